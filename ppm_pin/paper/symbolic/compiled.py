"""The closed forms compiled: one generated CPython extension module per model kind (internal).

:class:`~ppm_pin.paper.symbolic.numeric.SymbolicModel` evaluates one state or a batch through a C
function when this module can give it one; otherwise (no compiler, no headers, a failed build,
the switch off, the disk cache off, an input it cannot vouch for) the numpy and ``math``-module
paths of :mod:`ppm_pin.paper.symbolic.numeric` answer, and they raise the precise typed errors.

**What is generated.** For each kind (``"paper"``: eqs. (8)-(14) as printed; ``"derived"``) the
entries of the evaluation form (:func:`~ppm_pin.paper.symbolic.programs.evaluation_form`) and their
partials, with the parameters left as symbols, go through the same staged, CSE'd programs as the
numpy kernels (:func:`~ppm_pin.paper.symbolic.programs._kernel_program`, the stages of
:func:`~ppm_pin.paper.symbolic.programs._linear_algebra`):

- ``dynamics``: ``(M11, M12, M21, M22, C1, C2)`` of eqs. (6), (7) [kg], [N];
- ``forward``: ``qdd = M^{-1} (F - C)`` (eq. (3) solved by Cramer's rule, the fused program of the
  single-state path) [m/s^2];
- ``inverse``: ``F = M qdd + C`` (eq. (3)) [N], forces along the toolkit's convention;
- ``forward_derivatives`` / ``inverse_derivatives``: the twelve partials of each direction
  (row-major 2x2 blocks, ``[i, j] = d out_i / d in_j``).

**Parameters at run time.** Every maximal sub-expression of an entry that depends on the
parameters only (``m2 r2^2 / l``, ``1/(2 l)``, ...) is hoisted into a coefficient ``k[i]``; the
module's ``coefficients(p)`` computes them from the parameter values (order
``PARAMETERS``), once per model. So one build per kind serves every
:class:`~ppm_pin.Parameters`. The numpy kernels substitute the parameters first (sympy folds
the constants at 17 digits), so the two routes round differently: they agree to a few units in
the last place of the largest term of each output (the tests say how much).

**Checked calls.** ``dynamics(cfg, q, qd)``, ``forward(cfg, q, qd, F)``, ``inverse(cfg, q, qd,
qdd)``, ``forward_derivatives(cfg, q, qd, F)``, ``inverse_derivatives(cfg, q, qd, qdd)`` take
exact ``numpy.ndarray`` inputs of the float64 dtype (aligned, any strides), all of one shape
``(2,)``, ``(N, 2)`` (``N >= 1``); every state's positions must pass the model's test (the
actuator box widened by the range tolerance with ``check_range``, else the assembly branch
``0 < d3 - d1 < 2 l``; NaN fails both), every other value must be finite and every result
finite. Then they return new arrays (shapes as the numpy path's); otherwise ``None``, and the
caller's Python path gives the answer or the error. ``cfg`` is :meth:`CompiledClosedForm.config`
(the test, then the coefficients).

**Build.** The generated sources are committed (``cpp/closed_form/closed_form_<kind>.c``, written
by :func:`_write_sources`; a test fails when they are stale) and compiled when the package is
installed, by the same CMake build as the closed-chain core (``-O2 -ffp-contract=off``: no fused
multiply-adds, so the rounding is the same on every machine), into
``ppm_pin.paper.symbolic.closed_form_<kind>``. Nothing is compiled at run time.
``SymbolicModel.use_compiled = False`` (class or instance) evaluates a model on the numpy path.
"""

from __future__ import annotations

import functools
import importlib
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp
from sympy.printing.c import C99CodePrinter

from ..kinematics import RANGE_TOLERANCE
from ..parameters import Parameters
from . import _forms
from .cache import _disk_cached
from .derivatives import _PARTIALS
from .paper import ENTRIES
from .programs import (
    _DET,
    _ENTRY_SYMBOLS,
    _PARTIAL_SYMBOLS,
    _det_stage,
    _kernel_program,
    _linear_algebra,
    _partial_form,
    _solve_plan,
    _symbolic_form,
)
from .symbols import _PARAMETER_SYMBOLS, _parameter_values, d1, d1dot, d3, d3dot, l

__all__ = ["CompiledClosedForm", "compiled", "KINDS"]

_log = logging.getLogger(__name__)

_ABI_VERSION = 1
_OPERATIONS = ("dynamics", "forward", "inverse", "forward_derivatives", "inverse_derivatives")
"""The checked entry points of each module, in the order of the generated C."""
KINDS = ("paper", "derived")
"""The model kinds with a compiled module (eqs. (8)-(14) as printed; derived with sympy)."""
_CONFIG_HEAD = 6  # cfg[0..5]: range mode, lo1, lo3, hi1, hi3, 2 l
_STATE = (d1, d3, d1dot, d3dot)
_STATE_NAMES = ("d1", "d3", "d1dot", "d3dot")


class _Printer(C99CodePrinter):
    """C99 printer writing small integer powers as products (``pow`` is a libm call)."""

    def _print_Pow(self, expr):
        b, e = expr.args
        if e.is_Integer and 2 <= int(e) <= 4:
            base = self.parenthesize(b, 1000)
            return "(" + "*".join([base] * int(e)) + ")"
        if e.is_Integer and -4 <= int(e) <= -2:
            base = self.parenthesize(b, 1000)
            return "(1.0/(" + "*".join([base] * -int(e)) + "))"
        return super()._print_Pow(expr)


class _Hoist:
    """Replace every maximal parameter-only sub-expression by a coefficient symbol ``k[i]``
    (``-k[i]`` for the negative of one already there)."""

    def __init__(self, parameters) -> None:
        self.parameters = set(parameters)
        self.coefficients: list[sp.Expr] = []
        self._index: dict[sp.Expr, int] = {}

    def _constant(self, expr: sp.Expr) -> bool:
        return expr.free_symbols <= self.parameters

    def _k(self, expr: sp.Expr) -> sp.Expr:
        if expr.is_Number:
            return expr
        if expr in self._index:
            return sp.Symbol(f"k[{self._index[expr]}]", real=True)
        if -expr in self._index:
            return -sp.Symbol(f"k[{self._index[-expr]}]", real=True)
        self._index[expr] = len(self.coefficients)
        self.coefficients.append(expr)
        return sp.Symbol(f"k[{self._index[expr]}]", real=True)

    def __call__(self, expr: sp.Expr) -> sp.Expr:
        expr = sp.sympify(expr)
        if self._constant(expr):
            return self._k(expr)
        if expr.is_Atom:
            return expr
        if expr.is_Add or expr.is_Mul:
            const = [a for a in expr.args if self._constant(a)]
            rest = [self(a) for a in expr.args if not self._constant(a)]
            if const:
                rest.insert(0, self._k(expr.func(*const)))
            return expr.func(*rest)
        return expr.func(*[self(a) for a in expr.args])


def _c_lines(program, printer) -> list[str]:
    return [f"    const double {sym} = {printer.doprint(expr)};" for sym, expr in program]


def _op_source(name: str, inputs, outputs: dict, stages: tuple, prelude_c: dict, printer) -> str:
    """``static inline void op_<name>(const double *k, const double *x, double *out)``."""
    needed, program, reduced = _kernel_program(tuple(prelude_c), outputs, stages)
    lines = [f"    const double {n} = x[{i}];" for i, n in enumerate(inputs)]
    lines += [prelude_c[sym] for sym in prelude_c if sym in needed]
    lines += _c_lines(program, printer)
    lines += [f"    out[{i}] = {printer.doprint(e)};" for i, e in enumerate(reduced)]
    head = (
        f"static inline void op_{name}(const double *restrict k, const double *restrict x, "
        "double *restrict out)\n{"
    )
    return head + "\n" + "\n".join(lines) + "\n}\n"


_GROUPS = {
    "dynamics": (4, 2),
    "forward": (2,),
    "inverse": (2,),
    "forward_derivatives": (4, 4, 4),
    "inverse_derivatives": (4, 4, 4),
}  # the outputs of each operation: 4 values a (..., 2, 2) array, 2 a (..., 2) one


def _loop_source(name: str, n_in: int, groups: tuple[int, ...]) -> str:
    """``loop_<name>``: every state read (any strides), tested, evaluated, its results tested and
    stored; 0 at the first state that fails (the caller then declines), else 1. Written out in
    full (no loops over inputs or outputs) so the compiler keeps everything in registers."""
    n_out = sum(groups)
    lines = [
        f"static int loop_{name}(const double *restrict cfg, npy_intp n, const char *const *base,",
        "                        const npy_intp *s0, const npy_intp *s1, double *const *dst)",
        "{",
        "    const double *restrict k = cfg + CONFIG_HEAD;",
        "    const int box = cfg[0] != 0.0;",
        "    const double lo1 = cfg[1], lo3 = cfg[2], hi1 = cfg[3], hi3 = cfg[4], two_l = cfg[5];",
    ]
    for i in range(n_in):
        lines.append(f"    const char *b{i} = base[{i}];")
        lines.append(f"    const npy_intp r{i} = s0[{i}], c{i} = s1[{i}];")
    for g in range(len(groups)):
        lines.append(f"    double *restrict o{g} = dst[{g}];")
    lines += ["    for (npy_intp j = 0; j < n; ++j) {", f"        double x[{2 * n_in}], r[{n_out}];"]
    for i in range(n_in):
        lines.append(f"        x[{2 * i}] = *(const double *)(b{i} + j * r{i});")
        lines.append(f"        x[{2 * i + 1}] = *(const double *)(b{i} + j * r{i} + c{i});")
    lines += [
        "        const double u = x[1] - x[0];",
        "        const int inside = box ? (lo1 <= x[0]) & (x[0] <= hi1) & (lo3 <= x[1]) & (x[1] <= hi3)",
        "                               : (0.0 < u) & (u < two_l);  /* NaN fails both */",
        "        const int finite = "
        + " & ".join(f"(isfinite(x[{i}]) != 0)" for i in range(2, 2 * n_in))
        + ";",
        "        if (!(inside & finite))",
        "            return 0;",
        f"        op_{name}(k, x, r);",
        "        if (!(" + " & ".join(f"(isfinite(r[{m}]) != 0)" for m in range(n_out)) + "))",
        "            return 0;",
    ]
    m = 0
    for g, size in enumerate(groups):
        for i in range(size):
            lines.append(f"        o{g}[{size} * j + {i}] = r[{m}];")
            m += 1
    lines += ["    }", "    return 1;", "}", ""]
    return "\n".join(lines)


_TEMPLATE = Path(__file__).with_name("closed_form_module.c")


@_disk_cached
def _extension_source(kind: str) -> str:
    """The C source of the ``closed_form_<kind>`` extension module (cached; sympy work)."""
    form = _symbolic_form(kind)
    partials = _partial_form(kind)
    hoist = _Hoist(_PARAMETER_SYMBOLS)
    c_coefficient = hoist(1 / (2 * l))
    exprs = {e: form.exprs[e] for e in ENTRIES}
    raw_entry_stage = {_ENTRY_SYMBOLS[e]: exprs[e] for e in ENTRIES}
    algebra = _linear_algebra()
    det = _det_stage(raw_entry_stage, algebra)
    entry_stage = {s: hoist(x) for s, x in raw_entry_stage.items()}
    hoisted = {e: entry_stage[_ENTRY_SYMBOLS[e]] for e in ENTRIES}
    full_stage = {**entry_stage, **{_PARTIAL_SYMBOLS[n]: hoist(partials[n]) for n in _PARTIALS}}
    det = {_DET: hoist(det[_DET])}
    printer = _Printer()
    prelude = {
        _forms.u_sym: "    const double u = d3 - d1;",
        _forms.c_sym: f"    const double c = u * {c_coefficient};",
        _forms.z_sym: "    const double z = 1.0 / (1.0 - c * c);",
        _forms.v_sym: "    const double v = d3dot - d1dot;",
    }
    plan = {
        "dynamics": (_STATE_NAMES, hoisted, ()),
        **_solve_plan(_STATE_NAMES, ("F1", "F3"), ("qdd1", "qdd3"), algebra, entry_stage, det, full_stage),
    }
    assert tuple(plan) == _OPERATIONS
    ops = [
        _op_source(name, inputs, outputs, stages, prelude, printer)
        for name, (inputs, outputs, stages) in plan.items()
    ]
    ops += [_loop_source(name, len(spec[0]) // 2, _GROUPS[name]) for name, spec in plan.items()]
    names = {s.name: s for s in _PARAMETER_SYMBOLS}
    used = set().union(*(x.free_symbols for x in hoist.coefficients))
    order = [n for n in names if names[n] in used]
    reps, reduced = sp.cse(hoist.coefficients, symbols=sp.numbered_symbols("t"), optimizations="basic")
    coefficient_lines = [f"    const double {n} = p[{i}];" for i, n in enumerate(order)]
    coefficient_lines += _c_lines(reps, printer)
    coefficient_lines += [f"    k[{i}] = {printer.doprint(e)};" for i, e in enumerate(reduced)]
    generated = "\n".join(
        [
            f"#define MODULE_NAME closed_form_{kind}",
            f'#define MODULE_NAME_STR "closed_form_{kind}"',
            f"#define ABI_VERSION {_ABI_VERSION}",
            f"#define N_COEFFS {len(hoist.coefficients)}",
            f"#define N_PARAMS {len(order)}",
            f"#define CONFIG_HEAD {_CONFIG_HEAD}",
            "static const char *const PARAMETER_NAMES[N_PARAMS] = {"
            + ", ".join(f'"{n}"' for n in order)
            + "};",
            "",
            "static void compute_coefficients(const double *restrict p, double *restrict k)\n{",
            *coefficient_lines,
            "}",
            "",
            *ops,
        ]
    )
    header = (
        f"/* Generated by ppm_pin.paper.symbolic.compiled: the {kind!r} closed form of the Cheung & Hung (2005)\n"
        " * planar parallel manipulator, eqs. (3), (6)-(14), as a CPython extension. Do not edit. */\n"
    )
    return header + _TEMPLATE.read_text().replace("/* @GENERATED@ */", generated)


GENERATED_DIR = "cpp/closed_form"
"""Where the generated sources live in the source tree (built by CMakeLists.txt at install)."""


def _write_sources(directory: Path) -> list[Path]:
    """Write ``closed_form_<kind>.c`` of every kind into ``directory`` (the build's sources); return the paths.

    For developers after a change to the closed forms or to this generator
    (``python -m ppm_pin.paper.symbolic.compiled``); ``tests/test_compiled_closed_forms.py`` fails while the
    committed sources are stale.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in KINDS:
        path = directory / f"closed_form_{kind}.c"
        path.write_text(_extension_source(kind))
        paths.append(path)
    return paths


_modules: dict[str, object] = {}  # kind -> imported module, or None (not built: warned once)


def module(kind: str):
    """The extension module of ``kind`` built when the package was installed, or None (one warning).

    None happens only in a source tree that was not installed (no compiled module beside this
    file): the numpy path of :mod:`ppm_pin.paper.symbolic.numeric` then answers, with the same numbers.
    """
    if kind in _modules:
        return _modules[kind]
    mod = None
    try:
        mod = importlib.import_module(f"ppm_pin.paper.symbolic.closed_form_{kind}")
        if getattr(mod, "ABI_VERSION", None) != _ABI_VERSION:
            raise ImportError(f"ABI version {getattr(mod, 'ABI_VERSION', None)} != {_ABI_VERSION}")
    except ImportError as exc:
        _log.warning(
            "the compiled %s closed form is not installed (%s); using the numpy path (reinstall ppm_pin to build it)",
            kind,
            exc,
        )
        mod = None
    _modules[kind] = mod
    return mod


class CompiledClosedForm:
    """One model's compiled route: the module's checked calls and the configuration they read.

    Attributes:
        config: float64 array ``[range mode, lo1, lo3, hi1, hi3, 2 l, k...]`` (read-only): the
            state test (the actuator box widened by the range tolerance with ``check_range``,
            else the assembly branch) and the coefficients at the model's parameters.
        dynamics, forward, inverse, forward_derivatives, inverse_derivatives: the module's
            functions, each ``f(config, *arrays) -> result or None``.
    """

    dynamics: Callable[..., Any]
    forward: Callable[..., Any]
    inverse: Callable[..., Any]
    forward_derivatives: Callable[..., Any]
    inverse_derivatives: Callable[..., Any]

    def __init__(self, mod, params: Parameters, check_range: bool) -> None:
        values = {s.name: v for s, v in _parameter_values(params).items()}
        p = np.array([values[n] for n in mod.PARAMETERS], dtype=float)
        k = mod.coefficients(p)
        if k is None:  # a coefficient not finite (absurd but valid parameters): numpy path
            raise ValueError("coefficients not finite")
        lo = [x - RANGE_TOLERANCE for x in params.actuator_lower]
        hi = [x + RANGE_TOLERANCE for x in params.actuator_upper]
        head = [1.0 if check_range else 0.0, lo[0], lo[1], hi[0], hi[1], 2.0 * params.l]
        self.config = np.concatenate([np.array(head), k])
        self.config.flags.writeable = False
        self.module = mod
        for name in _OPERATIONS:
            setattr(self, name, getattr(mod, name))


def compiled(kind: str, params: Parameters, check_range: bool) -> CompiledClosedForm | None:
    """The compiled route of one model, or None (no module, or coefficients not finite)."""
    mod = module(kind)
    if mod is None:
        return None
    try:
        return _route(kind, params, check_range)
    except ValueError:
        _log.info("the compiled %s closed form declined these parameters (a coefficient is not finite)", kind)
        return None


@functools.lru_cache(maxsize=64)
def _route(kind: str, params: Parameters, check_range: bool) -> CompiledClosedForm:
    mod = module(kind)
    return CompiledClosedForm(mod, params, check_range)


if __name__ == "__main__":  # python -m ppm_pin.paper.symbolic.compiled [directory]: regenerate the sources
    import sys

    for written in _write_sources(Path(sys.argv[1] if len(sys.argv) > 1 else GENERATED_DIR)):
        print(written)
