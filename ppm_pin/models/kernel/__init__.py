"""Compiled hot path of :class:`~ppm_pin.models.closed_chain.ClosedChainModel` (internal).

The per-state work of the reduced closed-chain dynamics (closure rows, warm-started Newton,
the dependent solve, ``S``, ``s``, ``M_u``, ``C_u``, forward and inverse dynamics and their
derivatives) is a few dozen small Pinocchio and linear-algebra calls; from Python each costs
~1-40 us of glue. The
C++ source beside this file (``closed_chain_kernel.cpp``) does the same computation on
Pinocchio's own C++ API (the headers and ``libpinocchio_default`` of the installed ``pin``
wheel; Eigen's headers from ``cmeel-eigen``), batches included, behind a small C ABI called
through :mod:`ctypes`.

**Build.** On first use the source is compiled with the system C++ compiler (``$CXX``, else
``c++``/``g++``/``clang++``) into the cache directory of :mod:`ppm_pin._cache_dir`
(``<cache>/kernel/<key>/closed_chain_kernel.so``; with the disk cache switched off the kernel
is not built), the key a hash of the source, the Pinocchio
version and prefix, the compiler's version and the flags. That takes about 3 min of CPU
once (Pinocchio's templates are heavy); later processes load the cached file. A cached file is
used only if a sidecar checksum file matches its bytes and it loads and answers the ABI
version; else it is rebuilt. No compiler, a failed compile or a failed load make every model
use the Python path, with one logged warning per process.

**Per model.** :func:`create` packs the tree (joint types, placements, inertias, armature,
gravity), the closures and couplings (same rows, same weights), the joint springs, the
independent/dependent index sets and the tolerances of
:mod:`ppm_pin.models.closed_chain` into one int and one float array; the kernel rebuilds the
Pinocchio model from them and the handle is checked against the Python model (mass matrix,
nonlinear effects, closure Jacobian and residual at a seeded state, to 1e-12 relative) before
it is trusted. A model with a joint type the kernel does not know gets no handle (Python path).

**Switch.** ``PPM_PIN_KERNEL=0`` (or ``off``, ``no``, ``false``) turns the kernel off for the
process (with the compiled closed forms of :mod:`ppm_pin.symbolic.compiled`: the switch, the
compiler search and the cache install are shared, :mod:`ppm_pin._build`);
``ClosedChainModel.use_kernel = False`` (class or instance) for one model.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ... import _build
from ..._build import KERNEL_SWITCH_ENV, enabled
from ..._cache_dir import cache_dir

__all__ = [
    "KERNEL_SWITCH_ENV",
    "Status",
    "enabled",
    "library",
    "create",
    "KernelHandle",
    "build_library",
]

_log = logging.getLogger(__name__)

_SOURCE = Path(__file__).with_name("closed_chain_kernel.cpp")
_ABI_VERSION = 5
_DEFINES = [
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
    "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
]
_FLAGS = ["-O2", "-DNDEBUG", "-std=c++17", "-shared", "-fPIC", "-Wno-deprecated-declarations"]


class Status:
    """Per-state status codes of the kernel (``closed_chain_kernel.cpp``)."""

    OK = 0
    NEWTON_FAILED = 1
    SINGULAR = 2
    BAD_INPUT = 3
    NOT_PD = 4
    EXCEPTION = 5
    NOT_FINITE = 6
    OUT_OF_BOX = 7
    UNSUPPORTED = 8


# Joint types the kernel rebuilds (Pinocchio short names -> the codes of read_spec).
_JOINT_CODES = {
    "JointModelRX": 0,
    "JointModelRY": 1,
    "JointModelRZ": 2,
    "JointModelRUBX": 3,
    "JointModelRUBY": 4,
    "JointModelRUBZ": 5,
    "JointModelPX": 6,
    "JointModelPY": 7,
    "JointModelPZ": 8,
    "JointModelRevoluteUnaligned": 9,
    "JointModelRevoluteUnboundedUnaligned": 10,
    "JointModelPrismaticUnaligned": 11,
    "JointModelFreeFlyer": 12,
    "JointModelSpherical": 13,
    "JointModelSphericalZYX": 14,
    "JointModelPlanar": 15,
    "JointModelTranslation": 16,
}
_AXIS_JOINTS = {9, 10, 11}
_CLOSURE_CODES = {"point": 0, "weld": 1, "axis": 2}
_CHECK_RTOL = 1e-12
_F64 = np.dtype(np.float64)

_lock = threading.Lock()
_state: dict[str, object] = {}  # "lib": the loaded library or None (failed), "warned": bool


def _prefix() -> Path:
    """The ``cmeel.prefix`` of the installed ``pin`` wheel (headers, ``libpinocchio_default``)."""
    here = Path(pin.__file__).resolve()
    for parent in here.parents:
        if parent.name == "cmeel.prefix":
            return parent
    raise FileNotFoundError(f"no cmeel.prefix above {here}")


def _compiler() -> str | None:
    return _build.compiler("c++")


def _compiler_version(cxx: str) -> str:
    return _build.compiler_version(cxx)


def _extension_flags() -> list[str]:
    """Flags that also make the library a CPython extension module, when the headers are there.

    Python's own headers (``sysconfig``'s include path) and numpy's (``numpy.get_include()``);
    without them the library is built for ctypes only and one-state calls go through ctypes.
    """
    flags = _build.extension_flags()
    return ["-DPPK_PYTHON_EXTENSION", *flags] if flags else []


def _command(cxx: str, prefix: Path, out: Path, extension: bool = True) -> list[str]:
    include = prefix / "include"
    return [
        cxx,
        *_FLAGS,
        *_DEFINES,
        *(_extension_flags() if extension else []),
        f"-I{include}",
        f"-I{include / 'eigen3'}",
        str(_SOURCE),
        "-o",
        str(out),
    ] + [f"-L{prefix / 'lib'}", "-lpinocchio_default", f"-Wl,-rpath,{prefix / 'lib'}"]


def _key(cxx: str, prefix: Path) -> str:
    h = hashlib.sha256()
    h.update(_SOURCE.read_bytes())
    flags = " ".join(_FLAGS + _DEFINES + _extension_flags())
    for part in (pin.__version__, np.__version__, str(prefix), _compiler_version(cxx), flags):
        h.update(part.encode())
    return h.hexdigest()[:24]


def _digest(path: Path) -> str:
    return _build.digest(path)


def _load(path: Path):
    lib = ctypes.CDLL(str(path))
    lib.ppk_abi_version.restype = ctypes.c_int
    if lib.ppk_abi_version() != _ABI_VERSION:
        raise OSError(f"{path}: ABI version {lib.ppk_abi_version()} != {_ABI_VERSION}")
    vp, lp, ip = ctypes.c_void_p, ctypes.c_long, ctypes.c_int
    lib.ppk_create.restype = vp
    lib.ppk_create.argtypes = [vp, vp]
    lib.ppk_destroy.restype = None
    lib.ppk_destroy.argtypes = [vp]
    lib.ppk_check.restype = ip
    lib.ppk_check.argtypes = [vp] * 7
    lib.ppk_reset_warm.restype = None
    lib.ppk_reset_warm.argtypes = [vp]
    lib.ppk_get_warm.restype = ip
    lib.ppk_get_warm.argtypes = [vp] * 5
    lib.ppk_set_warm.restype = None
    lib.ppk_set_warm.argtypes = [vp] * 5
    lib.ppk_assemble.restype = lp
    lib.ppk_assemble.argtypes = [vp, lp, vp, vp, vp, vp]
    lib.ppk_dynamics.restype = lp
    lib.ppk_dynamics.argtypes = [vp, lp, vp, vp, vp, vp, vp, vp]
    lib.ppk_dynamics_full.restype = ip
    lib.ppk_dynamics_full.argtypes = [vp] * 5
    lib.ppk_forward.restype = lp
    lib.ppk_forward.argtypes = [vp, lp, vp, vp, vp, vp, vp, vp]
    lib.ppk_inverse.restype = lp
    lib.ppk_inverse.argtypes = [vp, lp, vp, vp, vp, vp, vp, vp]
    lib.ppk_bind.restype = None
    lib.ppk_bind.argtypes = [vp, ip, vp, vp, vp, vp, vp, vp]
    lib.ppk_one.restype = ip
    lib.ppk_one.argtypes = [vp, ip]
    lib.ppk_set_box.restype = None
    lib.ppk_set_box.argtypes = [vp, vp, vp]
    lib.ppk_rk4_held.restype = lp
    lib.ppk_rk4_held.argtypes = [vp, lp, vp, vp, vp, vp, ctypes.c_double, lp, vp, vp, vp]
    for name in ("ppk_forward_derivatives", "ppk_inverse_derivatives"):
        fn = getattr(lib, name)
        fn.restype = lp
        fn.argtypes = [vp, lp, vp, vp, vp, vp, vp, vp, vp, vp]
    lib.ppk_bind3.restype = None
    lib.ppk_bind3.argtypes = [vp, ip, vp]
    return lib


def _load_extension(path: Path):
    """The library's CPython entry points (``one``), or None when it was built for ctypes only."""
    return _build.load_extension(
        "ppm_pin.models.kernel.closed_chain_kernel", path
    )  # PyInit_closed_chain_kernel


def extension():
    """The loaded library's CPython module (one-state calls without ctypes), or None."""
    if library() is None:
        return None
    return _state.get("ext")


def _compile(command: list[str]) -> None:
    _build.run_compiler(command)


def build_library(directory: Path | None = None, *, force: bool = False) -> Path:
    """Compile the kernel (or find it cached); return the path of the shared library.

    Raises ``OSError``/``subprocess.CalledProcessError``/``FileNotFoundError`` when it cannot be
    built (no compiler, no headers, a compile error).
    """
    cxx = _compiler()
    if cxx is None:
        raise FileNotFoundError("no C++ compiler found (set CXX, or install g++ or clang++)")
    prefix = _prefix()
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        raise FileNotFoundError(
            f"Eigen headers not found in {prefix / 'include' / 'eigen3'} (pip install cmeel-eigen)"
        )
    base = directory if directory is not None else cache_dir()
    if base is None:  # a build per process would cost minutes each time
        raise FileNotFoundError("the disk cache is switched off (PPM_PIN_CACHE), so the kernel is not built")
    folder = Path(base) / "kernel" / _key(cxx, prefix)
    start = time.perf_counter()

    def build(out: Path) -> None:
        _log.warning("compiling the closed-chain kernel (once, ~3 min of CPU) into %s", folder)
        try:
            _compile(_command(cxx, prefix, out))
        except subprocess.CalledProcessError as exc:
            if not _extension_flags():
                raise
            _log.warning(
                "the closed-chain kernel did not compile as a Python extension (%s); building it for ctypes only",
                (exc.stderr or "").strip().splitlines()[-1:] or exc,
            )
            _compile(_command(cxx, prefix, out, extension=False))
        _log.info("closed-chain kernel compiled in %.1f s", time.perf_counter() - start)

    return _build.install_cached(
        folder, "closed_chain_kernel.so", build, force=force, what="closed-chain kernel"
    )


def library():
    """The loaded kernel library, or None (kernel off, or it cannot be built: one warning)."""
    if not enabled():
        return None
    if "lib" in _state:
        return _state["lib"]
    with _lock:
        if "lib" in _state:
            return _state["lib"]
        lib = None
        lib_path: Path | None = None
        try:
            lib_path = build_library()
            try:
                lib = _load(lib_path)
            except OSError:
                _log.warning("the cached closed-chain kernel %s does not load; rebuilding it", lib_path)
                lib_path = build_library(force=True)
                lib = _load(lib_path)
        except (OSError, subprocess.SubprocessError, FileNotFoundError) as exc:
            detail = getattr(exc, "stderr", "") or str(exc)
            _log.warning(
                "the compiled closed-chain kernel is unavailable (%s); using the Python path",
                detail.strip().splitlines()[-1] if detail.strip() else type(exc).__name__,
            )
        _state["ext"] = _load_extension(lib_path) if lib is not None and lib_path is not None else None
        _state["lib"] = lib
        return lib


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


class KernelHandle:
    """One model's compiled kernel: preallocated buffers and the C calls (single and batched)."""

    def __init__(self, lib, handle: int, nq: int, nv: int, nx: int, nu: int, nd: int, m: int) -> None:
        self._lib = lib
        self._h = ctypes.c_void_p(handle)
        self.nq, self.nv, self.nx, self.nu, self.nd, self.m = nq, nv, nx, nu, nd, m
        self._status = ctypes.c_int(0)
        self._status_ref = ctypes.byref(self._status)
        # One-state buffers, bound once in the kernel (ppk_bind): a call passes the handle and
        # one int (ppk_one), ~0.3 us of ctypes instead of ~1.5 us for eight pointers.
        sizes = {
            "assemble": ((nx,), ((nq,),)),
            "dynamics": ((nx, nu), ((nu, nu), (nu,))),
            "forward": ((nx, nu, nu), ((nu,),)),
            "inverse": ((nx, nu, nu), ((nu,),)),
            "full": ((nq, nv), ((nu, nu), (nu,))),
            "forward_derivatives": ((nx, nu, nu), ((nu, nu),) * 3),
            "inverse_derivatives": ((nx, nu, nu), ((nu, nu),) * 3),
        }
        self._guess = np.empty(nq)
        self._one_fn = lib.ppk_one
        ext: Any = _state.get("ext")
        self.ext = None if ext is None else ext.one  # one(address, op, a, b, c, guess)
        self.ext_rk4 = None if ext is None else ext.rk4  # rk4(address, x0, u0, F, guess, h, n)
        self.ext_gaps = None if ext is None else ext.gaps  # gaps(address, q)
        self.address = handle
        self.op_codes = {op: code for code, op in enumerate(sizes)}  # assemble 0 ... inverse_derivatives 6
        # op -> (input buffers, output buffers, flags without guess, flags with guess, input
        # shapes of one state, input shapes of a batch of one)
        self._one: dict[str, tuple] = {}
        for code, (op, (ins, outs)) in enumerate(sizes.items()):
            bi = [np.empty(k) for k in ins]
            bo = [np.empty(k) for k in outs]
            pi = [_ptr(b) for b in bi] + [None] * (3 - len(bi))
            po = [_ptr(b) for b in bo] + [None] * (2 - len(bo))
            lib.ppk_bind(self._h, code, *pi, _ptr(self._guess), *po[:2])
            if len(po) > 2:  # the derivatives' third output
                lib.ppk_bind3(self._h, code, po[2])
            shapes = (tuple(b.shape for b in bi), tuple((1,) + b.shape for b in bi))
            self._one[op] = (bi, bo, code, code | 8, *shapes)

    def __del__(self) -> None:
        lib, h = getattr(self, "_lib", None), getattr(self, "_h", None)
        if lib is not None and h is not None and h.value:
            lib.ppk_destroy(h)

    def load_one(self, op: str, arrays) -> int:
        """Copy one state into ``op``'s buffers if ``arrays`` are exactly that: 1 (one state), 2 (a batch of one), 0 (no).

        "Exactly": float64 ndarrays of shapes ``(k,)`` each, or ``(1, k)`` each, as the op takes.
        """
        bi, _, _, _, one, batch1 = self._one[op]
        a0 = arrays[0]
        if type(a0) is not np.ndarray:
            return 0
        nd = a0.ndim
        if nd == 1:
            shapes = one
        elif nd == 2:
            shapes = batch1
        else:
            return 0
        if len(arrays) != len(bi):
            return 0
        for b, a, shape in zip(bi, arrays, shapes):
            if type(a) is not np.ndarray or a.dtype is not _F64 or a.shape != shape:
                return 0
            b[...] = a  # (1, k) into (k,): numpy drops the leading 1
        return nd

    def run_one(self, op: str, guess) -> tuple[int, tuple[np.ndarray, ...]]:
        """``op`` ("assemble", "dynamics", "forward", "inverse", "full") on the state :meth:`load_one` copied in: (status, copies of the outputs)."""
        _, bo, plain, guessed = self._one[op][:4]
        if guess is not None:
            self._guess[...] = guess
            plain = guessed
        status = self._one_fn(self._h, plain)
        if len(bo) == 1:
            return status, (bo[0].copy(),)
        return status, tuple(b.copy() for b in bo)

    box: Any = None
    """The object last given to :meth:`set_box` (the model's ``_kernel_box()``)."""

    def set_box(self, box) -> None:
        """The input box ``(lower, upper)`` on ``x``, or None: :meth:`rk4_held` stops a run whose
        stage leaves it, the CPython entry refuses a state outside it (status ``OUT_OF_BOX``)."""
        self.box = box
        if box is None:
            self._lib.ppk_set_box(self._h, None, None)
            return
        lo, hi = (np.ascontiguousarray(b, dtype=float).reshape(self.nx) for b in box)
        self._lib.ppk_set_box(self._h, _ptr(lo), _ptr(hi))  # copied by the kernel

    def rk4_held(self, x0, u0, F, guess, h: float, n: int, xs, us) -> tuple[int, int]:
        """RK4 with ``F`` held, ``n`` steps of ``h`` from each run's ``(x0, u0)`` (C-contiguous arrays)."""
        g = None if guess is None else _ptr(guess)
        done = self._lib.ppk_rk4_held(
            self._h, x0.shape[0], _ptr(x0), _ptr(u0), _ptr(F), g, h, n, _ptr(xs), _ptr(us), self._status_ref
        )
        return done, self._status.value

    # warm start -------------------------------------------------------------------------
    def reset_warm(self) -> None:
        self._lib.ppk_reset_warm(self._h)

    def get_warm(self):
        """``(x, q, P or None, K)`` of the kernel's last assembly, or None."""
        x, q = np.empty(self.nx), np.empty(self.nq)
        P, K = np.empty((self.nd, self.m)), np.empty((self.m, self.nv))
        got = self._lib.ppk_get_warm(self._h, _ptr(x), _ptr(q), _ptr(P), _ptr(K))
        if not got:
            return None
        return x, q, (P if got == 1 else None), K

    def set_warm(self, warm) -> None:
        if warm is None:
            self.reset_warm()
            return
        x, q, K = (np.ascontiguousarray(warm[i], dtype=float) for i in (0, 1, 3))
        P = None if warm[2] is None else np.ascontiguousarray(warm[2], dtype=float)
        self._lib.ppk_set_warm(self._h, _ptr(x), _ptr(q), None if P is None else _ptr(P), _ptr(K))

    # evaluation ---------------------------------------------------------------------------
    def check(self, q: np.ndarray, v: np.ndarray):
        M, nle = np.empty((self.nv, self.nv)), np.empty(self.nv)
        K, phi = np.empty((self.m, self.nv)), np.empty(self.m)
        st = self._lib.ppk_check(self._h, _ptr(q), _ptr(v), _ptr(M), _ptr(nle), _ptr(K), _ptr(phi))
        return st, M, nle, K, phi

    def assemble(self, x: np.ndarray, guess, out: np.ndarray) -> tuple[int, int]:
        n = x.shape[0]
        done = self._lib.ppk_assemble(
            self._h, n, _ptr(x), None if guess is None else _ptr(guess), _ptr(out), self._status_ref
        )
        return done, self._status.value

    def dynamics(self, x, u, guess, M, C) -> tuple[int, int]:
        n = x.shape[0]
        g = None if guess is None else _ptr(guess)
        done = self._lib.ppk_dynamics(self._h, n, _ptr(x), _ptr(u), g, _ptr(M), _ptr(C), self._status_ref)
        return done, self._status.value

    def dynamics_full(self, q, v) -> tuple[int, np.ndarray, np.ndarray]:
        M, C = np.empty((self.nu, self.nu)), np.empty(self.nu)
        st = self._lib.ppk_dynamics_full(self._h, _ptr(q), _ptr(v), _ptr(M), _ptr(C))
        return st, M, C

    def forward(self, x, u, F, guess, out) -> tuple[int, int]:
        n = x.shape[0]
        g = None if guess is None else _ptr(guess)
        done = self._lib.ppk_forward(self._h, n, _ptr(x), _ptr(u), _ptr(F), g, _ptr(out), self._status_ref)
        return done, self._status.value

    def inverse(self, x, u, ud, guess, out) -> tuple[int, int]:
        n = x.shape[0]
        g = None if guess is None else _ptr(guess)
        done = self._lib.ppk_inverse(self._h, n, _ptr(x), _ptr(u), _ptr(ud), g, _ptr(out), self._status_ref)
        return done, self._status.value

    def forward_derivatives(self, x, u, F, guess, dx, du, dF) -> tuple[int, int]:
        """``(du'/dx, du'/du, du'/dF)`` of n states into the (n, nu, nu) arrays ``dx``, ``du``, ``dF``."""
        n = x.shape[0]
        g = None if guess is None else _ptr(guess)
        done = self._lib.ppk_forward_derivatives(
            self._h, n, _ptr(x), _ptr(u), _ptr(F), g, _ptr(dx), _ptr(du), _ptr(dF), self._status_ref
        )
        return done, self._status.value

    def inverse_derivatives(self, x, u, ud, guess, dx, du, dud) -> tuple[int, int]:
        """``(dF/dx, dF/du, dF/du')`` of n states into the (n, nu, nu) arrays ``dx``, ``du``, ``dud``."""
        n = x.shape[0]
        g = None if guess is None else _ptr(guess)
        done = self._lib.ppk_inverse_derivatives(
            self._h, n, _ptr(x), _ptr(u), _ptr(ud), g, _ptr(dx), _ptr(du), _ptr(dud), self._status_ref
        )
        return done, self._status.value


def joint_code(joint) -> int | None:
    """The kernel's code of a Pinocchio joint model (None: a type the kernel does not rebuild)."""
    return _JOINT_CODES.get(joint.shortname())


def joint_axis(joint) -> np.ndarray:
    """The axis of an unaligned revolute/prismatic joint (zeros for the other types)."""
    code = joint_code(joint)
    return np.asarray(joint.extract().axis, dtype=float) if code in _AXIS_JOINTS else np.zeros(3)


CLOSURE_CODES = dict(_CLOSURE_CODES)
"""Closure type -> the kernel's code."""


def create(chain, ints: list[int], reals: list[float]) -> KernelHandle | None:
    """A checked kernel handle for a :class:`ClosedChainModel` from its packed description, or None.

    ``ints``/``reals`` are what :meth:`ClosedChainModel.kernel_spec` packs (tree, closures,
    couplings, springs, index sets, weights, tolerances, in the order ``read_spec`` reads them);
    the rebuilt model is checked against the Python one before the handle is returned.
    """
    lib = library()
    if lib is None:
        return None
    ia = np.array(ints, dtype=np.intc)
    ra = np.array(reals, dtype=float)
    raw = lib.ppk_create(_ptr(ia), _ptr(ra))
    if not raw:
        _log.warning("%s: the compiled kernel refused the model; Python path", chain.name)
        return None
    model = chain.model
    nd = model.nv - chain.nu if chain.closure_set.n_rows else 0
    handle = KernelHandle(lib, raw, model.nq, model.nv, chain.nx, chain.nu, nd, chain.closure_set.n_rows)
    if not _self_check(chain, handle):
        return None
    return handle


def _self_check(chain, handle: KernelHandle) -> bool:
    """The rebuilt model equals the Python one at a seeded state (M, nle, K, phi to 1e-12 relative)."""
    model = chain.model
    rng = np.random.default_rng(7)
    q = pin.integrate(model, chain.q_reference, rng.uniform(-0.3, 0.3, model.nv))
    v = rng.uniform(-1.0, 1.0, model.nv)
    st, M, nle, K, phi = handle.check(np.ascontiguousarray(q), v)
    data = model.createData()
    pin.computeAllTerms(model, data, q, v)
    M_ref = np.triu(data.M) + np.triu(data.M, 1).T
    pin.computeJointJacobians(model, data, q)
    K_ref = np.zeros((chain.closure_set.n_rows, model.nv))
    phi_ref = np.zeros(chain.closure_set.n_rows)
    chain.closure_set.residual_and_jacobian(model, data, q, K_ref, phi_ref)
    pairs = (("M", M, M_ref), ("nle", nle, data.nle), ("K", K, K_ref), ("phi", phi, phi_ref))
    for name, got, ref in pairs:
        scale = max(1.0, float(np.max(np.abs(ref)))) if ref.size else 1.0
        if st != Status.OK or (ref.size and float(np.max(np.abs(got - ref))) > _CHECK_RTOL * scale):
            _log.warning(
                "%s: the compiled kernel's %s differs from the Python model's at a check state; Python path",
                chain.name,
                name,
            )
            return False
    return True
