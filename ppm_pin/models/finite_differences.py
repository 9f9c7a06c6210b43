"""Derivatives of any model's dynamics by central finite differences (the fallback).

For a model without analytical derivatives (see
:class:`~ppm_pin.models.interface.DifferentiableModel`), the partials of

.. math:: \\ddot q = f(q, \\dot q, F) \\quad\\text{and}\\quad F = g(q, \\dot q, \\ddot q)

are estimated column by column with central differences

.. math:: \\frac{\\partial f}{\\partial x_j} \\approx \\frac{f(x + h_j e_j) - f(x - h_j e_j)}{2 h_j},
    \\qquad h_j = \\epsilon^{1/3} \\max(|x_j|, x_{\\rm min}),

in SI units (``epsilon`` the double-precision machine epsilon, ``x_min`` =
:data:`_STEP_FLOOR` = 1e-2, so ``h_j`` is about 6e-7 m at a slider position of 0.1 m and
6e-8 at rest): truncation and round-off errors balance at about ``epsilon^(2/3)``, i.e.
1e-10 relative where the dynamics vary on a scale of ``|x|``; where they vary faster
(a few mm from a singular configuration) the truncation grows as ``(h/scale)^2``,
about 1e-7 there. Where a step leaves the model's
domain (e.g. an actuator range, which the model refuses with a :class:`~ppm_pin.errors.PPMError`),
the one-sided second-order formula ``(-3 f(x) + 4 f(x + h) - f(x + 2h)) / 2h`` is used on
the side that stays inside, state by state.

Costs 12 dynamics evaluations per state (batched), against one fused kernel call for
the analytical derivatives of the closed forms: use those where available.
"""

from __future__ import annotations

import numpy as np

from .._arrays import as_state_array, broadcast_states
from ..errors import PPMError

__all__ = ["forward_dynamics_derivatives", "inverse_dynamics_derivatives"]

_STEP_SCALE = float(np.finfo(float).eps) ** (1.0 / 3.0)
"""Relative step of the central differences, ``epsilon^(1/3)`` (about 6.1e-6)."""


_STEP_FLOOR = 1e-2
"""Smallest magnitude [SI] the step is scaled from (a zero coordinate still gets a step)."""


def _steps(x: np.ndarray) -> np.ndarray:
    return _STEP_SCALE * np.maximum(_STEP_FLOOR, np.abs(x))


def _central_difference(fn, args: list[np.ndarray], index: int) -> np.ndarray:
    """``d fn(*args) / d args[index]`` of a function of ``(N, n)`` arrays returning ``(N, m)``.

    Returns ``(N, m, n)``: column ``j`` is the derivative with respect to ``args[index][:, j]``.
    Falls back to one-sided second-order differences for states where a central step fails
    with a :class:`PPMError`.
    """
    x = args[index]
    cols = []
    for j in range(x.shape[-1]):
        h = _steps(x[:, j])

        def at(k: float, rows=slice(None), j=j, h=h):
            moved = [a[rows].copy() for a in args]
            moved[index][:, j] += k * h[rows]
            return np.asarray(fn(*moved), dtype=float)

        try:
            d = (at(1.0) - at(-1.0)) / (2.0 * h[:, None])
        except PPMError:
            rows = []
            for i in range(x.shape[0]):
                r = slice(i, i + 1)
                hi = h[i]
                try:
                    rows.append((at(1.0, r) - at(-1.0, r))[0] / (2.0 * hi))
                    continue
                except PPMError:
                    pass
                f0 = at(0.0, r)[0]
                try:
                    rows.append((-3.0 * f0 + 4.0 * at(1.0, r)[0] - at(2.0, r)[0]) / (2.0 * hi))
                except PPMError:
                    rows.append((3.0 * f0 - 4.0 * at(-1.0, r)[0] + at(-2.0, r)[0]) / (2.0 * hi))
            d = np.array(rows)
        cols.append(d)
    return np.stack(cols, axis=-1)


def _prepare(arrays, names, n: int):
    arrays = [as_state_array(a, name, n) for a, name in zip(arrays, names)]
    arrays = broadcast_states(*arrays, names=names)
    lead = arrays[0].shape[:-1]
    return lead, [np.ascontiguousarray(a.reshape(-1, n)) for a in arrays]


def _derivatives(fn, arrays, names):
    n = np.shape(arrays[0])[-1] if np.ndim(arrays[0]) else 2  # the state's coordinates (2: the paper's)
    lead, flat = _prepare(arrays, names, n)
    fn(*flat)  # the unperturbed state must evaluate: the model's own error if not
    shape = lead + (n, n)
    return tuple(_central_difference(fn, flat, k).reshape(shape) for k in range(3))


def forward_dynamics_derivatives(model, q, v, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(dqdd_dq, dqdd_dqd, dqdd_dF)`` of ``model.forward_dynamics`` by central differences.

    Args:
        model: Any :class:`~ppm_pin.models.interface.DynamicsModel`; ``n``, its number of
            independent coordinates, is the last axis of ``q`` (the paper's robot: ``(d1, d3)``, n = 2).
        q: Independent positions (the paper's robot: actuator positions [m]), ``(n,)`` or ``(..., n)``.
        v: Their velocities, broadcast with ``q``.
        tau: Their forces (N or N m), broadcast with ``q``.

    Returns:
        Three arrays ``(..., n, n)``, ``[..., i, j] = d qdd_i / d x_j`` ([1/s^2], [1/s], [1/kg]
        on the paper's robot).
    """
    return _derivatives(model.forward_dynamics, (q, v, tau), ("q", "v", "tau"))


def inverse_dynamics_derivatives(model, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(dF_dq, dF_dqd, dF_dqdd)`` of ``model.inverse_dynamics`` by central differences.

    Returns:
        Three arrays ``(..., n, n)``, ``[..., i, j] = d F_i / d x_j`` ([N/m], [N s/m], [kg] on the
        paper's robot); ``n`` as for :func:`forward_dynamics_derivatives`.
    """
    return _derivatives(model.inverse_dynamics, (q, v, a), ("q", "v", "a"))
