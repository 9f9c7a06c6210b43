"""The sympy symbols of the paper's dynamic model, their dimensions and parameter values.

Names follow Cheung & Hung (2005), Section II: the actuated coordinates
``q = [d1, d3]`` [m] (eq. (5)) and their rates, the Table I parameters
(with ``l = l2 = l4``), and the auxiliary quantities ``theta2`` (the
unnumbered equation after (5)), ``h1`` (eq. (13)) and ``h2`` (eq. (14)).

Symbol names are valid Python/C identifiers so that lambdify and the C
printer can use them as they are; :data:`_LATEX_NAMES` gives the paper's
typography for rendering.

Assumptions: lengths, masses and inertias are positive, velocities real,
``theta2`` is positive (it lies in ``(0, pi)`` on the assembly branch with
the apex above the rails), ``h1`` and ``h2`` are real.
"""

from __future__ import annotations

import sympy as sp
from sympy.physics import units

from ...errors import DimensionError
from ..parameters import Parameters

__all__ = [
    "d1",
    "d3",
    "d1dot",
    "d3dot",
    "l",
    "r2",
    "r4",
    "dy",
    "m1",
    "m2",
    "m3",
    "m4",
    "mp",
    "I2",
    "I4",
    "theta2",
    "h1",
    "h2",
    "COORDINATES",
    "STATE_SYMBOLS",
    "SYMBOL_DIMENSIONS",
    "substitute_parameters",
    "dimension_of",
]

# Actuated coordinates (eq. (5)) [m] and rates [m/s].
d1, d3 = sp.symbols("d1 d3", positive=True)
d1dot, d3dot = sp.symbols("d1dot d3dot", real=True)

# Table I parameters, SI units. l = l2 = l4 (the paper's symmetric case).
l, r2, r4, dy = sp.symbols("l r2 r4 dy", positive=True)
m1, m2, m3, m4, mp = sp.symbols("m1 m2 m3 m4 mp", positive=True)
I2, I4 = sp.symbols("I2 I4", positive=True)

# Auxiliary quantities of the paper: theta2 = theta4 (after eq. (5)), h1 (13), h2 (14).
theta2 = sp.Symbol("theta2", positive=True)
h1, h2 = sp.symbols("h1 h2", real=True)

COORDINATES = (d1, d3)
_VELOCITIES = (d1dot, d3dot)
STATE_SYMBOLS = COORDINATES + _VELOCITIES
_PARAMETER_SYMBOLS = (l, r2, r4, dy, m1, m2, m3, m4, mp, I2, I4)
"""Symbols whose values come from :class:`~ppm_pin.Parameters` (field of the same name)."""
_AUXILIARY_SYMBOLS = (theta2, h1, h2)

_L = units.length
_KG = units.mass
_T = units.time
SYMBOL_DIMENSIONS: dict[sp.Symbol, units.Dimension] = {
    d1: _L,
    d3: _L,
    d1dot: _L / _T,
    d3dot: _L / _T,
    l: _L,
    r2: _L,
    r4: _L,
    dy: _L,
    m1: _KG,
    m2: _KG,
    m3: _KG,
    m4: _KG,
    mp: _KG,
    I2: _KG * _L**2,
    I4: _KG * _L**2,
    theta2: units.Dimension(1),  # angle [rad], dimensionless
    # h1 (eq. (13)): (d3 - d1)^2 (d3dot - d1dot)^2 / L^3 -> L / T^2 (an acceleration).
    h1: _L / _T**2,
    # h2 (eq. (14)): (d3 - d1) / sqrt(L^2) -> dimensionless.
    h2: units.Dimension(1),
}
"""Physical dimension of every symbol (``sympy.physics.units`` dimensions; angles dimensionless).

``h1`` and ``h2`` get the dimensions implied by their printed definitions,
eqs. (13) and (14), so a term holding them can be checked without expanding them.
"""

_LATEX_NAMES: dict[sp.Symbol, str] = {
    d1: "d_{1}",
    d3: "d_{3}",
    d1dot: r"\dot{d}_{1}",
    d3dot: r"\dot{d}_{3}",
    l: "l",
    r2: "r_{2}",
    r4: "r_{4}",
    dy: "d_{y}",
    m1: "m_{1}",
    m2: "m_{2}",
    m3: "m_{3}",
    m4: "m_{4}",
    mp: "m_{p}",
    I2: "I_{2}",
    I4: "I_{4}",
    theta2: r"\theta_{2}",
    h1: "h_{1}",
    h2: "h_{2}",
}
"""The paper's typography, for ``sympy.latex(expr, symbol_names=LATEX_NAMES)``."""


def _parameter_values(params: Parameters | None = None) -> dict[sp.Symbol, float]:
    """Map each symbol of :data:`_PARAMETER_SYMBOLS` to its value in ``params`` (SI units).

    Args:
        params: Physical parameters (default :meth:`Parameters.paper`, Table I).
    """
    p = Parameters.paper() if params is None else params
    return {s: float(getattr(p, s.name)) for s in _PARAMETER_SYMBOLS}


def substitute_parameters(expr, params: Parameters | None = None):
    """``expr`` with every parameter symbol replaced by its value in ``params``.

    Works on any sympy object (expression, matrix); state and auxiliary
    symbols are left alone.
    """
    values = {s: sp.Float(v, 17) for s, v in _parameter_values(params).items()}
    return sp.sympify(expr).xreplace(values)


def dimension_of(expr) -> units.Dimension:
    """Physical dimension of ``expr`` from :data:`SYMBOL_DIMENSIONS`.

    Raises:
        DimensionError: An ``Add`` whose terms have different dimensions, a function
            (``sin``, ``acos``, ...) of a dimensioned argument, or a symbol without a
            known dimension.
    """
    from sympy.physics.units.systems.si import dimsys_SI

    def dim(e):
        if e.is_Number or e.is_NumberSymbol:
            return units.Dimension(1)
        if e.is_Symbol:
            if e not in SYMBOL_DIMENSIONS:
                raise DimensionError(f"no dimension known for symbol {e}")
            return SYMBOL_DIMENSIONS[e]
        if e.is_Mul:
            out = units.Dimension(1)
            for a in e.args:
                out = out * dim(a)
            return out
        if e.is_Pow:
            if dim(e.exp) != units.Dimension(1) and not dimsys_SI.is_dimensionless(dim(e.exp)):
                raise DimensionError(f"dimensioned exponent in {e}")
            return dim(e.base) ** e.exp
        if e.is_Add:
            dims = [dim(a) for a in e.args]
            for d in dims[1:]:
                if not dimsys_SI.equivalent_dims(d, dims[0]):
                    raise DimensionError(f"terms of {e} have different dimensions: {dims}")
            return dims[0]
        if isinstance(e, sp.Function):
            for a in e.args:
                if not dimsys_SI.is_dimensionless(dim(a)):
                    raise DimensionError(f"{e.func.__name__} of a dimensioned argument in {e}")
            return units.Dimension(1)
        raise DimensionError(f"cannot find the dimension of {e!r}")

    return dim(sp.sympify(expr))
