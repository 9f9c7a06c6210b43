"""The paper's dynamic model, eqs. (6)-(14), transcribed symbol for symbol.

**Nothing here is corrected.** Every term, sign and exponent is as printed in
Cheung & Hung (2005), Section II.B, with ``l2 = l4 = l`` (the paper's
symmetric case, Table I), ``s^2 theta2 = sin(theta2)^2``,
``c theta2 = cos(theta2)`` and ``s^4 theta2 = sin(theta2)^4``. Terms that look
dimensionally or physically wrong are kept; judging them is the comparison
harness's job (:mod:`ppm_pin.validation`), which needs an honest transcription
to mean anything.

As printed (``J`` abbreviates nothing in the paper; it is written out in each
fraction):

.. math::

    M_{11} &= m_1 + m_2 - \\frac{m_2 r_2^2}{l_2}
              + \\frac{m_4 r_4^2 + I_4 + m_2 r_2^2 + I_2}{4 l_2^2 s^2\\theta_2}
              - \\frac{m_p h_2 c\\theta_2}{2 s\\theta_2} - \\frac{m_p}{4}   && (8)

    M_{12} &= \\frac{m_4 r_4 + m_2 r_2}{2 l_2}
              - \\frac{m_4 r_4^2 + I_4 + m_2 r_2^2 + I_2}{4 l_2^2 s^2\\theta_2}
              + \\frac{m_p h_2 c\\theta_2}{2 s\\theta_2} - \\frac{m_p}{4}   && (9)

    M_{21} &= -M_{12}                                                       && (10)

    M_{22} &= -m_3 - m_4 + \\frac{m_4 r_4}{l_2}
              - \\frac{m_4 r_4^2 + I_4 + m_2 r_2^2 + I_2}{4 l_2^2 s^2\\theta_2}
              + \\frac{m_p h_2 c\\theta_2}{2 s\\theta_2} + \\frac{m_p}{4}   && (11)

    C_1 = C_2 &= -\\frac{(m_4 r_4^2 + I_4 + m_2 r_2^2 + I_2) c\\theta_2 (\\dot d_1 - \\dot d_3)^2}
                        {8 l_2^3 s^4\\theta_2}
                 + \\frac{m_p h_1 c\\theta_2}{2 s\\theta_2}                 && (12)

    h_1 &= -\\frac{(d_3 - d_1)^2(\\dot d_3 - \\dot d_1)^2}{16 (l^2 - (d_3 - d_1)^2/4)^{3/2}}
           - \\frac{(\\dot d_3 - \\dot d_1)^2}{4\\sqrt{l^2 - (d_3 - d_1)^2/4}}  && (13)

    h_2 &= -\\frac{d_3 - d_1}{4\\sqrt{l^2 - (d_3 - d_1)^2/4}}               && (14)

    \\theta_2 &= \\theta_4 = \\cos^{-1}((d_3 - d_1)/2l)                      && \\text{(after (5))}

with :math:`M_p` of eq. (6) and :math:`C_p = [C_1\\ C_2]^T` of eq. (7) entering
:math:`F_p = M_p(q)\\ddot q + C_p(q, \\dot q)` (eq. (3)), :math:`F_p = [F_1\\ F_3]^T`
(eq. (4)), :math:`q = [d_1\\ d_3]^T` (eq. (5)).

The paper's convention for F3 (what it states, which is little)
----------------------------------------------------------------
Eq. (4) names the inputs "the force exerted by the linear actuators",
``F_p = [F1 F3]^T``; Fig. 2 is a free-body diagram whose arrows are not
available in the text; nothing else fixes the direction of F3. The printed
second row has the pattern of the first row multiplied by -1 in most terms:
``M22`` starts with ``-m3 - m4`` (a kinetic-energy Hessian has a positive
diagonal), ``M21 = -M12`` (eq. (10)) where a Lagrangian mass matrix is
symmetric, and ``C2 = C1`` (eq. (12)). Read literally, the second equation
looks like that of an F3 taken along -X (or the second row negated), but the
print is not a clean mirror of the first row either: (8) ends in ``-m_p/4``
and (11) in ``+m_p/4``; (8) has ``-m_2 r_2^2/l_2`` where (11) has
``+m_4 r_4/l_2``. This module states the printed equations only; which
reading holds, and what else differs, is measured by the comparison harness.
The numerical model :func:`ppm_pin.paper.symbolic.paper_model` therefore evaluates
eq. (3) with the printed rows exactly, with F along whatever direction the
print implies (no sign is flipped).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import sympy as sp

from ..._arrays import as_state_array, broadcast_states
from ...errors import UnknownNameError
from ..kinematics import check_actuator_range
from ..models.closed_form import BIAS_ENTRIES, ENTRIES, MASS_ENTRIES
from ..parameters import Parameters
from .symbols import (
    _LATEX_NAMES,
    I2,
    I4,
    d1,
    d1dot,
    d3,
    d3dot,
    h1,
    h2,
    l,
    m1,
    m2,
    m3,
    m4,
    mp,
    r2,
    r4,
    substitute_parameters,
    theta2,
)

__all__ = [
    "Term",
    "ENTRIES",
    "MASS_ENTRIES",
    "BIAS_ENTRIES",
    "AUXILIARY",
    "paper_terms",
    "paper_entry",
    "evaluate_terms",
]


@dataclasses.dataclass(frozen=True)
class Term:
    """One additive term of a model entry, as printed (or as derived).

    Attributes:
        entry: ``"M11"``, ``"M12"``, ``"M21"``, ``"M22"``, ``"C1"`` or ``"C2"``.
        equation: Equation label, ``"8"`` .. ``"12"`` for the paper (``"derived"`` for the
            derived model's presented terms).
        index: 0-based position of the term in the printed sum.
        expr: The term in the printed symbols; ``theta2``, ``h1`` and ``h2`` are kept as
            symbols (substitute :data:`AUXILIARY` to get it in ``q`` and ``qd``).
        latex: LaTeX of ``expr`` in the paper's typography.
        description: What the term is, in words.
    """

    entry: str
    equation: str
    index: int
    expr: sp.Expr
    latex: str
    description: str


# l2 = l4 = l throughout (the paper's case, Table I).
_l2 = l
_s = sp.sin(theta2)
_c = sp.cos(theta2)
# The printed numerator of the link-rotation fractions, in the printed order.
_J = m4 * r4**2 + I4 + m2 * r2**2 + I2

# The printed terms of eqs. (8), (9), (11), (12), in the printed order, with their descriptions.
# Each is written exactly as on the page; sympy may reorder factors but changes no value.
_PRINTED: dict[str, tuple[str, list[tuple[sp.Expr, str]]]] = {
    "M11": (
        "8",
        [
            (m1, "slider 1 mass m1"),
            (m2, "link 2 mass m2"),
            (-m2 * r2**2 / _l2, "-m2 r2^2 / l2 (as printed)"),
            (_J / (4 * _l2**2 * _s**2), "link rotation: (m4 r4^2 + I4 + m2 r2^2 + I2) / (4 l2^2 s^2 theta2)"),
            (-mp * h2 * _c / (2 * _s), "platform: -mp h2 c theta2 / (2 s theta2)"),
            (-mp / 4, "platform: -mp / 4"),
        ],
    ),
    "M12": (
        "9",
        [
            ((m4 * r4 + m2 * r2) / (2 * _l2), "link coupling: (m4 r4 + m2 r2) / (2 l2)"),
            (-_J / (4 * _l2**2 * _s**2), "link rotation: -(m4 r4^2 + I4 + m2 r2^2 + I2) / (4 l2^2 s^2)"),
            (mp * h2 * _c / (2 * _s), "platform: +mp h2 c theta2 / (2 s theta2)"),
            (-mp / 4, "platform: -mp / 4"),
        ],
    ),
    "M22": (
        "11",
        [
            (-m3, "slider 3 mass: -m3"),
            (-m4, "link 4 mass: -m4"),
            (m4 * r4 / _l2, "+m4 r4 / l2"),
            (-_J / (4 * _l2**2 * _s**2), "link rotation: -(m4 r4^2 + I4 + m2 r2^2 + I2) / (4 l2^2 s^2)"),
            (mp * h2 * _c / (2 * _s), "platform: +mp h2 c theta2 / (2 s theta2)"),
            (mp / 4, "platform: +mp / 4"),
        ],
    ),
    "C1": (
        "12",
        [
            (
                -_J * _c * (d1dot - d3dot) ** 2 / (8 * _l2**3 * _s**4),
                "link rotation: -(m4 r4^2 + I4 + m2 r2^2 + I2) c (d1dot - d3dot)^2 / (8 l2^3 s^4)",
            ),
            (mp * h1 * _c / (2 * _s), "platform: +mp h1 c theta2 / (2 s theta2)"),
        ],
    ),
}

_half_height = sp.sqrt(l**2 - (d3 - d1) ** 2 / 4)
AUXILIARY: dict[sp.Symbol, tuple[str, sp.Expr]] = {
    theta2: ("after (5)", sp.acos((d3 - d1) / (2 * l))),
    h1: (
        "13",
        -((d3 - d1) ** 2) * (d3dot - d1dot) ** 2 / (16 * (l**2 - (d3 - d1) ** 2 / 4) ** sp.Rational(3, 2))
        - (d3dot - d1dot) ** 2 / (4 * _half_height),
    ),
    h2: ("14", -(d3 - d1) / (4 * _half_height)),
}
"""Auxiliary quantities as printed: symbol -> (equation label, expression in d1, d3, d1dot, d3dot, l).

``theta2 = theta4 = acos((d3 - d1) / 2l)`` is the unnumbered equation after (5), printed
``cos^{-1}((d_3 - d_1)/2l)`` and read as ``(d3 - d1) / (2 l)``: half the slider span over the
link length, as the geometry of Fig. 1 and eq. (1) require;
``h1`` is eq. (13) and ``h2`` eq. (14).
"""


def _latex(expr: sp.Expr) -> str:
    # -(a + b)/c prints as "- \frac{a + b}{c}", as the paper writes it, not "\frac{- a - b}{c}".
    plain, factored = (sp.latex(e, symbol_names=_LATEX_NAMES) for e in (expr, sp.factor_terms(expr)))
    return factored if factored.count("-") < plain.count("-") else plain


@functools.lru_cache(maxsize=None)
def _terms() -> dict[str, tuple[Term, ...]]:
    out: dict[str, tuple[Term, ...]] = {}
    for entry, (eq, printed) in _PRINTED.items():
        out[entry] = tuple(
            Term(entry, eq, i, expr, _latex(expr), desc) for i, (expr, desc) in enumerate(printed)
        )
    # Eq. (10): M21 = -M12, term by term.
    out["M21"] = tuple(
        Term("M21", "10", t.index, -t.expr, _latex(-t.expr), f"-({t.description}) [M21 = -M12, eq. (10)]")
        for t in out["M12"]
    )
    # Eq. (12): C1 = C2.
    out["C2"] = tuple(
        Term("C2", "12", t.index, t.expr, t.latex, f"{t.description} [C2 = C1, eq. (12)]") for t in out["C1"]
    )
    return {e: out[e] for e in ENTRIES}


def paper_terms() -> dict[str, list[Term]]:
    """The additive terms of eqs. (8)-(12), exactly as printed.

    Returns:
        ``{"M11": [...], "M12": [...], "M21": [...], "M22": [...], "C1": [...], "C2": [...]}``;
        ``M21``'s terms are the negated terms of ``M12`` tagged equation ``"10"``, ``C2``'s
        are ``C1``'s tagged ``"12"``. Expressions keep ``theta2``, ``h1``, ``h2`` as symbols.
    """
    return {e: list(ts) for e, ts in _terms().items()}


def _paper_entry_in_auxiliaries(entry: str) -> sp.Expr:
    """Sum of the printed terms of ``entry``, with ``theta2``, ``h1``, ``h2`` kept as symbols."""
    _check_entry(entry)
    return sp.Add(*(t.expr for t in _terms()[entry]))


def _substitute_auxiliaries(expr: sp.Expr) -> sp.Expr:
    return expr.xreplace({s: e for s, (_, e) in AUXILIARY.items()})


def paper_entry(entry: str) -> sp.Expr:
    """Eq. (8)-(12) entry in ``d1, d3, d1dot, d3dot`` and the parameters (auxiliaries substituted).

    ``sin(acos(x))`` becomes ``sqrt(1 - x^2)`` and ``cos(acos(x))`` becomes ``x``
    (sympy does this on construction; both are identities on the branch
    ``0 < theta2 < pi``, not corrections).
    """
    return _substitute_auxiliaries(_paper_entry_in_auxiliaries(entry))


def _check_entry(entry: str) -> None:
    if entry not in ENTRIES:
        raise UnknownNameError(f"unknown entry {entry!r}; expected one of {ENTRIES}")


@functools.lru_cache(maxsize=16)
def _term_functions(params: Parameters):
    """Per-entry vectorised functions of (d1, d3, d1dot, d3dot) returning the printed terms."""
    funcs = {}
    for entry, terms in _terms().items():
        exprs = [substitute_parameters(_substitute_auxiliaries(t.expr), params) for t in terms]
        funcs[entry] = sp.lambdify((d1, d3, d1dot, d3dot), exprs, modules="numpy", cse=True)
    return funcs


def evaluate_terms(q, qd, params: Parameters | None = None) -> dict[str, np.ndarray]:
    """Each entry's printed terms evaluated at states, one column per term.

    Args:
        q: Actuator positions ``[d1, d3]`` [m], shape ``(2,)`` or ``(N, 2)``; must lie in the
            actuator ranges of ``params``.
        qd: Actuator velocities [m/s], same leading shape as ``q`` (broadcast).
        params: Physical parameters (default Table I).

    Returns:
        ``{entry: array (N, n_terms)}`` for each of :data:`ENTRIES` (``N = 1`` for a single state);
        column ``k`` is term ``k`` of :func:`paper_terms` ``[entry]``, so each row sums to the
        printed entry. Units: [kg] for M entries, [N] for C entries.

    Raises:
        InputShapeError, NonFiniteInputError, ActuatorRangeError: bad ``q`` / ``qd``.
    """
    p = Parameters.paper() if params is None else params
    q = check_actuator_range(as_state_array(q, "q"), p, name="q")
    qd = as_state_array(qd, "qd")
    q, qd = broadcast_states(q, qd, names=("q", "qd"))
    q, qd = q.reshape(-1, 2), qd.reshape(-1, 2)
    n = q.shape[0]
    out = {}
    for entry, fn in _term_functions(p).items():
        cols = fn(q[:, 0], q[:, 1], qd[:, 0], qd[:, 1])
        out[entry] = np.stack([np.broadcast_to(np.asarray(c, dtype=float), (n,)) for c in cols], axis=-1)
    return out
