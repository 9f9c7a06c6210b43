"""Property-based checks of the generated C and of the compiled closed forms (hypothesis, issue 24).

**The generated C** (``ppm-pin symbolic --emit-c``, :mod:`ppm_pin.paper.symbolic.codegen`) is compiled
once per session with the system compiler into a temporary folder and called through
``ctypes``, in double as shipped and, as a witness, the same text in ``long double``. Drawn:
parameter sets (Table I, Table I perturbed, COM offsets at 0 and ``l``, absurd but valid ones:
masses and inertias by 1e-300 .. 1e300, lengths by 1e-100 .. 1e100; invalid ones: NaN, inf,
zero, negative, a COM offset beyond the link), states inside the actuator box, outside it
wherever the loop closes, at the assembly limits (``d3 - d1`` from 5e-324 up, to the last 64
ulps below ``2 l``, exactly ``2 l``, beyond, crossed or equal sliders), about origins as far as
1e300, and velocities, forces, accelerations, gains and errors of magnitude 1e-300 .. 1e300,
NaN, +-inf, -0.0, 5e-324 and the largest double. Property, for every function of the header
(``ppm_X(p, ...)`` and its ``ppm_X_k(k, ...)`` twin, the batched forms):

* it returns 0 with every output finite, or -1 with every output NaN (its documented
  convention): never another code, never a partial result; ``p`` and ``k`` forms give the same
  bits, a batch each row's single-state bits and the count of the failed rows;
* 0 only where the Python closed form (:func:`~ppm_pin.paper.symbolic.derived_model` without the range
  check, as the C checks no actuator range) answers, or raises only its overflow
  (:class:`~ppm_pin.errors.ModelEvaluationError`) where the exact value is a double; the numbers
  are Python's evaluation form (eqs. (6), (7) in ``c``, ``z``, ``v``, their partials, eq. (3))
  evaluated exactly (40 digits) at the C's own ``c``, ``z``, ``v``, to :data:`SAME_FORM_ULPS` ulps
  of the size of the result's rounding errors (:func:`_scales`);
* -1 wherever the Python raises; where Python answers, only when the C's evaluation order leaves
  the double range (an intermediate over- or underflows: the ``long double`` build answers, to
  the same tolerance). The same witness admits a 0 whose digits an underflow took.

**The compiled closed forms** (:mod:`ppm_pin.paper.symbolic.compiled`, built at install): the module's
entry points called directly with drawn array kinds (plain float64, strided, Fortran order,
negative and zero strides, read-only, unaligned, big-endian, a dtype with metadata, float32,
int, ``np.matrix``, an ndarray subclass, lists, 0-d, empty, other shapes). Property: a result
only for exact ``numpy.ndarray`` native aligned float64 inputs all of one shape ``(2,)`` or
``(N, 2)`` (any strides: they are read, as documented), equal to the numpy path's for the same
values, and only where the numpy path answers; everything else declined (``None``); no input
written.

Every call runs under pytest's ``faulthandler`` (checked below): a crash in C prints the Python
stack, which names the test. Profile as ``tests/test_properties.py``: derandomised, a fixed
number of examples per property (``N_*``); ``HYPOTHESIS_PROFILE=thorough`` for more.
"""

from __future__ import annotations

import ctypes
import faulthandler
import functools
import shutil
import subprocess
import warnings

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import event, given, settings
from hypothesis import strategies as st

from ppm_pin import Parameters
from ppm_pin.errors import ModelEvaluationError, ParameterError, PPMError
from ppm_pin.paper.symbolic import derived_model, paper_model
from ppm_pin.paper.symbolic.codegen import (
    C_PARAMETER_ORDER,
    HEADER_NAME,
    SOURCE_NAME,
    _c_sources,
    parameter_array,
)
from ppm_pin.paper.symbolic.derivatives import _PARTIALS
from ppm_pin.paper.symbolic.programs import _partial_form, evaluation_form
from ppm_pin.paper.symbolic.symbols import _parameter_values

# profiles: tests/conftest.py ("ci" by default; --hypothesis-profile=thorough for a long search)
THOROUGH = settings.default.max_examples >= 1000  # the "thorough" profile (tests/conftest.py)

N_STATES = 1000 if THOROUGH else 40
"""Examples of the state property per parameter set (each: every C function, both forms)."""
N_PARAMETER_SETS = 200 if THOROUGH else 8
"""Examples of the drawn-parameters property (each builds a Python model: ~0.5 s), 6 states each."""
N_INVALID = 1000 if THOROUGH else 60
"""Examples of invalid parameter arrays."""
N_BATCHES = 500 if THOROUGH else 30
"""Examples of the batched forms."""
N_ARRAYS = 3000 if THOROUGH else 150
"""Examples of the compiled module's entry points (each: every operation)."""

EPS = np.finfo(float).eps
SAME_FORM_ULPS = 64.0
"""C vs the exact value of Python's evaluation form at the C's ``c``, ``z``, ``v``, in units of
``eps`` times the size of the result's rounding errors (:func:`_scales`). The C evaluates the
same polynomials in ``(c, z, v)`` in double, with coefficients computed from ``p`` at run time
(a few roundings each) and its own CSE: a few ulps per operation over about a dozen
operations. Measured: 0.1 of this bound (6.4 ulps) over the CI examples (printed by ``-s``
as "largest error")."""
TINY = 1e-320
"""Absolute slack for results in the subnormal range (each operation there rounds to 5e-324)."""
COMPILED_ULPS = 32.0
"""Compiled module vs the numpy path: both round; the compiled code solves with ``M11 M22 - M12
M21`` (see :func:`test_compiled_module_matches_the_numpy_path`), so its solve is bounded with
the perturbation of ``M`` carried through."""
LONG_DOUBLE = np.finfo(np.longdouble).nexp > np.finfo(np.float64).nexp
"""The ``long double`` witness has a wider range here (x86-64: 80-bit); without it (long double
= double) no over- or underflow is excused."""

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no system C compiler (cc)")

SIGNATURES = {  # function -> (input names, output sizes)
    "mass_matrix": (("q",), (4,)),
    "bias": (("q", "qd"), (2,)),
    "dynamics": (("q", "qd"), (4, 2)),
    "computed_torque": (("q", "qd", "qdd_d", "e", "e_int", "e_dot", "kp", "ki", "kd"), (2,)),
    "forward_dynamics": (("q", "qd", "F"), (2,)),
    "partials": (("q", "qd"), (8, 8)),
    "forward_dynamics_partials": (("q", "qd", "F"), (2, 4, 4, 4)),
    "inverse_dynamics_partials": (("q", "qd", "qdd"), (2, 4, 4, 4)),
}
INPUTS = ("q", "qd", "F", "qdd", "qdd_d", "e", "e_int", "e_dot", "kp", "ki", "kd")
N_COEFFS = int(_c_sources()[HEADER_NAME].split("#define PPM_N_COEFFS ")[1].split()[0])
SENTINEL = 12345.0  # outputs are filled with this before a call: none may survive it
LARGEST = {"largest error": 0.0}  # of the bound, over the run (printed at the end with -s)


def test_faulthandler_is_on():
    """A crash in the C must print the Python stack (pytest's faulthandler plugin)."""
    assert faulthandler.is_enabled()


class _Library:
    """One build of the generated C (``double`` as shipped, or the same text in ``long double``)."""

    def __init__(self, folder, real: str) -> None:
        sources = _c_sources()
        header, source = sources[HEADER_NAME], sources[SOURCE_NAME]
        if real != "double":  # the same expressions, wider range (pow -> powl)
            header = header.replace("double", real)
            source = source.replace("#include <math.h>", "#include <math.h>\n").replace("double", real)
            source = source.replace("pow(", "powl(")
        folder.mkdir(parents=True, exist_ok=True)
        (folder / HEADER_NAME).write_text(header)
        (folder / SOURCE_NAME).write_text(source)
        so = folder / "libppm_dynamics.so"
        subprocess.run(
            [CC, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC"]
            + ["-o", str(so), str(folder / SOURCE_NAME), "-lm"],
            check=True,
            capture_output=True,
        )
        self.dtype = np.float64 if real == "double" else np.longdouble
        self.lib = ctypes.CDLL(str(so))
        D = ctypes.POINTER(ctypes.c_double if real == "double" else ctypes.c_longdouble)
        self._D = D
        for name, (inputs, outputs) in SIGNATURES.items():
            for fn in (getattr(self.lib, "ppm_" + name), getattr(self.lib, f"ppm_{name}_k")):
                fn.restype = ctypes.c_int
                fn.argtypes = [D] * (1 + len(inputs) + len(outputs))
        self.lib.ppm_coefficients.restype = ctypes.c_int
        self.lib.ppm_coefficients.argtypes = [D, D]
        self.lib.ppm_dynamics_batch.restype = ctypes.c_long
        self.lib.ppm_dynamics_batch.argtypes = [D, ctypes.c_long, D, D, D, D]
        self.lib.ppm_computed_torque_batch.restype = ctypes.c_long
        self.lib.ppm_computed_torque_batch.argtypes = [D, ctypes.c_long] + [D] * 10

    def ptr(self, a: np.ndarray):
        assert a.dtype == self.dtype and a.flags.c_contiguous and a.flags.writeable
        return a.ctypes.data_as(self._D)

    def array(self, values) -> np.ndarray:
        return np.array(values, dtype=self.dtype)

    def coefficients(self, p) -> tuple[int, np.ndarray]:
        k = np.full(N_COEFFS, SENTINEL, dtype=self.dtype)
        rc = self.lib.ppm_coefficients(self.ptr(self.array(p)), self.ptr(k))
        return rc, k

    def call(self, name: str, first, x: dict, suffix: str = ""):
        """``(return code, outputs)`` of ``ppm_<name><suffix>(first, inputs..., outputs...)``."""
        names, sizes = SIGNATURES[name]
        args = [self.array(x[n]) for n in names]
        outs = [np.full(s, SENTINEL, dtype=self.dtype) for s in sizes]
        first = self.array(first)
        fn = getattr(self.lib, f"ppm_{name}{suffix}")
        rc = fn(self.ptr(first), *(self.ptr(a) for a in args), *(self.ptr(o) for o in outs))
        for a, n in zip(args, names):  # inputs are const
            assert a.tobytes() == self.array(x[n]).tobytes(), f"{name} wrote {n}"
        return rc, outs


@pytest.fixture(scope="session")
def lib(tmp_path_factory):
    """The generated C compiled once per session (warnings are errors), and its long double twin."""
    out = tmp_path_factory.mktemp("ppm_c_properties")
    return _Library(out / "double", "double"), _Library(out / "long_double", "long double")


# ----------------------------------------------------------------------------- drawn values

SPECIAL = [
    np.nan,
    np.inf,
    -np.inf,
    -0.0,
    0.0,
    5e-324,
    -5e-324,
    1.7976931348623157e308,
    -1.7976931348623157e308,
]


@st.composite
def magnitudes(draw):
    """A float of any size: ordinary, 1e-300 .. 1e300 (log-uniform, either sign), or special."""
    kind = draw(st.sampled_from(["ordinary"] * 4 + ["magnitude"] * 4 + ["special"]))
    if kind == "ordinary":
        return draw(st.floats(-20.0, 20.0))
    if kind == "magnitude":
        return draw(st.sampled_from([1.0, -1.0])) * 10.0 ** draw(st.floats(-300.0, 300.0))
    return draw(st.sampled_from(SPECIAL))


def vectors():
    return st.tuples(magnitudes(), magnitudes())


@st.composite
def positions(draw, params: Parameters):
    """``[d1, d3]``: inside the box, outside it where the loop closes, at the assembly limits,
    beyond them, offset far from the origin, or non-finite."""
    two_l = 2.0 * params.l
    kind = draw(
        st.sampled_from(
            ["box", "closes", "to 0", "to 2 l", "exactly 2 l", "beyond", "crossed", "far", "special"]
        )
    )
    d1 = draw(st.floats(params.d1_min, params.d1_max))
    if kind == "box":
        return d1, draw(st.floats(params.d3_min, params.d3_max))
    if kind == "closes":
        return d1, d1 + two_l * draw(st.floats(0.0, 1.0, exclude_min=True, exclude_max=True))
    if kind == "to 0":  # d3 - d1 from the smallest subnormal up
        return d1, d1 + draw(st.sampled_from([5e-324, 1e-300, 1e-100, 1e-17, two_l * 1e-9]))
    if kind == "to 2 l":  # the links stretched to within a few ulps
        steps = draw(st.integers(1, 64))
        u = two_l
        for _ in range(steps):
            u = np.nextafter(u, 0.0)
        d1 = draw(st.sampled_from([0.0, -0.0, d1]))
        return d1, d1 + float(u)
    if kind == "exactly 2 l":
        d1 = draw(st.sampled_from([0.0, -0.0]))
        return d1, two_l
    if kind == "beyond":
        return d1, d1 + two_l * draw(st.floats(1.0, 1e300))
    if kind == "crossed":
        return d1, d1 - draw(st.sampled_from([0.0, -0.0, 5e-324, 1e-3, 1.0]))
    if kind == "far":  # the loop closes about a far origin (d3 - d1 rounds where it must)
        offset = draw(st.sampled_from([1.0, -1.0])) * 10.0 ** draw(st.floats(-300.0, 300.0))
        return offset, offset + two_l * draw(st.floats(0.0, 1.0, exclude_min=True, exclude_max=True))
    return draw(st.sampled_from(SPECIAL)), draw(st.sampled_from([params.d3_min] + SPECIAL))


def _scaled_lengths(s: float) -> Parameters:
    """Table I with every length (box, ``l``, COM offsets, ``dy``) scaled by ``s``."""
    p = Parameters.paper()
    lengths = ("d1_min", "d1_max", "d3_min", "d3_max", "l", "r2", "r4", "dy")
    return p.replace(**{n: getattr(p, n) * s for n in lengths})


MASSES = ("m1", "m2", "m3", "m4", "mp", "I2", "I4")
PARAMETER_SETS = {
    "Table I": Parameters.paper(),
    "Table I perturbed": Parameters.paper().scaled({"m2": 1.7, "m4": 0.6, "I2": 1.3, "l": 1.1, "r2": 0.9}),
    "COM offsets 0 and l": Parameters.paper().replace(r2=0.0, r4=0.07),
    "masses 1e-100": Parameters.paper().scaled({n: 1e-100 for n in MASSES}),
    "masses 1e100": Parameters.paper().scaled({n: 1e100 for n in MASSES}),
    "lengths 1e-50": _scaled_lengths(1e-50),
    "lengths 1e50": _scaled_lengths(1e50),
}


# ----------------------------------------------------------------------------- the exact reference


@functools.lru_cache(maxsize=None)
def _exact_entries(params: Parameters) -> dict:
    """The derived evaluation form's entries and partials at ``params`` (their exact binary
    values, 40 digits) as mpmath functions of ``(c, z, v)``: the Python closed form's expressions."""
    form = evaluation_form("derived")
    values = {s: sp.Float(v, 40) for s, v in _parameter_values(params).items()}
    E = form.exprs
    det = sp.expand(E["M11"] * E["M22"] - E["M12"] * E["M21"])  # exactly a z + b (no cancellation)
    exprs = {**E, **_partial_form("derived"), "det": det}
    return {n: sp.lambdify((form.c, form.z, form.v), e.xreplace(values), "mpmath") for n, e in exprs.items()}


def _mpf(x) -> mpmath.mpf:
    """The exact value of a double or long double."""
    p, q = np.longdouble(x).as_integer_ratio() if np.isfinite(x) else (float(x), 1)
    return mpmath.mpf(p) / q


def _exact(params: Parameters, k0, x: dict, real=np.float64) -> dict:
    """Every C function's outputs, exactly, at the C's own ``c``, ``z``, ``v`` (computed here as
    the C computes them, in ``real``: ``u = q[1] - q[0]``, ``c = u k[0]``, ``z = 1 / (1 - c c)``):
    object arrays of mpf, flattened as the C's outputs."""
    R = real
    q, qd = np.array(x["q"], dtype=R), np.array(x["qd"], dtype=R)
    u = q[1] - q[0]
    c = u * R(k0)
    z = R(1.0) / (R(1.0) - c * c)
    v = qd[1] - qd[0]
    with mpmath.workdps(40):
        f = _exact_entries(params)
        e = {n: fn(_mpf(c), _mpf(z), _mpf(v)) for n, fn in f.items()}
        a = {n: np.array([_mpf(t) for t in np.array(x[n], dtype=R)], dtype=object) for n in INPUTS}
        M = np.array([[e["M11"], e["M12"]], [e["M21"], e["M22"]]], dtype=object)
        C = np.array([e["C1"], e["C2"]], dtype=object)
        Mi = np.array([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]], dtype=object) / e["det"]
        dM = [
            np.array([[e[f"dM11_d{w}"], e[f"dM12_d{w}"]], [e[f"dM21_d{w}"], e[f"dM22_d{w}"]]])
            for w in ("d1", "d3")
        ]
        dC = [np.array([e[f"dC1_d{w}"], e[f"dC2_d{w}"]]) for w in ("d1", "d3")]
        dCdqd = np.array([[e[f"dC{i}_dd{w}dot"] for w in ("1", "3")] for i in ("1", "2")], dtype=object)
        w = a["qdd_d"] + a["kp"] * a["e"] + a["ki"] * a["e_int"] + a["kd"] * a["e_dot"]
        qdd = Mi @ (a["F"] - C)
        fq = np.stack([-Mi @ (dM[j] @ qdd + dC[j]) for j in range(2)], axis=-1)
        iq = np.stack([dM[j] @ a["qdd"] + dC[j] for j in range(2)], axis=-1)
        partials = np.array([e[n] for n in _PARTIALS], dtype=object)
        out = {
            "mass_matrix": (M.reshape(4),),
            "bias": (C,),
            "dynamics": (M.reshape(4), C),
            "computed_torque": (M @ w + C,),
            "forward_dynamics": (qdd,),
            "partials": (partials[:8], partials[8:]),
            "forward_dynamics_partials": (qdd, fq.reshape(4), (-Mi @ dCdqd).reshape(4), Mi.reshape(4)),
            "inverse_dynamics_partials": (M @ a["qdd"] + C, iq.reshape(4), dCdqd.reshape(4), M.reshape(4)),
        }
        parts = {"M": M, "C": C, "Mi": Mi, "dM": dM, "dC": dC, "dCdqd": dCdqd, "a": a, "qdd": qdd}
    return {"out": out, "parts": parts}


def _scales(name: str, parts: dict, want: tuple, perturbed_solve: bool = False) -> list:
    """Per output block, the elementwise size of its rounding errors.

    Sums of terms (``M`` and ``C`` entries, partials) round like their largest entry in the
    block (``M``: in the row); ``F = M w + C`` like ``|M| |w| + |C|``. The solve ``qdd = adj(M) (F - C) / det M``, with
    ``det M`` evaluated in its cancellation-free form (``a z + b``: the ``z^2`` terms of
    ``M11 M22 - M12^2`` cancel exactly), rounds like ``|M^-1| (|F| + |C|)``, its derivatives like
    ``|M^-1|`` times the size of what it multiplies, the rounding of ``qdd`` carried through
    ``dM``. With ``perturbed_solve`` (a solve with ``det M`` from the rounded entries, which
    loses digits where ``M`` is ill-conditioned, near ``d3 - d1 = 2 l``), the perturbation of
    ``M`` by a few ulps of each row's largest entry is carried through as well,
    ``|M^-1| |M|_row |M^-1|``. Works on object arrays of mpf and on long double arrays alike.
    """

    def block_max(w):
        return np.full(np.shape(w), np.abs(np.asarray(w)).max())

    if name in ("mass_matrix", "bias", "dynamics", "partials"):
        return [block_max(w) for w in want]
    a = {n: np.abs(v) for n, v in parts["a"].items()}
    # entries are sums of terms that may cancel (M12 = k3 - k1 z; the printed model's entries):
    # each rounds like the largest entry of its row (M) or block (partials)
    M = np.abs(parts["M"])
    M = np.stack([M.max(axis=1)] * 2, axis=1)
    C = block_max(parts["C"])
    dM, dC = [block_max(d) for d in parts["dM"]], [block_max(d) for d in parts["dC"]]
    dCdqd = block_max(parts["dCdqd"])
    if name == "computed_torque":
        return [M @ (a["qdd_d"] + a["kp"] * a["e"] + a["ki"] * a["e_int"] + a["kd"] * a["e_dot"]) + C]
    if name == "inverse_dynamics_partials":
        T = np.stack([dM[j] @ a["qdd"] + dC[j] for j in range(2)], axis=-1)
        return [M @ a["qdd"] + C, T.reshape(4), dCdqd.reshape(4), M.reshape(4)]
    Mi = np.abs(parts["Mi"])
    if perturbed_solve:
        Mi = Mi + Mi @ M @ Mi
    first = Mi @ (a["F"] + C)
    if name == "forward_dynamics":
        return [first]
    qdd = np.abs(parts["qdd"])
    T = np.stack([dM[j] @ (qdd + first) + dC[j] for j in range(2)], axis=-1)
    return [first, (Mi @ T).reshape(4), (Mi @ dCdqd).reshape(4), Mi.reshape(4)]


def _within(got, want, scales, ulps: float) -> float:
    """The largest ``|got - want|`` of a block in units of its bound (<= 1 passes)."""
    worst = 0.0
    with mpmath.workdps(40):
        for g, w, s in zip(got, want, scales):
            for gi, wi, si in zip(np.ravel(g), np.ravel(w), np.ravel(s)):
                bound = (
                    ulps * EPS * _mpf(si) + TINY if not isinstance(si, mpmath.mpf) else ulps * EPS * si + TINY
                )
                worst = max(worst, float(abs(_mpf(gi) - wi) / bound))
    return worst


# ----------------------------------------------------------------------------- the Python side


@functools.lru_cache(maxsize=None)
def _model(params: Parameters):
    return derived_model(params, check_range=False)


def _python(model, name: str, x: dict):
    """The Python closed form's public answer for C function ``name``: ``"answers"``, or the
    :class:`~ppm_pin.errors.PPMError` subclass it raises (anything else fails the test)."""
    a = {k: np.array(v, dtype=np.float64) for k, v in x.items()}
    try:
        with np.errstate(all="ignore"):
            if name == "mass_matrix":
                model.mass_matrix(a["q"])
            elif name == "bias":
                model.bias(a["q"], a["qd"])
            elif name == "dynamics":
                model.dynamics(a["q"], a["qd"])
            elif name == "computed_torque":  # eq. (18) from M and C; non-finite inputs are errors
                M, C = model.dynamics(a["q"], a["qd"])
                if not all(np.isfinite(a[n]).all() for n in SIGNATURES[name][0][2:]):
                    return PPMError
                w = a["qdd_d"] + a["kp"] * a["e"] + a["ki"] * a["e_int"] + a["kd"] * a["e_dot"]
                if not np.isfinite(M @ w + C).all():
                    return ModelEvaluationError
            elif name == "forward_dynamics":
                model.forward_dynamics(a["q"], a["qd"], a["F"])
            elif name == "partials":
                model.partials(a["q"], a["qd"])
            elif name == "forward_dynamics_partials":
                model.forward_dynamics(a["q"], a["qd"], a["F"])
                model.forward_dynamics_derivatives(a["q"], a["qd"], a["F"])
            elif name == "inverse_dynamics_partials":
                model.inverse_dynamics(a["q"], a["qd"], a["qdd"])
                model.inverse_dynamics_derivatives(a["q"], a["qd"], a["qdd"])
    except PPMError as exc:
        return type(exc)
    return "answers"


def _in_double_range(values) -> bool:
    with mpmath.workdps(40):
        return all(abs(v) <= mpmath.mpf(np.finfo(float).max) for b in values for v in np.ravel(b))


def _check_state(libs, params: Parameters, x: dict, label: str) -> None:
    lib, wide = libs
    model = _model(params)
    p = parameter_array(params)
    rc_k, k = lib.coefficients(p)
    assert rc_k in (0, -1) and (rc_k == 0) == bool(np.isfinite(k).all()), f"{label}: coefficients {rc_k} {k}"
    exact = None
    for name in SIGNATURES:
        rc, outs = lib.call(name, p, x)
        rc2, outs2 = lib.call(name, k, x, "_k")
        assert rc == rc2 and all(a.tobytes() == b.tobytes() for a, b in zip(outs, outs2)), (
            f"{label} {name}: p vs k"
        )
        assert rc in (0, -1), f"{label} {name}: return code {rc}"
        if rc == 0:
            assert all(np.isfinite(o).all() for o in outs), f"{label} {name}: 0 with {outs}"
        else:
            assert all(np.isnan(o).all() for o in outs), f"{label} {name}: -1 with {outs}"
        python = _python(model, name, x)
        event(f"C {rc}, Python {'answers' if python == 'answers' else 'raises'}")
        if rc != 0 and python != "answers":
            continue
        if exact is None:
            exact = _exact(params, k[0], x)
        want = exact["out"][name]
        if rc == 0:
            assert python == "answers" or python is ModelEvaluationError, (
                f"{label} {name} at {x}: the C answered {outs} where Python raises {python.__name__}"
            )
            if python is ModelEvaluationError and not _in_double_range(
                want
            ):  # else Python's order overflowed
                raise AssertionError(
                    f"{label} {name} at {x}: the C answered {outs}; the exact value overflows"
                )
            worst = _within(outs, want, _scales(name, exact["parts"], want), SAME_FORM_ULPS)
            if worst <= 1.0:
                LARGEST["largest error"] = max(LARGEST["largest error"], worst)
                continue
            reason = f"{label} {name} at {x}: C {outs} vs exact {want}, {worst:.3g} of the bound"
        else:
            reason = f"{label} {name} at {x}: -1 where Python answers"
        # The C's own evaluation order left the double range? Then its long double twin answers.
        assert LONG_DOUBLE, reason
        rc_w, k_w = wide.coefficients(p)
        rc_w, outs_w = wide.call(name, k_w, x, "_k")
        assert rc_w == 0, reason + f" (the long double build too: {rc_w})"
        exact_w = _exact(params, k_w[0], x, real=np.longdouble)
        want_w = exact_w["out"][name]
        worst_w = _within(outs_w, want_w, _scales(name, exact_w["parts"], want_w), SAME_FORM_ULPS)
        assert worst_w <= 1.0, reason + f" (the long double build: {worst_w:.3g} of the bound)"
        event(
            f"{name}: the double range in the C's order ({'-1' if rc else 'digits lost'}), long double answers"
        )


def _state(draw, params):
    x = {"q": draw(positions(params))}
    for n in INPUTS[1:]:
        x[n] = draw(vectors())
    return x


@pytest.mark.parametrize("which", list(PARAMETER_SETS))
@settings(max_examples=N_STATES)
@given(data=st.data())
def test_generated_c_matches_python(lib, which, data):
    """Every function of the generated C at drawn states: Python's numbers, or its error."""
    params = PARAMETER_SETS[which]
    _check_state(lib, params, _state(data.draw, params), which)


@st.composite
def valid_parameters(draw):
    """Table I perturbed (each mass and inertia by 0.5 .. 2, ``l`` by 1 .. 2, the COM offsets
    anywhere in ``[0, l]``), or absurd but valid (masses and inertias by 1e-300 .. 1e300,
    lengths by 1e-100 .. 1e100)."""
    p = Parameters.paper()
    if draw(st.booleans()):
        factors = {n: draw(st.floats(0.5, 2.0)) for n in ("m1", "m2", "m3", "m4", "mp", "I2", "I4")}
        factors["l"] = draw(st.floats(1.0, 2.0))
        p = p.scaled(factors)
        return p.replace(r2=p.l * draw(st.floats(0.0, 1.0)), r4=p.l * draw(st.floats(0.0, 1.0)))
    p = _scaled_lengths(10.0 ** draw(st.floats(-100.0, 100.0)))
    return p.scaled({n: 10.0 ** draw(st.floats(-300.0, 300.0)) for n in MASSES})


@settings(max_examples=N_PARAMETER_SETS)
@given(params=valid_parameters(), data=st.data())
def test_generated_c_matches_python_at_drawn_parameters(lib, params, data):
    for i in range(6):
        _check_state(lib, params, _state(data.draw, params), f"drawn parameters {params}, state {i}")


@st.composite
def parameter_arrays(draw):
    """Table I's ``p`` with one to three entries replaced by anything (NaN, inf, 0, -0.0, negative,
    5e-324, huge, a COM offset beyond ``l``)."""
    p = parameter_array()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(p) - 1))
        p[i] = draw(
            st.one_of(magnitudes(), st.just(2.0 * p[0]), st.just(p[0]), st.just(np.nextafter(p[0], 1.0)))
        )
    return p


def _python_parameters(p) -> bool:
    """Does :class:`~ppm_pin.Parameters` take these values (Table I's box, scaled with ``l``)?"""
    values = dict(zip(C_PARAMETER_ORDER, p))
    try:
        base = _scaled_lengths(values["l"] / Parameters.paper().l) if 0.0 < values["l"] < np.inf else None
        (base or Parameters.paper()).replace(**values)
    except ParameterError:
        return False
    return True


@settings(max_examples=N_INVALID)
@given(p=parameter_arrays())
def test_generated_c_takes_exactly_the_parameters_python_takes(lib, p):
    """``ppm_coefficients`` accepts a ``p`` only where :class:`~ppm_pin.Parameters` does; it refuses a
    valid one only when a parameter is absurd (beyond 1e+-100) and the coefficients' arithmetic
    leaves the double range (the long double build takes it; e.g. ``l = 1e154``: ``4 l^2``
    overflows); refused, every ``k`` and every output is NaN."""
    lib, wide = lib
    rc, k = lib.coefficients(p)
    valid = _python_parameters(p)
    event(f"C {rc}, Parameters {'takes' if valid else 'refuses'}")
    assert rc in (0, -1)
    if rc == 0:
        assert valid and np.isfinite(k).all(), (p, k)
    else:
        assert np.isnan(k).all(), k
        if valid:
            rc_w, k_w = wide.coefficients(p)
            absurd = any(v and not 1e-100 <= abs(v) <= 1e100 for v in p)
            assert LONG_DOUBLE and absurd and rc_w == 0, f"refused {p}"
            event(
                "C -1 for valid parameters: the coefficients leave the double range (long double takes them)"
            )
        state = {"q": (0.08, 0.14), "qd": (0.1, -0.2), "F": (1.0, 2.0), "qdd": (3.0, -1.0)}
        state |= {n: (1.0, 1.0) for n in INPUTS[4:]}
        for name in SIGNATURES:
            out = lib.call(name, p, state)
            assert out[0] == -1 and all(np.isnan(o).all() for o in out[1]), (name, out)


@settings(max_examples=N_BATCHES)
@given(data=st.data(), n=st.integers(0, 6), which=st.sampled_from(list(PARAMETER_SETS)))
def test_batched_forms_give_each_rows_single_state_bits(lib, data, n, which):
    lib = lib[0]
    params = PARAMETER_SETS[which]
    p = lib.array(parameter_array(params))
    states = [_state(data.draw, params) for _ in range(n)]
    rows = {name: lib.array([s[name] for s in states]).reshape(n, 2) for name in INPUTS}
    gains = {g: lib.array(data.draw(vectors())) for g in ("kp", "ki", "kd")}
    M, C, F = (np.full((n, m), SENTINEL) for m in (4, 2, 2))
    ptr = lib.ptr
    failed = lib.lib.ppm_dynamics_batch(ptr(p), n, ptr(rows["q"]), ptr(rows["qd"]), ptr(M), ptr(C))
    args = [ptr(rows[a]) for a in ("q", "qd", "qdd_d", "e", "e_int", "e_dot")] + [
        ptr(gains[g]) for g in gains
    ]
    failed_torque = lib.lib.ppm_computed_torque_batch(ptr(p), n, *args, ptr(F))
    single_failed = single_failed_torque = 0
    for j, s in enumerate(states):
        rc, (m, c) = lib.call("dynamics", p, s)
        single_failed += rc != 0
        assert M[j].tobytes() == m.tobytes() and C[j].tobytes() == c.tobytes(), (j, s)
        rc, (f,) = lib.call("computed_torque", p, s | gains)
        single_failed_torque += rc != 0
        assert F[j].tobytes() == f.tobytes(), (j, s)
    assert (failed, failed_torque) == (single_failed, single_failed_torque)


# ----------------------------------------------------------------------------- the compiled module


COMPILED_MODELS = {
    "derived": lambda: derived_model(),
    "paper": lambda: paper_model(),
    "derived, no range check": lambda: derived_model(check_range=False),
    "paper, no range check": lambda: paper_model(check_range=False),
    "derived, other parameters, no range check": lambda: derived_model(
        PARAMETER_SETS["Table I perturbed"], check_range=False
    ),
}
OPERATION_METHODS = {  # compiled operation -> (public method, the third input)
    "dynamics": ("dynamics", None),
    "forward": ("forward_dynamics", "F"),
    "inverse": ("inverse_dynamics", "qdd"),
    "forward_derivatives": ("forward_dynamics_derivatives", "F"),
    "inverse_derivatives": ("inverse_dynamics_derivatives", "qdd"),
}
KINDS = [
    "plain", "strided", "fortran", "negative strides", "zero strides", "read-only", "unaligned",
    "big-endian", "metadata", "float32", "int", "matrix", "subclass", "list", "0-d",
]  # fmt: skip


class _Sub(np.ndarray):
    pass


def _unaligned(a: np.ndarray) -> np.ndarray:
    buf = np.zeros(a.nbytes + 1, dtype=np.uint8)
    out = np.frombuffer(buf.data, dtype=np.float64, count=a.size, offset=1).reshape(a.shape)
    out[...] = a
    return out


def _as_kind(a: np.ndarray, kind: str):
    """``a`` (plain float64) as an array of ``kind``: the same values, another type or layout."""
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)  # np.matrix
        return _kind(a, kind)


def _kind(a: np.ndarray, kind: str):
    if a.ndim == 0 and kind in ("strided", "negative strides", "zero strides"):
        return a
    if kind == "strided":
        return np.repeat(a, 2, axis=-1)[..., ::2]
    if kind == "fortran":
        return np.asfortranarray(a)
    if kind == "negative strides":
        return np.flip(a, axis=-1)[..., ::-1]
    if kind == "zero strides":
        return np.broadcast_to(a[..., :1], a.shape) if np.all(a[..., :1] == a) else a
    if kind == "read-only":
        a = a.copy()
        a.flags.writeable = False
        return a
    if kind == "unaligned":
        return _unaligned(a)
    if kind == "big-endian":
        return a.astype(">f8")
    if kind == "metadata":
        return a.astype(np.dtype(np.float64, metadata={"unit": "m"}))
    if kind == "float32":
        return a.astype(np.float32)
    if kind == "int":
        return np.nan_to_num(a).astype(np.int64)
    if kind == "matrix":
        return np.asmatrix(a) if a.ndim <= 2 else a
    if kind == "subclass":
        return a.view(_Sub)
    if kind == "list":
        return a.tolist()
    if kind == "0-d":
        return np.float64(a.reshape(-1)[0]) if a.size else a
    return a


def _fingerprint(a):
    return (type(a), a.dtype.str, a.shape, a.tobytes()) if isinstance(a, np.ndarray) else repr(a)


def _eligible(arrays) -> bool:
    """What the module may answer: exact ndarrays, the native float64 descriptor, aligned, all of
    one shape (2,) or (N >= 1, 2)."""
    f8 = np.dtype(np.float64)
    if not all(type(a) is np.ndarray and a.dtype is f8 and a.flags.aligned for a in arrays):
        return False
    shape = arrays[0].shape
    return all(a.shape == shape for a in arrays) and (
        shape == (2,) or (len(shape) == 2 and shape[1] == 2 and shape[0] >= 1)
    )


@st.composite
def compiled_inputs(draw, params):
    """(q, qd, x) drawn as values, then each as a drawn kind, shape and layout."""
    shape = draw(st.sampled_from([(2,)] * 3 + [(1, 2), (3, 2)] * 2 + [(0, 2), (3,), (2, 1), (2, 2, 2), ()]))
    n = int(np.prod(shape[:-1])) if len(shape) > 1 else 1
    size = int(np.prod(shape))
    values = {}
    for name in ("q", "qd", "x"):
        flat = []
        while len(flat) < size:
            if name != "q":
                flat += list(draw(vectors()))
            elif draw(st.booleans()):  # inside the box half the time (the range-checked models answer)
                flat += [
                    draw(st.floats(params.d1_min, params.d1_max)),
                    draw(st.floats(params.d3_min, params.d3_max)),
                ]
            else:
                flat += list(draw(positions(params)))
        values[name] = np.array(flat[:size], dtype=np.float64).reshape(shape)
    assert n >= 0
    plain = draw(st.booleans())  # all plain half the time, else each input of any kind
    kinds = {name: "plain" if plain else draw(st.sampled_from(KINDS)) for name in values}
    if draw(st.integers(0, 9)) == 0:  # one input of another shape
        values["qd"] = values["qd"].reshape(-1)[:2].copy() if size >= 2 else np.zeros(2)
    return values, kinds


def _numpy_path(model, method: str, plain):
    """The numpy path's answer (batched kernels: a (2,) state as a batch of two), or None (PPMError)."""
    model.use_compiled = False
    single = plain[0].shape == (2,)
    args = [np.stack([a, a]) if single else a for a in plain]
    try:
        with np.errstate(all="ignore"):
            out = getattr(model, method)(*args)
    except PPMError:
        return None
    out = out if isinstance(out, tuple) else (out,)
    return tuple(o[0] for o in out) if single else out


@pytest.mark.parametrize("name", list(COMPILED_MODELS))
@settings(max_examples=N_ARRAYS)
@given(data=st.data())
def test_compiled_module_matches_the_numpy_path(name, data):
    """The compiled module's entry points: a result only for plain native float64 arrays, equal
    to the numpy path's; everything else declined.

    Found (reported, not fixed here): the compiled module and the single-state path solve with
    ``M11 M22 - M12 M21`` (``programs._det_stage`` keeps the entries' form when the parameters
    are symbols), which loses digits near ``d3 - d1 = 2 l``: at one ulp below it (Table I),
    ``forward_dynamics_derivatives``' ``dqdd/dF`` is 0.61685 where the batched numpy path and the
    exact value give 0.61275; the bound here carries the perturbation of ``M``."""
    fast = COMPILED_MODELS[name]()
    slow = COMPILED_MODELS[name]()
    route = fast._compiled
    assert route is not None, "the compiled closed forms are not installed"
    values, kinds = data.draw(compiled_inputs(fast.params))
    for op, (method, third) in OPERATION_METHODS.items():
        names = ("q", "qd") if third is None else ("q", "qd", "x")
        arrays = [_as_kind(values[n], kinds[n]) for n in names]
        before = [_fingerprint(a) for a in arrays]
        with np.errstate(all="ignore"):
            out = getattr(route, op)(route.config, *arrays)
        assert [_fingerprint(a) for a in arrays] == before, f"{op} wrote an input"
        eligible = _eligible(arrays)
        event(
            f"{'plain float64' if eligible else 'other kinds'}, {'declined' if out is None else 'answered'}"
        )
        if out is None:
            continue
        assert eligible, (
            f"{op} answered {[type(a).__name__ + ' ' + str(getattr(a, 'dtype', '')) for a in arrays]}"
        )
        out = out if isinstance(out, tuple) else (out,)
        plain = [np.array(values[n], dtype=np.float64) for n in names]
        want = _numpy_path(slow, method, plain)
        assert want is not None, f"{op} answered {out} where the numpy path raises"
        assert all(o.shape == w.shape and o.dtype == np.float64 for o, w in zip(out, want)), op
        # per state, the same bounds as the C's, from the numpy path's own M, C, partials, M^-1
        states = plain[0].reshape(-1, 2).shape[0]
        for j in range(states):
            pick = [p.reshape(-1, 2)[j] for p in plain]
            got = [o.reshape(states, -1)[j] for o in out]
            ref = [w.reshape(states, -1)[j] for w in want]
            parts = _numpy_parts(slow, pick, third)
            csub = {
                "dynamics": "dynamics",
                "forward": "forward_dynamics",
                "inverse": "inverse_dynamics_partials",
            }
            kind = csub.get(
                op,
                "forward_dynamics_partials" if op == "forward_derivatives" else "inverse_dynamics_partials",
            )
            scales = _scales(kind, parts, ref, perturbed_solve=True)
            if op == "inverse":
                scales = scales[:1]
            elif op in ("forward_derivatives", "inverse_derivatives"):
                scales = scales[1:]
            worst = max(
                float(
                    np.max(
                        np.abs(np.asarray(g, dtype=np.longdouble) - np.asarray(r))
                        / (COMPILED_ULPS * EPS * s + TINY)
                    )
                )
                for g, r, s in zip(got, ref, scales)
            )
            assert worst <= 1.0, f"{name} {op} state {j}: {got} vs {ref}, {worst:.3g} of the bound"


def _numpy_parts(model, pick, third):
    """M, C, partials and M^-1 at one state for :func:`_scales`: the numpy kernels in long double
    (the same expressions; no overflow where the double path's partials would)."""
    L = np.longdouble
    cols = [np.array([t], dtype=L) for t in (*pick[0], *pick[1])]
    x = np.array(pick[2] if len(pick) > 2 else np.zeros(2), dtype=L)
    k = model.kernels
    with np.errstate(all="ignore"):
        m11, m12, m21, m22, c1, c2 = (float_[0] for float_ in k.both(*cols))
        values = [v[0] for v in k.partials(*cols)]
        Mi = np.array([v[0] for v in k.forward_derivatives(*cols, *[np.array([t], dtype=L) for t in x])[8:]])
    p = dict(zip(_PARTIALS, values))
    M, C = np.array([[m11, m12], [m21, m22]]), np.array([c1, c2])
    dM = [
        np.array([[p[f"dM11_d{w}"], p[f"dM12_d{w}"]], [p[f"dM21_d{w}"], p[f"dM22_d{w}"]]])
        for w in ("d1", "d3")
    ]
    dC = [np.array([p[f"dC1_d{w}"], p[f"dC2_d{w}"]]) for w in ("d1", "d3")]
    dCdqd = np.array([[p[f"dC{i}_dd{w}dot"] for w in ("1", "3")] for i in ("1", "2")])
    Mi = Mi.reshape(2, 2)
    return {
        "M": M,
        "C": C,
        "Mi": Mi,
        "dM": dM,
        "dC": dC,
        "dCdqd": dCdqd,
        "a": {"F": x, "qdd": x},
        "qdd": Mi @ (x - C),
    }


# ----------------------------------------------------------------------------- named cases (issue 24)


def _rounds_below_one(l: float) -> bool:
    return 2.0 * l * (0.5 * (1.0 / l)) < 1.0


@pytest.mark.parametrize("l", [24.5, 0.12250000000000001, 0.07])
def test_generated_c_refuses_the_chain_stretched_to_exactly_2_l(lib, l):
    """``d3 - d1 = 2 l`` cannot assemble: -1 and NaN, as Python's AssemblyError, for every ``l``.
    Before: the C tested ``c = u / (2 l) < 1``, and where ``2 l fl(1 / (2 l))`` rounds below 1
    (``l`` = 24.5, 0.12250000000000001; not Table I's 0.07) it returned M of 4e13 with 0. One ulp below, it
    answers."""
    lib = lib[0]
    assert _rounds_below_one(l) == (l != 0.07)
    params = Parameters.paper().replace(l=l, r2=min(0.043, l), r4=min(0.046, l))
    p = parameter_array(params)
    below = {n: (0.0, 0.0) for n in INPUTS} | {"q": (0.0, float(np.nextafter(2.0 * l, 0.0)))}
    at = below | {"q": (0.0, 2.0 * l)}
    for name in SIGNATURES:
        rc, outs = lib.call(name, p, at)
        assert rc == -1 and all(np.isnan(o).all() for o in outs), (name, rc, outs)
        assert lib.call(name, p, below)[0] == 0, name


@pytest.mark.parametrize("which", ["Table I", "masses 1e100", "lengths 1e-50"])
def test_generated_c_solves_accurately_one_ulp_below_2_l(lib, which):
    """Where M is ill-conditioned (``d3 - d1`` one ulp below ``2 l``) the forward dynamics and
    ``dqdd/dF = M^-1`` keep their digits: ``det M`` in the ``a z + b`` form. Before (``M11 M22 -
    M12 M21`` of the rounded entries): Table I's ``dqdd/dF`` 0.61685 where it is 0.61275; at
    lengths 1e-50 (``z`` term 1e98 beside masses of 1) det cancelled to 0 and every solve gave -1
    where Python answers."""
    lib = lib[0]
    params = PARAMETER_SETS[which]
    p = parameter_array(params)
    x = {n: (0.0, 0.0) for n in INPUTS} | {
        "q": (0.0, float(np.nextafter(2.0 * params.l, 0.0))),
        "F": (1.0, -2.0),
    }
    rc_k, k = lib.coefficients(p)
    exact = _exact(params, k[0], x)
    for name in ("forward_dynamics", "forward_dynamics_partials"):
        rc, outs = lib.call(name, p, x)
        assert rc == 0, name
        want = exact["out"][name]
        blocks = (0, 3) if name == "forward_dynamics_partials" else (0,)  # qdd and M^-1 (dqdd/dq
        # multiplies qdd's rounding by dM ~ z^2: the property's bound carries it)
        with mpmath.workdps(40):
            for got, w in (b for i, b in enumerate(zip(outs, want)) if i in blocks):
                err = max(float(abs(_mpf(g) - wi)) for g, wi in zip(got, w))
                assert err <= 1e-12 * max(float(abs(wi)) for wi in w), (name, got, w)


def test_report_the_largest_error(capsys):
    """Prints the largest C-vs-exact error seen this run, in units of the bound (with -s)."""
    with capsys.disabled():
        print(f"\ngenerated C vs exact: largest error {LARGEST['largest error']:.3g} of the bound")
