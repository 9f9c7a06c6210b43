"""Closed-form kinematics of the manipulator, eqs. (1) and (2) of the paper.

All functions are vectorised over leading dimensions: ``q`` has shape
``(2,)`` or ``(..., 2)`` holding ``[d1, d3]`` [m]; ``xy`` holds ``[x, y]`` of
the end-effector point G [m] in the base frame of Fig. 1.
"""

from __future__ import annotations

import math

import numpy as np

from .._arrays import as_state_array, real_scalar
from ..errors import ActuatorRangeError, AssemblyError, ParameterError, UnreachablePointError
from .parameters import Parameters, as_parameters

__all__ = [
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "in_workspace",
    "check_actuator_range",
    "RANGE_TOLERANCE",
]

RANGE_TOLERANCE = 1e-12
"""Slack [m] allowed on actuator ranges, so round-off at a bound is not an error."""


def _params(params: Parameters | None) -> Parameters:
    return as_parameters(params)


def in_workspace(q, params: Parameters | None = None, tol: float = RANGE_TOLERANCE) -> np.ndarray:
    """Boolean array: is each ``q = [d1, d3]`` inside the actuator ranges, widened by ``tol`` [m] (>= 0)?"""
    p = _params(params)
    tol = real_scalar(tol, "tol", "m")
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ParameterError(f"tol must be a finite number >= 0 m, got {tol!r}")
    q = as_state_array(q, "q")
    lo = np.array(p.actuator_lower) - tol
    hi = np.array(p.actuator_upper) + tol
    return np.all((q >= lo) & (q <= hi), axis=-1)


def check_actuator_range(q, params: Parameters | None = None, name: str = "q") -> np.ndarray:
    """Return ``q`` as an array, or raise :class:`ActuatorRangeError` naming the first bad entry."""
    p = _params(params)
    q = as_state_array(q, name)
    inside = in_workspace(q, p)
    if not np.all(inside):
        idx = np.argwhere(~np.asarray(inside).reshape(-1))[0][0]
        bad = q.reshape(-1, 2)[idx]
        raise ActuatorRangeError(
            f"{name} = [{float(bad[0])!r}, {float(bad[1])!r}] m (state {idx}) is outside the actuator ranges "
            f"d1 in [{p.d1_min}, {p.d1_max}] m, d3 in [{p.d3_min}, {p.d3_max}] m"
        )
    return q


def _half_span(q: np.ndarray, p: Parameters) -> tuple[np.ndarray, np.ndarray]:
    """u = (d3 - d1)/2 and h = sqrt(l^2 - u^2), the apex height above the rails."""
    u = 0.5 * (q[..., 1] - q[..., 0])
    arg = p.l**2 - u**2
    if np.any(u <= 0.0) or np.any(arg <= 0.0):
        bad = q.reshape(-1, 2)[np.argmax(((u <= 0) | (arg <= 0)).reshape(-1))]
        raise AssemblyError(
            f"q = [{float(bad[0])!r}, {float(bad[1])!r}] m cannot assemble: need 0 < d3 - d1 < 2 l = {2 * p.l!r} m"
        )
    return u, np.sqrt(arg)


def _link_angle(q, params: Parameters | None = None) -> np.ndarray:
    """theta2 = theta4 = acos((d3 - d1) / 2l) [rad], angle of both links to the X axis."""
    p = _params(params)
    q = as_state_array(q, "q")
    u, _ = _half_span(q, p)
    return np.arccos(u / p.l)


def forward_kinematics(q, params: Parameters | None = None, check_range: bool = False) -> np.ndarray:
    """Eq. (1): ``G = [(d1 + d3)/2, sqrt(l^2 - (d3 - d1)^2/4) + dy]`` [m].

    With ``check_range=True`` positions outside the actuator ranges raise
    :class:`ActuatorRangeError`; any q that cannot assemble raises
    :class:`AssemblyError`.
    """
    p = _params(params)
    q = check_actuator_range(q, p) if check_range else as_state_array(q, "q")
    _, h = _half_span(q, p)
    return np.stack([0.5 * (q[..., 0] + q[..., 1]), h + p.dy], axis=-1)


def inverse_kinematics(xy, params: Parameters | None = None, check_range: bool = True) -> np.ndarray:
    """Eq. (2): ``d1,3 = x -/+ sqrt(l^2 - (y - dy)^2)`` [m], the branch with d1 < d3.

    Points with ``y - dy`` outside ``(0, l)`` are unreachable
    (:class:`UnreachablePointError`); with ``check_range=True`` (default) a
    result outside the actuator ranges raises :class:`ActuatorRangeError`.
    """
    p = _params(params)
    xy = as_state_array(xy, "xy")
    height = xy[..., 1] - p.dy
    bad = (height <= 0.0) | (height >= p.l)
    if np.any(bad):
        pt = xy.reshape(-1, 2)[np.argmax(bad.reshape(-1))]
        raise UnreachablePointError(
            f"point [{float(pt[0])!r}, {float(pt[1])!r}] m is unreachable: need dy < y < dy + l, "
            f"i.e. y in ({p.dy!r}, {p.dy + p.l!r}) m"
        )
    half = np.sqrt(p.l**2 - height**2)
    q = np.stack([xy[..., 0] - half, xy[..., 0] + half], axis=-1)
    if check_range:
        check_actuator_range(q, p, name="inverse_kinematics(xy)")
    return q


def jacobian(q, params: Parameters | None = None) -> np.ndarray:
    """d G / d q of eq. (1), shape ``(..., 2, 2)``: rows (x, y), columns (d1, d3).

    .. math:: J = \\begin{bmatrix} 1/2 & 1/2 \\\\ u/(2h) & -u/(2h) \\end{bmatrix},
              \\quad u = (d_3 - d_1)/2,\\ h = \\sqrt{l^2 - u^2}
    """
    p = _params(params)
    q = as_state_array(q, "q")
    u, h = _half_span(q, p)
    k = u / (2.0 * h)
    J = np.empty(q.shape[:-1] + (2, 2))
    J[..., 0, :] = 0.5
    J[..., 1, 0] = k
    J[..., 1, 1] = -k
    return J
