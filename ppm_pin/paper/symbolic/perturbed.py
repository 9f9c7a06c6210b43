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

from ..._arrays import as_state_array, require_finite_result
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

    :meth:`forward_dynamics` takes ``(n_runs, 2)`` states, run ``i`` with
    parameter set ``i``. Each set is validated (:class:`Parameters` rules) on
    construction. A state that cannot assemble (not ``0 < d3 - d1 < 2 l``)
    raises :class:`~ppm_pin.errors.AssemblyError`.
    """

    name = "derived, per-run parameters"
    coordinates = ("d1", "d3")
    nu = 2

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
            raise InputShapeError(
                f"q and qd must have shape ({self.n_runs}, 2), got {q.shape} and {qd.shape}"
            )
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
        """``value`` through the input normaliser, one state per run ``(n_runs, 2)``."""
        arr = as_state_array(value, name)
        if arr.shape != (self.n_runs, 2):
            raise InputShapeError(
                f"{name} must have shape ({self.n_runs}, 2) (one state per run), got {arr.shape}"
            )
        return arr

    def dynamics(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """``(M, C)`` per run, shapes ``(n_runs, 2, 2)`` [kg] and ``(n_runs, 2)`` [N]."""
        q, qd = self._runs(q, "q"), self._runs(qd, "qd")
        E = require_finite_result(
            self._entries(q, qd).T, f"{self.name}: M(q), C(q, qd)", {"q": q, "qd": qd}
        ).T
        return E[:4].T.reshape(-1, 2, 2), E[4:].T

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` per run [kg], ``(n_runs, 2, 2)``."""
        q = self._runs(q, "q")
        return self.dynamics(q, np.zeros_like(q))[0]

    def bias(self, q, qd) -> np.ndarray:
        """``C(q, qd)`` per run [N], ``(n_runs, 2)``."""
        return self.dynamics(q, qd)[1]

    def forward_dynamics(self, q, qd, F) -> np.ndarray:
        """``qdd = M^{-1} (F - C)`` per run [m/s^2] (explicit 2x2 inverse), ``(n_runs, 2)``."""
        q, qd, F = self._runs(q, "q"), self._runs(qd, "qd"), self._runs(F, "F")
        m11, m12, m21, m22, c1, c2 = self._entries(q, qd)
        r1, r2 = F[:, 0] - c1, F[:, 1] - c2
        det = m11 * m22 - m12 * m21
        with np.errstate(all="ignore"):  # a non-finite result is raised, with its run
            qdd = np.stack([(m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det], axis=-1)
        return require_finite_result(qdd, f"{self.name}: forward dynamics", {"q": q, "qd": qd, "F": F})

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """``F = M qdd + C`` per run [N], ``(n_runs, 2)``."""
        M, C = self.dynamics(q, qd)
        qdd = self._runs(qdd, "qdd")
        F = np.einsum("nij,nj->ni", M, qdd) + C
        return require_finite_result(F, f"{self.name}: inverse dynamics", {"qdd": qdd})
