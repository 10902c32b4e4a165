"""Gymnasium environments of the thesis's balance task (section 3.5), stepped in Rust.

Observation (eq. 3.12), 17 float32 values in this order (``telerun.observation_names()``):
``traj(t)`` (2, the feedforward motor targets, rad), ``q_u`` (2, link angles, rad), ``q̇_u`` (2,
rad/s), ``q_a`` (2, motor angles, rad), ``q̇_a`` (2, rad/s), the base height (m), the base
velocity x, z (m/s), the base acceleration x, z (m/s², as an IMU less gravity), γ (rad), γ̇
(rad/s). The thesis's TERMINAL is ``terminated``.

Action (eq. 3.13/3.14): in [-1, 1], scaled to ±0.2 rad and added to the trajectory's targets
(``action="joints"``, two values), or turning the foot tip's polar angle about the hip by up to
±0.2 rad (``action="polar"``, one value, chapter 5). One step holds it for 15 control ticks of
1 kHz (66.6 Hz; the motors run at 8 kHz within).

Reward (eq. 3.15): exp(-½ (γ/σ)²) / (σ √(2π)), σ = 0.4. Terminated when the base comes down to
5 cm or |γ| ≥ 40°; truncated after 20 s. ``info`` holds the episode's time ``t`` (s) and the
base's x (m).

Reset: the hopper at rest at the trajectory's pose at the start time, balanced on its foot
(turned about the hip until its centre of mass is above the foot: γ ≈ -0.11 rad for the
default gait).
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from telerun._telerun import OBSERVATION, BalanceEnv, BalanceVec

_OBSERVATION_SPACE = spaces.Box(-np.inf, np.inf, shape=(OBSERVATION,), dtype=np.float32)


def _options(trajectory, theta, start_s, action, vary_start, robot, set, render_mode) -> tuple:
    """The Rust core's arguments from an environment's options."""
    if render_mode is not None:
        raise ValueError(f"render_mode={render_mode!r}: this environment does not render")
    return (os.fspath(trajectory), dict(theta) if theta else None, start_s, action, vary_start, robot, set)


def _action_space(size: int) -> spaces.Box:
    return spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)


class HopperBalanceEnv(gymnasium.Env):
    """``telerun/HopperBalance-v0`` (``action="joints"``) and ``telerun/HopperBalancePolar-v0``
    (``action="polar"``).

    Options: ``trajectory`` (a ``telerun.trajectory`` file; default ``"thesis"``: section
    3.5.2's gait, Θ0 with d2 = -0.3 in the thesis's convention), ``theta`` (name -> value
    changes of Θ), ``start_s`` (the trajectory time an episode starts at, 0.75 s),
    ``vary_start`` (each reset drops the hopper from up to 1 cm and pushes it by up to ±0.05
    m/s, from the seeded generator), ``robot`` and ``set`` (the robot file and changed keys).
    The thesis's 10 Hz action filter and observation history (appendix E) are the wrappers
    ``telerun.wrappers.ActionFilter`` and ``telerun.wrappers.History``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        action: str = "joints",
        trajectory: str | os.PathLike[str] = "thesis",
        theta: dict[str, float] | None = None,
        start_s: float | None = None,
        vary_start: bool = False,
        robot: str = "hopper",
        set: list[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._env = BalanceEnv(*_options(trajectory, theta, start_s, action, vary_start, robot, set, render_mode))
        self.observation_space = _OBSERVATION_SPACE
        self.action_space = _action_space(self._env.action_size)

    def _info(self) -> dict[str, Any]:
        s = self._env.state()
        return {"t": s["t"], "x": float(s["base_position"][0])}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            # The first reset without a seed draws one, as Gymnasium's environments do.
            seed = int(self.np_random.integers(2**63))
        self._seeded = True
        o = self._env.reset(seed)
        return o.astype(np.float32), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        o, r, terminated, truncated = self._env.step(np.asarray(action, dtype=np.float64))
        return o.astype(np.float32), r, terminated, truncated, self._info()

    def roll_out(self, policy: Any = None, seed: int | None = None) -> dict[str, Any]:
        """One episode from ``reset(seed)`` with a ``telerun.Policy`` (none: zero actions),
        played in Rust: ``seconds``, ``fell``, ``distance_m``, ``speed_m_s``, ``return``,
        ``steps``."""
        return self._env.roll_out(policy, seed)


class HopperBalanceVectorEnv(VectorEnv):
    """``gymnasium.make_vec("telerun/HopperBalance-v0", num_envs=N)``: N environments stepped
    together in Rust, autoreset in Gymnasium's next-step mode (the step after an episode ended
    resets it, ignores its action and returns its first observation with reward 0).
    Environment i of ``reset(seed=s)`` is seeded s + i. The options are those of
    ``HopperBalanceEnv``."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        action: str = "joints",
        trajectory: str | os.PathLike[str] = "thesis",
        theta: dict[str, float] | None = None,
        start_s: float | None = None,
        vary_start: bool = False,
        robot: str = "hopper",
        set: list[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._envs = BalanceVec(
            num_envs, *_options(trajectory, theta, start_s, action, vary_start, robot, set, render_mode)
        )
        self.num_envs = num_envs
        self.single_observation_space = _OBSERVATION_SPACE
        self.single_action_space = _action_space(self._envs.action_size)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, num_envs
        )

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if isinstance(seed, list):
            first = seed[0]
            if first is None or seed != [first + i for i in range(len(seed))]:
                raise ValueError(f"seed={seed}: seeds must be consecutive (s, s + 1, ...)")
            seed = first
        super().reset(seed=seed)
        if seed is None and not hasattr(self, "_seeded"):
            # As the single environment: the first reset without a seed draws one.
            seed = int(self.np_random.integers(2**62))
        self._seeded = True
        o = self._envs.reset(seed)
        return o.astype(np.float32), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        o, r, terminated, truncated = self._envs.step(np.asarray(actions, dtype=np.float64))
        return o.astype(np.float32), r, terminated, truncated, {}
