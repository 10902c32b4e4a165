"""The package's face of the library: robots, trajectories, fit and replay, and its errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import telerun
from conftest import run_json


def test_a_standing_hopper_keeps_its_time_and_stands():
    hopper = telerun.Robot("hopper")
    assert (hopper.name, hopper.joints, hopper.period) == ("hopper", 2, 0.001)
    s0 = hopper.state()
    hopper.step(s0["q_a"], ticks=1000)
    s = hopper.state()
    # 1000 ticks of 1 ms; held at its start pose it neither falls nor leaves the ground far.
    assert s["t"] == pytest.approx(1.0, abs=1e-9)
    assert abs(s["base_position"][1] - s0["base_position"][1]) < 0.02
    assert s["foot_contact"] == [True]
    hopper.reset()
    assert hopper.state()["t"] == 0.0
    biped = telerun.Robot("biped")
    assert biped.joints == 6 and biped.state()["foot_force"].shape == (2, 2)


def test_the_quadruped_stands_on_four_feet_in_3d():
    quadruped = telerun.Robot("quadruped")
    assert quadruped.joints == 12
    s0 = quadruped.state()
    quadruped.step(s0["q_u"], ticks=1000)
    s = quadruped.state()
    assert s["t"] == pytest.approx(1.0, abs=1e-9)
    assert s["foot_contact"] == [True] * 4
    # Standing still the ground carries the weight: m g = 12.743 kg x 9.81 m/s^2 = 125.0 N.
    assert s["foot_force"][:, 1].sum() == pytest.approx(12.743 * 9.81, rel=0.02)
    assert abs(s["base_position"][1] - s0["base_position"][1]) < 0.02
    assert np.abs(s["roll_pitch_yaw"]).max() < 0.02
    # The feet stand at the hips (x +-0.1881 m) and 0.04675 + 0.08 m out: the CoM, near the
    # middle, is about 0.127 m from the nearest (side) edge of their rectangle.
    assert 0.10 < s["margin"] < 0.14
    assert np.allclose(s["zmp"], s["cop"], atol=0.005)


def test_a_cpg_gait_replays_on_the_quadruped_with_its_theta():
    # The slow trot with a longer step: Θ changed as for a fitted trajectory.
    r = telerun.replay("cpg:trot-slow", {"d_step": 0.04}, periods=6, transient=2)
    assert r["preset"] == "trot-slow"
    assert r["theta"]["d_step"] == 0.04
    # Its stance share: (pi / 3 pi) / (pi / 12 pi + pi / 3 pi) = 0.8.
    assert r["commanded_duty_factor"] == pytest.approx(0.8)
    assert len(r["footfalls"]["duty_factor"]) == 4
    assert r["v_m_s"] > 0.05
    with pytest.raises(telerun.TelerunError, match="unknown parameter `A1` of a CPG gait"):
        telerun.replay("cpg:trot-slow", {"A1": 1.0})
    with pytest.raises(telerun.TelerunError, match="no such CPG gait"):
        telerun.replay("cpg:gallop")


def test_errors_name_the_bad_value():
    hopper = telerun.Robot("hopper")
    with pytest.raises(telerun.TelerunError, match="3 targets for a robot of 2 joints"):
        hopper.step(np.zeros(3))
    with pytest.raises(ValueError, match="nope.json"):
        telerun.Trajectory.load("nope.json")
    with pytest.raises(telerun.TelerunError, match="unknown parameter `A9`"):
        telerun.replay("thesis", {"A9": 1.0})
    with pytest.raises(telerun.TelerunError, match="`biped` is not a hopper"):
        telerun.BalanceEnv(robot="biped")
    with pytest.raises(telerun.TelerunError, match="no robot description `wheel`"):
        telerun.Robot("wheel")


def test_a_trajectory_is_its_fourier_series():
    """Eq. 3.8 recomputed from the file's own text with numpy: q_j(t) = A_j (a0 + Σ_k a_k
    cos(kω(t + φ_j)) + b_k sin(kω(t + φ_j))) + d_j."""
    traj = telerun.Trajectory.load("thesis")
    assert traj.names == ["A1", "A2", "d1", "d2", "omega", "phi2"]
    assert traj.joints == [1, 2]
    f = json.loads(traj.to_json())
    th = f["theta"]
    t = np.linspace(0.0, 1.3, 57)
    expected = []
    for j, c in enumerate(f["channels"]):
        u = th["omega"] * (t + th["phase"][j])
        k = np.arange(1, len(c["a"]) + 1)[:, None]
        series = c["a0"] + (np.array(c["a"])[:, None] * np.cos(k * u)).sum(0)
        series += (np.array(c["b"])[:, None] * np.sin(k * u)).sum(0)
        expected.append(th["gain"][j] * series + th["offset"][j])
    np.testing.assert_allclose(traj.evaluate(t), np.array(expected).T, rtol=0, atol=1e-12)
    moved = traj.evaluate(0.3, {"d1": th["offset"][0] + 0.1})
    np.testing.assert_allclose(moved[0, 0] - traj.evaluate(0.3)[0, 0], 0.1, atol=1e-12)


def test_replay_reports_what_the_command_does():
    """The same report, key for key and value for value, as `telerun replay`."""
    ours = telerun.replay("thesis", {"omega": 12.0}, periods=8)
    theirs = run_json("replay", "thesis", "--theta", "omega=12", "--periods", "8")
    assert ours == theirs
    assert ours["theta"]["omega"] == 12.0 and ours["hops"] > 0


def test_a_replay_recorded_and_fitted_gives_back_its_gait(tmp_path):
    """The thesis's gait played (Θ0, ω0 = 2π/0.5 s), recorded to CSV, fitted: the fit finds its
    frequency and the targets' shape again."""
    csv = tmp_path / "replay.csv"
    telerun.replay("thesis", record=csv, periods=20)
    assert csv.exists() and csv.with_suffix(".json").exists()
    fitted = telerun.fit(csv)
    thesis = telerun.Trajectory.load("thesis")
    omega = dict(zip(thesis.names, thesis.theta))["omega"]
    got = dict(zip(fitted.names, fitted.theta))["omega"]
    assert got == pytest.approx(omega, rel=0.01)
    t = np.linspace(0, 2 * math.pi / omega, 50)
    # Same gait up to the time origin: compare the ranges of each channel.
    for j in range(2):
        a, b = fitted.evaluate(t)[:, j], thesis.evaluate(t)[:, j]
        assert np.ptp(a) == pytest.approx(np.ptp(b), rel=0.05)
