"""Physically consistent random perturbations of rigid-body inertias.

A body's inertia is consistent when its mass is positive and its second moment of mass about the
centre of mass, ``Sigma = integral rho r r^T dV = tr(I_c)/2 * 1 - I_c``, is symmetric positive
semi-definite (equivalently: principal moments >= 0 that satisfy the triangle inequalities;
Wensing, Kim and Slotine, "Linear matrix inequalities for physically consistent inertial
parameter identification", IEEE RA-L 2018). A perturbation that acts on ``Sigma`` by congruence
keeps that by construction:

- mass ``m' = m (1 + s_m)``, ``s_m ~ U(-spread, spread)``;
- centre of mass ``c' = c + spread * r * u``, ``u ~ U(-1, 1)^3``, ``r`` the body's radius of
  gyration ``sqrt(tr(I_c) / (2 m))`` (its size, as the mass sees it);
- ``Sigma' = (m'/m) A Sigma A^T`` with ``A = expm(spread * B)``, ``B ~ U(-1, 1)^{3x3}`` (a random
  stretch and turn of the mass distribution); ``I_c' = tr(Sigma') 1 - Sigma'``.

Every draw is a rigid body a real part could be; a zero-mass body (a frame) stays zero.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..errors import ParameterError

__all__: list[str] = []

_MAX_SPREAD = 0.5
"""Largest relative spread accepted: beyond it a draw may halve a mass or move a COM by a body size."""


def _check_spread(spread) -> float:
    if isinstance(spread, bool) or not isinstance(spread, (int, float, np.integer, np.floating)):
        raise ParameterError(f"spread must be a number in [0, {_MAX_SPREAD}], got {spread!r}")
    s = float(spread)
    if not (math.isfinite(s) and 0.0 <= s <= _MAX_SPREAD):
        raise ParameterError(f"spread must lie in [0, {_MAX_SPREAD}] (relative), got {spread!r}")
    return s


def _perturb_inertia(inertia: pin.Inertia, spread: float, rng: np.random.Generator) -> pin.Inertia:
    """One physically consistent draw around ``inertia`` (module docstring); ``spread = 0`` returns a copy."""
    s = _check_spread(spread)
    m = float(inertia.mass)
    if m <= 0.0 or s == 0.0:
        return pin.Inertia(inertia)
    c = np.asarray(inertia.lever, dtype=float)
    Ic = np.asarray(inertia.inertia, dtype=float)
    Sigma = 0.5 * np.trace(Ic) * np.eye(3) - Ic
    scale = 1.0 + rng.uniform(-s, s)
    radius = math.sqrt(max(np.trace(Ic), 0.0) / (2.0 * m))
    c_new = c + s * radius * rng.uniform(-1.0, 1.0, 3)
    A = scipy.linalg.expm(s * rng.uniform(-1.0, 1.0, (3, 3)))
    Sigma_new = scale * (A @ Sigma @ A.T)
    Sigma_new = 0.5 * (Sigma_new + Sigma_new.T)
    I_new = np.trace(Sigma_new) * np.eye(3) - Sigma_new
    return pin.Inertia(m * scale, c_new, I_new)


def _perturbed_inertias(nominal, n_runs: int, spread: float, seed: int, runs=None) -> np.ndarray:
    """``n_runs`` draws of every body of ``nominal`` (a list of ``pin.Inertia``): ``(n_runs, n_bodies, 10)``.

    Seeded per run (run ``i`` by the ``i``-th child of ``numpy.random.SeedSequence(seed)``, its
    ``spawn``), so run ``i`` is the same draw whatever ``n_runs`` or the order of evaluation;
    rows are :func:`_inertia_vector`. ``runs``: the indices (in ``[0, n_runs)``) of the runs to
    draw, in that order (default: all): a worker draws its own chunk's, the same numbers.
    """
    _check_spread(spread)
    if isinstance(n_runs, bool) or not isinstance(n_runs, (int, np.integer)) or n_runs < 1:
        raise ParameterError(f"n_runs must be an integer >= 1, got {n_runs!r}")
    rows = np.arange(int(n_runs)) if runs is None else np.asarray(runs)
    if rows.ndim != 1 or rows.dtype.kind not in "iu" or np.any(rows < 0) or np.any(rows >= n_runs):
        raise ParameterError(f"runs must be indices in [0, {n_runs}), got {np.asarray(runs).tolist()!r}")
    # SeedSequence(seed).spawn(n)[i] is SeedSequence(seed, spawn_key=(i,)): one child without the others
    children = [np.random.SeedSequence(int(seed), spawn_key=(int(i),)) for i in rows]
    out = np.empty((len(rows), len(nominal), 10))
    for i, child in enumerate(children):
        rng = np.random.default_rng(child)
        for b, inertia in enumerate(nominal):
            out[i, b] = _inertia_vector(_perturb_inertia(inertia, spread, rng))
    return out


def _inertia_vector(inertia: pin.Inertia) -> np.ndarray:
    """``[m, c_x, c_y, c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]`` (mass [kg], COM [m], inertia at the COM [kg m^2])."""
    I = np.asarray(inertia.inertia, dtype=float)
    return np.array(
        [
            float(inertia.mass),
            *np.asarray(inertia.lever, dtype=float),
            I[0, 0],
            I[0, 1],
            I[1, 1],
            I[0, 2],
            I[1, 2],
            I[2, 2],
        ]
    )


def _inertia_from_vector(v) -> pin.Inertia:
    """The inverse of :func:`_inertia_vector`."""
    v = np.asarray(v, dtype=float)
    I = np.array([[v[4], v[5], v[7]], [v[5], v[6], v[8]], [v[7], v[8], v[9]]])
    return pin.Inertia(float(v[0]), v[1:4].copy(), I)
