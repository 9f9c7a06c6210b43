"""Types of the compiled closed-chain core (cpp/bindings/chain_module.cpp); see ppm_pin.models.closed_chain."""

from collections.abc import Sequence

import numpy as np

ASSEMBLY_TOLERANCE: float
SINGULARITY_TOLERANCE: float
WARM_START_RADIUS: float
QUATERNION_TOLERANCE: float
MAX_NEWTON_STEPS: int
MAX_DAMPED_STEPS: int
GIL_RELEASE_WORK: int
STATUS: dict[str, int]
PINOCCHIO_VERSION: str

class Failure(RuntimeError):
    """args: (status, state index, coordinate index, sigma, residual, value, message, x)."""

class ChainModel:
    nq: int
    nv: int
    m: int
    nu: int
    nx: int
    nd: int
    length_scale: float
    constant_subspaces: bool
    independent_v: list[int]
    dependent_v: list[int]
    row_kind: list[int]
    linear_v: list[bool]
    row_weights: list[float]
    column_weights: list[float]
    x_scale: list[float]
    def __init__(
        self,
        model: object,
        closures: Sequence[tuple[int, int, int, tuple[float, float, float]]],
        couplings: Sequence[tuple[int, int, float, float]],
        springs: Sequence[tuple[int, float, float, float]],
        independent: Sequence[int],
        q_reference: np.ndarray,
        warm_start: bool,
    ) -> None: ...

_Guess = np.ndarray | list[float] | None

class ChainData:
    def __init__(self, model: ChainModel) -> None: ...
    def reset_warm(self) -> None: ...
    def set_box(self, lower: np.ndarray, upper: np.ndarray) -> None: ...
    def clear_box(self) -> None: ...
    def assemble(self, x: np.ndarray, guess: _Guess = None, from_guess: bool = False) -> np.ndarray: ...
    def dynamics(
        self, x: np.ndarray, u: np.ndarray, guess: _Guess = None
    ) -> tuple[np.ndarray, np.ndarray]: ...
    def forward(self, x: np.ndarray, u: np.ndarray, F: np.ndarray, guess: _Guess = None) -> np.ndarray: ...
    def inverse(self, x: np.ndarray, u: np.ndarray, ud: np.ndarray, guess: _Guess = None) -> np.ndarray: ...
    def derivatives(
        self, forward: bool, x: np.ndarray, u: np.ndarray, w: np.ndarray, guess: _Guess = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def velocity_map(self, x: np.ndarray, guess: _Guess = None) -> np.ndarray: ...
    def full_state(
        self, x: np.ndarray, u: np.ndarray, guess: _Guess = None
    ) -> tuple[np.ndarray, np.ndarray]: ...
    def dynamics_from_full_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def solve_constrained(
        self, x: np.ndarray, u: np.ndarray, F: np.ndarray, guess: _Guess = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def rk4_held(
        self, x0: np.ndarray, u0: np.ndarray, F: np.ndarray, guess: _Guess, h: float, n_steps: int
    ) -> tuple[np.ndarray, np.ndarray]: ...
    def closure_terms(self, q: np.ndarray, v: np.ndarray | None = None) -> tuple[np.ndarray, ...]: ...
    def closure_gaps(self, q: np.ndarray) -> np.ndarray: ...
    def close(self, q: np.ndarray, columns: Sequence[int]) -> tuple[np.ndarray, float]: ...

def held_runs(
    datas: Sequence[ChainData],
    x0: np.ndarray,
    u0: np.ndarray,
    F: np.ndarray,
    h: float,
    n_steps: int,
    gaps: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int]:
    """Run r on datas[r]: (with gaps) the largest closure gap of the assembled x0[r], then rk4_held;
    (xs, us, gaps or None, first failed run or -1)."""

class PidLaw:
    """The sampled PID computed-torque law of eq. (18) (cpp/control/pid_law.hpp) and its state."""

    n: int
    period: float
    integral: np.ndarray
    def __init__(
        self,
        n: int,
        period: float,
        kp: Sequence[float],
        ki: Sequence[float],
        kd: Sequence[float],
        gain_rows: int,
        alpha: Sequence[float],
        alpha_per_run: bool,
        limit: Sequence[float],
        anti_windup: bool,
        from_error: Sequence[float],
        estimate: Sequence[float],
    ) -> None: ...
    def check_runs(self, runs: int) -> str: ...
    def reset(self) -> None: ...
    def pre(
        self, q_meas: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray, a_d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def post(self, M: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    def commit(self) -> None: ...
    def demand(
        self, M: np.ndarray, C: np.ndarray, a_d: np.ndarray, e: np.ndarray, z: np.ndarray, edot: np.ndarray
    ) -> np.ndarray: ...
    def saturate(self, demand: np.ndarray) -> np.ndarray: ...
    def integrate_mask(self, demand: np.ndarray, e: np.ndarray) -> np.ndarray: ...

def closed_loop(
    law: PidLaw,
    ctl_data: ChainData,
    plant_datas: Sequence[ChainData],
    x: np.ndarray,
    u: np.ndarray,
    profile: tuple[np.ndarray, np.ndarray, np.ndarray, int],
    sensing: tuple[np.ndarray | None, np.ndarray | None],
    steps: tuple[float, int, int, bool],
    records: tuple[
        np.ndarray, np.ndarray, np.ndarray, int, tuple[np.ndarray, ...] | None, int, np.ndarray | None
    ],
) -> int:
    """K periods of the sampled eq. (18) loop on the compiled plant(s), records written in place; the
    number of periods completed."""
