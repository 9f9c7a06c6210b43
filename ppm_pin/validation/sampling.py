"""The states a model is validated at: a grid over the actuator box plus seeded random states.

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
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import AssemblyError, ParameterError, SingularConfigurationError, ValidationError
from ..paper.parameters import Parameters, as_parameters

__all__ = [
    "ChainSample",
    "SampleSpec",
    "StateSample",
    "sample_chain_states",
    "sample_states",
    "DEFAULT_CHAIN_SPAN",
    "DEFAULT_N_STATES",
    "DEFAULT_QD_MAX",
    "DEFAULT_QDD_MAX",
]

DEFAULT_N_STATES = 4096
"""Default sample size: ~0.2-0.6 s of reference evaluation (55-150 us per state)."""
DEFAULT_QD_MAX = 0.5
"""Largest actuator speed sampled [m/s] (the paper's 7.5 mm move in 70 ms peaks near 0.2 m/s)."""
DEFAULT_QDD_MAX = 10.0
"""Largest typical actuator acceleration [m/s^2] (the paper's quintic move peaks near 9 m/s^2)."""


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
    qd_max: float = DEFAULT_QD_MAX
    qdd_max: float = DEFAULT_QDD_MAX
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
            _check_half_width(name, getattr(self, name))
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


_MAX_HALF_WIDTH = float(np.finfo(float).max) / 2.0
"""Largest half-width of a uniform draw ``[-a, a]``: its width ``2 a`` must be a finite double."""


def _check_half_width(name: str, value) -> None:
    """Refuse a half-width (``qd_max``, ``qdd_max``, ``span``) that is not a number in (0, 8.99e307]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(value) and 0 < value <= _MAX_HALF_WIDTH):
        raise ParameterError(
            f"{name} must be a finite number > 0 and at most {_MAX_HALF_WIDTH:.3g} (the states are drawn "
            f"uniformly in +-{name}, a width that must be a finite double), got {value!r}"
        )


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


DEFAULT_CHAIN_SPAN = 0.2
"""Half-width of the box of independent coordinates sampled around a closed chain's reference
configuration: [rad] for an angle, times the mechanism's length scale [m] for a length."""


@dataclasses.dataclass(frozen=True, eq=False)
class ChainSample:
    """States of a closed chain drawn around its reference configuration (:func:`sample_chain_states`).

    Attributes:
        q: Independent coordinates ``x``, ``(N, nx)`` [rad or m; a floating base's position [m]
            and unit quaternion ``(x, y, z, w)``].
        qd: Their velocities ``u``, ``(N, nu)`` [rad/s or m/s].
        qdd: Typical accelerations, ``(N, nu)`` [rad/s^2 or m/s^2].
        dropped: States drawn but left out: the loop does not close there, or the closed pose
            is singular (:data:`~ppm_pin.models.closed_chain.SINGULARITY_TOLERANCE`).
        half_width: Half-width of the box per velocity coordinate (the tangent space of ``x``,
            ``(nu,)``) [rad or m].
        centre: The reference coordinates the box is centred on, ``(nx,)``.
        linear: Per velocity coordinate, whether it is a length [m] (else an angle [rad]).
        labels: Per velocity coordinate, a name: the joint's, or ``{root}.vx`` ... ``{root}.wz``
            for the 6 of a floating base (LOCAL frame: linear, then angular).
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    dropped: int
    half_width: np.ndarray
    centre: np.ndarray
    linear: tuple[bool, ...]
    labels: tuple[str, ...] = ()


def sample_chain_states(
    chain,
    n_states: int = DEFAULT_N_STATES,
    *,
    span: float = DEFAULT_CHAIN_SPAN,
    qd_max: float = DEFAULT_QD_MAX,
    qdd_max: float = DEFAULT_QDD_MAX,
    seed: int = 0,
) -> ChainSample:
    """Seeded states of a :class:`~ppm_pin.models.closed_chain.ClosedChainModel` near its reference.

    Positions ``x = x_ref (+) dx`` with ``dx`` uniform in ``+- w`` per velocity coordinate
    (``w = span`` [rad] for an angle, ``span * L`` [m] for a length, ``L`` the chain's
    ``length_scale``); ``(+)`` is addition, and on a floating base the free-flyer's integration
    on its Lie group (``pin.integrate``: the root moves by up to ``span * L`` along each of its
    LOCAL axes and turns by a rotation vector of up to ``span`` [rad] per axis, so its
    quaternion stays a unit one). Velocities uniform in ``|qd_i| <= qd_max``, accelerations in
    ``|qdd_i| <= qdd_max`` (per coordinate, in its own unit). A drawn position where the loops
    do not close or the closed pose is singular is left out (counted in ``dropped``); if more
    than half are, the box is too large for this mechanism and
    :class:`~ppm_pin.errors.ValidationError` says so.

    Raises:
        ParameterError: a bad ``n_states``, ``span``, ``qd_max``, ``qdd_max`` or ``seed``.
        ValidationError: too many states dropped.
    """
    import pinocchio as pin

    if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 1:
        raise ParameterError(f"n_states must be an integer >= 1, got {n_states!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be an integer >= 0, got {seed!r}")
    for name, value in (("span", span), ("qd_max", qd_max), ("qdd_max", qdd_max)):
        _check_half_width(name, value)
    labels, linear = chain.coordinates, chain.linear_coordinates
    half = np.where(linear, span * chain.length_scale, span)
    centre = chain.reference_coordinates()
    rng = np.random.default_rng(seed)
    dx = rng.uniform(-1.0, 1.0, (n_states, chain.nu)) * half
    qd = rng.uniform(-qd_max, qd_max, (n_states, chain.nu))
    qdd = rng.uniform(-qdd_max, qdd_max, (n_states, chain.nu))
    if chain.floating_base is None:
        x = centre + dx
    else:
        free = pin.liegroups.SE3()
        x = np.empty((n_states, chain.nx))
        x[:, :7] = [free.integrate(centre[:7], d[:6]) for d in dx]
        x[:, 7:] = centre[7:] + dx[:, 6:]
    keep = np.ones(n_states, dtype=bool)
    for i, xi in enumerate(x):
        try:
            chain.velocity_map(xi)
        except (AssemblyError, SingularConfigurationError):
            keep[i] = False
    dropped = int(n_states - keep.sum())
    if dropped > n_states // 2:
        raise ValidationError(
            f"{dropped} of {n_states} states drawn within +-{half.tolist()} of the reference coordinates "
            f"{centre.tolist()} of {chain.name!r} do not close or are singular; sample a smaller box (span)"
        )
    out = [a[keep] for a in (x, qd, qdd)]
    for a in out:
        a.setflags(write=False)
    return ChainSample(out[0], out[1], out[2], dropped, half, centre, linear, labels)
