"""Type stubs of the Rust extension ``telerun._telerun`` (python/src/lib.rs). Arrays in are
numpy float64 or float32 arrays, or lists of numbers (one dimension)."""

from typing import Any, Union

import numpy as np
import numpy.typing as npt

Floats = Union[npt.NDArray[np.float64], npt.NDArray[np.float32], list[float]]

OBSERVATION: int
ACTION_RAD: float
TICKS_PER_ACTION: int
SIGMA: float
MAX_GAMMA_RAD: float
GROUND_M: float
SECONDS: float

class TelerunError(ValueError):
    """An error of telerun: a bad file, key or value (the message names it)."""

class Robot:
    """A simulated robot (the hopper or the biped), stepped one control tick at a time."""

    def __init__(self, robot: str = "hopper", set: list[str] | None = None) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def joints(self) -> int: ...
    @property
    def period(self) -> float:
        """The control period, s."""
    def reset(self) -> None: ...
    def step(self, targets: Floats, ticks: int = 1) -> None:
        """``ticks`` control ticks with motor targets ``targets`` (rad, one per joint)."""
    def state(self) -> dict[str, Any]:
        """``t``, ``q_a``, ``qd_a``, ``q_u``, ``qd_u``, ``tau_j``, ``energy``,
        ``base_position``, ``base_velocity``, ``base_acceleration``, ``gamma``, ``gamma_rate``,
        ``foot_contact``, ``foot_force``, ``foot_in_base``, ``foot_in_world``, ``com``."""

class Trajectory:
    """A periodic gait (``telerun.trajectory/2``): Fourier series per channel and Θ."""

    @staticmethod
    def load(path: str) -> Trajectory:
        """A trajectory file, or ``"thesis"``."""
    @property
    def names(self) -> list[str]:
        """Θ's free parameters: A1…An, d1…dn, omega, phi2…phin."""
    @property
    def theta(self) -> npt.NDArray[np.float64]: ...
    @property
    def joints(self) -> list[int]:
        """The joints the channels drive, 1-based."""
    def evaluate(
        self, t: float | Floats, theta: dict[str, float] | None = None
    ) -> npt.NDArray[np.float64]:
        """Motor targets at times ``t``: ``len(t) × channels``."""
    def to_json(self) -> str: ...

class BalanceEnv:
    """The balance task of thesis 3.5 (the core of ``telerun/HopperBalance-v0``)."""

    def __init__(
        self,
        trajectory: str = "thesis",
        theta: dict[str, float] | None = None,
        start_s: float | None = None,
        action: str = "joints",
        vary_start: bool = False,
        robot: str = "hopper",
        set: list[str] | None = None,
    ) -> None: ...
    @property
    def action_size(self) -> int: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float64]: ...
    def step(self, action: Floats) -> tuple[npt.NDArray[np.float64], float, bool, bool]: ...
    def state(self) -> dict[str, Any]: ...
    def roll_out(self, policy: Policy | None = None, seed: int | None = None) -> dict[str, Any]: ...

class BalanceVec:
    """``n`` balance environments stepped together in Rust (next-step autoreset)."""

    def __init__(
        self,
        n: int,
        trajectory: str = "thesis",
        theta: dict[str, float] | None = None,
        start_s: float | None = None,
        action: str = "joints",
        vary_start: bool = False,
        robot: str = "hopper",
        set: list[str] | None = None,
    ) -> None: ...
    def __len__(self) -> int: ...
    @property
    def action_size(self) -> int: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float64]: ...
    def step(
        self, actions: Floats
    ) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_], npt.NDArray[np.bool_]
    ]: ...

class Policy:
    """A learned policy (``telerun.policy/1``): observation(s) -> deterministic action(s)."""

    def __init__(self, path: str) -> None: ...
    @property
    def metadata(self) -> dict[str, str]: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def action_size(self) -> int: ...
    def __call__(self, observation: Floats) -> npt.NDArray[np.float64]: ...

def fit(
    csv: str,
    channels: list[str] | None = None,
    window: tuple[float, float] | None = None,
    order: int | None = None,
    out: str | None = None,
    force: bool = False,
) -> Trajectory:
    """Fits a periodic gait to a recording (as ``telerun fit``) and writes its file; the
    order is 4 when not given (8 for a quadruped's recording)."""

def replay_json(
    trajectory: str,
    theta: dict[str, float] | None = None,
    robot: str | None = None,
    set: list[str] | None = None,
    transient: int = 5,
    periods: int = 20,
    v0: float | None = None,
    episodes: int = 1,
    seed: int = 0,
    record: str | None = None,
    force: bool = False,
) -> str: ...
def observation_names() -> list[str]: ...
