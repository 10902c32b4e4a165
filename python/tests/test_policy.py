"""The committed balance policy (policies/hopper_balance.safetensors), evaluated without
PyTorch: its MLP recomputed with numpy from the file, the thesis's evaluation (3.5.2: upright
for 20 s) over 100 seeded starts, the gait alone tipping within 3 s, and `telerun replay
--policy` giving the same episodes in Rust."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
import safetensors.numpy

import telerun
from conftest import ROOT, run_json

POLICY = ROOT / "policies" / "hopper_balance.safetensors"
ENV = "telerun/HopperBalance-v0"


def numpy_policy(path):
    """The file's MLP with numpy: ReLU between the layers, tanh at the end (in float64)."""
    t = safetensors.numpy.load_file(str(path))
    layers = [(t[f"layers.{i}.weight"], t[f"layers.{i}.bias"]) for i in range(len(t) // 2)]

    def act(o):
        x = np.asarray(o, dtype=np.float32).astype(np.float64)
        for k, (w, b) in enumerate(layers):
            x = x @ w.T + b
            x = np.maximum(x, 0) if k < len(layers) - 1 else np.tanh(x)
        return x

    return act


STARTS = 100


def episodes(policy):
    """`STARTS` seeded varied starts (seeds 0, 1, …) played through Gymnasium, the policy
    called from Python."""
    env = gymnasium.make(ENV, vary_start=True)
    out = []
    for seed in range(STARTS):
        o, info = env.reset(seed=seed)
        x0 = info["x"]
        while True:
            o, r, terminated, truncated, info = env.step(policy(o))
            if terminated or truncated:
                break
        out.append({"seconds": info["t"], "fell": terminated, "distance_m": info["x"] - x0})
    return out


def test_the_policy_file_is_its_mlp():
    policy = telerun.load_policy(POLICY)
    assert policy.metadata["format"] == "telerun.policy/1"
    assert policy.metadata["env"] == ENV
    assert (policy.observation_size, policy.action_size) == (17, 2)
    o = np.random.default_rng(0).normal(size=(200, 17)) * 2
    # telerun computes in f32 (as PyTorch did), numpy here in f64: the observation's
    # normalisation folded into the first layer makes its terms large (1/σ up to ~1e2), so the
    # f32 rounding of the sums reaches ~1e-5.
    np.testing.assert_allclose(policy(o), numpy_policy(POLICY)(o), atol=1e-4)


@pytest.fixture(scope="module")
def ours():
    return episodes(telerun.load_policy(POLICY))


def test_the_policy_keeps_the_hopper_upright_and_the_gait_alone_does_not(ours):
    upright = [e for e in ours if not e["fell"]]
    print("fell:", [(seed, round(e["seconds"], 2)) for seed, e in enumerate(ours) if e["fell"]])
    # Issue 13's 9 of 10 on 100 starts (this policy: 95; two of its falls are seeds 2 and 5,
    # so seeds 0-9 alone give 8; policies/README.md).
    assert len(upright) >= 90
    # Upright for the whole 20 s, and at least as far as the thesis's 1.9 m.
    assert all(e["seconds"] == pytest.approx(20.0, abs=0.02) for e in upright)
    assert all(e["distance_m"] >= 1.9 for e in upright)
    # Without it every start tips over within 3 s (thesis: after 2-3 jumps).
    alone = episodes(lambda o: np.zeros(2, dtype=np.float32))
    print("alone: at most", round(max(e["seconds"] for e in alone), 2), "s")
    assert all(e["fell"] and e["seconds"] < 3.0 for e in alone)


def test_replay_with_the_policy_in_rust_gives_the_python_evaluation(ours):
    python = ours
    rust = run_json(
        "replay", "thesis", "--policy", str(POLICY), "--episodes", str(STARTS), "--seed", "0"
    )
    assert len(rust["episodes"]) == len(python) == STARTS
    assert rust["upright"] == sum(not e["fell"] for e in python)
    for p, r in zip(python, rust["episodes"]):
        assert r["fell"] == p["fell"]
        assert r["seconds"] == pytest.approx(p["seconds"], abs=1e-9)
        assert r["distance_m"] == pytest.approx(p["distance_m"], rel=0.01, abs=1e-3)
