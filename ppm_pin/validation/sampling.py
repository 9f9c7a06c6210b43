"""The states a model of any mechanism is validated at, drawn through its closure.

:func:`_sample_chain_states` draws seeded states of a
:class:`~ppm_pin.models.closed_chain.ClosedChainModel` around its closed reference
configuration: positions in a box around it (a floating base moved on its Lie group), velocities
and typical accelerations uniform in ``+-v_max``, ``+-a_max`` per coordinate; states where the
loops do not close, or the pose is singular, left out. (The paper's robot is sampled over its
actuator box by :mod:`ppm_pin.paper.validation.sampling`.)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import AssemblyError, ParameterError, SingularConfigurationError, ValidationError

__all__ = ["check_half_width", "DEFAULT_CHAIN_SPAN", "DEFAULT_N_STATES", "DEFAULT_V_MAX", "DEFAULT_A_MAX"]

DEFAULT_N_STATES = 4096
"""Default sample size: ~0.2-0.6 s of reference evaluation (55-150 us per state)."""
DEFAULT_V_MAX = 0.5
"""Largest speed sampled per coordinate [m/s or rad/s] (the paper's 7.5 mm move in 70 ms peaks near 0.2 m/s)."""
DEFAULT_A_MAX = 10.0
"""Largest typical acceleration per coordinate [m/s^2 or rad/s^2] (the paper's quintic move peaks near 9 m/s^2)."""


_MAX_HALF_WIDTH = float(np.finfo(float).max) / 2.0
"""Largest half-width of a uniform draw ``[-a, a]``: its width ``2 a`` must be a finite double."""


def check_half_width(name: str, value) -> None:
    """Refuse a half-width (``v_max``, ``a_max``, ``span``) that is not a number in (0, 8.99e307]."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    if not (math.isfinite(value) and 0 < value <= _MAX_HALF_WIDTH):
        raise ParameterError(
            f"{name} must be a finite number > 0 and at most {_MAX_HALF_WIDTH:.3g} (the states are drawn "
            f"uniformly in +-{name}, a width that must be a finite double), got {value!r}"
        )


DEFAULT_CHAIN_SPAN = 0.2
"""Half-width of the box of independent coordinates sampled around a closed chain's reference
configuration: [rad] for an angle, times the mechanism's length scale [m] for a length."""


@dataclasses.dataclass(frozen=True, eq=False)
class _ChainSample:
    """States of a closed chain drawn around its reference configuration (:func:`_sample_chain_states`).

    Attributes:
        q: Independent coordinates, ``(N, nq)`` [rad or m; a floating base's position [m]
            and unit quaternion ``(x, y, z, w)``].
        v: Their velocities, ``(N, nv)`` [rad/s or m/s].
        a: Typical accelerations, ``(N, nv)`` [rad/s^2 or m/s^2].
        dropped: States drawn but left out: the loop does not close there, or the closed pose
            is singular (:data:`~ppm_pin.models.closed_chain.SINGULARITY_TOLERANCE`).
        half_width: Half-width of the box per velocity coordinate (the tangent space of ``q``,
            ``(nv,)``) [rad or m].
        centre: The reference coordinates the box is centred on, ``(nq,)``.
        linear: Per velocity coordinate, whether it is a length [m] (else an angle [rad]).
        labels: Per velocity coordinate, a name: the joint's, or ``{root}.vx`` ... ``{root}.wz``
            for the 6 of a floating base (LOCAL frame: linear, then angular).
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    dropped: int
    half_width: np.ndarray
    centre: np.ndarray
    linear: tuple[bool, ...]
    labels: tuple[str, ...] = ()


def _sample_chain_states(
    chain,
    n_states: int = DEFAULT_N_STATES,
    *,
    span: float = DEFAULT_CHAIN_SPAN,
    v_max: float = DEFAULT_V_MAX,
    a_max: float = DEFAULT_A_MAX,
    seed: int = 0,
) -> _ChainSample:
    """Seeded states of a :class:`~ppm_pin.models.closed_chain.ClosedChainModel` near its reference.

    Positions ``x = x_ref (+) dx`` with ``dx`` uniform in ``+- w`` per velocity coordinate
    (``w = span`` [rad] for an angle, ``span * L`` [m] for a length, ``L`` the chain's
    ``length_scale``); ``(+)`` is addition, and on a floating base the free-flyer's integration
    on its Lie group (``pin.integrate``: the root moves by up to ``span * L`` along each of its
    LOCAL axes and turns by a rotation vector of up to ``span`` [rad] per axis, so its
    quaternion stays a unit one). Velocities uniform in ``|v_i| <= v_max``, accelerations in
    ``|a_i| <= a_max`` (per coordinate, in its own unit). A drawn position where the loops
    do not close or the closed pose is singular is left out (counted in ``dropped``); if more
    than half are, the box is too large for this mechanism and
    :class:`~ppm_pin.errors.ValidationError` says so.

    Raises:
        ParameterError: a bad ``n_states``, ``span``, ``v_max``, ``a_max`` or ``seed``.
        ValidationError: too many states dropped.
    """
    import pinocchio as pin

    if isinstance(n_states, bool) or not isinstance(n_states, (int, np.integer)) or n_states < 1:
        raise ParameterError(f"n_states must be an integer >= 1, got {n_states!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be an integer >= 0, got {seed!r}")
    for name, value in (("span", span), ("v_max", v_max), ("a_max", a_max)):
        check_half_width(name, value)
    labels, linear = chain.coordinates, chain.linear_coordinates
    half = np.where(linear, span * chain.length_scale, span)
    centre = chain.reference_coordinates()
    rng = np.random.default_rng(seed)
    dx = rng.uniform(-1.0, 1.0, (n_states, chain.nv)) * half
    v = rng.uniform(-v_max, v_max, (n_states, chain.nv))
    a = rng.uniform(-a_max, a_max, (n_states, chain.nv))
    if chain.floating_base is None:
        x = centre + dx
    else:
        free = pin.liegroups.SE3()
        x = np.empty((n_states, chain.nq))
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
    out = [s[keep] for s in (x, v, a)]
    for s in out:
        s.setflags(write=False)
    return _ChainSample(out[0], out[1], out[2], dropped, half, centre, linear, labels)
