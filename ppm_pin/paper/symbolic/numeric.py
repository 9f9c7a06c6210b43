"""Fast numerics of the symbolic models behind the common model interface.

Each model's six entries (``M11 M12 M21 M22 C1 C2``) are rewritten exactly into
the form of :mod:`ppm_pin.paper.symbolic._forms` (``A(c, v) + B(c, v) z^n`` with
``c = cos(theta2)``, ``z = 1/sin^2(theta2)``, ``v = d3dot - d1dot``), the
parameters substituted, common subexpressions eliminated (the staged programs of
:mod:`ppm_pin.paper.symbolic.programs`), and the result printed once as Python source for
numpy (vectorised) and for the ``math`` module (one state). Compiled kernels are
cached per ``(model, Parameters)``.

Public constructors: :func:`paper_model` (eqs. (8)-(14) as printed, printed
row signs included) and :func:`derived_model` (Lagrange, forces along +X).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import numpy as np
import sympy as sp
from sympy.printing.numpy import NumPyPrinter
from sympy.printing.pycode import PythonCodePrinter

from ..._arrays import as_flag, as_real_array
from ...errors import AssemblyError, ModelEvaluationError
from ..kinematics import RANGE_TOLERANCE
from ..models.closed_form import ClosedFormModel
from ..parameters import Parameters
from . import _forms
from .cache import _disk_cached
from .compiled import compiled
from .derivatives import _PARTIALS
from .inplace import _inplace_source
from .paper import ENTRIES, MASS_ENTRIES
from .programs import (
    _ENTRY_SYMBOLS,
    _PARTIAL_SYMBOLS,
    _QDD1,
    _QDD3,
    F1,
    F3,
    _det_stage,
    _kernel_program,
    _linear_algebra,
    _model_entries,
    _partial_form,
    _solve_plan,
    _symbolic_form,
)
from .symbols import d1, d1dot, d3, d3dot, substitute_parameters

__all__ = [
    "SymbolicModel",
    "PaperModel",
    "DerivedModel",
    "Kernels",
    "paper_model",
    "derived_model",
]

_BIAS = ("C1", "C2")
_PLAIN = (float, int)  # element types the single-state path accepts (bool and numpy scalars fall back)
_F8 = np.dtype(
    np.float64
)  # compared by identity on the single-state path (an equal, other instance falls back)
_OPERATION_ARGUMENTS = {
    "dynamics": ("q", "v"),
    "forward": ("q", "v", "tau"),
    "inverse": ("q", "v", "a"),
    "forward_derivatives": ("q", "v", "tau"),
    "inverse_derivatives": ("q", "v", "a"),
}
"""The arguments' names of each compiled operation, for the normaliser's messages."""
_INPLACE_UFUNCS: tuple[str, ...] = ("add", "subtract", "multiply", "divide", "negative", "positive", "power")
_INPLACE_UFUNCS += ("sqrt", "sin", "cos", "arccos", "exp", "log")  # what inplace.py may emit


def _kernel_body(prelude: dict, outputs: dict, printer, stages: tuple = ()) -> tuple[list, list]:
    """``(assignment lines, output expressions)`` as Python text: the prelude lines the program
    needs, then the CSE'd assignments of :func:`_kernel_program` (unindented)."""
    needed, program, reduced = _kernel_program(tuple(prelude), outputs, stages)
    lines = [prelude[sym] for sym in prelude if sym in needed]
    lines += [f"{sym} = {printer.doprint(expr)}" for sym, expr in program]
    return lines, [printer.doprint(e) for e in reduced]


def _kernel_source(name: str, args, prelude: dict, outputs: dict, printer, stages: tuple = ()) -> str:
    """Python source of ``name(args) -> tuple(outputs)`` (:func:`_kernel_body`)."""
    lines, results = _kernel_body(prelude, outputs, printer, stages)
    head = [f"def {name}({', '.join(str(a) for a in args)}):"]
    return "\n".join(head + [f"    {x}" for x in lines] + [f"    return ({', '.join(results)},)"])


def _inplace_kernel(
    name: str, args, prelude_exprs: dict, outputs: dict, stages: tuple = ()
) -> tuple[str, int]:
    """:func:`~ppm_pin.paper.symbolic.inplace._inplace_source` of the same program as :func:`_kernel_source`."""
    needed, program, reduced = _kernel_program(tuple(prelude_exprs), outputs, stages, divide=True)
    head = [(sym, prelude_exprs[sym]) for sym in prelude_exprs if sym in needed]
    return _inplace_source(name, args, head + program, reduced)


class _MathPrinter(PythonCodePrinter):
    """``math``-module printer that writes x**2 as x*x (faster for floats)."""

    def _print_Pow(self, expr, rational=False):
        if expr.exp == 2:
            b = self.parenthesize(expr.base, 1000)
            return f"{b}*{b}"
        return super()._print_Pow(expr, rational=rational)


@dataclasses.dataclass(frozen=True)
class Kernels:
    """Compiled evaluation functions of one model at one set of parameters.

    numpy kernels take 1-D arrays (one state per element); ``fast*`` take Python floats
    (``math`` module) and are unchecked.

    Attributes:
        mass: ``(d1, d3) -> (M11, M12, M21, M22)``.
        bias: ``(d1, d3, d1dot, d3dot) -> (C1, C2)``.
        both: ``(d1, d3, d1dot, d3dot) -> (M11, M12, M21, M22, C1, C2)``.
        forward: ``(d1, d3, d1dot, d3dot, F1, F3) -> (qdd1, qdd3)`` (eq. (3) solved, fused).
        inverse: ``(d1, d3, d1dot, d3dot, qdd1, qdd3) -> (F1, F3)`` (eq. (3), fused).
        forward_derivatives: ``(d1, d3, d1dot, d3dot, F1, F3) ->`` 12 values: ``dqdd/dq``,
            ``dqdd/dqd``, ``dqdd/dF``, each 2x2 row-major.
        inverse_derivatives: ``(d1, d3, d1dot, d3dot, qdd1, qdd3) ->`` 12 values: ``dF/dq``,
            ``dF/dqd``, ``dF/dqdd``, each 2x2 row-major.
        partials: ``(d1, d3, d1dot, d3dot) ->`` the 16 values of
            :data:`~ppm_pin.paper.symbolic.derivatives._PARTIALS`.
        fast, fast_forward_derivatives, fast_inverse_derivatives: as ``both``,
            ``forward_derivatives`` and ``inverse_derivatives`` for Python floats.
        source: The generated source (for inspection).
        inplace: ``{name: (kernel, n_buffers)}`` for each of :data:`INPLACE_KERNELS`: the same
            evaluation as the numpy kernel ``name``, written as ``kernel(out, scratch, *columns)``
            with ``out=`` ufunc calls into the output columns and ``n_buffers`` scratch arrays
            (:mod:`ppm_pin.paper.symbolic.inplace`).
    """

    mass: Callable
    bias: Callable
    both: Callable
    forward: Callable
    inverse: Callable
    forward_derivatives: Callable
    inverse_derivatives: Callable
    partials: Callable
    fast: Callable
    fast_forward_derivatives: Callable
    fast_inverse_derivatives: Callable
    source: str
    inplace: dict = dataclasses.field(default_factory=dict)


def _prelude(params: Parameters) -> dict:
    """Source lines of :data:`_forms._PRELUDE` with the parameters substituted, written for speed."""
    k = repr(1.0 / (2.0 * params.l))
    return {
        _forms.u_sym: "u = d3 - d1",
        _forms.c_sym: f"c = u * {k}",
        _forms.z_sym: "z = 1.0 / (1.0 - c * c)",
        _forms.v_sym: "v = d3dot - d1dot",
    }


@_disk_cached
def _kernel_sources(kind: str, params: Parameters) -> tuple[str, str, dict]:
    """Python source of the numpy and the math-module kernels of ``kind`` at ``params`` (cached),
    and the single-state bodies (:func:`_kernel_body`, ``math`` module) of ``dynamics`` (M, C),
    ``forward`` (eq. (3) solved, fused) and ``inverse`` (eq. (3)) for :func:`_single_state`."""
    form = _symbolic_form(kind)
    exprs = {e: substitute_parameters(form.exprs[e], params) for e in ENTRIES}  # in this order
    partials = {n: substitute_parameters(x, params) for n, x in _partial_form(kind).items()}
    entry_stage = {_ENTRY_SYMBOLS[e]: exprs[e] for e in ENTRIES}
    full_stage = {**entry_stage, **{_PARTIAL_SYMBOLS[n]: partials[n] for n in _PARTIALS}}
    algebra = _linear_algebra()
    prelude = _prelude(params)
    args = (d1, d3, d1dot, d3dot)
    npp = NumPyPrinter({"fully_qualified_modules": False, "allow_unknown_functions": False})
    mp = _MathPrinter({"fully_qualified_modules": False})
    fwd_stages = (entry_stage, algebra["det"])
    fd_stages = (full_stage, algebra["det"], algebra["solve"])
    fd_args, id_args = args + (F1, F3), args + (_QDD1, _QDD3)
    src = "\n\n".join(
        [
            _kernel_source("mass", args[:2], prelude, {e: exprs[e] for e in MASS_ENTRIES}, npp),
            _kernel_source("bias", args, prelude, {e: exprs[e] for e in _BIAS}, npp),
            _kernel_source("both", args, prelude, exprs, npp),
            _kernel_source("forward", fd_args, prelude, algebra["forward"], npp, fwd_stages),
            _kernel_source("inverse", id_args, prelude, algebra["inverse"], npp, (entry_stage,)),
            _kernel_source(
                "forward_derivatives", fd_args, prelude, algebra["forward_derivatives"], npp, fd_stages
            ),
            _kernel_source(
                "inverse_derivatives", id_args, prelude, algebra["inverse_derivatives"], npp, (full_stage,)
            ),
            _kernel_source("partials", args, prelude, partials, npp),
        ]
    )
    fast_src = "\n\n".join(
        [
            _kernel_source("fast", args, prelude, exprs, mp),
            _kernel_source(
                "fast_forward_derivatives", fd_args, prelude, algebra["forward_derivatives"], mp, fd_stages
            ),
            _kernel_source(
                "fast_inverse_derivatives",
                id_args,
                prelude,
                algebra["inverse_derivatives"],
                mp,
                (full_stage,),
            ),
        ]
    )
    det_stage = _det_stage(entry_stage, algebra)
    single = {
        "dynamics": _kernel_body(prelude, exprs, mp),
        "forward": _kernel_body(prelude, algebra["forward_divided"], mp, (entry_stage, det_stage)),
        "inverse": _kernel_body(prelude, algebra["inverse"], mp, (entry_stage,)),
    }
    return src, fast_src, single


INPLACE_KERNELS = (
    "mass",
    "bias",
    "both",
    "forward",
    "inverse",
    "forward_derivatives",
    "inverse_derivatives",
    "partials",
)
"""The numpy kernels that also exist in the ``out=`` form of :mod:`ppm_pin.paper.symbolic.inplace`."""


@_disk_cached
def _inplace_sources(kind: str, params: Parameters) -> tuple[str, dict]:
    """Source of the ``out=`` kernels of ``kind`` at ``params`` and each one's scratch-buffer count."""
    form = _symbolic_form(kind)
    exprs = {e: substitute_parameters(form.exprs[e], params) for e in ENTRIES}
    partials = {n: substitute_parameters(x, params) for n, x in _partial_form(kind).items()}
    entry_stage = {_ENTRY_SYMBOLS[e]: exprs[e] for e in ENTRIES}
    full_stage = {**entry_stage, **{_PARTIAL_SYMBOLS[n]: partials[n] for n in _PARTIALS}}
    algebra = _linear_algebra()
    prelude = {
        _forms.u_sym: d3 - d1,
        _forms.c_sym: _forms.u_sym * sp.Float(1.0 / (2.0 * params.l), 17),
        _forms.z_sym: 1 / (1 - _forms.c_sym**2),
        _forms.v_sym: d3dot - d1dot,
    }
    args = (d1, d3, d1dot, d3dot)
    det_stage = _det_stage(entry_stage, algebra)
    plan = {
        "mass": (args[:2], {e: exprs[e] for e in MASS_ENTRIES}, ()),
        "bias": (args, {e: exprs[e] for e in _BIAS}, ()),
        "both": (args, exprs, ()),
        **_solve_plan(args, (F1, F3), (_QDD1, _QDD3), algebra, entry_stage, det_stage, full_stage),
        "partials": (args, partials, ()),
    }
    sources, buffers = [], {}
    for name, (a, outputs, stages) in plan.items():
        text, n = _inplace_kernel(f"{name}_into", a, prelude, outputs, stages)
        sources.append(text)
        buffers[name] = n
    return "\n\n".join(sources), buffers


@functools.lru_cache(maxsize=32)
def _kernels(kind: str, params: Parameters) -> Kernels:
    src, fast_src, _ = _kernel_sources(kind, params)
    ns_np: dict = {"numpy": np, **{k: getattr(np, k) for k in ("sqrt", "arccos", "sin", "cos")}}
    ns_math: dict = {"math": math, "sqrt": math.sqrt, "acos": math.acos, "sin": math.sin, "cos": math.cos}
    exec(compile(src, f"<ppm_pin.paper.symbolic {kind} numpy kernels>", "exec"), ns_np)
    exec(compile(fast_src, f"<ppm_pin.paper.symbolic {kind} math kernels>", "exec"), ns_math)
    into_src, buffers = _inplace_sources(kind, params)
    ns_into: dict = {k: getattr(np, k) for k in _INPLACE_UFUNCS}
    ns_into["array"] = np.array  # the kernels' constants are 0-d arrays
    exec(compile(into_src, f"<ppm_pin.paper.symbolic {kind} in-place kernels>", "exec"), ns_into)
    return Kernels(
        mass=ns_np["mass"],
        bias=ns_np["bias"],
        both=ns_np["both"],
        forward=ns_np["forward"],
        inverse=ns_np["inverse"],
        forward_derivatives=ns_np["forward_derivatives"],
        inverse_derivatives=ns_np["inverse_derivatives"],
        partials=ns_np["partials"],
        fast=ns_math["fast"],
        fast_forward_derivatives=ns_math["fast_forward_derivatives"],
        fast_inverse_derivatives=ns_math["fast_inverse_derivatives"],
        source=src + "\n\n" + fast_src + "\n\n" + into_src,
        inplace={name: (ns_into[f"{name}_into"], buffers[name]) for name in INPLACE_KERNELS},
    )


_empty = np.empty
_ndarray = np.ndarray
_ONE = (2,)  # the single-state shape

# The checked single-state functions: (inputs, the names their two values unpack to).
_SINGLE_INPUTS = {
    "dynamics": (("q", "d1", "d3"), ("v", "d1dot", "d3dot")),
    "forward": (("q", "d1", "d3"), ("v", "d1dot", "d3dot"), ("tau", "F1", "F3")),
    "inverse": (("q", "d1", "d3"), ("v", "d1dot", "d3dot"), ("a", "qdd1", "qdd3")),
}


def _single_state_source(name: str, body: tuple[list, list], state_test: str) -> str:
    """Source of ``one_<name>(...)``: one state, checked, in one Python frame; None to decline.

    It accepts only exact ``numpy.ndarray`` inputs of dtype float64 holding two values each
    (anything else, e.g. lists, other dtypes, batches, declines before any unpacking), whose
    positions pass ``state_test`` (the actuator box, or the loop-closure condition; False for
    NaN) and whose other values have a finite sum (so each is finite). Then the generated
    ``math``-module body runs inline and the result is returned if its sum is finite. A value
    that unpacks to something other than two floats (shape ``(2, 1)``, ``(1, 2)``) fails the
    comparisons or the unpacking with TypeError/ValueError, a float division by zero or an
    overflowing power raises ZeroDivisionError/OverflowError: all decline too, and the caller's
    checked array path then gives the result or the precise error. One ``math.isfinite`` on a
    sum replaces numpy reductions on tiny arrays.
    """
    inputs = _SINGLE_INPUTS[name]
    lines, results = body
    params = ", ".join(i[0] for i in inputs)
    test = " and ".join(
        [f"type({i[0]}) is _ndarray" for i in inputs]
        + [f"{i[0]}.dtype is _F8" for i in inputs]
        + [f"{i[0]}.size == 2" for i in inputs]
    )
    others = " + ".join(x for i in inputs[1:] for x in i[1:])
    src = [f"def one_{name}({params}):", f"    if {test}:", "        try:"]
    src += [f"            {i[1]}, {i[2]} = {i[0]}.tolist()" for i in inputs]
    src += [f"            if not ({state_test} and _isfinite({others})):", "                return None"]
    src += [f"            {x}" for x in lines]
    names = [x if x.isidentifier() else f"_r{k}" for k, x in enumerate(results)]  # no copy of a name
    src += [f"            {n} = {x}" for n, x in zip(names, results) if n != x]
    src += [
        "        except (TypeError, ValueError, ZeroDivisionError, OverflowError):",
        "            return None",
        f"        if _isfinite({' + '.join(names)}):",
    ]
    if name == "dynamics":
        src += ["            _M = _empty(_S22)"]
        src += [f"            _M[{k // 2}, {k % 2}] = {names[k]}" for k in range(4)]
        src += [
            "            _C = _empty(2)",
            f"            _C[0] = {names[4]}",
            f"            _C[1] = {names[5]}",
        ]
        src += ["            return _M, _C"]
    else:
        src += [
            "            _out = _empty(2)",
            f"            _out[0] = {names[0]}",
            f"            _out[1] = {names[1]}",
        ]
        src += ["            return _out"]
    src += ["    return None"]
    return "\n".join(src)


def _batch_of_one(*arrays) -> bool:
    """True when every input is a float64 ndarray of shape ``(1, 2)`` (one simulated run)."""
    for a in arrays:
        if type(a) is not np.ndarray or a.shape != (1, 2) or a.dtype is not _F8:
            return False
    return True


@functools.lru_cache(maxsize=64)
def _single_state(kind: str, params: Parameters, check_range: bool) -> dict[str, Callable]:
    """``{"dynamics", "forward", "inverse": checked one-state function}`` (:func:`_single_state_source`).

    The state test is the actuator box widened by ``RANGE_TOLERANCE`` (as the array path's
    range check) with ``check_range``, else the loop-closure condition ``0 < d3 - d1 < 2 l``;
    its bounds are literals of the generated source.
    """
    if check_range:
        lo = [x - RANGE_TOLERANCE for x in params.actuator_lower]
        hi = [x + RANGE_TOLERANCE for x in params.actuator_upper]
        test = f"{lo[0]!r} <= d1 <= {hi[0]!r} and {lo[1]!r} <= d3 <= {hi[1]!r}"
    else:
        test = f"0.0 < d3 - d1 < {2.0 * params.l!r}"
    bodies = _kernel_sources(kind, params)[2]
    src = "\n\n".join(_single_state_source(name, bodies[name], test) for name in _SINGLE_INPUTS)
    ns: dict = {"_ndarray": np.ndarray, "_F8": _F8, "_isfinite": math.isfinite, "_empty": np.empty}
    ns.update({"_S22": (2, 2), "sqrt": math.sqrt, "acos": math.acos, "sin": math.sin, "cos": math.cos})
    ns["math"] = math
    exec(compile(src, f"<ppm_pin.paper.symbolic {kind} single-state functions>", "exec"), ns)
    return {name: ns[f"one_{name}"] for name in _SINGLE_INPUTS}


_ROW = 2048  # values per row of the column-bounds reduction (even: the two columns alternate)


def _column_bounds(q: np.ndarray) -> tuple[float, float, float, float]:
    """``(min q[:, 0], min q[:, 1], max q[:, 0], max q[:, 1])`` of a float ``(N, 2)`` array.

    A reduction down one strided column reads every other value and costs about twice a
    contiguous one; so a C-contiguous ``q`` is read as rows of :data:`_ROW` values, reduced
    down the rows (contiguous, vectorised), and the short row of minima (maxima) is split by
    column. NaN propagates through ``minimum``/``maximum`` as through ``min``/``max``.
    """
    n = q.shape[0]
    rows = (2 * n) // _ROW
    if rows < 2 or not q.flags.c_contiguous:
        d1, d3 = q[:, 0], q[:, 1]
        return d1.min(), d3.min(), d1.max(), d3.max()
    body = q.reshape(-1)[: rows * _ROW].reshape(rows, _ROW)
    lo = np.minimum.reduce(body, axis=0)
    hi = np.maximum.reduce(body, axis=0)
    tail = q[rows * _ROW // 2 :]
    if tail.shape[0]:
        lo = np.concatenate([lo, tail.reshape(-1)])
        hi = np.concatenate([hi, tail.reshape(-1)])
    return lo[0::2].min(), lo[1::2].min(), hi[0::2].max(), hi[1::2].max()


def _declining(kernel: Callable) -> Callable:
    """``kernel`` on Python floats, or None where float arithmetic raises (a division by zero
    where numpy would give inf, e.g. ``c = 1`` by rounding just inside ``d3 - d1 < 2 l``, or an
    overflowing power): the caller then takes the array path, which names the state."""

    def declining(*args):
        try:
            return kernel(*args)
        except (ZeroDivisionError, OverflowError):
            return None

    return declining


def _matrix(m) -> np.ndarray:
    """2x2 array from the first four of ``m`` (row-major); item stores beat ``np.array`` of nested tuples."""
    x = _empty((2, 2))
    x[0, 0] = m[0]
    x[0, 1] = m[1]
    x[1, 0] = m[2]
    x[1, 1] = m[3]
    return x


def _vector(a: float, b: float) -> np.ndarray:
    x = _empty(2)
    x[0] = a
    x[1] = b
    return x


class SymbolicModel(ClosedFormModel):
    """A closed-form model compiled from sympy expressions (common interface).

    Args:
        params: Physical parameters (default :meth:`Parameters.paper`, Table I).
        check_range: Raise :class:`~ppm_pin.errors.ActuatorRangeError` outside the actuator
            ranges (default True).

    Every method takes one state ``(2,)`` or batches ``(..., 2)``; inputs are checked
    (shape, finiteness, range) and raise the project's errors.

    ``dynamics``, ``forward_dynamics``, ``inverse_dynamics`` and their derivatives first try the
    compiled extension of :mod:`ppm_pin.paper.symbolic.compiled` (one checked C call for a float64
    ``(2,)`` state, a ``(1, 2)`` batch of one or an ``(N, 2)`` batch); whatever it declines
    (other types, shapes or dtypes, bad values) takes the paths below, which give the answer
    or the precise error. In a source tree that was not installed (no compiled module), or with
    ``use_compiled = False`` only the numpy and ``math``-module paths run.
    """

    kind: str = ""
    use_compiled: bool = True
    """Evaluate through the compiled extension when it is available (set False on the class or
    an instance for the numpy and ``math``-module paths only)."""
    block_size: int = 16384
    """States per block of the batched kernels: the scratch buffers (one block each) stay in the
    L2/L3 cache while each ufunc call's fixed cost (~1 us) is spread over many states. Measured
    per state on the fused forward kernel (2-core AMD EPYC, 512 KiB L2 per core): 4096 states
    22.9 ns, 8192 20.4 ns, 16384 19.7 ns, 65536 27 ns, whole arrays (1e5) 31 ns."""

    def __init__(self, params: Parameters | None = None, check_range: bool = True) -> None:
        super().__init__(params, check_range)
        self._k = _kernels(self.kind, self.params)
        # Python floats: compared with Python floats on the single-state path (numpy scalars are slower).
        self._lo = tuple(x - RANGE_TOLERANCE for x in self.params.actuator_lower)
        self._hi = tuple(x + RANGE_TOLERANCE for x in self.params.actuator_upper)
        self._fast = _declining(self._k.fast)
        self._fast_forward_derivatives = _declining(self._k.fast_forward_derivatives)
        self._fast_inverse_derivatives = _declining(self._k.fast_inverse_derivatives)
        k = self._k
        # the out= form of each numpy kernel (the batched path evaluates through it)
        self._into = {getattr(k, name): k.inplace[name] for name in k.inplace}
        self._range_paths()

    @property
    def check_range(self) -> bool:
        """Raise :class:`~ppm_pin.errors.ActuatorRangeError` outside the actuator ranges."""
        return self._check_range

    @check_range.setter
    def check_range(self, value: bool) -> None:
        self._check_range = as_flag(value, "check_range")
        if "_k" in self.__dict__:  # changed after construction: the fast paths follow it
            self._range_paths()

    def _range_paths(self) -> None:
        """The fast paths that test the range or only the closure (generated for ``check_range``)."""
        self._box = (*self._lo, *self._hi) if self._check_range else ()  # the single-state fast check
        one = _single_state(self.kind, self.params, self._check_range)
        self._one_dynamics, self._one_forward, self._one_inverse = (
            one["dynamics"],
            one["forward"],
            one["inverse"],
        )
        self._compiled = compiled(self.kind, self.params, self._check_range)  # None: not available

    def _compiled_call(self, operation: str, *arrays):
        """``operation`` of the compiled route (:mod:`ppm_pin.paper.symbolic.compiled`) on ``arrays``, or
        None: no compiled route, ``use_compiled`` off, or a call it declines (the paths below answer)."""
        route = self._compiled
        if route is None or not self.use_compiled:
            return None
        if not all(type(a) is np.ndarray and a.dtype is _F8 for a in arrays):
            # other array kinds (np.matrix, big-endian, float32, lists) take the same route as the
            # plain float64 array, so they give its answer to the bit (the normaliser's typed errors)
            arrays = tuple(
                as_real_array(a, n, "shape (..., 2)") for a, n in zip(arrays, _OPERATION_ARGUMENTS[operation])
            )
        return getattr(route, operation)(route.config, *arrays)

    # ClosedFormModel kernels
    def _mass_matrix_kernel(self, d1, d3):
        return self._k.mass(d1, d3)

    def _bias_kernel(self, d1, d3, d1dot, d3dot):
        return self._k.bias(d1, d3, d1dot, d3dot)

    def _screen(self, arrays) -> bool:
        """Cheap check that lets a clean batch skip the detailed input checks.

        True only for float arrays of one shape ``(N, 2)`` whose positions lie in the
        actuator box (min/max propagate NaN, so such positions are also finite) and
        whose other arrays have a finite sum. A batch that fails goes through the
        detailed checks of :class:`ClosedFormModel`, which raise the precise error
        (or accept it, e.g. a sum that overflowed).
        """
        q = arrays[0]
        for a in arrays:
            if type(a) is not np.ndarray or a.dtype is not _F8 or a.ndim != 2 or a.shape != q.shape:
                return False
        if q.shape[1] != 2 or q.shape[0] == 0:
            return False
        if self.check_range:
            lo, hi = self._lo, self._hi
            min1, min3, max1, max3 = _column_bounds(q)
            if not (min1 >= lo[0] and max1 <= hi[0] and min3 >= lo[1] and max3 <= hi[1]):
                return False
        elif not math.isfinite(q.sum()):
            return False
        return all(math.isfinite(a.sum()) for a in arrays[1:])

    def _inputs(self, arrays, names):
        if self._screen(arrays):
            lead, arrays = arrays[0].shape[:1], list(arrays)
        else:
            lead, arrays = super()._inputs(arrays, names)
        if not self.check_range:  # inside the box the loop always closes (Parameters checks it)
            self._check_assembly(arrays[0], names[0])
        return lead, arrays

    def _check_assembly(self, q: np.ndarray, name: str = "q") -> None:
        """Raise :class:`AssemblyError` unless 0 < d3 - d1 < 2 l for every state."""
        u = q[..., 1] - q[..., 0]
        bad = ~((u > 0.0) & (u < 2.0 * self.params.l))
        if np.any(bad):
            i = int(np.argmax(bad.reshape(-1)))
            d = q.reshape(-1, 2)[i]
            raise AssemblyError(
                f"{name} = [{float(d[0])!r}, {float(d[1])!r}] m (state {i}) cannot assemble: "
                f"need 0 < d3 - d1 < 2 l = {2.0 * self.params.l!r} m"
            )

    def _evaluate(self, kernel, arrays, n_out: int, what: str, names) -> np.ndarray:
        """``kernel`` over the states of ``arrays`` (each ``(N, 2)``) in cache-sized blocks: ``(N, n_out)``.

        The kernel reads the two columns of every array; its outputs go straight into one
        preallocated result. A result that is not finite (a singular M, or an overflow from
        absurd but finite inputs) raises :class:`ModelEvaluationError` naming the state.
        """
        n = arrays[0].shape[0]
        out = np.empty((n, n_out))
        into = self._into.get(kernel)
        with np.errstate(all="ignore"):  # a non-finite result is raised below, with the state
            if into is not None:
                fn, n_buffers = into
                block = self.block_size
                size = min(n, block)
                scratch = list(_empty((n_buffers, size)))
                columns = [c for a in arrays for c in (a[:, 0], a[:, 1])]
                outputs = [out[:, i] for i in range(n_out)]
                for start in range(0, n, block):
                    stop = min(start + block, n)
                    t = scratch if stop - start == size else [x[: stop - start] for x in scratch]
                    fn([o[start:stop] for o in outputs], t, *[c[start:stop] for c in columns])
            else:
                for start in range(0, n, self.block_size):
                    b = slice(start, min(start + self.block_size, n))
                    cols = [c for a in arrays for c in (a[b, 0], a[b, 1])]
                    for i, x in enumerate(kernel(*cols)):
                        out[b, i] = x
            finite = math.isfinite(out.sum()) or np.isfinite(out).all()
        if not finite:
            self._not_finite(out, arrays, what, names)
        return out

    def _not_finite(self, out, arrays, what: str, names) -> None:
        self._finite(out, what, dict(zip(names, arrays)))  # raises ModelEvaluationError naming the state

    def _M(self, q):
        return self._evaluate(self._k.mass, (q,), 4, "M(q)", ("q",)).reshape(-1, 2, 2)

    def _C(self, q, qd):
        return self._evaluate(self._k.bias, (q, qd), 2, "C(q, v)", ("q", "v"))

    def _state_pair(self, q, qd):
        """``(d1, d3, d1dot, d3dot)`` for the common single state: two float64 ``(2,)`` arrays inside
        the actuator box with finite velocities; anything else goes to :meth:`_one_state`.

        The shape test comes first: a batch must never reach ``tolist`` (it would unpack every
        state into Python floats).
        """
        if (
            type(q) is _ndarray
            and type(qd) is _ndarray
            and q.shape == _ONE
            and qd.shape == _ONE
            and q.dtype is _F8
            and qd.dtype is _F8
            and self._box
        ):
            lo1, lo3, hi1, hi3 = self._box
            try:
                d1, d3 = q.tolist()
                v1, v3 = qd.tolist()
                if lo1 <= d1 <= hi1 and lo3 <= d3 <= hi3 and math.isfinite(v1 + v3):
                    return d1, d3, v1, v3
            except (TypeError, ValueError):
                return None
        return self._one_state(q, qd)

    def _state_triple(self, q, qd, x):
        """As :meth:`_state_pair` with a third vector (forces or accelerations): six floats or None."""
        if (
            type(q) is _ndarray
            and type(qd) is _ndarray
            and type(x) is _ndarray
            and q.shape == _ONE
            and qd.shape == _ONE
            and x.shape == _ONE
            and q.dtype is _F8
            and qd.dtype is _F8
            and x.dtype is _F8
            and self._box
        ):
            lo1, lo3, hi1, hi3 = self._box
            try:
                d1, d3 = q.tolist()
                v1, v3 = qd.tolist()
                x1, x3 = x.tolist()
                if lo1 <= d1 <= hi1 and lo3 <= d3 <= hi3 and math.isfinite(v1 + v3 + x1 + x3):
                    return d1, d3, v1, v3, x1, x3
            except (TypeError, ValueError):
                return None
        return self._one_state(q, qd, x)

    def _one_state(self, *vectors):
        """Python floats ``[d1, d3, ...]`` for one clean state given as length-2 vectors, else None.

        A single state skips numpy's per-call overhead (about 30 us for the array checks
        and kernels); anything unusual (batches, NaN, out of range, odd types such as
        complex, bool or numpy scalars) returns None and takes the checked array path,
        which raises the precise error.
        """
        out: list = []
        for v in vectors:
            t = type(v)
            if isinstance(v, np.ndarray) and (t is not np.ndarray or v.dtype is not _F8) and v.size == 2:
                # np.matrix, big-endian, float32, ...: the plain float64 values, so the same path
                # (and the same answer to the bit) as the plain array; non-real kinds go to the checks
                if v.dtype.kind not in "iuf":
                    return None
                v, t = as_real_array(v, "state"), np.ndarray
            if t is np.ndarray and v.dtype is _F8:  # the common case: unpack, checking the shape by it
                if v.size != 2:  # a batch: never unpack it into Python floats
                    return None
                try:
                    a, b = v.tolist()
                except (TypeError, ValueError):  # 0-d or not 2 elements
                    return None
                if type(a) is not float or type(b) is not float:  # e.g. shape (2, 1)
                    return None
                out.append(a)
                out.append(b)
                continue
            if (t is list or t is tuple) and len(v) == 2:
                a, b = v
                if not (type(a) in _PLAIN and type(b) in _PLAIN):
                    return None
                out.append(float(a))
                out.append(float(b))
            else:
                return None
        d1, d3 = out[0], out[1]
        if self.check_range:
            lo, hi = self._lo, self._hi
            if not (lo[0] <= d1 <= hi[0] and lo[1] <= d3 <= hi[1]):  # also False for NaN
                return None
        elif not 0.0 < d3 - d1 < 2.0 * self.params.l:
            return None
        # NaN or inf make the sum non-finite (so does an overflowing sum of finite values: the
        # array path then decides).
        if len(out) > 2 and not math.isfinite(sum(out[2:])):
            return None
        return out

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` [kg], shape ``(..., 2, 2)`` (eq. (6))."""
        one = self._one_state(q)
        if one is not None:
            m = self._fast(one[0], one[1], 0.0, 0.0)
            if m is not None and math.isfinite(m[0] + m[1] + m[2] + m[3]):
                return _matrix(m)
        return super().mass_matrix(q)

    def bias(self, q, v) -> np.ndarray:
        """``C(q, v)`` [N], shape ``(..., 2)`` (eq. (7))."""
        one = self._state_pair(q, v)
        if one is not None:
            m = self._fast(*one)
            if m is not None and math.isfinite(m[4] + m[5]):
                return _vector(m[4], m[5])
        return super().bias(q, v)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """``tau = M(q) a + C(q, v)`` [N], shape ``(..., 2)`` (eq. (3)).

        The compiled route first (class docstring); then one state as float64 arrays takes a
        generated single-frame path (checks, eq. (3) fused with M and C, the result); anything
        else (lists, batches, bad input) the paths below.
        """
        tau = self._compiled_call("inverse", q, v, a)
        if tau is not None:
            return tau
        tau = self._one_inverse(q, v, a)
        if tau is not None:
            return tau
        if _batch_of_one(q, v, a):
            tau = self._one_inverse(q[0], v[0], a[0])
            if tau is not None:
                return tau[None]
        one = self._state_triple(q, v, a)
        m = None if one is None else self._fast(one[0], one[1], one[2], one[3])
        if m is not None:
            m11, m12, m21, m22, c1, c2 = m
            a1, a3 = one[4], one[5]
            f1, f3 = m11 * a1 + m12 * a3 + c1, m21 * a1 + m22 * a3 + c2
            if math.isfinite(f1 + f3):
                return _vector(f1, f3)
        names = ("q", "v", "a")
        lead, arrays = self._inputs((q, v, a), names)
        try:
            tau = self._evaluate(self._k.inverse, arrays, 2, "inverse dynamics tau", names)
        except ModelEvaluationError:
            # the error names M and C if they overflowed (else tau), as the unfused evaluation did
            self._evaluate(self._k.both, arrays[:2], 6, "M(q), C(q, v)", names[:2])
            raise
        return tau.reshape(lead + (2,))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """``a = M(q)^{-1} (tau - C(q, v))`` [m/s^2], shape ``(..., 2)`` (eq. (3) solved).

        One generated kernel per block evaluates M and C and solves the 2x2 system by
        Cramer's rule (no intermediate M, C arrays). After the compiled route (class
        docstring), one state as float64 arrays takes a generated single-frame path (the same
        checks, the same fused program in the ``math`` module). Raises :class:`ModelEvaluationError` where M is singular or the result is not finite.
        """
        a = self._compiled_call("forward", q, v, tau)
        if a is not None:
            return a
        a = self._one_forward(q, v, tau)
        if a is not None:
            return a
        if _batch_of_one(q, v, tau):
            a = self._one_forward(q[0], v[0], tau[0])
            if a is not None:
                return a[None]
        one = self._state_triple(q, v, tau)
        m = None if one is None else self._fast(one[0], one[1], one[2], one[3])
        if m is not None:
            m11, m12, m21, m22, c1, c2 = m
            r1, r3 = one[4] - c1, one[5] - c2
            det = m11 * m22 - m12 * m21
            if det != 0.0:
                a1, a3 = (m22 * r1 - m12 * r3) / det, (m11 * r3 - m21 * r1) / det
                if math.isfinite(a1 + a3):
                    return _vector(a1, a3)
        names = ("q", "v", "tau")
        lead, arrays = self._inputs((q, v, tau), names)
        return self._evaluate(self._k.forward, arrays, 2, "forward dynamics a", names).reshape(lead + (2,))

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(M, C)`` in one call, shapes ``(..., 2, 2)`` [kg] and ``(..., 2)`` [N].

        The compiled route first (class docstring); then one state as float64 arrays takes a
        generated single-frame path (checks, M and C, the two arrays); lists and tuples the
        float path below; batches the blocked kernels.
        """
        both = self._compiled_call("dynamics", q, v)
        if both is not None:
            return both
        both = self._one_dynamics(q, v)
        if both is not None:
            return both
        if _batch_of_one(q, v):  # (1, 2) arrays (one simulated run): the single-state frame
            both = self._one_dynamics(q[0], v[0])
            if both is not None:
                return both[0][None], both[1][None]
        one = self._state_pair(q, v)
        if one is not None:
            m = self._fast(*one)
            if m is not None and math.isfinite(
                sum(m)
            ):  # inlined _matrix and _vector: this is the hot single-state call
                M = _empty((2, 2))
                M[0, 0] = m[0]
                M[0, 1] = m[1]
                M[1, 0] = m[2]
                M[1, 1] = m[3]
                C = _empty(2)
                C[0] = m[4]
                C[1] = m[5]
                return M, C
        names = ("q", "v")
        lead, arrays = self._inputs((q, v), names)
        out = self._evaluate(self._k.both, arrays, 6, "M(q), C(q, v)", names)
        return out[:, :4].reshape(lead + (2, 2)), out[:, 4:].reshape(lead + (2,))

    def _derivatives(self, operation, fast, kernel, arrays, names, what):
        out = self._compiled_call(operation, *arrays)
        if out is not None:
            return out
        one = self._state_triple(*arrays)
        if one is not None:
            d = fast(*one)
            if d is not None and math.isfinite(sum(d)):
                one_state = np.array(d).reshape(3, 2, 2)
                return one_state[0], one_state[1], one_state[2]
        lead, arrays = self._inputs(arrays, names)
        out = self._evaluate(kernel, arrays, 12, what, names).reshape((-1, 3, 2, 2))
        shape = lead + (2, 2)
        return out[:, 0].reshape(shape), out[:, 1].reshape(shape), out[:, 2].reshape(shape)

    def forward_dynamics_derivatives(self, q, v, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Partial derivatives of ``a = M^{-1}(tau - C)``, analytical (generated from sympy).

        .. math::

            \\frac{\\partial \\ddot q}{\\partial q_k} = -M^{-1}\\Big(\\frac{\\partial M}{\\partial q_k}
                \\ddot q + \\frac{\\partial C}{\\partial q_k}\\Big), \\quad
            \\frac{\\partial \\ddot q}{\\partial \\dot q} = -M^{-1}\\frac{\\partial C}{\\partial \\dot q},
            \\quad \\frac{\\partial \\ddot q}{\\partial \\tau} = M^{-1}.

        Args:
            q: Actuator positions ``[d1, d3]`` [m], ``(2,)`` or ``(..., 2)``.
            v: Actuator velocities [m/s], broadcast with ``q``.
            tau: Actuator forces ``[F1, F3]`` [N], broadcast with ``q``.

        Returns:
            ``(dqdd_dq [1/s^2], dqdd_dqd [1/s], dqdd_dF [1/kg])``, each ``(..., 2, 2)`` with
            ``[..., i, j] = d qdd_i / d x_j``.
        """
        return self._derivatives(
            "forward_derivatives",
            self._fast_forward_derivatives,
            self._k.forward_derivatives,
            (q, v, tau),
            ("q", "v", "tau"),
            "forward dynamics derivatives",
        )

    def inverse_dynamics_derivatives(self, q, v, a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Partial derivatives of ``tau = M(q) a + C(q, v)``, analytical (generated from sympy).

        ``dF/dq_k = dM/dq_k a + dC/dq_k``, ``dF/dqd = dC/dqd``, ``dF/dqdd = M``.

        Returns:
            ``(dF_dq [N/m], dF_dqd [N s/m], dF_dqdd [kg])``, each ``(..., 2, 2)`` with
            ``[..., i, j] = d F_i / d x_j``.
        """
        return self._derivatives(
            "inverse_derivatives",
            self._fast_inverse_derivatives,
            self._k.inverse_derivatives,
            (q, v, a),
            ("q", "v", "a"),
            "inverse dynamics derivatives",
        )

    def partials(self, q, v) -> dict[str, np.ndarray]:
        """The partial derivatives of the entries, ``{name: array (...)}`` for each of
        :data:`~ppm_pin.paper.symbolic.derivatives._PARTIALS` (``"dM11_dd1"`` [kg/m] ... ``"dC2_dd3dot"``
        [N s/m])."""
        names = ("q", "v")
        lead, arrays = self._inputs((q, v), names)
        out = self._evaluate(self._k.partials, arrays, len(_PARTIALS), "the partials", names)
        return {p: out[:, i].reshape(lead) for i, p in enumerate(_PARTIALS)}

    def fast_dynamics(self, d1: float, d3: float, d1dot: float, d3dot: float) -> tuple[float, ...]:
        """``(M11, M12, M21, M22, C1, C2)`` at one state, as Python floats. **Unchecked.**

        The lean path for a control loop in Python: no shape, finiteness or range checks
        (an out-of-range state gives a wrong number or a math error, not a
        :class:`~ppm_pin.errors.PPMError`). Use :meth:`dynamics` unless you checked the state.
        """
        return self._k.fast(d1, d3, d1dot, d3dot)

    @property
    def kernels(self) -> Kernels:
        """The compiled evaluation functions behind this model (bare, unchecked; for benchmarks)."""
        return self._k

    @property
    def generated_source(self) -> str:
        """The Python source of the compiled kernels (for inspection)."""
        return self._k.source

    def entries(self) -> dict[str, sp.Expr]:
        """The six symbolic entries, parameters left as symbols."""
        return _model_entries(self.kind)


class PaperModel(SymbolicModel):
    """Eqs. (3), (6)-(14) exactly as printed, including the printed second-row signs.

    ``inverse_dynamics`` returns what eq. (3) gives with the printed ``M`` and ``C``;
    nothing is flipped (see :mod:`ppm_pin.paper.symbolic.paper` on the F3 convention).
    """

    name = "paper-printed"
    kind = "paper"


class DerivedModel(SymbolicModel):
    """The Lagrangian model of :mod:`ppm_pin.paper.symbolic.derived`, forces along +X."""

    name = "derived"
    kind = "derived"


def paper_model(params: Parameters | None = None, check_range: bool = True) -> PaperModel:
    """The paper's printed model (eqs. (6)-(14)) behind the common interface."""
    return PaperModel(params, check_range)


def derived_model(params: Parameters | None = None, check_range: bool = True) -> DerivedModel:
    """The model derived from the geometry by Lagrange, behind the common interface.

    The first call derives and simplifies (about 2-3 s); later calls are cached.
    """
    return DerivedModel(params, check_range)
