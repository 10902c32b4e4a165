"""The thesis's study of Θ (appendix C) with Optuna, shared by several worker processes.

    python examples/optuna_study.py [--trajectory thesis] [--storage study.log]
        [--study thesis] [--workers 2] [--trials 10] [--seed 0] [--transient 5] [--periods 20]

Each worker is a process of its own with a multivariate TPE sampler (`n_startup_trials=5`,
seeded `--seed` + its index) on one study in shared storage: a JournalStorage file (the
default; Optuna's journal takes a lock per write, so processes can share it) or any RDB URL
(`sqlite:///study.db`, `postgresql://…`) given as `--storage`. Each worker runs `--trials`
trials; a trial samples the period T uniformly within the trajectory's ω bounds (thesis: T in
[0.4, 0.6] s, ω = 2π/T) and the other parameters of Θ uniformly within theirs, plays the gait
with `telerun.replay` and scores it by CoT_v0 (eq. 3.10). Prints one JSON object: trials,
best value and Θ, wall time and trials per second.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import time

import optuna

import telerun


def storage(text: str) -> optuna.storages.BaseStorage | str:
    """An RDB URL as it is; anything else a journal file."""
    if "://" in text:
        return text
    return optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(text))


def space(trajectory: str) -> list[tuple[str, float, float]]:
    """(name, low, high) of Θ's free parameters from the trajectory's bounds, in `telerun
    optimize`'s order; ω as the bounds of T = 2π/ω."""
    b = json.loads(telerun.Trajectory.load(trajectory).to_json())["bounds"]
    n = len(b["gain"])
    low_w, high_w = b["omega"]
    return (
        [(f"A{j + 1}", *b["gain"][j]) for j in range(n)]
        + [(f"d{j + 1}", *b["offset"][j]) for j in range(n)]
        + [("T", 2 * math.pi / high_w, 2 * math.pi / low_w)]
        + [(f"phi{j + 1}", *b["phase"][j]) for j in range(1, n)]
    )


def theta_of(params: dict[str, float]) -> dict[str, float]:
    """Θ (telerun's names) of a trial's parameters: T becomes ω."""
    theta = {k: v for k, v in params.items() if k != "T"}
    theta["omega"] = 2 * math.pi / params["T"]
    return theta


def work(args: argparse.Namespace, worker: int) -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    parameters = space(args.trajectory)
    study = optuna.load_study(
        study_name=args.study,
        storage=storage(args.storage),
        sampler=optuna.samplers.TPESampler(
            n_startup_trials=5, multivariate=True, seed=args.seed + worker
        ),
    )

    def objective(trial: optuna.Trial) -> float:
        params = {name: trial.suggest_float(name, low, high) for name, low, high in parameters}
        report = telerun.replay(
            args.trajectory,
            theta_of(params),
            transient=args.transient,
            periods=args.periods,
        )
        return report["cot_v0"]

    study.optimize(objective, n_trials=args.trials)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trajectory", default="thesis")
    parser.add_argument("--storage", default="study.log")
    parser.add_argument("--study", default="thesis")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--trials", type=int, default=10, help="per worker")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--transient", type=int, default=5)
    parser.add_argument("--periods", type=int, default=20)
    args = parser.parse_args()
    optuna.create_study(
        study_name=args.study,
        storage=storage(args.storage),
        direction="minimize",
        load_if_exists=True,
    )
    started = time.monotonic()
    context = multiprocessing.get_context("spawn")
    workers = [context.Process(target=work, args=(args, w)) for w in range(args.workers)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    failed = [w.exitcode for w in workers if w.exitcode != 0]
    if failed:
        raise SystemExit(f"workers failed with exit codes {failed}")
    wall = time.monotonic() - started
    study = optuna.load_study(study_name=args.study, storage=storage(args.storage))
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    print(
        json.dumps(
            {
                "optuna": optuna.__version__,
                "workers": args.workers,
                "trials": len(study.trials),
                "complete": len(done),
                "best_value": study.best_value,
                "best_theta": theta_of(study.best_params),
                "wall_s": wall,
                "trials_per_s": args.workers * args.trials / wall,
            }
        )
    )


if __name__ == "__main__":
    main()
