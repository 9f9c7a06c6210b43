"""Exact rewriting of a model's entries into a cheap evaluation form (internal).

Both models' entries depend on the state only through

.. math:: c = \\cos\\theta_2 = (d_3 - d_1)/2l, \\qquad v = \\dot d_3 - \\dot d_1,

and become rational in ``c`` once ``sin(theta2) = sqrt(1 - c^2)`` and
``sqrt(l^2 - (d3 - d1)^2/4) = l sqrt(1 - c^2)`` are written in one root (all
its powers are even). With ``z = 1/(1 - c^2) = 1/sin^2(theta2)`` each entry is
rewritten exactly as ``A(c, v) + B(c, v) z^n`` (polynomial division), which
costs a handful of flops per state. The rewriting is algebra, not
approximation; tests compare it with the original expressions.

An entry that does not fit (a root of odd power left, or another denominator)
is kept as it is and evaluated directly.
"""

from __future__ import annotations

import dataclasses

import sympy as sp

from .symbols import d1, d1dot, d3, d3dot, l

__all__ = ["c_sym", "z_sym", "v_sym", "u_sym", "EvaluationForm", "evaluation_form"]

u_sym = sp.Symbol("u", positive=True)  # d3 - d1 [m]
c_sym = sp.Symbol("c", positive=True)  # cos(theta2) = u / (2 l)
z_sym = sp.Symbol("z", positive=True)  # 1 / sin(theta2)^2 = 1 / (1 - c^2)
v_sym = sp.Symbol("v", real=True)  # d3dot - d1dot [m/s]
_S = sp.Symbol("S", positive=True)  # sin(theta2) during the rewriting

_PRELUDE = (
    (u_sym, d3 - d1),
    (c_sym, u_sym / (2 * l)),
    (z_sym, 1 / (1 - c_sym**2)),
    (v_sym, d3dot - d1dot),
)
"""Assignments computed before the entries, in order (symbol, expression)."""


@dataclasses.dataclass(frozen=True)
class EvaluationForm:
    """Entries rewritten in the prelude's variables.

    Attributes:
        exprs: ``{entry: expression}`` in ``c``, ``z``, ``v`` and the parameter symbols (or,
            for an entry that did not fit, in ``d1, d3, d1dot, d3dot``).
        rational: ``{entry: True}`` when the entry was rewritten as ``A + B z^n``.
    """

    exprs: dict[str, sp.Expr]
    rational: dict[str, bool]

    # The prelude's variables, so a user of the form needs no private name.
    c = c_sym
    z = z_sym
    v = v_sym
    u = u_sym


def _one_root(expr: sp.Expr) -> sp.Expr:
    """Substitute d3 = d1 + 2 l c and write every square root of the link geometry through S."""
    e = expr.subs({d3: d1 + 2 * l * c_sym, d3dot: d1dot + v_sym})
    roots = {sp.expand(l**2 - l**2 * c_sym**2): l**2 * _S**2, sp.expand(1 - c_sym**2): _S**2}

    def swap(p):
        base = sp.expand(p.base)
        return sp.Pow(roots[base], p.exp) if base in roots else p

    return e.replace(lambda p: p.is_Pow and p.exp.is_Rational and p.exp.q == 2, swap)


def _rewrite(expr: sp.Expr) -> sp.Expr | None:
    e = sp.cancel(_one_root(expr))
    num, den = sp.fraction(e)
    for x in (num, den):  # only even powers of S = sin(theta2) turn rational
        if x.has(_S) and any(m[0] % 2 for m in sp.Poly(x, _S).monoms()):
            return None
    e = sp.cancel(e.subs(_S, sp.sqrt(1 - c_sym**2)))
    if e.free_symbols & {d1, d3, d3dot, _S}:
        return None
    num, den = sp.fraction(e)
    base = 1 - c_sym**2
    for n in range(sp.degree(den, c_sym) // 2, -1, -1):
        k = sp.cancel(den / base**n)
        if not k.has(c_sym):
            break
    else:  # pragma: no cover - degree 0 always breaks
        return None
    if k.has(c_sym) or k.has(v_sym):
        return None
    if n == 0:
        return sp.horner(sp.expand(num / k), c_sym) if num.has(c_sym) else sp.expand(num / k)
    q, r = sp.div(sp.Poly(num, c_sym), sp.Poly(sp.expand(base**n), c_sym))
    A = sp.expand(q.as_expr() / k)
    B = sp.expand(r.as_expr() / k)
    return sp.collect(A, v_sym) + sp.collect(B, v_sym) * z_sym**n


def evaluation_form(entries: dict[str, sp.Expr]) -> EvaluationForm:
    """Rewrite each entry (in d1, d3, d1dot, d3dot and parameter symbols) as ``A + B z^n``."""
    exprs, rational = {}, {}
    for name, expr in entries.items():
        r = _rewrite(expr)
        rational[name] = r is not None
        exprs[name] = expr if r is None else r
    return EvaluationForm(exprs, rational)
