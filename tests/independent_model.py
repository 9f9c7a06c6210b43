"""An independent closed form of the manipulator, written from the geometry of Fig. 1.

Used only to check the Pinocchio reference. Bodies and their Jacobians in
q = [d1, d3] (u = (d3 - d1)/2, h = sqrt(l^2 - u^2)):

- slider 1 at (d1, 0), slider 3 at (d3, 0);
- link 2 COM at A + (r2/l)(P - A), link 4 COM at B + (r4/l)(P - B);
- both links turn at theta2' = (d1' - d3') / (2h) (opposite signs, same square);
- platform at the apex P = (d1 + u, h).

``M = sum m J^T J + (I2 + I4) j^T j`` and ``C = sum m J^T (Jdot qd) + ...``,
with ``Jdot qd`` by complex-step differentiation (exact to round-off).
"""

from __future__ import annotations

import numpy as np

from ppm_pin import Parameters


def _jacobians(q, p: Parameters):
    d1, d3 = q[..., 0], q[..., 1]
    u = 0.5 * (d3 - d1)
    h = np.sqrt(p.l**2 - u**2)
    k = u / (2.0 * h)
    one, zero = np.ones_like(d1), np.zeros_like(d1)
    J = {
        "slider1": np.stack([np.stack([one, zero], -1), np.stack([zero, zero], -1)], -2),
        "slider3": np.stack([np.stack([zero, one], -1), np.stack([zero, zero], -1)], -2),
        "link2": np.stack(
            [
                np.stack([1 - p.r2 / (2 * p.l) * one, p.r2 / (2 * p.l) * one], -1),
                np.stack([p.r2 / p.l * k, -p.r2 / p.l * k], -1),
            ],
            -2,
        ),
        "link4": np.stack(
            [
                np.stack([p.r4 / (2 * p.l) * one, 1 - p.r4 / (2 * p.l) * one], -1),
                np.stack([p.r4 / p.l * k, -p.r4 / p.l * k], -1),
            ],
            -2,
        ),
        "platform": np.stack([np.stack([0.5 * one, 0.5 * one], -1), np.stack([k, -k], -1)], -2),
    }
    omega = np.stack([1.0 / (2.0 * h), -1.0 / (2.0 * h)], -1)  # theta2 rate per qd
    return J, omega


def _masses(p: Parameters):
    return {"slider1": p.m1, "slider3": p.m3, "link2": p.m2, "link4": p.m4, "platform": p.mp}


def mass_matrix(q, p: Parameters) -> np.ndarray:
    J, omega = _jacobians(np.asarray(q, dtype=float), p)
    M = sum(m * np.swapaxes(J[b], -1, -2) @ J[b] for b, m in _masses(p).items())
    return M + (p.I2 + p.I4) * omega[..., :, None] * omega[..., None, :]


def bias(q, qd, p: Parameters, step: float = 1e-20) -> np.ndarray:
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    J, omega = _jacobians(q, p)
    Jc, omega_c = _jacobians(q + 1j * step * qd, p)  # complex step along qd: Jdot = Im(J(q + i e qd)) / e
    C = np.zeros(q.shape)
    for b, m in _masses(p).items():
        Jdot_qd = np.einsum("...ij,...j->...i", Jc[b].imag / step, qd)
        C = C + m * np.einsum("...ji,...j->...i", J[b], Jdot_qd)
    omega_dot = np.einsum("...j,...j->...", omega_c.imag / step, qd)
    return C + (p.I2 + p.I4) * omega * omega_dot[..., None]
