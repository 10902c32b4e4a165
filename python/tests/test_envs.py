"""The Gymnasium environments: the checker, the observation's layout, the feedforward gait
alone tipping over (thesis 3.5.2: 2-3 jumps), the vector form against single environments,
the polar variant and the wrappers."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import telerun
from telerun.wrappers import ActionFilter, History

IDS = ["telerun/HopperBalance-v0", "telerun/HopperBalancePolar-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasiums_checker_passes(env_id):
    env = gymnasium.make(env_id, vary_start=True)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_the_observation_is_eq_3_12_in_its_documented_order():
    env = gymnasium.make("telerun/HopperBalance-v0")
    o, info = env.reset(seed=3)
    names = telerun.observation_names()
    assert len(names) == len(o) == telerun.OBSERVATION == 17
    for _ in range(20):
        o, r, terminated, truncated, info = env.step(np.array([0.3, -0.2], dtype=np.float32))
    s = env.unwrapped._env.state()
    by = dict(zip(names, o.astype(np.float64)))
    f32 = lambda v: float(np.float32(v))  # noqa: E731
    assert by["gamma"] == f32(s["gamma"]) and by["gamma_rate"] == f32(s["gamma_rate"])
    assert by["x_b_z"] == f32(s["base_position"][1])
    assert [by["q_u_1"], by["q_u_2"]] == [f32(v) for v in s["q_u"]]
    assert [by["qd_a_1"], by["qd_a_2"]] == [f32(v) for v in s["qd_a"]]
    # The feedforward targets at the trajectory time now (t0 = 0.75 s, 20 steps of 15 ms).
    traj = telerun.Trajectory.load("thesis")
    q = traj.evaluate(0.75 + 20 * 0.015, {"d2": 0.3})[0]
    assert [by["traj_1"], by["traj_2"]] == pytest.approx(q, abs=1e-6)
    # Eq. 3.15 with σ = 0.4.
    assert r == pytest.approx(math.exp(-0.5 * (s["gamma"] / 0.4) ** 2) / (0.4 * math.sqrt(2 * math.pi)))
    assert info["t"] == pytest.approx(20 * 0.015, abs=1e-9)


def test_without_the_agent_the_hopper_tips_within_3_s():
    env = gymnasium.make("telerun/HopperBalance-v0")
    env.reset(seed=0)
    for k in range(1, 2000):
        o, r, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert k * 0.015 < 3.0
    assert abs(o[15]) >= telerun.MAX_GAMMA_RAD * (1 - 1e-6) or o[10] <= telerun.GROUND_M + 1e-6


def test_the_vector_env_steps_as_single_envs_and_autoresets_next_step():
    n, seed = 4, 11
    vec = gymnasium.make_vec("telerun/HopperBalance-v0", num_envs=n, vary_start=True)
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    singles = [gymnasium.make("telerun/HopperBalance-v0", vary_start=True) for _ in range(n)]
    o, _ = vec.reset(seed=seed)
    for i, e in enumerate(singles):
        oi, _ = e.reset(seed=seed + i)
        np.testing.assert_array_equal(o[i], oi)
    # Different seeds, different pushes (xd_b_x, up to ±0.05 m/s).
    pushes = o[:, 11]
    assert len(set(pushes.tolist())) == n and np.all(np.abs(pushes) <= 0.05)
    rng = np.random.default_rng(0)
    done = np.zeros(n, bool)
    ended_at = None
    for k in range(400):
        a = rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
        o, r, term, trunc, _ = vec.step(a)
        for i, e in enumerate(singles):
            if done[i]:
                # Next-step autoreset: the action is ignored, the first observation returned.
                first, _ = e.reset()
                np.testing.assert_array_equal(o[i], first)
                assert (r[i], term[i], trunc[i]) == (0.0, False, False)
                done[i] = False
                continue
            oi, ri, ti, tri, _ = e.step(a[i])
            np.testing.assert_array_equal(o[i], oi)
            assert (r[i], term[i], trunc[i]) == (ri, ti, tri)
            if ti or tri:
                done[i] = True
                ended_at = ended_at or k
    assert ended_at is not None, "no episode ended in 6 s of random actions"
    vec.close()


def test_the_polar_variant_turns_the_whole_leg():
    env = gymnasium.make("telerun/HopperBalancePolar-v0")
    assert env.action_space.shape == (1,)
    a = gymnasium.make("telerun/HopperBalance-v0")
    o1, _ = env.reset(seed=0)
    o2, _ = a.reset(seed=0)
    np.testing.assert_array_equal(o1, o2)
    # +1 on the polar angle is +0.2 rad on both joints' targets.
    for _ in range(5):
        p = env.step(np.array([0.5], dtype=np.float32))[0]
        j = a.step(np.array([0.5, 0.5], dtype=np.float32))[0]
    np.testing.assert_array_equal(p, j)


def test_the_action_filter_is_a_10_hz_low_pass():
    env = ActionFilter(gymnasium.make("telerun/HopperBalance-v0"))
    alpha = 1 - math.exp(-2 * math.pi * 10 / (1000 / 15))
    assert env.alpha == pytest.approx(alpha) and alpha == pytest.approx(0.6103, abs=1e-4)
    env.reset(seed=0)
    for k in range(1, 4):
        filtered = env.action(np.ones(2))
        np.testing.assert_allclose(filtered, 1 - (1 - alpha) ** k, rtol=1e-6)


def test_the_history_holds_the_last_observations_and_actions():
    env = History(gymnasium.make("telerun/HopperBalance-v0"), horizon=2)
    assert env.observation_space.shape == (2 * 17 + 2 * 2,)
    o0, _ = env.reset(seed=0)
    np.testing.assert_array_equal(o0[:17], 0)
    a = np.array([0.1, -0.2], dtype=np.float32)
    o1, *_ = env.step(a)
    np.testing.assert_array_equal(o1[:17], o0[17:34])
    np.testing.assert_array_equal(o1[-2:], a)
    np.testing.assert_array_equal(o1[34:36], 0)
