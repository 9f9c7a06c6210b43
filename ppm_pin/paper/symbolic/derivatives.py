"""Exact partial derivatives of a closed-form model's entries, in the cheap evaluation form.

A model's entries ``M11 .. C2`` are written (:mod:`ppm_pin.paper.symbolic._forms`) in the prelude
variables

.. math::

    u = d_3 - d_1, \\quad c = \\frac{u}{2l} = \\cos\\theta_2, \\quad
    z = \\frac{1}{1 - c^2} = \\frac{1}{\\sin^2\\theta_2}, \\quad v = \\dot d_3 - \\dot d_1,

(or, for an entry that did not fit that form, in ``d1, d3, d1dot, d3dot`` directly). Their
partial derivatives with respect to the state follow by the chain rule through the prelude,

.. math::

    \\frac{\\partial X}{\\partial d_3} = \\frac{\\partial X}{\\partial d_3}\\Big|_{\\rm direct}
        + \\frac{1}{2l}\\Big(\\frac{\\partial X}{\\partial c} + 2 c z^2 \\frac{\\partial X}{\\partial z}\\Big),
    \\qquad
    \\frac{\\partial X}{\\partial d_1} = \\frac{\\partial X}{\\partial d_1}\\Big|_{\\rm direct}
        - \\frac{1}{2l}\\Big(\\frac{\\partial X}{\\partial c} + 2 c z^2 \\frac{\\partial X}{\\partial z}\\Big),

    \\frac{\\partial X}{\\partial \\dot d_3} = \\frac{\\partial X}{\\partial \\dot d_3}\\Big|_{\\rm direct}
        + \\frac{\\partial X}{\\partial v}, \\qquad
    \\frac{\\partial X}{\\partial \\dot d_1} = \\frac{\\partial X}{\\partial \\dot d_1}\\Big|_{\\rm direct}
        - \\frac{\\partial X}{\\partial v},

using :math:`dz/dc = 2 c z^2`. A polynomial in ``(c, z, v)`` stays one, so the partials cost
a few flops more than the entries. This is exact algebra (sympy ``diff``), not a numerical
derivative; the tests compare it with complex-step and finite differences of the original
expressions.

Names: ``"dM11_dd1"`` is :math:`\\partial M_{11}/\\partial d_1` [kg/m],
``"dC2_dd3dot"`` is :math:`\\partial C_2/\\partial \\dot d_3` [N s/m]; ``M`` depends on ``q``
only, so only its ``q`` partials are listed.
"""

from __future__ import annotations

import sympy as sp

from ..models.closed_form import BIAS_ENTRIES, MASS_ENTRIES
from . import _forms
from .symbols import _VELOCITIES, COORDINATES, d1, d1dot, d3, d3dot, l

__all__: list[str] = []


def _partial_name(entry: str, var: sp.Symbol) -> str:
    """Name of the partial of ``entry`` with respect to the state symbol ``var``, e.g. ``"dM11_dd1"``."""
    return f"d{entry}_d{var.name}"


_PARTIALS: tuple[str, ...] = tuple(
    [_partial_name(e, v) for v in COORDINATES for e in MASS_ENTRIES]
    + [_partial_name(e, v) for v in COORDINATES + _VELOCITIES for e in BIAS_ENTRIES]
)
"""Every partial, in a fixed order: ``dM/dd1`` (4), ``dM/dd3`` (4), ``dC/dd1``, ``dC/dd3``,
``dC/dd1dot``, ``dC/dd3dot`` (2 each); 16 in all."""

# d c / d q and d v / d qd of the prelude (c = (d3 - d1) / 2l, v = d3dot - d1dot).
_DC_DQ = {d1: -1 / (2 * l), d3: 1 / (2 * l)}
_DV_DQD = {d1dot: sp.S.NegativeOne, d3dot: sp.S.One}


def _total_derivative(expr: sp.Expr, var: sp.Symbol) -> sp.Expr:
    """``d expr / d var`` for ``expr`` in the prelude variables and/or the state symbols (exact)."""
    c, z, v = _forms.c_sym, _forms.z_sym, _forms.v_sym
    out = sp.diff(expr, var)
    if var in _DC_DQ:
        out += (sp.diff(expr, c) + 2 * c * z**2 * sp.diff(expr, z)) * _DC_DQ[var]
    if var in _DV_DQD:
        out += sp.diff(expr, v) * _DV_DQD[var]
    return sp.expand(out)


def _partial_exprs(form: _forms.EvaluationForm) -> dict[str, sp.Expr]:
    """``{name: expression}`` of every entry of :data:`_PARTIALS` for an evaluation form."""
    out = {}
    for v in COORDINATES:
        for e in MASS_ENTRIES:
            out[_partial_name(e, v)] = _total_derivative(form.exprs[e], v)
    for v in COORDINATES + _VELOCITIES:
        for e in BIAS_ENTRIES:
            out[_partial_name(e, v)] = _total_derivative(form.exprs[e], v)
    return {name: out[name] for name in _PARTIALS}
