"""Dimensional analysis of additive terms: every term of an M entry must be a mass, of a C entry a force.

Dimensions are exponent vectors over the SI base dimensions, computed from
``SYMBOL_DIMENSIONS`` (``symbol -> sympy.physics.units`` dimension, e.g.
:data:`ppm_pin.paper.symbolic.symbols.SYMBOL_DIMENSIONS`) by walking the expression:
products add exponents, numeric powers scale them, every summand of a sum
must agree, and the arguments of functions (``sin``, ``cos``, ``acos``, ...)
must be dimensionless.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping

import sympy as sp
from sympy.physics import units
from sympy.physics.units.systems.si import dimsys_SI

from ...errors import DimensionError

__all__ = ["Dim", "dimension_of"]

Dim = tuple[tuple[str, sp.Rational], ...]
"""A dimension: sorted ``((base name, exponent), ...)`` without zero exponents; ``()`` is dimensionless."""


@functools.lru_cache(maxsize=256)
def _to_dim(dimension: units.Dimension) -> Dim:
    """A ``sympy.physics.units`` dimension as a :data:`Dim`."""
    deps = dimsys_SI.get_dimensional_dependencies(dimension)
    return tuple(
        sorted((str(k.name if hasattr(k, "name") else k), sp.Rational(v)) for k, v in deps.items() if v != 0)
    )


_MASS = _to_dim(units.mass)
_FORCE = _to_dim(units.mass * units.length / units.time**2)
_ENTRY_DIMENSIONS = {"M11": _MASS, "M12": _MASS, "M21": _MASS, "M22": _MASS, "C1": _FORCE, "C2": _FORCE}
"""Dimension every additive term of each entry must have (prismatic actuators: kg and N)."""

_UNIT_NAMES = {
    "mass": "kg",
    "length": "m",
    "time": "s",
    "current": "A",
    "temperature": "K",
    "amount_of_substance": "mol",
    "luminous_intensity": "cd",
}


def _format_dimension(dim: Dim) -> str:
    """``kg m s^-2`` style text (``1`` for dimensionless)."""
    if not dim:
        return "1 (dimensionless)"
    parts = []
    order = list(_UNIT_NAMES)
    for name, exp in sorted(dim, key=lambda d: order.index(d[0]) if d[0] in order else len(order)):
        unit = _UNIT_NAMES.get(name, name)
        parts.append(unit if exp == 1 else f"{unit}^{exp}")
    return " ".join(parts)


@dataclasses.dataclass(frozen=True)
class _DimensionIssue(DimensionError):
    """A sum whose summands disagree, or a function of a dimensional argument, inside an expression."""

    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.message} in {self.where}"


def _add(a: Dim, b: Dim, k=1) -> Dim:
    d = dict(a)
    for name, exp in b:
        d[name] = d.get(name, 0) + k * exp
    return tuple(sorted((n, sp.Rational(e)) for n, e in d.items() if e != 0))


def _scale(a: Dim, k) -> Dim:
    return tuple((n, sp.Rational(e) * k) for n, e in a if e * k != 0)


def dimension_of(expr: sp.Expr, dimensions: Mapping[sp.Symbol, units.Dimension]) -> Dim:
    """The dimension of ``expr`` given each symbol's dimension.

    Raises:
        DimensionIssue: a sum with summands of different dimensions (naming the sum and the
            dimensions), a function of a dimensional argument, a power with a symbolic exponent
            of a dimensional base, or a symbol without a dimension.
    """
    table = {s: _to_dim(d) for s, d in dimensions.items()}
    by_name = {s.name: d for s, d in table.items()}

    def walk(e) -> Dim:
        if e.is_Number or e in (sp.pi, sp.E):
            return ()
        if e.is_Symbol:
            if e in table:
                return table[e]
            if e.name in by_name:
                return by_name[e.name]
            raise _DimensionIssue(str(e), f"symbol {e} has no dimension")
        if e.is_Mul:
            out: Dim = ()
            for a in e.args:
                out = _add(out, walk(a))
            return out
        if e.is_Pow:
            base, ex = e.args
            db = walk(base)
            if ex.is_Number:
                return _scale(db, sp.Rational(ex))
            if db or walk(ex):
                raise _DimensionIssue(str(e), "a symbolic power of a dimensional quantity")
            return ()
        if e.is_Add:
            dims = [(a, walk(a)) for a in e.args]
            first = dims[0][1]
            for a, d in dims[1:]:
                if d != first:
                    raise _DimensionIssue(
                        str(e),
                        f"summands of different dimensions: {dims[0][0]} is {_format_dimension(first)}, "
                        f"{a} is {_format_dimension(d)}",
                    )
            return first
        if isinstance(e, sp.Abs):
            return walk(e.args[0])
        if isinstance(e, sp.Function):
            for a in e.args:
                d = walk(a)
                if d:
                    raise _DimensionIssue(
                        str(e), f"{e.func.__name__} of an argument of dimension {_format_dimension(d)}"
                    )
            return ()
        raise _DimensionIssue(str(e), f"cannot assign a dimension to {type(e).__name__}")

    return walk(sp.sympify(expr))
