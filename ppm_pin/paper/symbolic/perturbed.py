"""The derived closed form with one parameter set per run, vectorised over runs (the Monte-Carlo plant).

:class:`PerturbedPlantModel` evaluates the derived model of
:mod:`ppm_pin.paper.symbolic.derived` for ``n_runs`` parameter sets at once. It is
exact, not a surrogate: the derived entries are polynomials in

.. math:: c = \\cos\\theta_2 = \\frac{d_3 - d_1}{2 l}, \\qquad
          z = \\frac{1}{\\sin^2\\theta_2} = \\frac{1}{1 - c^2}, \\qquad
          v = \\dot d_3 - \\dot d_1

(:func:`~ppm_pin.paper.symbolic.programs.evaluation_form`) whose coefficients
depend on the parameters only, so each run's coefficients are computed once
and every evaluation costs a few vectorised flops per run. Rows follow eq. (3)
in this toolkit's convention: ``M qdd + C = F`` with ``F = [F1, F3]`` [N]
along +X.

Which parameters vary per run is :data:`PERTURBED_PARAMETERS` (masses, link
inertias, COM offsets); the link length ``l``, ``dy`` and the actuator box are
shared, since the controller and the encoders rely on that kinematics.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import numpy as np

from ..._arrays import as_state_array, broadcast_states, require_finite_result
from ...errors import AssemblyError, InputShapeError, SymbolicFormError
from ..models.closed_form import ENTRIES
from ..parameters import Parameters
from .programs import evaluation_form

__all__ = ["PERTURBED_PARAMETERS", "PerturbedPlantModel", "run_parameters"]

PERTURBED_PARAMETERS = ("m1", "m2", "m3", "m4", "mp", "I2", "I4", "r2", "r4")
"""Plant parameters perturbed per run (masses, link inertias, COM offsets)."""


@functools.lru_cache(maxsize=None)
def _polynomial_form():
    """Derived entries as ``sum_k a_k(params) c^i z^j v^m``: (monomials, coefficient functions per entry).

    Built from the exact evaluation form the symbolic package compiles
    (:func:`~ppm_pin.paper.symbolic.programs.evaluation_form`, with ``c``, ``z``, ``v`` as there).
    """
    import sympy as sp

    from . import symbols as S

    form = evaluation_form("derived")
    if not all(form.rational[e] for e in ENTRIES):
        raise SymbolicFormError("the derived model's entries are not all polynomial in (c, z, v)")
    gens = (form.c, form.z, form.v)
    params = tuple(getattr(S, name) for name in ("l",) + PERTURBED_PARAMETERS)
    monomials: list[tuple[int, int, int]] = []
    coefficients: dict[str, list[tuple[int, Callable]]] = {}
    for entry in ENTRIES:
        poly = sp.Poly(sp.expand(form.exprs[entry]), *gens)
        terms = []
        for exps, coeff in poly.terms():
            if coeff.free_symbols - set(params):
                raise SymbolicFormError(f"{entry}: coefficient {coeff} depends on more than the parameters")
            if exps not in monomials:
                monomials.append(exps)
            terms.append((monomials.index(exps), sp.lambdify(params, coeff, modules="numpy")))
        coefficients[entry] = terms
    return tuple(monomials), coefficients


def run_parameters(params: Parameters, factors: np.ndarray) -> list[Parameters]:
    """One :class:`Parameters` per run: ``params`` with :data:`PERTURBED_PARAMETERS` times ``factors`` (n, 9)."""
    factors = np.asarray(factors, dtype=float)
    return [params.scaled(dict(zip(PERTURBED_PARAMETERS, row))) for row in factors]


class PerturbedPlantModel:
    """The derived closed form with one parameter set per run, vectorised over runs.

    Args:
        params: Nominal parameters (``l``, ``dy`` and the actuator ranges are shared by all runs).
        factors: ``(n_runs, 9)`` multipliers of :data:`PERTURBED_PARAMETERS`.

    :meth:`forward_dynamics` takes ``(n_runs, 2)`` states (or ``(..., n_runs, 2)``), run ``i`` with
    parameter set ``i``. Each set is validated (:class:`Parameters` rules) on
    construction. A state that cannot assemble (not ``0 < d3 - d1 < 2 l``)
    raises :class:`~ppm_pin.errors.AssemblyError`.
    """

    name = "derived, per-run parameters"
    coordinates = ("d1", "d3")
    nq = nv = nu = 2

    def __init__(self, params: Parameters, factors) -> None:
        factors = np.asarray(factors, dtype=float)
        if factors.ndim != 2 or factors.shape[1] != len(PERTURBED_PARAMETERS):
            raise InputShapeError(
                f"factors must have shape (n_runs, {len(PERTURBED_PARAMETERS)}) for {PERTURBED_PARAMETERS}, "
                f"got {factors.shape}"
            )
        self.params = params
        self.factors = factors
        self.run_params = run_parameters(params, factors)  # validates every set
        values = {n: np.array([getattr(p, n) for p in self.run_params]) for n in PERTURBED_PARAMETERS}
        args = (np.full(len(factors), params.l),) + tuple(values[n] for n in PERTURBED_PARAMETERS)
        monomials, coefficients = _polynomial_form()
        self._monomials = monomials
        n = len(factors)
        # coef[e][k]: per-run coefficient of monomial k in entry e (zero where absent)
        self._coef = np.zeros((len(ENTRIES), len(monomials), n))
        for e, entry in enumerate(ENTRIES):
            for k, fn in coefficients[entry]:
                self._coef[e, k] = np.broadcast_to(fn(*args), (n,))
        self._inv_2l = 1.0 / (2.0 * params.l)

    @property
    def n_runs(self) -> int:
        return self.factors.shape[0]

    def _entries(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if q.shape != (self.n_runs, 2) or qd.shape != q.shape:
            raise InputShapeError(f"q and v must have shape ({self.n_runs}, 2), got {q.shape} and {qd.shape}")
        c = (q[:, 1] - q[:, 0]) * self._inv_2l
        if not np.all((c > 0.0) & (c < 1.0)):
            run = int(np.argmax(~((c > 0.0) & (c < 1.0))))
            raise AssemblyError(
                f"run {run}: q = {q[run].tolist()} m cannot assemble: need 0 < d3 - d1 < 2 l = {2 * self.params.l!r} m"
            )
        z = 1.0 / (1.0 - c * c)
        v = qd[:, 1] - qd[:, 0]
        basis = {"c": c, "z": z, "v": v}
        mono = np.empty((len(self._monomials), self.n_runs))
        for k, (i, j, m) in enumerate(self._monomials):
            value = np.ones(self.n_runs)
            for base, power in zip("czv", (i, j, m)):
                if power:
                    value = value * basis[base] ** power
            mono[k] = value
        return np.einsum("ekn,kn->en", self._coef, mono)

    def _runs(self, value, name: str) -> np.ndarray:
        """``value`` through the input normaliser, one state per run ``(..., n_runs, 2)``."""
        arr = as_state_array(value, name)
        if arr.ndim < 2 or arr.shape[-2:] != (self.n_runs, 2):
            raise InputShapeError(
                f"{name} must have shape ({self.n_runs}, 2) or (..., {self.n_runs}, 2) (one state per run), "
                f"got {arr.shape}"
            )
        return arr

    def _per_batch(self, one, names, *arrays):
        """``one`` (the ``(n_runs, 2)`` evaluation) on each ``(n_runs, 2)`` block of states with more
        leading dimensions, stacked back to them (one block: ``one`` itself, the same arithmetic)."""
        arrays = tuple(self._runs(a, n) for a, n in zip(arrays, names))
        if all(a.ndim == 2 for a in arrays):
            return one(*arrays)
        arrays = broadcast_states(*arrays, names=names)
        lead = arrays[0].shape[:-2]
        # reshape(*shape): numpy's stubs type a tuple shape as 0-d under mypy's python_version 3.10
        flat = [a.reshape(-1, self.n_runs, 2) for a in arrays]
        outs = [one(*(f[i] for f in flat)) for i in range(flat[0].shape[0])]
        if isinstance(outs[0], tuple):
            return tuple(np.stack(parts).reshape(lead + parts[0].shape) for parts in zip(*outs))
        return np.stack(outs).reshape(lead + outs[0].shape)

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(M, C)`` per run, shapes ``(..., n_runs, 2, 2)`` [kg] and ``(..., n_runs, 2)`` [N]."""
        return self._per_batch(self._dynamics, ("q", "v"), q, v)

    def _dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        E = require_finite_result(self._entries(q, v).T, f"{self.name}: M(q), C(q, v)", {"q": q, "v": v}).T
        return E[:4].T.reshape(-1, 2, 2), E[4:].T

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` per run [kg], ``(..., n_runs, 2, 2)``."""
        q = self._runs(q, "q")
        return self.dynamics(q, np.zeros_like(q))[0]

    def bias(self, q, v) -> np.ndarray:
        """``C(q, v)`` per run [N], ``(..., n_runs, 2)``."""
        return self.dynamics(q, v)[1]

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """``a = M^{-1} (tau - C)`` per run [m/s^2] (explicit 2x2 inverse), ``(..., n_runs, 2)``."""
        return self._per_batch(self._forward, ("q", "v", "tau"), q, v, tau)

    def _forward(self, q, v, tau) -> np.ndarray:
        m11, m12, m21, m22, c1, c2 = self._entries(q, v)
        r1, r2 = tau[:, 0] - c1, tau[:, 1] - c2
        det = m11 * m22 - m12 * m21
        with np.errstate(all="ignore"):  # a non-finite result is raised, with its run
            a = np.stack([(m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det], axis=-1)
        return require_finite_result(a, f"{self.name}: forward dynamics", {"q": q, "v": v, "tau": tau})

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """``tau = M a + C`` per run [N], ``(..., n_runs, 2)``."""
        return self._per_batch(self._inverse, ("q", "v", "a"), q, v, a)

    def _inverse(self, q, v, a) -> np.ndarray:
        M, C = self._dynamics(q, v)
        tau = np.einsum("nij,nj->ni", M, a) + C
        return require_finite_result(tau, f"{self.name}: inverse dynamics", {"a": a})
