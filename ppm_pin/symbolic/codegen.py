"""C code for a real-time controller: M(q), C(q, qd) and the eq. (18) force law of the derived model.

The paper's controller runs on a DSP at 2 kHz. :func:`c_sources` prints, with
sympy's C99 code printer and common-subexpression elimination, the derived
model (:mod:`ppm_pin.symbolic.derived`, forces along +X) in the exact
evaluation form of :mod:`ppm_pin.symbolic._forms` and the PID computed-torque
law of eq. (18),

.. math:: F = M(q)\\,[\\ddot q^d + K_p e + K_i \\textstyle\\int e\\,dt + K_d \\dot e] + C(q, \\dot q),

with diagonal gains (``kp``, ``ki``, ``kd`` hold the diagonals).

**Parameters are passed at run time**, as an array ``p[PPM_N_PARAMS]`` in the
order of :data:`C_PARAMETER_ORDER` (:func:`parameter_array` builds it), so one
compiled library serves any :class:`~ppm_pin.Parameters`; the header also
defines ``PPM_DEFAULT_PARAMS``, the array of the parameters given to
:func:`write_c_sources` (Table I by default).

Functions (all return 0 on success, -1 when a state cannot assemble, i.e. not
``0 < d3 - d1 < 2 l``, or is not finite; batched forms return the number of
such states and write NaN for them):

.. code-block:: c

    int ppm_mass_matrix(const double *p, const double q[2], double M[4]);       /* row-major */
    int ppm_bias(const double *p, const double q[2], const double qd[2], double C[2]);
    int ppm_dynamics(const double *p, const double q[2], const double qd[2], double M[4], double C[2]);
    int ppm_computed_torque(const double *p, const double q[2], const double qd[2],
                            const double qdd_d[2], const double e[2], const double e_int[2],
                            const double e_dot[2], const double kp[2], const double ki[2],
                            const double kd[2], double F[2]);
    long ppm_dynamics_batch(const double *p, long n, const double *q, const double *qd,
                            double *M, double *C);                                 /* q: n x 2 ... */
    long ppm_computed_torque_batch(const double *p, long n, const double *q, const double *qd,
                                   const double *qdd_d, const double *e, const double *e_int,
                                   const double *e_dot, const double kp[2], const double ki[2],
                                   const double kd[2], double *F);

Actuator ranges are **not** checked in C (the controller owns its limits).
"""

from __future__ import annotations

import functools
from pathlib import Path

import sympy as sp

from ..parameters import Parameters
from . import _forms
from .numeric import _symbolic_form
from .symbols import I2, I4, d1, d1dot, d3, d3dot, l, m1, m2, m3, m4, mp, r2, r4

__all__ = ["C_PARAMETER_ORDER", "parameter_array", "c_sources", "write_c_sources", "HEADER_NAME", "SOURCE_NAME"]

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


def _block(assignments: dict[str, sp.Expr], indent: str = "    ") -> list[str]:
    """CSE'd C statements assigning each output lvalue."""
    reps, reduced = sp.cse(list(assignments.values()), symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [f"{indent}const double {s} = {_ccode(e)};" for s, e in reps]
    lines += [f"{indent}{lhs} = {_ccode(e)};" for lhs, e in zip(assignments, reduced)]
    return lines


_UNPACK = [
    "    " + "; ".join(f"const double {s} = p[{i}]" for i, s in enumerate(C_PARAMETER_ORDER[:5])) + ";",
    "    " + "; ".join(f"const double {s} = p[{i + 5}]" for i, s in enumerate(C_PARAMETER_ORDER[5:])) + ";",
]


def _prelude(with_velocity: bool) -> list[str]:
    lines = ["    const double d1 = q[0], d3 = q[1];"]
    if with_velocity:
        lines.append("    const double d1dot = qd[0], d3dot = qd[1];")
    lines += [
        "    if (!(isfinite(d1) && isfinite(d3) && d3 - d1 > 0.0 && d3 - d1 < 2.0 * l)) return -1;",
    ]
    if with_velocity:
        lines.append("    if (!(isfinite(d1dot) && isfinite(d3dot))) return -1;")
    for sym, expr in _forms.PRELUDE:
        if sym is _forms.v_sym and not with_velocity:
            continue
        lines.append(f"    const double {sym} = {_ccode(expr)};")
    return lines


def _unused_ok(lines: list[str]) -> list[str]:
    # Parameters a function does not need are cast to void to keep -Wall quiet.
    return lines + ["    " + " ".join(f"(void){s};" for s in C_PARAMETER_ORDER) + " (void)d1; (void)d3;"]


@functools.lru_cache(maxsize=4)
def c_sources(params: Parameters | None = None) -> dict[str, str]:
    """``{file name: text}`` of the C header and source (derived model, eq. (18))."""
    p = Parameters.paper() if params is None else params
    form = _symbolic_form("derived").exprs
    M = [form[e] for e in ("M11", "M12", "M21", "M22")]
    C = [form[e] for e in ("C1", "C2")]
    # Eq. (18): F = M (qdd_d + Kp e + Ki int e + Kd edot) + C, diagonal gains.
    w = [
        sp.Symbol(f"qdd_d[{i}]") + sp.Symbol(f"kp[{i}]") * sp.Symbol(f"e[{i}]")
        + sp.Symbol(f"ki[{i}]") * sp.Symbol(f"e_int[{i}]") + sp.Symbol(f"kd[{i}]") * sp.Symbol(f"e_dot[{i}]")
        for i in range(2)
    ]
    F = [M[0] * w[0] + M[1] * w[1] + C[0], M[2] * w[0] + M[3] * w[1] + C[1]]

    def function(signature: str, outputs: dict[str, sp.Expr], with_velocity: bool) -> str:
        body = _UNPACK + _prelude(with_velocity)
        body = _unused_ok(body)
        body += _block(outputs) + ["    return 0;"]
        return signature + " {\n" + "\n".join(body) + "\n}\n"

    default = ", ".join(repr(x) for x in parameter_array(p))
    header = f"""/* Generated by ppm_pin.symbolic.codegen: derived model of the Cheung & Hung (2005) manipulator.
 * F = M(q) qdd + C(q, qd) (eq. (3)), q = [d1, d3] [m], F = [F1, F3] [N] along +X; eq. (18) force law.
 * Parameters at run time: p[PPM_N_PARAMS] = {{{", ".join(C_PARAMETER_ORDER)}}} (SI units).
 * Return 0 on success, -1 for a state that cannot assemble (need 0 < d3 - d1 < 2 l) or is not finite.
 * Actuator ranges are not checked here. Do not edit: regenerate with `ppm-pin symbolic --emit-c DIR`.
 */
#ifndef PPM_DYNAMICS_H
#define PPM_DYNAMICS_H

#define PPM_N_PARAMS {len(C_PARAMETER_ORDER)}
/* The parameters this file was generated with, in the order above. */
#define PPM_DEFAULT_PARAMS {{{default}}}

int ppm_mass_matrix(const double *p, const double q[2], double M[4]);
int ppm_bias(const double *p, const double q[2], const double qd[2], double C[2]);
int ppm_dynamics(const double *p, const double q[2], const double qd[2], double M[4], double C[2]);
int ppm_computed_torque(const double *p, const double q[2], const double qd[2], const double qdd_d[2],
                        const double e[2], const double e_int[2], const double e_dot[2],
                        const double kp[2], const double ki[2], const double kd[2], double F[2]);
long ppm_dynamics_batch(const double *p, long n, const double *q, const double *qd, double *M, double *C);
long ppm_computed_torque_batch(const double *p, long n, const double *q, const double *qd,
                               const double *qdd_d, const double *e, const double *e_int,
                               const double *e_dot, const double kp[2], const double ki[2],
                               const double kd[2], double *F);

#endif /* PPM_DYNAMICS_H */
"""
    parts = [
        f"/* Generated by ppm_pin.symbolic.codegen (sympy C99 printer, CSE). Do not edit. */\n"
        f'#include <math.h>\n#include "{HEADER_NAME}"\n',
        function(
            "int ppm_mass_matrix(const double *p, const double q[2], double M[4])",
            {f"M[{i}]": x for i, x in enumerate(M)},
            False,
        ),
        function(
            "int ppm_bias(const double *p, const double q[2], const double qd[2], double C[2])",
            {f"C[{i}]": x for i, x in enumerate(C)},
            True,
        ),
        function(
            "int ppm_dynamics(const double *p, const double q[2], const double qd[2], double M[4], double C[2])",
            {**{f"M[{i}]": x for i, x in enumerate(M)}, **{f"C[{i}]": x for i, x in enumerate(C)}},
            True,
        ),
        function(
            "int ppm_computed_torque(const double *p, const double q[2], const double qd[2], "
            "const double qdd_d[2],\n                        const double e[2], const double e_int[2], "
            "const double e_dot[2],\n                        const double kp[2], const double ki[2], "
            "const double kd[2], double F[2])",
            {f"F[{i}]": x for i, x in enumerate(F)},
            True,
        ),
        """long ppm_dynamics_batch(const double *p, long n, const double *q, const double *qd, double *M, double *C) {
    long failed = 0;
    for (long k = 0; k < n; ++k) {
        if (ppm_dynamics(p, q + 2 * k, qd + 2 * k, M + 4 * k, C + 2 * k) != 0) {
            for (int i = 0; i < 4; ++i) M[4 * k + i] = NAN;
            C[2 * k] = C[2 * k + 1] = NAN;
            ++failed;
        }
    }
    return failed;
}
""",
        """long ppm_computed_torque_batch(const double *p, long n, const double *q, const double *qd,
                               const double *qdd_d, const double *e, const double *e_int,
                               const double *e_dot, const double kp[2], const double ki[2],
                               const double kd[2], double *F) {
    long failed = 0;
    for (long k = 0; k < n; ++k) {
        const long j = 2 * k;
        if (ppm_computed_torque(p, q + j, qd + j, qdd_d + j, e + j, e_int + j, e_dot + j, kp, ki, kd, F + j) != 0) {
            F[j] = F[j + 1] = NAN;
            ++failed;
        }
    }
    return failed;
}
""",
    ]
    return {HEADER_NAME: header, SOURCE_NAME: "\n".join(parts)}


def write_c_sources(dirpath, params: Parameters | None = None) -> list[Path]:
    """Write :func:`c_sources` into ``dirpath`` (created if needed); return the paths written."""
    out = Path(dirpath)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in c_sources(params).items():
        path = out / name
        path.write_text(text)
        paths.append(path)
    return paths
