"""Test states, kept apart from test logic: seeded, across the whole actuator box."""

from __future__ import annotations

import numpy as np

from ppm_pin import Parameters

MAX_SPEED = 0.5
"""Largest actuator speed sampled [m/s]."""


def box_states(n: int, seed: int, params: Parameters | None = None, margin: float = 0.0):
    """``n`` seeded uniform samples ``(q, qd)`` over the actuator box, |qd| <= MAX_SPEED."""
    p = Parameters.paper() if params is None else params
    rng = np.random.default_rng(seed)
    lo = np.array(p.actuator_lower) + margin
    hi = np.array(p.actuator_upper) - margin
    q = rng.uniform(lo, hi, size=(n, 2))
    qd = rng.uniform(-MAX_SPEED, MAX_SPEED, size=(n, 2))
    return q, qd


def box_corners_and_centre(params: Parameters | None = None) -> np.ndarray:
    """The four corners of the actuator box and its centre, shape (5, 2)."""
    p = Parameters.paper() if params is None else params
    return np.array(
        [
            [p.d1_min, p.d3_min],
            [p.d1_min, p.d3_max],
            [p.d1_max, p.d3_min],
            [p.d1_max, p.d3_max],
            [0.5 * (p.d1_min + p.d1_max), 0.5 * (p.d3_min + p.d3_max)],
        ]
    )
