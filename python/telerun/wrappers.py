"""The wrappers of the thesis's hardware training (appendix E): the action filter and the
observation history, for any environment with a Box observation and action."""

from __future__ import annotations

import math
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces


class ActionFilter(gymnasium.ActionWrapper):
    """A first-order low-pass on the action (appendix E: corner 10 Hz at the agent's 66.6 Hz;
    section 3.5.3: the raw policy's noise is harmful to the motors). y_k = y_{k-1} + α (a_k -
    y_{k-1}), α = 1 - exp(-2π f_c / f_s); reset to zero with the environment."""

    def __init__(self, env: gymnasium.Env, cutoff_hz: float = 10.0, rate_hz: float = 1000.0 / 15):
        super().__init__(env)
        if not (0 < cutoff_hz and 0 < rate_hz):
            raise ValueError(f"cutoff_hz={cutoff_hz}, rate_hz={rate_hz}: both must be positive")
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff_hz / rate_hz)
        self._y = np.zeros(env.action_space.shape, dtype=np.float64)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._y[:] = 0.0
        return self.env.reset(**kwargs)

    def action(self, action: Any) -> np.ndarray:
        self._y += self.alpha * (np.asarray(action, dtype=np.float64) - self._y)
        return self._y.astype(self.env.action_space.dtype)


class History(gymnasium.Wrapper):
    """The last ``horizon`` observations and actions as one observation (appendix E's
    ``HistoryWrapper`` of rl_zoo3, horizon 2): [o_{k-h+1} … o_k, a_{k-h} … a_{k-1}], zeros
    before the episode's start."""

    def __init__(self, env: gymnasium.Env, horizon: int = 2):
        super().__init__(env)
        if horizon < 1:
            raise ValueError(f"horizon={horizon}: at least 1")
        o, a = env.observation_space, env.action_space
        assert isinstance(o, spaces.Box) and isinstance(a, spaces.Box)
        self.horizon = horizon
        low = np.concatenate([np.tile(o.low, horizon), np.tile(a.low, horizon)])
        high = np.concatenate([np.tile(o.high, horizon), np.tile(a.high, horizon)])
        self.observation_space = spaces.Box(low, high, dtype=o.dtype)
        self._o = np.zeros((horizon, o.shape[0]), dtype=o.dtype)
        self._a = np.zeros((horizon, a.shape[0]), dtype=o.dtype)

    def _observation(self) -> np.ndarray:
        return np.concatenate([self._o.ravel(), self._a.ravel()])

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        o, info = self.env.reset(**kwargs)
        self._o[:] = 0.0
        self._a[:] = 0.0
        self._o[-1] = o
        return self._observation(), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        o, r, terminated, truncated, info = self.env.step(action)
        self._o = np.roll(self._o, -1, axis=0)
        self._o[-1] = o
        self._a = np.roll(self._a, -1, axis=0)
        self._a[-1] = action
        return self._observation(), r, terminated, truncated, info
