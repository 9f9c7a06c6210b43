"""The derivative route to a model error's effect on the accelerations agrees with re-evaluation."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from ppm_pin.validation.statistics import first_order_accelerations, solve_accelerations

EXACT_REL = 1e-9
"""The exact identity ``qdd1 - qdd0 = -(M + dM)^{-1}(dM qdd0 + dC)``: the difference of two solves
cancels ``log10(1/eps)`` digits (1e-16 / 1e-4 = 1e-12), and M is random (condition up to ~1e2)."""


def _spd(rng, n):
    A = rng.normal(size=(n, 2, 2))
    return A @ np.swapaxes(A, 1, 2) + 0.5 * np.eye(2)


def test_first_order_is_the_derivative_and_converges_quadratically():
    rng = np.random.default_rng(7)
    n = 200
    M, C, F = _spd(rng, n), rng.normal(size=(n, 2)), rng.normal(size=(n, 2))
    X, Y = rng.normal(size=(n, 2, 2)), rng.normal(size=(n, 2))
    qdd0 = solve_accelerations(M, C, F)
    gaps = []
    for eps in (1e-2, 1e-3, 1e-4):
        exact = solve_accelerations(M + eps * X, C + eps * Y, F) - qdd0
        linear = first_order_accelerations(M, C, eps * X, eps * Y, F)
        gaps.append(np.abs(linear - exact).max() / np.abs(exact).max())
        # the exact change is the same map with the perturbed mass matrix
        r = np.einsum("nij,nj->ni", eps * X, qdd0) + eps * Y
        assert_allclose(
            exact, -solve_accelerations(M + eps * X, np.zeros_like(C), r), rtol=EXACT_REL, atol=1e-15
        )
    # relative disagreement O(eps): down 10x per decade
    assert gaps[0] < 0.2 and 7.0 < gaps[0] / gaps[1] < 13.0 and 7.0 < gaps[1] / gaps[2] < 13.0
