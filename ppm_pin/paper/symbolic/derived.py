"""The dynamic model derived from the mechanism's geometry (Lagrange), not typed from the paper.

Geometry (Fig. 1; the same quantities as the URDF of :mod:`ppm_pin.description`)::

                  P = ((d1 + d3)/2, sqrt(l^2 - (d3 - d1)^2/4))      apex, platform (mp)
                   / \\
          link 2  /   \\  link 4        COMs at A + r2 (P - A)/l and B + r4 (P - B)/l,
                 /θ2 θ4\\                inertias I2, I4 about the COMs
     -----------A-------B-----------> X  sliders m1 at A = (d1, 0), m3 at B = (d3, 0)

Link 2 points along angle ``theta2`` from +X and link 4 along ``pi - theta2``
(``theta4 = theta2`` by symmetry), ``theta2 = acos((d3 - d1)/2l)``. The belt
keeps the platform from rotating, so it translates with P. The plane is
horizontal (no potential energy). With every body's COM position ``p_b(q)``
and rotation angle ``phi_b(q)`` written in ``q = [d1, d3]`` (the dependent
coordinates eliminated explicitly through the closure),

.. math::

    T(q, \\dot q) = \\sum_b \\tfrac12 m_b |\\dot p_b|^2 + \\tfrac12 I_b \\dot\\phi_b^2,
    \\qquad
    \\frac{d}{dt}\\frac{\\partial T}{\\partial \\dot q} - \\frac{\\partial T}{\\partial q} = F,

which gives :math:`F = M(q)\\ddot q + C(q, \\dot q)` with
:math:`M = \\partial^2 T/\\partial\\dot q^2` and
:math:`C_i = \\sum_j \\frac{\\partial^2 T}{\\partial\\dot q_i\\partial q_j}\\dot q_j
- \\frac{\\partial T}{\\partial q_i}`.
``F = [F1, F3]`` are the actuator forces on sliders 1 and 3, **both along +X**
(the generalised forces of ``d1`` and ``d3``).

:func:`derived_terms` re-expresses the result in the layout of eqs. (8)-(12)
(``theta2``, ``h1``, ``h2`` where they fit); the decomposition is computed and
checked exactly, not typed.
"""

from __future__ import annotations

import dataclasses

import sympy as sp

from ...errors import SymbolicFormError, UnknownNameError
from .cache import _disk_cached
from .paper import AUXILIARY, ENTRIES, MASS_ENTRIES, Term, _latex
from .symbols import I2, I4, d1, d1dot, d3, d3dot, h1, h2, l, m1, m2, m3, m4, mp, r2, r4, theta2

__all__ = ["Body", "bodies", "kinetic_energy", "derived_dynamics", "derived_terms"]

_q = (d1, d3)
_qd = (d1dot, d3dot)


@dataclasses.dataclass(frozen=True)
class Body:
    """A rigid body of the mechanism in actuated coordinates.

    Attributes:
        name: Body name.
        mass: Mass symbol [kg].
        inertia: Moment of inertia about the COM, about Z [kg m^2] (0 for bodies that only translate).
        com: COM position ``(x, y)`` [m] in ``d1, d3``.
        angle: Rotation angle about Z [rad] in ``d1, d3`` (0 for translating bodies).
    """

    name: str
    mass: sp.Expr
    inertia: sp.Expr
    com: tuple[sp.Expr, sp.Expr]
    angle: sp.Expr


def bodies() -> tuple[Body, ...]:
    """The five bodies: sliders 1 and 3, links 2 and 4, the platform (translating with P)."""
    half = (d3 - d1) / 2
    A = sp.Matrix([d1, 0])
    B = sp.Matrix([d3, 0])
    P = sp.Matrix([(d1 + d3) / 2, sp.sqrt(l**2 - half**2)])
    theta = sp.acos((d3 - d1) / (2 * l))
    G2 = A + r2 * (P - A) / l
    G4 = B + r4 * (P - B) / l
    return (
        Body("slider 1", m1, sp.S.Zero, (A[0], A[1]), sp.S.Zero),
        Body("slider 3", m3, sp.S.Zero, (B[0], B[1]), sp.S.Zero),
        Body("link 2", m2, I2, (G2[0], G2[1]), theta),
        Body("link 4", m4, I4, (G4[0], G4[1]), sp.pi - theta),
        Body("platform", mp, sp.S.Zero, (P[0], P[1]), sp.S.Zero),  # belt: no rotation
    )


def _rate(expr: sp.Expr) -> sp.Expr:
    """Time derivative of a function of q along qd."""
    return sum(sp.diff(expr, qi) * qdi for qi, qdi in zip(_q, _qd))


def kinetic_energy() -> sp.Expr:
    """``T(q, qd)`` [J] summed over :func:`bodies`."""
    T = sp.S.Zero
    for b in bodies():
        vx, vy = (_rate(c) for c in b.com)
        w = _rate(b.angle)
        T += sp.Rational(1, 2) * b.mass * (vx**2 + vy**2) + sp.Rational(1, 2) * b.inertia * w**2
    return T


def _simplify(expr: sp.Expr) -> sp.Expr:
    # The entries are rational in d1, d3 once the square roots pair up; cancel, then group by parameter.
    expr = sp.cancel(sp.together(sp.expand(expr)))
    return sp.collect(sp.expand(sp.numer(expr)), (m1, m2, m3, m4, mp, I2, I4)) / sp.denom(expr)


@_disk_cached
def derived_dynamics() -> tuple[sp.Matrix, sp.Matrix]:
    """``(M, C)`` from Euler-Lagrange, in ``d1, d3, d1dot, d3dot`` and the parameters (cached).

    ``M`` is 2x2 [kg], ``C`` is 2x1 [N]; ``F = M qdd + C`` with F along +X.
    """
    T = kinetic_energy()
    M = sp.Matrix(2, 2, lambda i, j: _simplify(sp.diff(T, _qd[i], _qd[j])))
    dT_dqd = [sp.diff(T, v) for v in _qd]
    C = sp.Matrix(
        [
            _simplify(sum(sp.diff(dT_dqd[i], _q[j]) * _qd[j] for j in range(2)) - sp.diff(T, _q[i]))
            for i in range(2)
        ]
    )
    return M, C


def _derived_entry(entry: str) -> sp.Expr:
    """One entry (``"M11"`` ... ``"C2"``) of :func:`derived_dynamics`."""
    M, C = derived_dynamics()
    table = {"M11": M[0, 0], "M12": M[0, 1], "M21": M[1, 0], "M22": M[1, 1], "C1": C[0], "C2": C[1]}
    if entry not in table:
        raise UnknownNameError(f"unknown entry {entry!r}; expected one of {ENTRIES}")
    return table[entry]


# --- Presentation in the paper's layout ---------------------------------------------------------
# Every entry is linear in the masses and inertias. For each parameter p its coefficient is fitted,
# exactly, to the paper's basis functions of theta2 (and h1, h2); the fit must leave no dependence
# on the state, or the derivation does not fit the layout and we say so.
_c = sp.Symbol("c_theta2", positive=True)  # cos(theta2) during the fit; sin(theta2) = sqrt(1 - c^2)
_w = sp.Symbol("w_rate", real=True)  # d3dot - d1dot during the fit
_s2 = 1 - _c**2
_h1_c = AUXILIARY[h1][1].subs({d3: d1 + 2 * l * _c, d3dot: d1dot + _w})
_h2_c = AUXILIARY[h2][1].subs({d3: d1 + 2 * l * _c})


def _basis():
    """(name, expression in c and w for the fit, expression for display) of the paper's layout."""
    s, c = sp.sin(theta2), sp.cos(theta2)
    return {
        "one": (sp.S.One, sp.S.One),
        "rot": (1 / (4 * l**2 * _s2), 1 / (4 * l**2 * s**2)),
        "plat": (_h2_c * _c / (2 * sp.sqrt(_s2)), h2 * c / (2 * s)),
        "rot_c": (_c * _w**2 / (8 * l**3 * _s2**2), c * (d1dot - d3dot) ** 2 / (8 * l**3 * s**4)),
        "plat_c": (_h1_c * _c / (2 * sp.sqrt(_s2)), h1 * c / (2 * s)),
    }


# Which of the paper's functions each parameter's coefficient may use (sliders: constants only; links:
# constants and the rotation term; platform: constants and the h1/h2 terms).
_MASS_BASIS = {
    m1: ("one",),
    m3: ("one",),
    m2: ("one", "rot"),
    m4: ("one", "rot"),
    I2: ("rot",),
    I4: ("rot",),
    mp: ("one", "plat"),
}
_BIAS_BASIS = {
    m1: (),
    m3: (),
    m2: ("rot_c",),
    m4: ("rot_c",),
    I2: ("rot_c",),
    I4: ("rot_c",),
    mp: ("plat_c",),
}
_DESCRIPTION = {
    "one": "constant",
    "rot": "link rotation, 1 / (4 l^2 s^2 theta2)",
    "plat": "platform, h2 c theta2 / (2 s theta2)",
    "rot_c": "link rotation, c theta2 (d1dot - d3dot)^2 / (8 l^3 s^4 theta2)",
    "plat_c": "platform, h1 c theta2 / (2 s theta2)",
}


def _in_fit_variables(expr: sp.Expr) -> sp.Expr:
    return sp.cancel(expr.subs({d3: d1 + 2 * l * _c, d3dot: d1dot + _w}))


def _fit(f: sp.Expr, names: tuple[str, ...], basis) -> dict[str, sp.Expr]:
    """Exact coefficients a_k (free of the state) with f = sum_k a_k basis_k."""
    state = {d1, d1dot, _c, _w}
    f = sp.cancel(f)
    if not names:
        if f != 0:
            raise SymbolicFormError(f"derived coefficient {f} does not fit the paper's layout (expected 0)")
        return {}
    g = [sp.cancel(basis[n][0]) for n in names]
    if len(names) == 1:
        coeffs = [sp.cancel(f / g[0])]
    else:  # names = ("one", x): the derivative in c isolates x's coefficient
        a = sp.cancel(sp.diff(f, _c) / sp.diff(g[1], _c))
        coeffs = [sp.cancel(f - a * g[1]), a]
    residual = sp.cancel(f - sum(a * b for a, b in zip(coeffs, g)))
    if any(c.free_symbols & state for c in coeffs) or residual != 0:
        raise SymbolicFormError(f"derived coefficient {f} does not fit the paper's layout {names}")
    return {n: sp.factor(a) for n, a in zip(names, coeffs)}


@_disk_cached
def _derived_layout() -> dict[str, tuple[Term, ...]]:
    basis = _basis()
    out = {}
    for entry in ENTRIES:
        table = _MASS_BASIS if entry in MASS_ENTRIES else _BIAS_BASIS
        f = _in_fit_variables(_derived_entry(entry))
        grouped: dict[str, sp.Expr] = {}
        for p, names in table.items():
            for n, a in _fit(sp.diff(f, p), names, basis).items():
                grouped[n] = grouped.get(n, sp.S.Zero) + a * p
        rest = sp.cancel(f - sum(sp.diff(f, p) * p for p in table))
        if rest != 0:
            raise SymbolicFormError(f"{entry} is not linear in the masses and inertias: remainder {rest}")
        terms: list[Term] = []
        for n in ("one", "rot", "plat", "rot_c", "plat_c"):
            if n not in grouped or grouped[n] == 0:
                continue
            if n == "one":  # constants: one term per mass, as the paper lists them
                pieces = sp.Add.make_args(sp.expand(grouped[n]))
            else:
                pieces = (sp.Mul(sp.factor(grouped[n]), basis[n][1]),)
            for piece in pieces:
                terms.append(Term(entry, "derived", len(terms), piece, _latex(piece), _DESCRIPTION[n]))
        out[entry] = tuple(terms)
    return out


def derived_terms() -> dict[str, list[Term]]:
    """The derived M and C in the layout of eqs. (8)-(12): additive terms per entry.

    Terms use ``theta2``, ``h1`` and ``h2`` (as defined by eqs. (13), (14) and the
    equation after (5)) where they fit; :func:`_derived_entry_in_auxiliaries` sums
    them. The decomposition is computed from :func:`derived_dynamics` and checked
    exactly (an :class:`ArithmeticError` would mean the layout does not fit).
    """
    return {e: list(t) for e, t in _derived_layout().items()}


def _derived_entry_in_auxiliaries(entry: str) -> sp.Expr:
    """Sum of :func:`derived_terms` ``[entry]``, in ``theta2``, ``h1``, ``h2``."""
    return sp.Add(*(t.expr for t in _derived_layout()[entry]))
