"""Optuna's TPE driving `telerun replay`: the reference `telerun optimize` is compared with
at equal trials, set up as the thesis's study (appendix C): `TPESampler(multivariate=True,
n_startup_trials=5)`, the period T sampled uniformly (ω = 2π/T), CoT_v0.

Usage:
    python -m venv /tmp/optuna && /tmp/optuna/bin/pip install -r python/requirements-test.txt
    /tmp/optuna/bin/python scripts/optuna_compare.py TRAJ.json [--trials 50] [--seed 0]
        [--telerun target/release/telerun] [--robot hopper] [--transient 5] [--periods 20]

Each trial plays one episode with `telerun replay TRAJ --theta …` and scores it with the
replay's `cot_v0` (eq. 3.10), within the trajectory's bounds (`telerun.trajectory/2`: a gain,
offset and phase per channel, channel 1's phase fixed at 0; ω's as bounds of T), in the order
`telerun optimize` searches them (A1…An, d1…dn, T, phi2…phin). Prints one JSON object: the
best cost and Θ, and every trial's cost.
"""

import argparse
import json
import math
import subprocess
import time

import optuna


def parameters(bounds: dict) -> list:
    """(name, [low, high]) of Θ's free parameters, `omega` with ω's bounds."""
    n = len(bounds["gain"])
    return (
        [(f"A{j + 1}", bounds["gain"][j]) for j in range(n)]
        + [(f"d{j + 1}", bounds["offset"][j]) for j in range(n)]
        + [("omega", bounds["omega"])]
        + [(f"phi{j + 1}", bounds["phase"][j]) for j in range(1, n)]
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("trajectory")
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--telerun", default="telerun")
    parser.add_argument("--robot", default="hopper")
    parser.add_argument("--transient", type=int, default=5)
    parser.add_argument("--periods", type=int, default=20)
    args = parser.parse_args()
    with open(args.trajectory) as f:
        space = parameters(json.load(f)["bounds"])

    def objective(trial: optuna.Trial) -> float:
        theta = {}
        for p, (low, high) in space:
            if p == "omega":
                theta[p] = 2.0 * math.pi / trial.suggest_float("T", 2.0 * math.pi / high, 2.0 * math.pi / low)
            else:
                theta[p] = trial.suggest_float(p, low, high)
        out = subprocess.run(
            [
                args.telerun, "replay", args.trajectory, "--robot", args.robot,
                "--theta", ",".join(f"{p}={v!r}" for p, v in theta.items()),
                "--transient", str(args.transient), "--periods", str(args.periods),
            ],
            capture_output=True, text=True, check=False,
        )
        if out.returncode != 0:
            raise RuntimeError(out.stderr.strip())
        return json.loads(out.stdout)["cot_v0"]

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="minimize",
        sampler=optuna.samplers.TPESampler(n_startup_trials=5, multivariate=True, seed=args.seed),
    )
    started = time.monotonic()
    study.optimize(objective, n_trials=args.trials, catch=(RuntimeError,))
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    print(json.dumps({
        "sampler": "optuna TPESampler(multivariate=True)",
        "optuna": optuna.__version__,
        "trials": len(study.trials),
        "complete": len(done),
        "wall_s": time.monotonic() - started,
        "best_cost": study.best_value if done else None,
        "best_theta": study.best_params if done else None,
        "costs": [t.value for t in study.trials],
    }))


if __name__ == "__main__":
    main()
