"""Hand-written closed forms for the harness tests, kept apart from test logic.

:func:`correct_terms` is the manipulator's M and C written by hand from the
geometry (not taken from :mod:`ppm_pin.paper.symbolic.derived`), grouped differently
from the paper on purpose (``mp / (4 sin^2 theta2)`` instead of ``mp/4`` plus
an ``h2`` term), forces along +X. :func:`inject` replaces one term, so a test
knows exactly which errors a model carries.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from ppm_pin.paper.models.closed_form import ClosedFormModel
from ppm_pin.paper.symbolic.symbols import I2, I4, d1, d1dot, d3, d3dot, l, m1, m2, m3, m4, mp, r2, r4, theta2
from ppm_pin.paper.symbolic.terms import ModelTerm, TermModel, TermSet

_s, _c = sp.sin(theta2), sp.cos(theta2)
_K = m2 * r2**2 + I2 + m4 * r4**2 + I4
_w2 = (d3dot - d1dot) ** 2

_TERMS = {
    "M11": [m1, m2, -m2 * r2 / l, _K / (4 * l**2 * _s**2), mp / (4 * _s**2)],
    "M12": [(m2 * r2 + m4 * r4) / (2 * l), -_K / (4 * l**2 * _s**2), mp / 2, -mp / (4 * _s**2)],
    "M21": [(m2 * r2 + m4 * r4) / (2 * l), -_K / (4 * l**2 * _s**2), mp / 2, -mp / (4 * _s**2)],
    "M22": [m3, m4, -m4 * r4 / l, _K / (4 * l**2 * _s**2), mp / (4 * _s**2)],
    "C1": [-_K * _c * _w2 / (8 * l**3 * _s**4), -mp * _c * _w2 / (8 * l * _s**4)],
    "C2": [_K * _c * _w2 / (8 * l**3 * _s**4), mp * _c * _w2 / (8 * l * _s**4)],
}
_EQUATIONS = {"M11": "A1", "M12": "A2", "M21": "A3", "M22": "A4", "C1": "A5", "C2": "A6"}
AUXILIARY = {theta2: ("theta", sp.acos((d3 - d1) / (2 * l)))}


def correct_terms() -> TermSet:
    """The correct model as terms (equation labels ``A1``..``A6``)."""
    terms = {
        e: [ModelTerm(e, _EQUATIONS[e], i, x, "hand-written") for i, x in enumerate(xs)]
        for e, xs in _TERMS.items()
    }
    return TermSet.from_terms(terms, AUXILIARY, name="hand-written")


def inject(terms: TermSet, changes: dict[tuple[str, int], sp.Expr], name: str = "injected") -> TermSet:
    """``terms`` with term ``index`` of ``entry`` replaced by ``expr`` for each ``(entry, index): expr``."""
    new = {e: list(ts) for e, ts in terms.terms.items()}
    for (entry, index), expr in changes.items():
        t = new[entry][index]
        new[entry][index] = ModelTerm(t.entry, t.equation, t.index, sp.sympify(expr), "injected")
    return terms.replace_terms(new, name=name)


def negate_row(terms: TermSet, row: int) -> TermSet:
    """The same model with row ``row`` (0 or 1) of eq. (3) multiplied by -1 (force along -X)."""
    entries = (("M11", "M12", "C1"), ("M21", "M22", "C2"))[row]
    new = {
        e: [ModelTerm(t.entry, t.equation, t.index, -t.expr, t.description) for t in ts]
        if e in entries
        else list(ts)
        for e, ts in terms.terms.items()
    }
    return terms.replace_terms(new, name=f"row {row + 1} negated")


def swap_rows(terms: TermSet) -> TermSet:
    """The same model with the two rows of eq. (3) swapped."""
    swap = {"M11": "M21", "M12": "M22", "M21": "M11", "M22": "M12", "C1": "C2", "C2": "C1"}
    new = {
        e: [ModelTerm(e, t.equation, t.index, t.expr, t.description) for t in terms.terms[swap[e]]]
        for e in terms.terms
    }
    return terms.replace_terms(new, name="rows swapped")


def term_model(terms: TermSet) -> TermModel:
    return TermModel(terms)


class OffsetBlackBox(ClosedFormModel):
    """The correct model as numbers only (no terms), plus a constant offset in M11 [kg]."""

    name = "black box"

    def __init__(self, offset: float, params=None):
        super().__init__(params)
        self._inner = TermModel(correct_terms(), self.params)
        self.offset = offset

    def _mass_matrix_kernel(self, d1, d3):
        q = np.stack([d1, d3], -1)
        M = self._inner.mass_matrix(q)
        return M[:, 0, 0] + self.offset, M[:, 0, 1], M[:, 1, 0], M[:, 1, 1]

    def _bias_kernel(self, d1, d3, d1dot, d3dot):
        C = self._inner.bias(np.stack([d1, d3], -1), np.stack([d1dot, d3dot], -1))
        return C[:, 0], C[:, 1]


def add_term(terms: TermSet, entry: str, expr: sp.Expr, name: str = "extra") -> TermSet:
    """``terms`` with one more term at the end of ``entry``."""
    new = {e: list(ts) for e, ts in terms.terms.items()}
    eq = new[entry][0].equation
    new[entry].append(ModelTerm(entry, eq, len(new[entry]), sp.sympify(expr), "injected extra term"))
    return terms.replace_terms(new, name=name)


def parse(text: str) -> sp.Expr:
    """A correction printed by the harness, read back in the project's symbols (with their assumptions)."""
    from ppm_pin.paper.symbolic import symbols as S

    names = {s.name: s for s in S.STATE_SYMBOLS + S._PARAMETER_SYMBOLS + S._AUXILIARY_SYMBOLS}
    return sp.sympify(text, locals=names)
