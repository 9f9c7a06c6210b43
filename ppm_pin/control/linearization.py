"""Linearisation of the actuated dynamics about a state, and its zero-order-hold discretisation.

With the state ``x = [q, v]`` (the paper's robot: ``q = [d1, d3]`` [m], ``v`` [m/s]) and the
input ``u = tau`` [N], eq. (3) gives ``x' = [v, M(q)^{-1}(tau - C(q, v))]``; about ``(q, v, tau)``

.. math::

    \\delta x' = A\\,\\delta x + B\\,\\delta u, \\qquad
    A = \\begin{bmatrix} 0 & I \\\\ \\partial\\ddot q/\\partial q & \\partial\\ddot q/\\partial\\dot q
        \\end{bmatrix}, \\qquad
    B = \\begin{bmatrix} 0 \\\\ \\partial\\ddot q/\\partial F \\end{bmatrix} = \\begin{bmatrix} 0 \\\\ M^{-1}
        \\end{bmatrix},

and with the input held over a sample ``dt`` (zero-order hold),

.. math::

    \\exp\\Big(\\begin{bmatrix} A & B \\\\ 0 & 0 \\end{bmatrix} dt\\Big)
        = \\begin{bmatrix} A_d & B_d \\\\ 0 & I \\end{bmatrix}, \\qquad
    \\delta x_{k+1} = A_d\\,\\delta x_k + B_d\\,\\delta u_k.

The derivatives come from the model's ``forward_dynamics_derivatives`` when it has one
(analytical: the closed forms of :mod:`ppm_pin.paper.symbolic`, the Pinocchio models), else from
central finite differences of its ``forward_dynamics``
(:mod:`ppm_pin.models.finite_differences`, about 1e-10 relative, 12 evaluations per state).
The linearisation is about an arbitrary ``(q, qd, F)``, not only an equilibrium: the
constant term ``f(x0, u0)`` is left out (it is ``[qd, qdd]`` at the point).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from .._arrays import as_real_array
from ..errors import InputShapeError, ParameterError
from ..models import finite_differences

__all__ = ["linearize", "discretize_zoh", "METHODS"]

METHODS = ("auto", "analytic", "finite_difference")
"""``method`` of :func:`linearize`: the model's derivatives if it has them (``auto``), only those
(``analytic``, an error if missing), or central finite differences."""


def _derivatives(model, q, v, tau, method: str):
    if method not in METHODS:
        raise ParameterError(f"method must be one of {METHODS}, got {method!r}")
    analytic = getattr(model, "forward_dynamics_derivatives", None)
    if method == "analytic" and analytic is None:
        raise ParameterError(
            f"model {getattr(model, 'name', model)!r} has no forward_dynamics_derivatives; "
            "use method='finite_difference' or 'auto'"
        )
    if analytic is not None and method != "finite_difference":
        return analytic(q, v, tau)
    return finite_differences.forward_dynamics_derivatives(model, q, v, tau)


def linearize(model, q, v, tau, method: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``x' = [v, a]`` about ``(q, v, tau)`` (continuous time).

    Args:
        model: Any :class:`~ppm_pin.models.interface.DynamicsModel` of ``n`` independent
            coordinates (``model.coordinates``; the paper's robot: ``(d1, d3)``).
        q: Independent positions, ``(n,)`` or ``(..., n)`` (the paper's robot: [m]).
        v: Their velocities, broadcast with ``q``.
        tau: Their forces, broadcast with ``q``.
        method: One of :data:`METHODS`.

    Returns:
        ``A`` ``(..., 2n, 2n)`` and ``B`` ``(..., 2n, n)`` for the state ``[q, v]`` and the input
        ``tau`` (the paper's robot: ``[d1, d3, d1dot, d3dot]`` and ``[F1, F3]``, blocks in 1/s^2,
        1/s and 1/kg).
    """
    a_q, a_v, a_tau = _derivatives(model, q, v, tau, method)
    lead, n = a_q.shape[:-2], a_q.shape[-1]
    A = np.zeros(lead + (2 * n, 2 * n))
    A[..., :n, n:] = np.eye(n)
    A[..., n:, :n] = a_q
    A[..., n:, n:] = a_v
    B = np.zeros(lead + (2 * n, n))
    B[..., n:, :] = a_tau
    return A, B


def discretize_zoh(A, B, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation ``(A_d, B_d)`` of ``x' = A x + B u`` over ``dt`` [s].

    Exact for an input held constant over the sample: the matrix exponential
    (``scipy.linalg.expm``) of the augmented matrix ``[[A, B], [0, 0]] dt``, batched over
    leading dimensions.

    Raises:
        ParameterError: ``dt`` is not a positive finite number.
        InputShapeError: ``A`` is not ``(..., n, n)`` or ``B`` not ``(..., n, m)`` with matching
            leading dimensions, or either holds NaN or infinity.
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
        raise ParameterError(f"dt must be a positive number of seconds, got {dt!r}")
    if not (math.isfinite(dt) and dt > 0.0):
        raise ParameterError(f"dt must be positive and finite [s], got {dt!r}")
    A, B = as_real_array(A, "A", "shape (..., n, n)"), as_real_array(B, "B", "shape (..., n, m)")
    if A.ndim < 2 or A.shape[-1] != A.shape[-2] or B.ndim != A.ndim or B.shape[:-1] != A.shape[:-1]:
        raise InputShapeError(f"A must be (..., n, n) and B (..., n, m) alike; got {A.shape} and {B.shape}")
    if A.dtype.kind not in "fiu" or B.dtype.kind not in "fiu":
        raise InputShapeError(f"A and B must be real arrays; got dtypes {A.dtype} and {B.dtype}")
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise InputShapeError("A and B must be finite")
    n, m = A.shape[-1], B.shape[-1]
    lead = A.shape[:-2]
    aug = np.zeros(lead + (n + m, n + m))
    aug[..., :n, :n] = A * dt
    aug[..., :n, n:] = B * dt
    E = scipy.linalg.expm(aug)
    return E[..., :n, :n], E[..., :n, n:]
