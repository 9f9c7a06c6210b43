"""Benchmark rows of the derivatives: the closed forms' analytical derivatives and Pinocchio's anchor.

Rows (keys in brackets), on the same seeded states as every other row:

- ``forward_dynamics_derivatives`` and ``inverse_dynamics_derivatives`` of the derived closed
  form, vectorised per state [``derived_forward_derivatives_vectorised``,
  ``derived_inverse_derivatives_vectorised``] and one checked call from Python
  [``derived_forward_derivatives_one_state``]; the target is at most 3x the dynamics they
  differentiate (``derived_forward_vectorised`` in the same run: compare the ratio column);
- Pinocchio's own ``aba`` and ``computeABADerivatives`` on the mechanism's open tree, one call
  per state [``pinocchio_aba``, ``pinocchio_aba_derivatives``]: the cost ratio of analytical
  derivatives that Pinocchio itself reaches (about 1.5-2x).

Checks before timing: the closed form's derivatives against central finite differences of
the **Pinocchio** reference (``ReferenceModel.forward_dynamics``/``inverse_dynamics``, an
independent route: numerical, not symbolic, and another model); ABA's ``dqdd/dtau`` against
the inverse of ``crba``.
"""

from __future__ import annotations

import numpy as np

from ..models import finite_differences
from .core import BenchContext, Case, Check, Prepared, Target, batched, per_state, rel_error

__all__: list[str] = []

_DERIVATIVE_FD_RTOL = 1e-6
"""Analytical derivatives vs central differences of the Pinocchio reference (truncation near the
singular edge of the box, see :mod:`ppm_pin.models.finite_differences`)."""
_ABA_MINV_RTOL = 1e-9
"""``computeABADerivatives``' ``dqdd/dtau`` vs ``inv(crba)`` (relative to the largest entry)."""


def _blocks_error(got, want) -> float:
    return max(rel_error(g, w) for g, w in zip(got, want))


def _forward_vectorised(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    got = model.forward_dynamics_derivatives(s.q_big, s.qd_big, s.F_big)
    k = s.q.shape[0]
    fd = finite_differences.forward_dynamics_derivatives(ctx.reference, s.q, s.qd, s.F)
    check = Check(
        f"dqdd/dq, dqdd/dqd, dqdd/dF vs central differences of Pinocchio's forward dynamics, "
        f"first {k} states (relative)",
        _blocks_error([g[:k] for g in got], fd),
        _DERIVATIVE_FD_RTOL,
    )
    return batched(ctx, check, model.forward_dynamics_derivatives, s.q_big, s.qd_big, s.F_big)


def _inverse_vectorised(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    qdd_big = model.forward_dynamics(s.q_big, s.qd_big, s.F_big)
    got = model.inverse_dynamics_derivatives(s.q_big, s.qd_big, qdd_big)
    k = s.q.shape[0]
    fd = finite_differences.inverse_dynamics_derivatives(ctx.reference, s.q, s.qd, qdd_big[:k])
    check = Check(
        f"dF/dq, dF/dqd, dF/dqdd vs central differences of Pinocchio's inverse dynamics, "
        f"first {k} states (relative)",
        _blocks_error([g[:k] for g in got], fd),
        _DERIVATIVE_FD_RTOL,
    )
    return batched(ctx, check, model.inverse_dynamics_derivatives, s.q_big, s.qd_big, qdd_big)


def _forward_one(ctx: BenchContext, numpy: bool = False) -> Prepared:
    model, s = ctx.derived(numpy), ctx.states
    jobs = list(zip(s.q, s.qd, s.F))
    out, run = per_state(model.forward_dynamics_derivatives, jobs)
    fd = finite_differences.forward_dynamics_derivatives(ctx.reference, s.q, s.qd, s.F)
    got = [np.array([o[i] for o in out]) for i in range(3)]
    check = Check(
        "one-state derivatives vs central differences of Pinocchio's forward dynamics (relative)",
        _blocks_error(got, fd),
        _DERIVATIVE_FD_RTOL,
    )
    return Prepared(run, len(jobs), len(jobs), check)


def _aba_jobs(ctx: BenchContext):
    ref, s = ctx.reference, ctx.states
    full = [ref.full_state(q, qd) for q, qd in zip(s.q, s.qd)]
    taus = []
    for F in s.F:
        tau = np.zeros(ref.model.nv)
        tau[ref.actuated_velocity_indices] = F
        taus.append(tau)
    return [(q, v, tau) for (q, v), tau in zip(full, taus)]


def _aba(ctx: BenchContext, derivatives: bool) -> Prepared:
    import pinocchio as pin

    ref = ctx.reference
    model, data = ref.model, ref.data
    jobs = _aba_jobs(ctx)
    errors = []
    for q, v, tau in jobs:
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        if derivatives:
            minv = np.asarray(pin.computeABADerivatives(model, data, q, v, tau)[2])
            errors.append(rel_error(minv, np.linalg.inv(M)))
        else:
            a = pin.aba(model, data, q, v, tau)
            rhs = tau - pin.nonLinearEffects(model, data, q, v)
            errors.append(rel_error(a, np.linalg.solve(M, rhs)))
    what = "dqdd/dtau vs inv(crba)" if derivatives else "aba vs crba solve of (tau - nle)"
    check = Check(f"{what} on the open tree (relative)", max(errors), _ABA_MINV_RTOL)
    fn = pin.computeABADerivatives if derivatives else pin.aba

    def run():
        for q, v, tau in jobs:
            fn(model, data, q, v, tau)

    return Prepared(run, len(jobs), len(jobs), check)


def _derivative_cases() -> list[Case]:
    """The derivative rows, in table order."""
    return [
        Case("pinocchio_aba", "pin.aba, open tree (derivatives anchor)", "call", lambda c: _aba(c, False)),
        Case(
            "pinocchio_aba_derivatives",
            "pin.computeABADerivatives, open tree",
            "call",
            lambda c: _aba(c, True),
        ),
        Case(
            "derived_forward_derivatives_vectorised",
            "derived closed form, vectorised forward_dynamics_derivatives()",
            "state",
            _forward_vectorised,
            target=Target(
                60.0,
                "< 60 ns per state (3x the 20 ns forward_dynamics target; see its ratio in this run)",
                "one C loop (the compiled module): per state ~45 flops and 2 divisions, the input and "
                "result tests, 12 stores into 3 fresh arrays (their page faults ~3 ns); the numpy row: 57 "
                "ufunc passes per block of 8192 states",
            ),
        ),
        Case(
            "derived_forward_derivatives_vectorised_numpy",
            "derived closed form, vectorised forward_dynamics_derivatives(), numpy path (compiled off)",
            "state",
            lambda c: _forward_vectorised(c, numpy=True),
        ),
        Case(
            "derived_inverse_derivatives_vectorised",
            "derived closed form, vectorised inverse_dynamics_derivatives()",
            "state",
            _inverse_vectorised,
        ),
        Case(
            "derived_forward_derivatives_one_state",
            "derived closed form, one state, checked forward_dynamics_derivatives()",
            "state",
            _forward_one,
        ),
        Case(
            "derived_forward_derivatives_one_state_numpy",
            "derived closed form, one state, checked forward_dynamics_derivatives(), math path (compiled off)",
            "state",
            lambda c: _forward_one(c, numpy=True),
        ),
    ]
