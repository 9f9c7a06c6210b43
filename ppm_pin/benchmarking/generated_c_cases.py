"""Rows of the generated C (:mod:`ppm_pin.paper.symbolic.codegen`), compiled with ``cc -O2`` and called via ctypes.

One call per state and batched; checked against Pinocchio and against the generated numpy kernels.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess

import numpy as np

from .core import REFERENCE_RTOL, BenchContext, Check, Prepared, Unavailable, _mc_error, rel_error

_C_RTOL = 1e-12
"""Generated C against the generated numpy kernels (same expressions, different compilers)."""

__all__: list[str] = []


def _c_library(ctx: BenchContext):
    def build():
        try:
            from ..paper.symbolic.codegen import parameter_array, write_c_sources
        except ImportError as exc:
            raise Unavailable(f"ppm_pin.paper.symbolic.codegen is not available ({exc})") from exc
        cc = shutil.which("cc") or shutil.which("gcc")
        if cc is None:
            raise Unavailable("no C compiler (cc) on PATH")
        src = [p for p in write_c_sources(ctx.tmpdir / "c") if p.suffix == ".c"][0]
        so = ctx.tmpdir / "c" / "libppm_dynamics.so"
        proc = subprocess.run(
            [cc, "-O2", "-shared", "-fPIC", "-o", str(so), str(src), "-lm"], capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise Unavailable(f"compiling the generated C failed: {proc.stderr.strip()[:300]}")
        lib = ctypes.CDLL(str(so))
        vp = ctypes.c_void_p
        lib.ppm_dynamics.restype = ctypes.c_int
        lib.ppm_dynamics.argtypes = [vp, vp, vp, vp, vp]
        lib.ppm_dynamics_batch.restype = ctypes.c_long
        lib.ppm_dynamics_batch.argtypes = [vp, ctypes.c_long, vp, vp, vp, vp]
        p = np.ascontiguousarray(parameter_array(ctx.params), dtype=float)
        return lib, p

    return ctx.cached("c_library", build)


def _addr(a: np.ndarray) -> int:
    return a.ctypes.data


def _c_one(ctx: BenchContext) -> Prepared:
    lib, p = _c_library(ctx)
    s = ctx.states
    n = s.q.shape[0]
    q, qd = np.ascontiguousarray(s.q), np.ascontiguousarray(s.qd)
    M, C = np.empty((n, 4)), np.empty((n, 2))
    fn = lib.ppm_dynamics
    pp = _addr(p)
    # Pointers to each state's rows, computed once: the timed loop is one ctypes call per state.
    jobs = [
        (pp, _addr(q) + 16 * k, _addr(qd) + 16 * k, _addr(M) + 32 * k, _addr(C) + 16 * k) for k in range(n)
    ]
    codes = [fn(*j) for j in jobs]
    err = _mc_error(ctx, M.reshape(n, 2, 2), C) if not any(codes) else math.inf
    check = Check("ppm_dynamics M, C vs Pinocchio (relative)", err, REFERENCE_RTOL)
    keep = (q, qd, M, C, p)  # the pointers above point into these

    def run(keep=keep):
        for j in jobs:
            fn(*j)

    return Prepared(run, n, n, check)


def _c_batched(ctx: BenchContext) -> Prepared:
    lib, p = _c_library(ctx)
    s = ctx.states
    n = s.q_big.shape[0]
    q, qd = np.ascontiguousarray(s.q_big), np.ascontiguousarray(s.qd_big)
    M, C = np.empty((n, 4)), np.empty((n, 2))
    args = (_addr(p), n, _addr(q), _addr(qd), _addr(M), _addr(C))
    failed = lib.ppm_dynamics_batch(*args)
    M_py, C_py = ctx.derived().dynamics(q, qd)
    err = max(rel_error(M.reshape(n, 2, 2), M_py), rel_error(C, C_py)) if failed == 0 else math.inf
    k = s.q.shape[0]
    err = max(err / _C_RTOL * REFERENCE_RTOL, _mc_error(ctx, M[:k].reshape(k, 2, 2), C[:k]))
    check = Check(
        f"ppm_dynamics_batch vs the numpy kernels on all {n} states (scaled by {_C_RTOL:g} -> "
        f"{REFERENCE_RTOL:g}) and vs Pinocchio on the first {k} (relative)",
        err,
        REFERENCE_RTOL,
    )
    keep = (q, qd, M, C, p)
    fn = lib.ppm_dynamics_batch
    calls = ctx.config.batch_calls

    def run(keep=keep):
        for _ in range(calls):
            fn(*args)

    return Prepared(run, calls * n, calls * n, check)
