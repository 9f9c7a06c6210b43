"""Rows of the derived closed form (:mod:`ppm_pin.paper.symbolic`), each checked against Pinocchio first.

One state from Python (unchecked ``fast_dynamics``; the checked ``dynamics``, ``forward_dynamics`` and
``inverse_dynamics``), and the vectorised ``dynamics``, ``forward_dynamics`` and ``inverse_dynamics`` per
state; each checked row through the compiled route (:mod:`ppm_pin.paper.symbolic.compiled`) where it is
available, and with ``numpy=True`` through the numpy and ``math``-module paths (``*_numpy`` rows).
"""

from __future__ import annotations

import math

import numpy as np

from .core import REFERENCE_RTOL, BenchContext, Check, Prepared, _mc_error, batched, per_state, rel_error

__all__: list[str] = []


def _derived_fast_one(ctx: BenchContext) -> Prepared:
    model, s = ctx.derived(), ctx.states
    fast = model.fast_dynamics
    rows = [tuple(float(x) for x in (*q, *qd)) for q, qd in zip(s.q, s.qd)]
    out, run = per_state(fast, rows)
    vals = np.array(out)
    check = Check(
        "fast_dynamics M, C vs Pinocchio (relative)",
        _mc_error(ctx, vals[:, :4].reshape(-1, 2, 2), vals[:, 4:]),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(rows), len(rows), check)


def _derived_checked_one(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    pairs = list(zip(s.q, s.qd))
    out, run = per_state(model.dynamics, pairs)
    check = Check(
        "dynamics M, C vs Pinocchio (relative)",
        _mc_error(ctx, np.array([o[0] for o in out]), np.array([o[1] for o in out])),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(pairs), len(pairs), check)


def _derived_checked_forward_one(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    jobs = list(zip(s.q, s.qd, s.F))
    out, run = per_state(model.forward_dynamics, jobs)
    check = Check(
        "forward_dynamics qdd vs Pinocchio (relative)", rel_error(np.array(out), ctx.qdd_ref), REFERENCE_RTOL
    )
    return Prepared(run, len(jobs), len(jobs), check)


def _derived_checked_inverse_one(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    jobs = list(zip(s.q, s.qd, ctx.qdd_ref))
    out, run = per_state(model.inverse_dynamics, jobs)
    check = Check(
        "inverse_dynamics F of Pinocchio's qdd vs the F it came from (relative)",
        rel_error(np.array(out), s.F),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(jobs), len(jobs), check)


def _derived_vectorised(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    M, C = model.dynamics(s.q_big, s.qd_big)
    k = s.q.shape[0]
    err = _mc_error(ctx, M[:k], C[:k]) if np.all(np.isfinite(M)) and np.all(np.isfinite(C)) else math.inf
    check = Check(
        f"M, C vs Pinocchio on the first {k} states, all {len(s.q_big)} finite (relative)",
        err,
        REFERENCE_RTOL,
    )
    return batched(ctx, check, model.dynamics, s.q_big, s.qd_big)


def _derived_forward_vectorised(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    qdd = model.forward_dynamics(s.q_big, s.qd_big, s.F_big)
    k = s.q.shape[0]
    check = Check(
        f"qdd vs Pinocchio on the first {k} states (relative)",
        rel_error(qdd[:k], ctx.qdd_ref),
        REFERENCE_RTOL,
    )
    return batched(ctx, check, model.forward_dynamics, s.q_big, s.qd_big, s.F_big)


def _derived_inverse_vectorised(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    k = s.q.shape[0]
    # Pinocchio's accelerations for the first k states, the model's own for the rest
    qdd = np.concatenate([ctx.qdd_ref, model.forward_dynamics(s.q_big[k:], s.qd_big[k:], s.F_big[k:])])
    F = model.inverse_dynamics(s.q_big, s.qd_big, qdd)
    check = Check(
        f"F of Pinocchio's qdd vs the F it came from on the first {k} states, "
        f"all {len(s.q_big)} round trips (relative)",
        max(rel_error(F[:k], s.F), rel_error(F, s.F_big)),
        REFERENCE_RTOL,
    )
    return batched(ctx, check, model.inverse_dynamics, s.q_big, s.qd_big, qdd)
