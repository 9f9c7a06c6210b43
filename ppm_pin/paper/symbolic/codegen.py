"""C code for a real-time controller: M(q), C(q, qd) and the eq. (18) force law of the derived model.

The paper's controller runs on a DSP at 2 kHz. :func:`_c_sources` prints, with
sympy's C99 code printer and common-subexpression elimination, the derived
model (:mod:`ppm_pin.paper.symbolic.derived`, forces along +X) in the exact
evaluation form of :mod:`ppm_pin.paper.symbolic._forms` and the PID computed-torque
law of eq. (18),

.. math:: F = M(q)\\,[\\ddot q^d + K_p e + K_i \\textstyle\\int e\\,dt + K_d \\dot e] + C(q, \\dot q),

with diagonal gains (``kp``, ``ki``, ``kd`` hold the diagonals).

**Parameters are passed at run time**, not baked in: an array
``p[PPM_N_PARAMS]`` in the order of :data:`C_PARAMETER_ORDER`
(:func:`parameter_array` builds it), so one compiled library serves any
:class:`~ppm_pin.Parameters`. Each function ``ppm_X(p, ...)`` has a twin
``ppm_X_k(k, ...)`` taking the coefficients ``k[PPM_N_COEFFS]`` that
``ppm_coefficients(p, k)`` computes once, for a control loop that should do
no parameter arithmetic per call; the batched forms compute ``k`` once
themselves. The header also defines ``PPM_DEFAULT_PARAMS``, the ``p`` of the
parameters given to :func:`write_c_sources` (Table I by default).

Functions (``int`` ones return 0 on success and -1 on failure, i.e. when a state cannot
assemble (not ``0 < d3 - d1 < 2 l``), when any input, gain or parameter is NaN or infinite,
when the parameters are invalid (``l``, masses, inertias not positive, ``r2``, ``r4`` not in
``[0, l]``), or when a result overflows (a finite but huge velocity): on failure every output
is NaN, never a partial or infinite result with 0; batched forms loop in C, return the number
of such states and write NaN for them):

.. code-block:: c

    int ppm_coefficients(const double *p, double k[PPM_N_COEFFS]);            /* -1: invalid p */
    int ppm_mass_matrix(const double *p, const double q[2], double M[4]);       /* row-major */
    int ppm_bias(const double *p, const double q[2], const double qd[2], double C[2]);
    int ppm_dynamics(const double *p, const double q[2], const double qd[2], double M[4], double C[2]);
    int ppm_computed_torque(const double *p, const double q[2], const double qd[2],
                            const double qdd_d[2], const double e[2], const double e_int[2],
                            const double e_dot[2], const double kp[2], const double ki[2],
                            const double kd[2], double F[2]);
    int ppm_forward_dynamics(const double *p, const double q[2], const double qd[2],
                             const double F[2], double qdd[2]);          /* qdd = M^-1 (F - C) */
    int ppm_partials(const double *p, const double q[2], const double qd[2],
                     double dM[8], double dC[8]);
    int ppm_forward_dynamics_partials(const double *p, const double q[2], const double qd[2],
                                      const double F[2], double qdd[2], double dqdd_dq[4],
                                      double dqdd_dqd[4], double dqdd_dF[4]);
    int ppm_inverse_dynamics_partials(const double *p, const double q[2], const double qd[2],
                                      const double qdd[2], double F[2], double dF_dq[4],
                                      double dF_dqd[4], double dF_dqdd[4]);
    /* ... and a ppm_X_k twin of each (first argument k) */
    long ppm_dynamics_batch(const double *p, long n, const double *q, const double *qd,
                            double *M, double *C);                     /* q, qd: n x 2; M: n x 4 */
    long ppm_computed_torque_batch(const double *p, long n, const double *q, const double *qd,
                                   const double *qdd_d, const double *e, const double *e_int,
                                   const double *e_dot, const double kp[2], const double ki[2],
                                   const double kd[2], double *F);

The partials (:mod:`ppm_pin.paper.symbolic.derivatives`): ``dM = [dM/dd1, dM/dd3]`` (each 2x2
row-major), ``dC = [dC/dd1, dC/dd3, dC/dd1dot, dC/dd3dot]``; the Jacobians of the dynamics are
2x2 row-major, ``J[2 i + j] = d out_i / d in_j``.

Actuator ranges are **not** checked in C (the controller owns its limits).
"""

from __future__ import annotations

import functools
from pathlib import Path

import sympy as sp

from ...errors import SymbolicFormError
from ..parameters import Parameters
from . import _forms
from .derivatives import _PARTIALS
from .programs import (
    _ENTRY_SYMBOLS,
    _IDET,
    _QDD1,
    _QDD3,
    F1,
    F3,
    _linear_algebra,
    _partial_form,
    _symbolic_form,
)
from .symbols import I2, I4, l, m1, m2, m3, m4, mp, r2, r4

__all__ = ["C_PARAMETER_ORDER", "parameter_array", "write_c_sources", "HEADER_NAME", "SOURCE_NAME"]

C_PARAMETER_ORDER = ("l", "r2", "r4", "m1", "m2", "m3", "m4", "mp", "I2", "I4")
"""Order of the run-time parameter array ``p`` (fields of :class:`~ppm_pin.Parameters`, SI units)."""
_PARAM_SYMBOLS = (l, r2, r4, m1, m2, m3, m4, mp, I2, I4)
HEADER_NAME = "ppm_dynamics.h"
SOURCE_NAME = "ppm_dynamics.c"


def parameter_array(params: Parameters | None = None) -> list[float]:
    """The run-time parameter array ``p`` for the generated C, in :data:`C_PARAMETER_ORDER`."""
    p = Parameters.paper() if params is None else params
    return [float(getattr(p, name)) for name in C_PARAMETER_ORDER]


def _ccode(expr) -> str:
    return sp.ccode(expr, standard="C99")


def _block(assignments: dict[str, sp.Expr], indent: str = "    ", prefix: str = "t") -> list[str]:
    """CSE'd C statements assigning each output lvalue."""
    reps, reduced = sp.cse(
        list(assignments.values()), symbols=sp.numbered_symbols(prefix), optimizations="basic"
    )
    lines = [f"{indent}const double {s} = {_ccode(e)};" for s, e in reps]
    lines += [f"{indent}{lhs} = {_ccode(e)};" for lhs, e in zip(assignments, reduced)]
    return lines


def _split_coefficients(entries: dict[str, sp.Expr]) -> tuple[list[sp.Expr], dict[str, sp.Expr]]:
    """Split each entry, a polynomial in (c, z, v), into parameter-only coefficients k[i] and a state part.

    Returns the coefficient expressions (k[0] = 1/(2 l) is the scale of c) and the
    entries written with symbols ``k[i]``.
    """
    state = (_forms.c_sym, _forms.z_sym, _forms.v_sym)
    coeffs: list[sp.Expr] = [1 / (2 * l)]
    index: dict[sp.Expr, int] = {}
    out = {}
    for name, expr in entries.items():
        poly = sp.Poly(sp.expand(expr), *state)
        terms = []
        for monom, coeff in poly.terms():
            coeff = sp.factor(coeff)
            key, sign = coeff, 1
            if coeff not in index and -coeff in index:  # share k[i] between +a and -a
                key, sign = -coeff, -1
            if key not in index:
                index[key] = len(coeffs)
                coeffs.append(key)
            k = sp.Symbol(f"k[{index[key]}]")
            terms.append(sign * k * sp.Mul(*(s**e for s, e in zip(state, monom))))
        out[name] = sp.Add(*terms)
    return coeffs, out


def _prelude_c(with_velocity: bool, two_l: int) -> list[str]:
    """The state test and the form variables: the loop closes where ``0 < d3 - d1 < 2 l``, tested on
    ``u = d3 - d1`` itself (``k[two_l] = 2 l``) as the Python models do. (A test on ``c = u / (2 l)``
    would let ``u = 2 l`` through where ``2 l * fl(1 / (2 l))`` rounds below 1, e.g. ``l = 24.5``:
    a finite, huge answer where the chain cannot assemble.)"""
    lines = [
        "    const double u = q[1] - q[0];",
        f"    if (!(u > 0.0 && u < k[{two_l}])) return -1;  /* cannot assemble (or NaN) */",
        "    const double c = u * k[0];  /* cos(theta2) */",
        "    const double z = 1.0 / (1.0 - c * c);  /* 1 / sin^2(theta2) */",
    ]
    if with_velocity:
        lines += ["    const double v = qd[1] - qd[0];", "    if (!isfinite(v)) return -1;"]
    return lines


@functools.lru_cache(maxsize=4)
def _c_sources(params: Parameters | None = None) -> dict[str, str]:
    """``{file name: text}`` of the C header and source (derived model, eq. (18))."""
    p = Parameters.paper() if params is None else params
    form = _symbolic_form("derived")
    if not all(form.rational.values()):  # pragma: no cover - the derived model is rational in c
        raise SymbolicFormError("the derived model did not reduce to the A + B z^n form")
    partials = _partial_form("derived")
    # det M in the form variables (programs._det_stage): the z^2 terms of M11 M22 - M12 M21 cancel
    # exactly, so near d3 - d1 = 2 l (z -> 1e16) the solve does not lose the digits the entries
    # would (measured before: qdd 1% off, or det = 0 and -1 at absurd but valid parameters).
    det = sp.expand((form.exprs["M11"] * form.exprs["M22"] - form.exprs["M12"] * form.exprs["M21"]))
    coeffs, entries = _split_coefficients({**form.exprs, **partials, "det": det})
    two_l = len(coeffs)  # k[two_l] = 2 l: the assembly test on u = d3 - d1 (_prelude_c)
    coeffs.append(2 * l)
    M = [entries[e] for e in ("M11", "M12", "M21", "M22")]
    C = [entries[e] for e in ("C1", "C2")]
    # Eq. (18): F = M (qdd_d + Kp e + Ki int e + Kd edot) + C, diagonal gains.
    w = [
        sp.Symbol(f"qdd_d[{i}]")
        + sp.Symbol(f"kp[{i}]") * sp.Symbol(f"e[{i}]")
        + sp.Symbol(f"ki[{i}]") * sp.Symbol(f"e_int[{i}]")
        + sp.Symbol(f"kd[{i}]") * sp.Symbol(f"e_dot[{i}]")
        for i in range(2)
    ]
    F = [M[0] * w[0] + M[1] * w[1] + C[0], M[2] * w[0] + M[3] * w[1] + C[1]]

    # Partials and the solve: entries and partials first (shared CSE), then the 2x2 algebra of
    # programs._linear_algebra on them (Cramer's rule), as in the Python kernels.
    entry_stage = {f"const double {e}": entries[e] for e in _ENTRY_SYMBOLS}
    first_stage = entry_stage | {f"const double {n}": entries[n] for n in _PARTIALS}
    algebra = _linear_algebra()
    to_c = {F1: sp.Symbol("F[0]"), F3: sp.Symbol("F[1]")}
    to_c_inverse = {_QDD1: sp.Symbol("qdd[0]"), _QDD3: sp.Symbol("qdd[1]")}

    def staged(first: dict, *stages: dict) -> list[str]:
        lines = _block(first, prefix="t")
        for i, stage in enumerate(stages):
            lines += _block(stage, prefix=f"s{i}_")
        return lines

    def c_names(block: dict, arrays: dict[str, str], subs: dict) -> dict:
        """Outputs ``a_q01`` etc. of the algebra as C lvalues ``dqdd_dq[1]``."""
        out = {}
        for name, expr in block.items():
            head, ij = name[:-2], name[-2:]
            out[f"{arrays[head]}[{2 * int(ij[0]) + int(ij[1])}]"] = expr.xreplace(subs)
        return out

    det_stage = {f"const double {_IDET}": 1 / entries["det"]}
    solve_stage = {f"const double {s}": e.xreplace(to_c) for s, e in algebra["solve"].items()}
    forward_out = {"qdd[0]": _QDD1, "qdd[1]": _QDD3}
    fwd_partials = c_names(
        algebra["forward_derivatives"], {"a_q": "dqdd_dq", "a_qd": "dqdd_dqd", "a_F": "dqdd_dF"}, to_c
    )
    inv_partials = c_names(
        algebra["inverse_derivatives"], {"f_q": "dF_dq", "f_qd": "dF_dqd", "f_qdd": "dF_dqdd"}, to_c_inverse
    )
    inverse_force = {
        "F[0]": (sp.Symbol("M11") * _QDD1 + sp.Symbol("M12") * _QDD3 + sp.Symbol("C1")).xreplace(
            to_c_inverse
        ),
        "F[1]": (sp.Symbol("M21") * _QDD1 + sp.Symbol("M22") * _QDD3 + sp.Symbol("C2")).xreplace(
            to_c_inverse
        ),
    }
    mass_out = {f"M[{i}]": x for i, x in enumerate(M)}
    bias_out = {f"C[{i}]": x for i, x in enumerate(C)}
    partial_out = {f"dM[{i}]": entries[n] for i, n in enumerate(_PARTIALS[:8])} | {
        f"dC[{i}]": entries[n] for i, n in enumerate(_PARTIALS[8:])
    }

    # (name, argument declarations after the first, argument names, body, outputs (array, size), uses qd)
    functions = [
        ("ppm_mass_matrix", "const double q[2], double M[4]", "q, M", _block(mass_out), [("M", 4)], False),
        (
            "ppm_bias",
            "const double q[2], const double qd[2], double C[2]",
            "q, qd, C",
            _block(bias_out),
            [("C", 2)],
            True,
        ),
        (
            "ppm_dynamics",
            "const double q[2], const double qd[2], double M[4], double C[2]",
            "q, qd, M, C",
            _block({**mass_out, **bias_out}),
            [("M", 4), ("C", 2)],
            True,
        ),
        (
            "ppm_computed_torque",
            "const double q[2], const double qd[2], const double qdd_d[2], const double e[2], "
            "const double e_int[2], const double e_dot[2], const double kp[2], const double ki[2], "
            "const double kd[2], double F[2]",
            "q, qd, qdd_d, e, e_int, e_dot, kp, ki, kd, F",
            _block({f"F[{i}]": x for i, x in enumerate(F)}),
            [("F", 2)],
            True,
        ),
        (
            "ppm_forward_dynamics",
            "const double q[2], const double qd[2], const double F[2], double qdd[2]",
            "q, qd, F, qdd",
            staged(entry_stage, det_stage, solve_stage, forward_out),
            [("qdd", 2)],
            True,
        ),
        (
            "ppm_partials",
            "const double q[2], const double qd[2], double dM[8], double dC[8]",
            "q, qd, dM, dC",
            _block(partial_out),
            [("dM", 8), ("dC", 8)],
            True,
        ),
        (
            "ppm_forward_dynamics_partials",
            "const double q[2], const double qd[2], const double F[2], double qdd[2], double dqdd_dq[4], "
            "double dqdd_dqd[4], double dqdd_dF[4]",
            "q, qd, F, qdd, dqdd_dq, dqdd_dqd, dqdd_dF",
            staged(first_stage, det_stage, solve_stage, {**forward_out, **fwd_partials}),
            [("qdd", 2), ("dqdd_dq", 4), ("dqdd_dqd", 4), ("dqdd_dF", 4)],
            True,
        ),
        (
            "ppm_inverse_dynamics_partials",
            "const double q[2], const double qd[2], const double qdd[2], double F[2], double dF_dq[4], "
            "double dF_dqd[4], double dF_dqdd[4]",
            "q, qd, qdd, F, dF_dq, dF_dqd, dF_dqdd",
            staged(first_stage, {**inverse_force, **inv_partials}),
            [("F", 2), ("dF_dq", 4), ("dF_dqd", 4), ("dF_dqdd", 4)],
            True,
        ),
    ]
    batches = [
        ("ppm_dynamics_batch", "long n, const double *q, const double *qd, double *M, double *C"),
        (
            "ppm_computed_torque_batch",
            "long n, const double *q, const double *qd, const double *qdd_d, const double *e, "
            "const double *e_int, const double *e_dot, const double kp[2], const double ki[2], "
            "const double kd[2], double *F",
        ),
    ]

    def wrap(text: str, indent: int) -> str:
        """Break a C argument list after commas at about 100 columns."""
        out, line = [], ""
        for piece in text.split(", "):
            if line and len(line) + len(piece) + indent > 100:
                out.append(line + ",")
                line = piece
            else:
                line = f"{line}, {piece}" if line else piece
        return ("\n" + " " * indent).join(out + [line])

    def declaration(name: str, first: str, args: str, ret: str) -> str:
        head = f"{ret} {name}("
        return head + wrap(f"{first}, {args}", len(head)) + ")"

    unpack = "\n".join(f"    const double {s} = p[{i}];" for i, s in enumerate(C_PARAMETER_ORDER))
    positive = " && ".join(f"{s} > 0.0" for s in C_PARAMETER_ORDER if s not in ("r2", "r4"))
    check = (
        "    /* Every parameter finite (> 0 and < inf rejects NaN too), masses, inertias and l\n"
        "       positive, the COM offsets in [0, l], as Parameters requires. */\n"
        f"    if (!({positive} && isfinite(l) && r2 >= 0.0 && r2 <= l && r4 >= 0.0 && r4 <= l"
        + "".join(f" && isfinite({s})" for s in C_PARAMETER_ORDER if s != "l")
        + ")) {\n"
        "        for (int i = 0; i < PPM_N_COEFFS; ++i) k[i] = NAN;\n"
        "        return -1;\n"
        "    }\n"
    )
    coefficient_fn = (
        "int ppm_coefficients(const double *p, double k[PPM_N_COEFFS]) {\n"
        + unpack
        + "\n"
        + check
        + "\n".join(_block({f"k[{i}]": e for i, e in enumerate(coeffs)}, prefix="a"))
        + "\n    for (int i = 0; i < PPM_N_COEFFS; ++i)\n"
        "        if (!isfinite(k[i])) {  /* e.g. an overflow from absurd but finite parameters */\n"
        "            for (int j = 0; j < PPM_N_COEFFS; ++j) k[j] = NAN;\n"
        "            return -1;\n"
        "        }\n"
        "    return 0;\n}\n"
    )
    prototypes = ["int ppm_coefficients(const double *p, double k[PPM_N_COEFFS]);"]
    bodies = [coefficient_fn]
    for name, args, names, body, outputs, with_velocity in functions:
        sig_eval = declaration(f"{name}_eval", "const double *k", args, "static int")
        sig_k = declaration(f"{name}_k", "const double *k", args, "int")
        sig_p = declaration(name, "const double *p", args, "int")
        prototypes += [sig_k + ";", sig_p + ";"]
        bodies.append(
            sig_eval
            + " {\n"
            + "\n".join(_prelude_c(with_velocity, two_l) + body + ["    return 0;"])
            + "\n}\n"
        )
        finite = "\n        && ".join(f"isfinite({a}[{i}])" for a, size in outputs for i in range(size))
        fill = "\n".join(f"        for (int i = 0; i < {size}; ++i) {a}[i] = NAN;" for a, size in outputs)
        bodies.append(
            sig_k
            + f""" {{
    if ({name}_eval(k, {names}) == 0 && {finite}) return 0;
{fill}
    return -1;
}}
"""
        )
        bodies.append(
            sig_p
            + " {\n    double k[PPM_N_COEFFS];\n    ppm_coefficients(p, k);  /* NaN when p is invalid */\n"
            f"    return {name}_k(k, {names});\n}}\n"
        )
    for name, args in batches:
        prototypes.append(declaration(name, "const double *p", args, "long") + ";")
    bodies.append(
        declaration("ppm_dynamics_batch", "const double *p", batches[0][1], "long")
        + """ {
    double k[PPM_N_COEFFS];
    ppm_coefficients(p, k);
    long failed = 0;
    for (long j = 0; j < n; ++j) {
        if (ppm_dynamics_k(k, q + 2 * j, qd + 2 * j, M + 4 * j, C + 2 * j) != 0) {
            for (int i = 0; i < 4; ++i) M[4 * j + i] = NAN;
            C[2 * j] = C[2 * j + 1] = NAN;
            ++failed;
        }
    }
    return failed;
}
"""
    )
    bodies.append(
        declaration("ppm_computed_torque_batch", "const double *p", batches[1][1], "long")
        + """ {
    double k[PPM_N_COEFFS];
    ppm_coefficients(p, k);
    long failed = 0;
    for (long j = 0; j < 2 * n; j += 2) {
        if (ppm_computed_torque_k(k, q + j, qd + j, qdd_d + j, e + j, e_int + j, e_dot + j,
                                  kp, ki, kd, F + j) != 0) {
            F[j] = F[j + 1] = NAN;
            ++failed;
        }
    }
    return failed;
}
"""
    )
    default = ", ".join(repr(x) for x in parameter_array(p))
    header = f"""/* Generated by ppm_pin.paper.symbolic.codegen: derived model of the Cheung & Hung (2005)
 * planar parallel manipulator.
 * F = M(q) qdd + C(q, qd) (eq. (3)), q = [d1, d3] [m], F = [F1, F3] [N] along +X; eq. (18) force law.
 * Parameters at run time: p[PPM_N_PARAMS] = {{{", ".join(C_PARAMETER_ORDER)}}} (SI units).
 * Each ppm_X(p, ...) has a ppm_X_k(k, ...) twin taking the coefficients k = ppm_coefficients(p)
 * computed once (no parameter arithmetic per call); the batched forms compute k once themselves.
 * int functions return 0 on success and -1 (every output NaN) when the state cannot assemble
 * (need 0 < d3 - d1 < 2 l), an input, gain or parameter is NaN or infinite, the parameters are
 * invalid (l, masses, inertias > 0; 0 <= r2, r4 <= l) or a result overflows; batched forms
 * return the number of such states (their rows NaN).
 * Partials: dM = [dM/dd1, dM/dd3] (2x2 row-major each), dC = [dC/dd1, dC/dd3, dC/dd1dot, dC/dd3dot];
 * Jacobians J[2 i + j] = d out_i / d in_j (dqdd_dq, dqdd_dqd, dqdd_dF = M^-1; dF_dq, dF_dqd, dF_dqdd = M).
 * Actuator ranges are not checked here. Do not edit: regenerate with `ppm-pin symbolic --emit-c DIR`.
 */
#ifndef PPM_DYNAMICS_H
#define PPM_DYNAMICS_H

#define PPM_N_PARAMS {len(C_PARAMETER_ORDER)}
#define PPM_N_COEFFS {len(coeffs)}
/* The parameters this file was generated with, in the order above. */
#define PPM_DEFAULT_PARAMS {{{default}}}

{chr(10).join(prototypes)}

#endif /* PPM_DYNAMICS_H */
"""
    parts = [
        f"/* Generated by ppm_pin.paper.symbolic.codegen (sympy C99 printer, CSE). Do not edit. */\n"
        f'#include <math.h>\n#include "{HEADER_NAME}"\n',
        *bodies,
    ]
    return {HEADER_NAME: header, SOURCE_NAME: "\n".join(parts)}


def write_c_sources(dirpath, params: Parameters | None = None) -> list[Path]:
    """Write :func:`_c_sources` into ``dirpath`` (created if needed); return the paths written."""
    out = Path(dirpath)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in _c_sources(params).items():
        path = out / name
        path.write_text(text)
        paths.append(path)
    return paths
