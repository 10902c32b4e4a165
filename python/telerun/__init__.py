"""telerun for Python: the simulated hopper and biped of the "Tele Running" thesis, their gaits
(trajectories, fit, replay) and Gymnasium environments of its balance task (section 3.5).

Everything runs in telerun's Rust library (``telerun._telerun``); this package adds the Gymnasium
face and small conveniences. Importing it registers:

- ``telerun/HopperBalance-v0``: the thesis's balance task (eq. 3.12-3.15), actions on the two
  motor targets;
- ``telerun/HopperBalancePolar-v0``: the outlook of chapter 5, one action turning the foot tip's
  polar angle about the hip.

Both have a vector form stepped in Rust (``gymnasium.make_vec(id, num_envs=N)``).
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping

import gymnasium

from telerun._telerun import (
    ACTION_RAD,
    GROUND_M,
    MAX_GAMMA_RAD,
    OBSERVATION,
    SECONDS,
    SIGMA,
    TICKS_PER_ACTION,
    BalanceEnv,
    BalanceVec,
    Policy,
    Robot,
    TelerunError,
    Trajectory,
    fit,
    observation_names,
    replay_json,
)

__all__ = [
    "ACTION_RAD",
    "GROUND_M",
    "MAX_GAMMA_RAD",
    "OBSERVATION",
    "SECONDS",
    "SIGMA",
    "TICKS_PER_ACTION",
    "BalanceEnv",
    "BalanceVec",
    "Policy",
    "Robot",
    "TelerunError",
    "Trajectory",
    "fit",
    "load_policy",
    "observation_names",
    "replay",
]


def replay(
    trajectory: str | os.PathLike[str] = "thesis",
    theta: Mapping[str, float] | None = None,
    *,
    robot: str | None = None,
    set: list[str] | None = None,
    transient: int = 5,
    periods: int = 20,
    v0: float | None = None,
    episodes: int = 1,
    seed: int = 0,
    record: str | os.PathLike[str] | None = None,
    force: bool = False,
) -> dict[str, Any]:
    """Plays ``trajectory`` (a file, or ``"thesis"``) at Θ (the file's with ``theta`` changed)
    on the simulated robot (the hopper unless ``robot`` names another) and measures it: the
    same report, key for key, as ``telerun replay`` prints (v_m_s, cot, cot_v0, clearance_m,
    hops, footfalls, ...). ``"cpg:PRESET"`` (``"cpg:trot-slow"``, ...) plays a CPG gait on the
    quadruped instead, ``theta`` then its parameters (omega_stance, omega_swing, coupling,
    d_step, g_c, g_p, h)."""
    text = replay_json(
        os.fspath(trajectory),
        dict(theta) if theta else None,
        robot,
        set,
        transient,
        periods,
        v0,
        episodes,
        seed,
        os.fspath(record) if record is not None else None,
        force,
    )
    return json.loads(text)


def load_policy(path: str | os.PathLike[str]) -> Policy:
    """A learned policy file (``telerun.policy/1``, safetensors): a callable from an
    observation (or rows of them) to its deterministic action in [-1, 1], computed in Rust
    exactly as ``telerun replay --policy`` does."""
    return Policy(os.fspath(path))


for _id, _action in (
    ("telerun/HopperBalance-v0", "joints"),
    ("telerun/HopperBalancePolar-v0", "polar"),
):
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="telerun.envs:HopperBalanceEnv",
            vector_entry_point="telerun.envs:HopperBalanceVectorEnv",
            max_episode_steps=None,
            kwargs={"action": _action},
        )
