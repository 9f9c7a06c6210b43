"""The library of physically possible term shapes and term variants the residual is attributed to.

When a candidate entry disagrees with the reference, the harness asks which
*edit* of its printed terms reproduces the reference exactly. The edits it
tries, in order of preference (a simpler explanation is tried first):

1. the printed terms themselves with a changed coefficient (a sign flip is the
   coefficient -1, a term to drop the coefficient 0), and, for a term whose
   units are wrong, the **dimension repairs** ``term * L^k`` for each length
   symbol ``L`` (``l, r2, r4, dy``) and the power ``k`` that fixes the units
   (this is where ``r -> r^2`` and ``x l`` / ``/ l`` typos are found);
2. missing terms from a **library of shapes**: every term the candidate prints
   in any entry (first: a shape the model prints elsewhere is the likelier
   omission), then every term of a trusted model of the same mechanism (the
   derived Lagrange model, :mod:`ppm_pin.paper.symbolic.derived`), each with a free
   coefficient;
3. **factor variants** of each printed term: times a dimensionless factor
   (``r2/l``, ``l/r2``, ``r4/l``, ``l/r4``, ``cos theta2``, ``1/cos theta2``,
   ``sin^2 theta2``, ``1/sin^2 theta2``) and its **mirror** (subscripts 2 <-> 4,
   1 <-> 3 swapped: the mechanism is symmetric, so the typo is plausible);
4. the printed and library terms **split by inertial parameter** (a grouped term
   such as ``(m4 r4^2 + I4 + m2 r2^2 + I2)/(4 l^2 s^2 theta2)`` becomes four),
   for errors inside a group.

Only dimensionally consistent shapes are offered. Everything robot-specific is
in :class:`AttributionLibrary`; :func:`default_library` builds it for this
manipulator, and a user can pass another for another mechanism.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import sympy as sp
from sympy.physics import units

from ..models.closed_form import ENTRIES
from ..symbolic.terms import TermSet

__all__ = ["AttributionLibrary", "default_library"]


@dataclasses.dataclass(frozen=True)
class AttributionLibrary:
    """What the attribution may use, for one mechanism.

    Attributes:
        shapes: ``{entry: ((expr, origin), ...)}`` of trusted term shapes (in this toolkit's
            convention); the origin says where a shape comes from (e.g. ``"derived"``).
        factors: ``((factor, label), ...)`` dimensionless factors for the factor variants.
        mirror: Substitution that swaps symmetric symbols (``{m2: m4, m4: m2, ...}``), or ``{}``.
        length_symbols: Symbols of dimension length used by dimension repairs.
        inertial_symbols: Masses and inertias: entries are linear in them, terms split along them.
        symbol_dimensions: ``{symbol: sympy.physics.units dimension}`` for every symbol.
        auxiliary: Definitions of the auxiliary symbols the shapes use (``{symbol: expr}``).
    """

    shapes: Mapping[str, tuple[tuple[sp.Expr, str], ...]]
    factors: tuple[tuple[sp.Expr, str], ...]
    mirror: Mapping[sp.Symbol, sp.Symbol]
    length_symbols: tuple[sp.Symbol, ...]
    inertial_symbols: tuple[sp.Symbol, ...]
    symbol_dimensions: Mapping[sp.Symbol, units.Dimension]
    auxiliary: Mapping[sp.Symbol, sp.Expr] = dataclasses.field(default_factory=dict)


def default_library(trusted: TermSet | None = None) -> AttributionLibrary:
    """The library for the Cheung & Hung manipulator.

    Args:
        trusted: Term shapes of a trusted model (default: the derived model of
            :func:`ppm_pin.paper.symbolic.terms.derived_term_set`).
    """
    from ..symbolic import symbols as S
    from ..symbolic.terms import derived_term_set

    trusted = derived_term_set() if trusted is None else trusted
    shapes = {
        e: tuple((t.expr, f"{trusted.name} model, {t.where}") for t in trusted.terms[e]) for e in ENTRIES
    }
    s, c = sp.sin(S.theta2), sp.cos(S.theta2)
    factors = (
        (S.r2 / S.l, "times r2/l"),
        (S.l / S.r2, "times l/r2"),
        (S.r4 / S.l, "times r4/l"),
        (S.l / S.r4, "times l/r4"),
        (c, "times cos(theta2)"),
        (1 / c, "divided by cos(theta2)"),
        (s**2, "times sin(theta2)^2"),
        (1 / s**2, "divided by sin(theta2)^2"),
    )
    mirror = {S.m1: S.m3, S.m3: S.m1, S.m2: S.m4, S.m4: S.m2, S.r2: S.r4, S.r4: S.r2, S.I2: S.I4, S.I4: S.I2}
    return AttributionLibrary(
        shapes=shapes,
        factors=factors,
        mirror=mirror,
        length_symbols=(S.l, S.r2, S.r4, S.dy),
        inertial_symbols=(S.m1, S.m2, S.m3, S.m4, S.mp, S.I2, S.I4),
        symbol_dimensions=S.SYMBOL_DIMENSIONS,
        auxiliary=dict(trusted.auxiliary),
    )
