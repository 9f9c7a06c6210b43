"""Cost per state of the closed-form models against the Pinocchio reference, measured in one run.

Checks first (derived model vs ``ReferenceModel`` to 1e-10 relative, fast path
vs vectorised path), then times, with its own protocol (best of ``repeat``
rounds, unlike the round-robin medians of :func:`~ppm_pin.benchmarking.run_benchmarks`):

- vectorised ``dynamics(q, qd)`` (M and C, input checks included) of the derived
  and the printed models over ``n`` states, and the bare generated numpy kernel on
  whole arrays (no blocks; its time swings 8-25 ns with the allocator's state, one
  reason ``dynamics`` works in cache-sized blocks);
- the unchecked single-state ``fast_dynamics`` (``math`` module);
- the generated C (batched) when a C compiler is present;
- ``ReferenceModel.dynamics`` per state over a smaller batch.

Targets: vectorised < 20 ns per state over 1e5 states, single state < 2 us.
``ppm-pin bench --closed-form-detail`` adds this to the benchmark report;
``python benchmarks/bench_closed_form.py`` prints it.
"""

from __future__ import annotations

import ctypes
import logging
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from ..errors import ValidationError
from ..paper.models.reference import ReferenceModel
from ..paper.parameters import Parameters
from ..paper.symbolic import derived_model, paper_model
from ..paper.symbolic.codegen import parameter_array, write_c_sources

__all__ = ["closed_form_detail"]

logger = logging.getLogger(__name__)

_AGREEMENT_RTOL = 1e-10
"""Largest relative difference of the derived model from Pinocchio before anything is timed."""
_VECTOR_TARGET_NS = 20.0
"""Target per state [ns] of the vectorised derived ``dynamics`` over 1e5 states."""
_SINGLE_TARGET_NS = 2000.0
"""Target per state [ns] of the unchecked single-state ``fast_dynamics``."""


def _states(n: int, seed: int, params):
    rng = np.random.default_rng(seed)
    q = np.column_stack(
        [rng.uniform(params.d1_min, params.d1_max, n), rng.uniform(params.d3_min, params.d3_max, n)]
    )
    return q, rng.uniform(-0.5, 0.5, (n, 2))


def _best(fn, repeat: int, number: int) -> float:
    """Best mean time of one call [s] over ``repeat`` rounds of ``number`` calls."""
    fn()  # warm-up: caches, allocator
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def _compile_c(tmp: Path):
    cc = shutil.which("cc")
    if cc is None:
        return None
    src = [p for p in write_c_sources(tmp) if p.suffix == ".c"][0]
    so = tmp / "libppm.so"
    proc = subprocess.run(
        [cc, "-O2", "-shared", "-fPIC", "-o", str(so), str(src), "-lm"], capture_output=True, text=True
    )
    if proc.returncode != 0:
        logger.warning("generated C row skipped: compiling failed: %s", proc.stderr.strip()[:300])
        return None
    lib = ctypes.CDLL(str(so))
    D = ctypes.POINTER(ctypes.c_double)
    lib.ppm_dynamics_batch.restype = ctypes.c_long
    lib.ppm_dynamics_batch.argtypes = [D, ctypes.c_long, D, D, D, D]
    return lib, D


def closed_form_detail(n: int = 100_000, repeat: int = 7, n_reference: int = 200, seed: int = 0) -> dict:
    """Check, then time; returns per-state times [ns] and ratios measured in this run.

    Args:
        n: States of the vectorised batch.
        repeat: Timing rounds (the best is kept).
        n_reference: States of the ``ReferenceModel.dynamics`` row (a Python loop).
        seed: Seed of the states.

    Returns:
        ``{"n", "agreement_with_pinocchio", "per_state_ns", "speedup_vs_pinocchio", "targets"}``.

    Raises:
        ValidationError: the derived model disagrees with Pinocchio, a fast path with its vectorised
            path, or the generated C with Python (nothing is timed then).
    """
    params = Parameters.paper()
    ref = ReferenceModel(params)
    derived, paper = derived_model(params), paper_model(params)
    q, qd = _states(n, seed, params)

    # Checks before the clock counts.
    qr, qdr = q[:n_reference], qd[:n_reference]
    M_ref, C_ref = ref.dynamics(qr, qdr)
    M_d, C_d = derived.dynamics(qr, qdr)
    err_M = float(np.max(np.abs(M_d - M_ref) / np.abs(M_ref)))
    # Relative to the batch's largest |C|: where d1dot ~ d3dot, C cancels and the reference's
    # round-off (~1e-17 N) dominates an elementwise ratio.
    err_C = float(np.max(np.abs(C_d - C_ref)) / np.max(np.abs(C_ref)))
    if not (err_M < _AGREEMENT_RTOL and err_C < _AGREEMENT_RTOL):
        raise ValidationError(
            f"derived model disagrees with Pinocchio: rel. err. M {err_M:.2e}, C {err_C:.2e} "
            f"(allowed {_AGREEMENT_RTOL:g})"
        )
    one = tuple(float(x) for x in (*q[0], *qd[0]))
    for model in (derived, paper):
        M, C = model.dynamics(q[:1], qd[:1])
        batch = np.concatenate([M.reshape(4), C.reshape(2)])
        if not np.allclose(model.fast_dynamics(*one), batch, rtol=1e-14):
            raise ValidationError(f"{model.name}: fast path disagrees with the vectorised path")

    results: dict = {"n": n, "agreement_with_pinocchio": {"M_rel": err_M, "C_rel": err_C}}
    per_state = {}
    d1, d3, d1d, d3d = (np.ascontiguousarray(x) for x in (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1]))
    for model in (derived, paper):  # discarded round: whichever whole-array kernel runs first pays
        _best(lambda k=model.kernels.both: k(d1, d3, d1d, d3d), 2, 10)  # ~2x for the allocator's warm-up
    for model in (derived, paper):
        per_state[f"{model.name} dynamics (checked, vectorised)"] = (
            _best(lambda m=model: m.dynamics(q, qd), repeat, 10) / n
        )
        k = model.kernels.both
        per_state[f"{model.name} bare numpy kernel (whole arrays)"] = (
            _best(lambda k=k: k(d1, d3, d1d, d3d), repeat, 10) / n
        )
        per_state[f"{model.name} fast_dynamics (one state, unchecked)"] = _best(
            lambda m=model: m.fast_dynamics(*one), repeat, 20_000
        )
        per_state[f"{model.name} dynamics (one state, checked)"] = _best(
            lambda m=model: m.dynamics(q[0], qd[0]), repeat, 2_000
        )
    with tempfile.TemporaryDirectory() as tmp:
        compiled = _compile_c(Path(tmp))
        if compiled is not None:
            lib, D = compiled
            p = np.array(parameter_array(params))
            M, C = np.empty((n, 4)), np.empty((n, 2))
            args = [a.ctypes.data_as(D) for a in (p, q, qd, M, C)]
            failed = lib.ppm_dynamics_batch(args[0], n, *args[1:])
            if failed != 0 or not np.allclose(M.reshape(n, 2, 2), derived.mass_matrix(q), rtol=1e-12):
                raise ValidationError(f"generated C disagrees with Python ({failed} states failed)")
            per_state["derived generated C (batched, via ctypes)"] = (
                _best(lambda: lib.ppm_dynamics_batch(args[0], n, *args[1:]), repeat, 10) / n
            )
    per_state["pinocchio ReferenceModel.dynamics"] = _best(lambda: ref.dynamics(qr, qdr), 3, 1) / n_reference
    reference = per_state["pinocchio ReferenceModel.dynamics"]
    results["per_state_ns"] = {k: v * 1e9 for k, v in per_state.items()}
    results["speedup_vs_pinocchio"] = {k: reference / v for k, v in per_state.items()}
    results["targets"] = {
        "vectorised_ns": _VECTOR_TARGET_NS,
        "single_state_ns": _SINGLE_TARGET_NS,
        "derived_vectorised_ok": results["per_state_ns"]["derived dynamics (checked, vectorised)"]
        < _VECTOR_TARGET_NS,
        "derived_single_ok": results["per_state_ns"]["derived fast_dynamics (one state, unchecked)"]
        < _SINGLE_TARGET_NS,
    }
    return results
