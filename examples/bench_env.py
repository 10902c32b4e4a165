"""Agent steps per second of `telerun/HopperBalance-v0` (each step 15 control ticks of 1 kHz,
the motors at 8 kHz within), through Gymnasium as an agent sees it:

    python examples/bench_env.py [--seconds 5] [--repeats 3]

Single environment (`gymnasium.make`) and a vector of 8 (`gymnasium.make_vec`, stepped in
Rust), on one core (one process pinned to CPU 0) and on two (two such processes at once,
pinned to CPUs 0 and 1, their rates summed). Random actions; episodes reset as they end.
Prints one JSON object of medians over the repeats.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import time

import gymnasium
import numpy as np

import telerun  # noqa: F401  (registers the environments)

ENV = "telerun/HopperBalance-v0"


def rate(kind: str, seconds: float, cpu: int) -> float:
    """Agent steps per second of `kind` (single | vec8) over `seconds`, pinned to `cpu`."""
    os.sched_setaffinity(0, {cpu})
    rng = np.random.default_rng(cpu)
    if kind == "single":
        env = gymnasium.make(ENV)
        env.reset(seed=0)
        actions = rng.uniform(-1, 1, (1000, 2)).astype(np.float32)
        steps, start = 0, time.perf_counter()
        while time.perf_counter() - start < seconds:
            for a in actions:
                _, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    env.reset()
            steps += len(actions)
        return steps / (time.perf_counter() - start)
    env = gymnasium.make_vec(ENV, num_envs=8)
    env.reset(seed=0)
    actions = rng.uniform(-1, 1, (100, 8, 2)).astype(np.float32)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions:
            env.step(a)
        steps += 8 * len(actions)
    return steps / (time.perf_counter() - start)


def _worker(kind: str, seconds: float, cpu: int, out: multiprocessing.Queue) -> None:
    out.put(rate(kind, seconds, cpu))


def on_cores(kind: str, seconds: float, cores: int) -> float:
    """The summed rate of `cores` processes at once, one per CPU."""
    context = multiprocessing.get_context("spawn")
    out = context.Queue()
    processes = [context.Process(target=_worker, args=(kind, seconds, c, out)) for c in range(cores)]
    for p in processes:
        p.start()
    rates = [out.get() for _ in processes]
    for p in processes:
        p.join()
    return sum(rates)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    figures = {}
    for kind in ("single", "vec8"):
        for cores in (1, 2):
            rates = [on_cores(kind, args.seconds, cores) for _ in range(args.repeats)]
            figures[f"{kind}_{cores}_core{'s' if cores > 1 else ''}_steps_per_s"] = statistics.median(rates)
    print(json.dumps({"env": ENV, "ticks_per_step": telerun.TICKS_PER_ACTION, **figures}))


if __name__ == "__main__":
    main()
