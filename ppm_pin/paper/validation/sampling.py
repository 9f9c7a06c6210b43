"""The states a model of the paper's robot is validated at: a grid over the actuator box plus seeded random states.

The actuator box is Table I's ``d1 in [d1_min, d1_max]``, ``d3 in [d3_min, d3_max]``.
A :class:`SampleSpec` fixes the sample completely (it is hashable, so the
expensive reference values can be cached per ``(params, spec)``):

- a ``grid x grid`` lattice over the box, every grid state moving at the same
  velocity :attr:`SampleSpec.grid_qd` (default ``[+qd_max, -qd_max]``, the
  fastest closing of the two sliders, where the velocity terms are largest), so
  the error over the grid can be drawn as a map of ``(d1, d3)``;
- ``n_states - grid**2`` random states: positions uniform over the box and
  velocities uniform over ``|qd_i| <= qd_max`` [m/s], from
  ``numpy.random.default_rng(seed)``;
- a typical acceleration per state, uniform over ``|qdd_i| <= qdd_max``
  [m/s^2], used to measure what a model error does to accelerations and forces.

The sizes (:data:`~ppm_pin.validation.sampling.DEFAULT_N_STATES`, ``DEFAULT_V_MAX``,
``DEFAULT_A_MAX``) are the engine's, for any mechanism (its ``v_max``, ``a_max``: here ``qd_max``, ``qdd_max``
in the paper robot's actuator names).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...errors import ParameterError
from ...validation.sampling import DEFAULT_A_MAX, DEFAULT_N_STATES, DEFAULT_V_MAX, check_half_width
from ..parameters import Parameters, as_parameters

__all__ = ["SampleSpec", "StateSample", "sample_states"]


@dataclasses.dataclass(frozen=True)
class SampleSpec:
    """How to sample states over the actuator box.

    Attributes:
        n_states: Total number of states (grid plus random), >= 1.
        grid: Grid points per axis; ``None`` picks ``floor(sqrt(n_states / 4))``,
            capped at 64 (a quarter of the states on the grid). 0 means no grid.
        qd_max: Largest actuator speed [m/s], > 0.
        qdd_max: Largest typical actuator acceleration [m/s^2], > 0.
        seed: Seed of ``numpy.random.default_rng``.
        grid_qd: Velocity of every grid state [m/s]; ``None`` means ``(qd_max, -qd_max)``.
    """

    n_states: int = DEFAULT_N_STATES
    grid: int | None = None
    qd_max: float = DEFAULT_V_MAX
    qdd_max: float = DEFAULT_A_MAX
    seed: int = 0
    grid_qd: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if (
            isinstance(self.n_states, bool)
            or not isinstance(self.n_states, (int, np.integer))
            or self.n_states < 1
        ):
            raise ParameterError(f"n_states must be an integer >= 1, got {self.n_states!r}")
        object.__setattr__(self, "n_states", int(self.n_states))
        grid = self.grid_side
        if grid * grid > self.n_states:
            raise ParameterError(
                f"grid = {grid} needs {grid * grid} states but n_states = {self.n_states}; "
                f"use grid <= {math.isqrt(self.n_states)}"
            )
        for name in ("qd_max", "qdd_max"):
            check_half_width(name, getattr(self, name))
        if self.grid_qd is not None:
            gqd = tuple(float(v) for v in self.grid_qd)
            if len(gqd) != 2 or not all(math.isfinite(v) for v in gqd):
                raise ParameterError(f"grid_qd must be two finite speeds [m/s], got {self.grid_qd!r}")
            object.__setattr__(self, "grid_qd", gqd)

    @property
    def grid_side(self) -> int:
        """Grid points per axis actually used."""
        if self.grid is None:
            return min(64, math.isqrt(self.n_states // 4))
        if isinstance(self.grid, bool) or not isinstance(self.grid, (int, np.integer)) or self.grid < 0:
            raise ParameterError(f"grid must be an integer >= 0, got {self.grid!r}")
        return int(self.grid)

    @property
    def grid_velocity(self) -> tuple[float, float]:
        """Velocity of the grid states [m/s]."""
        return self.grid_qd if self.grid_qd is not None else (self.qd_max, -self.qd_max)


@dataclasses.dataclass(frozen=True)
class StateSample:
    """States over the actuator box (the grid first, then the random states).

    Attributes:
        spec: The specification the sample was drawn from.
        q: Positions ``[d1, d3]`` [m], shape ``(N, 2)``.
        qd: Velocities [m/s], shape ``(N, 2)``.
        qdd: Typical accelerations [m/s^2], shape ``(N, 2)``.
        grid_d1: Grid values of d1 [m], shape ``(g,)`` (empty without a grid).
        grid_d3: Grid values of d3 [m], shape ``(g,)``; grid state ``i * g + j`` is
            ``(grid_d1[i], grid_d3[j])``.
    """

    spec: SampleSpec
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    grid_d1: np.ndarray
    grid_d3: np.ndarray

    @property
    def n_grid(self) -> int:
        """Number of grid states (the first ``n_grid`` rows)."""
        return self.grid_d1.size * self.grid_d3.size

    def __len__(self) -> int:
        return self.q.shape[0]


def sample_states(params: Parameters | None = None, spec: SampleSpec | None = None) -> StateSample:
    """Draw the states of ``spec`` over the actuator box of ``params`` (default Table I)."""
    p = as_parameters(params)
    spec = SampleSpec() if spec is None else spec
    rng = np.random.default_rng(spec.seed)
    g = spec.grid_side
    lo, hi = np.array(p.actuator_lower), np.array(p.actuator_upper)
    g1 = np.linspace(p.d1_min, p.d1_max, g) if g else np.zeros(0)
    g3 = np.linspace(p.d3_min, p.d3_max, g) if g else np.zeros(0)
    q_grid = np.stack(np.meshgrid(g1, g3, indexing="ij"), axis=-1).reshape(-1, 2)
    qd_grid = np.broadcast_to(np.array(spec.grid_velocity), q_grid.shape)
    n_random = spec.n_states - q_grid.shape[0]
    q_rand = rng.uniform(lo, hi, size=(n_random, 2))
    qd_rand = rng.uniform(-spec.qd_max, spec.qd_max, size=(n_random, 2))
    q = np.concatenate([q_grid, q_rand])
    qd = np.concatenate([qd_grid, qd_rand])
    qdd = rng.uniform(-spec.qdd_max, spec.qdd_max, size=(spec.n_states, 2))
    for a in (q, qd, qdd, g1, g3):
        a.setflags(write=False)
    return StateSample(spec=spec, q=q, qd=qd, qdd=qdd, grid_d1=g1, grid_d3=g3)
