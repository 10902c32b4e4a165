"""The thesis's balance agent (section 3.5): Soft Actor-Critic from stable-baselines3 on
`telerun/HopperBalance-v0`, exported as a `telerun.policy/1` file that telerun plays in Rust.

    pip install -e python[train]      # (or the pinned python/requirements-train.txt)
    python examples/train_balance.py --timesteps 300000 --seed 0 \
        --out policies/hopper_balance.safetensors [--checkpoints runs/balance] [--vary-start]

Hyperparameters: stable-baselines3's SAC defaults (lr 3e-4, batch 256, buffer 1e6, gamma
0.99, tau 0.005, automatic entropy) with appendix E's `learning_starts=600`, `train_freq=1`,
and hidden layers of 64-64 instead of 256-256 (`--net`: a gradient step of the smaller
networks costs a fraction, and on a 2-core machine the gradient steps are the training's
wall time); appendix E's other keys (`qf_learning_rate`, `policy_delay`,
`gradient_steps=10`, layer norm and dropout) are DroQ's of sbx, the JAX port the thesis used on
hardware, and not options of stable-baselines3's SAC. The policy is trained without the action
filter and the history (section 3.5.2 trained the simulated hopper without them; they are
`telerun.wrappers.ActionFilter` and `History`), so that the exported MLP maps the environment's
observation to its action directly.

Checkpoints (the model, its replay buffer and the normalisation) every 50,000 steps into
`--checkpoints`, and every `--eval-every` steps the actor exported there and evaluated over
the tests' 100 seeded varied starts (a JSON line on stderr: upright, the seeds it fell from, the
mean distance); a progress bar. At the end: the export, the largest difference between
PyTorch's deterministic actions and telerun's (Rust) on the observations of one episode, and
the evaluation, as JSON. Choose a checkpoint by other seeds than the tests' (policies/README.md
used 1000-1299). stable-baselines3's `check_env` runs
first.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import gymnasium
import numpy as np
import safetensors.numpy
import stable_baselines3
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import telerun

ENV = "telerun/HopperBalance-v0"


def export(model: SAC, path: str, metadata: dict[str, str]) -> None:
    """The actor's MLP (latent_pi's Linear layers, then mu) as `telerun.policy/1`, with the
    observation normalisation folded into its first layer: W (o - μ)/s + b = (W/s) o + (b -
    (W/s) μ), s = √(σ² + ε), so the file maps the environment's raw observation."""
    actor = model.policy.actor
    linears = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [actor.mu]
    assert all(isinstance(m, torch.nn.ReLU) for m in actor.latent_pi if not isinstance(m, torch.nn.Linear))
    weights = [m.weight.detach().cpu().numpy().astype(np.float64) for m in linears]
    biases = [m.bias.detach().cpu().numpy().astype(np.float64) for m in linears]
    normalize = model.get_vec_normalize_env()
    if normalize is not None:
        rms = normalize.obs_rms
        scale = 1.0 / np.sqrt(rms.var + normalize.epsilon)
        biases[0] = biases[0] - weights[0] @ (rms.mean * scale)
        weights[0] = weights[0] * scale
    tensors = {}
    for i, (w, b) in enumerate(zip(weights, biases)):
        tensors[f"layers.{i}.weight"] = w.astype(np.float32)
        tensors[f"layers.{i}.bias"] = b.astype(np.float32)
    safetensors.numpy.save_file(tensors, path, metadata={"format": "telerun.policy/1", **metadata})


def evaluate(policy: telerun.Policy, starts: int = 100) -> list[dict]:
    """`policy` over `starts` varied starts seeded 0, 1, …, played in Rust."""
    env = gymnasium.make(ENV, vary_start=True).unwrapped
    return [env.roll_out(policy, seed=s) for s in range(starts)]


class HardStarts(gymnasium.Wrapper):
    """With probability `p`, a reset is drawn again until its start is a hard one: pushed by at
    least `push` m/s, either way or (`backward`) only against the gait's direction. The varied
    starts push by up to ±0.05 m/s; the policies trained on the uniform draw fall mostly from
    the strongest backward pushes from a low drop (test seeds 2 and 5, policies/README.md),
    which the uniform draw rarely gives."""

    def __init__(self, env: gymnasium.Env, p: float, push: float, backward: bool):
        super().__init__(env)
        self.p, self.push, self.backward = p, push, backward
        self.velocity = telerun.observation_names().index("xd_b_x")

    def hard(self, o: np.ndarray) -> bool:
        v = o[self.velocity]
        return (-v if self.backward else abs(v)) >= self.push

    def reset(self, **kwargs):
        o, info = self.env.reset(**kwargs)
        if self.np_random.random() < self.p:
            while not self.hard(o):
                o, info = self.env.reset()
        return o, info


class Progress(BaseCallback):
    """Every `every` steps: the actor exported into the checkpoints and evaluated, one JSON
    line on stderr (how the training's progress is followed without TensorBoard)."""

    def __init__(self, every: int, folder: str, metadata: dict[str, str]):
        super().__init__()
        self.every, self.folder, self.metadata = every, folder, metadata

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            path = os.path.join(self.folder, f"policy_{self.num_timesteps}.safetensors")
            export(self.model, path, {**self.metadata, "timesteps": str(self.num_timesteps)})
            episodes = evaluate(telerun.load_policy(path))
            line = {
                "timesteps": self.num_timesteps,
                "upright": sum(not e["fell"] for e in episodes),
                "fell": [seed for seed, e in enumerate(episodes) if e["fell"]],
                "distance_m": round(float(np.mean([e["distance_m"] for e in episodes])), 2),
            }
            print(json.dumps(line), file=sys.stderr, flush=True)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--timesteps", type=int, default=300_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="policies/hopper_balance.safetensors")
    parser.add_argument("--checkpoints", default="runs/balance")
    parser.add_argument("--vary-start", action="store_true", help="train from varied starts")
    parser.add_argument("--threads", type=int, default=1, help="PyTorch threads")
    parser.add_argument("--eval-every", type=int, default=20_000, help="steps between evaluations")
    parser.add_argument(
        "--normalize", action="store_true", help="normalise observations (folded into the export)"
    )
    parser.add_argument(
        "--hard-starts",
        type=float,
        default=0.0,
        help="probability that a training start is a hard one (HardStarts; with --vary-start)",
    )
    parser.add_argument(
        "--hard-push", type=float, default=0.03, help="the push of a hard start, m/s, at least"
    )
    parser.add_argument(
        "--backward", action="store_true", help="hard starts are pushed backwards only"
    )
    parser.add_argument(
        "--resume",
        help="go on from a checkpoint (CHECKPOINTS/sac_N_steps.zip, its replay buffer and normalisation beside it)",
    )
    parser.add_argument(
        "--net", default="64,64", help="hidden layers of actor and critics (SB3's default: 256,256)"
    )
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    check_env(gymnasium.make(ENV, vary_start=args.vary_start).unwrapped)
    def make() -> gymnasium.Env:
        env = gymnasium.make(ENV, vary_start=args.vary_start)
        if args.hard_starts == 0:
            return env
        return HardStarts(env, args.hard_starts, args.hard_push, args.backward)

    env = DummyVecEnv([make])
    if args.resume:
        folder, name = os.path.split(args.resume)
        steps = name.removeprefix("sac_").removesuffix("_steps.zip")
        if args.normalize:
            env = VecNormalize.load(os.path.join(folder, f"sac_vecnormalize_{steps}_steps.pkl"), env)
        model = SAC.load(args.resume, env=env, device="cpu")
        model.load_replay_buffer(os.path.join(folder, f"sac_replay_buffer_{steps}_steps.pkl"))
    else:
        if args.normalize:
            # Running mean and variance of the observation (base accelerations reach 100
            # m/s², angles 1 rad); no clipping, so that export() can fold it into the MLP.
            env = VecNormalize(env, norm_obs=True, norm_reward=False, clip_obs=1e9)
        model = SAC(
            "MlpPolicy",
            env,
            learning_starts=600,
            train_freq=1,
            seed=args.seed,
            verbose=0,
            device="cpu",
            policy_kwargs={"net_arch": [int(n) for n in args.net.split(",")]},
        )
    checkpoints = CheckpointCallback(
        save_freq=50_000,
        save_path=args.checkpoints,
        name_prefix="sac",
        save_replay_buffer=True,
        save_vecnormalize=True,
    )
    metadata = {
        "env": ENV,
        "command": " ".join(["python", *sys.argv]),
        "seed": str(args.seed),
        "vary_start": str(args.vary_start),
        "hard_starts": str(args.hard_starts),
        "hard_push": str(args.hard_push),
        "backward": str(args.backward),
        "resumed_from": args.resume or "",
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }
    os.makedirs(args.checkpoints, exist_ok=True)
    progress = Progress(args.eval_every, args.checkpoints, metadata)
    started = time.monotonic()
    model.learn(
        total_timesteps=args.timesteps,
        callback=[checkpoints, progress],
        progress_bar=True,
        reset_num_timesteps=not args.resume,
    )
    wall = time.monotonic() - started
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    export(
        model,
        args.out,
        {**metadata, "timesteps": str(model.num_timesteps), "wall_time_s": f"{wall:.0f}"},
    )
    policy = telerun.load_policy(args.out)
    episodes = evaluate(policy)
    evaluation = gymnasium.make(ENV, vary_start=True).unwrapped
    # PyTorch's actor against telerun's on the observations of one episode.
    o, _ = evaluation.reset(seed=0)
    observations = []
    for _ in range(1000):
        observations.append(o)
        o, _, terminated, truncated, _ = evaluation.step(policy(o))
        if terminated or truncated:
            break
    observations = np.array(observations, dtype=np.float32)
    normalize = model.get_vec_normalize_env()
    inputs = normalize.normalize_obs(observations) if normalize is not None else observations
    theirs, _ = model.predict(inputs, deterministic=True)
    difference = float(np.abs(policy(observations) - theirs).max())
    print(
        json.dumps(
            {
                "out": args.out,
                "timesteps": args.timesteps,
                "wall_time_s": wall,
                "torch_vs_telerun_max_abs": difference,
                "upright": sum(not e["fell"] for e in episodes),
                "episodes": episodes,
            }
        )
    )


if __name__ == "__main__":
    main()
