"""Classical Runge-Kutta integration of a model's reduced dynamics.

- :func:`rk4_step`: one RK4 step of ``dx/dt = f(t, x)`` for a tuple of arrays (the plant of
  :mod:`ppm_pin.control.simulation` and the linearised loop use it);
- :func:`rk4_held`: ``n`` RK4 steps of ``x' = u``, ``u' = forward_dynamics(x, u, F)`` of any model
  with the force ``F`` held constant (a zero-order-hold control period), the same arithmetic as
  :func:`rk4_step`. :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.rk4_held` runs it in
  the compiled kernel where it can.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["rk4_step", "rk4_held"]


def rk4_step(f, t: float, x: tuple[np.ndarray, ...], h: float) -> tuple[np.ndarray, ...]:
    """One classical Runge-Kutta step of ``dx/dt = f(t, x)`` for a tuple of arrays ``x``."""
    k1 = f(t, x)
    k2 = f(t + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(x, k1)))
    k3 = f(t + 0.5 * h, tuple(a + 0.5 * h * b for a, b in zip(x, k2)))
    k4 = f(t + h, tuple(a + h * b for a, b in zip(x, k3)))
    return tuple(
        a + (h / 6.0) * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4)
    )


def rk4_held(model: Any, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int):
    """``n`` RK4 steps of ``h`` [s] of ``model.forward_dynamics`` under the held force ``tau``.

    ``q``, ``v``, ``tau``: ``(n_runs, k)`` arrays (coordinates in a vector space). Returns
    ``(qs, qds)``, each ``(n_runs, n, k)``: the state after every step.
    """

    def f(_t, x):
        return (x[1], model.forward_dynamics(x[0], x[1], tau))

    qs = np.empty((q.shape[0], n, q.shape[1]))
    qds = np.empty_like(qs)
    x: tuple[np.ndarray, ...] = (q, v)
    for i in range(n):
        x = rk4_step(f, i * h, x, h)
        qs[:, i], qds[:, i] = x
    return qs, qds
