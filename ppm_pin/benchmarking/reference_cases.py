"""Rows of the Pinocchio reference: the anchor and :class:`~ppm_pin.ReferenceModel`'s queries.

- ``pin.constraintDynamics`` on the closed chain, called directly on the reference model's
  Pinocchio model/data/constraints with consistent full states (the anchor, ratio 1);
- ``ReferenceModel``: ``mass_matrix`` + ``bias``, ``dynamics`` (one pass), ``forward_dynamics``,
  ``inverse_dynamics``, each checked against the derived closed form or the reduced route;

The ``ReferenceModel`` rows measure its one route, the compiled core :mod:`ppm_pin.models._chain`.
"""

from __future__ import annotations

import numpy as np

from ..models.pinocchio_constraints import pinocchio_constraints
from .core import REFERENCE_RTOL, BenchContext, BenchStates, Check, Prepared, per_state, rel_error

__all__: list[str] = []


def _constraint_dynamics(ctx: BenchContext) -> Prepared:
    import pinocchio as pin

    ref, s = ctx.reference, ctx.states
    model, data = ref.model, ref.data
    cms, cds, prox, _ = pinocchio_constraints(ref)
    act = ref.actuated_velocity_indices
    full = [ref.full_state(q, qd) for q, qd in zip(s.q, s.qd)]
    taus = []
    for F in s.F:
        tau = np.zeros(model.nv)
        tau[act] = F
        taus.append(tau)
    jobs = [(q, v, tau) for (q, v), tau in zip(full, taus)]
    qdd = np.array(
        [pin.constraintDynamics(model, data, q, v, tau, cms, cds, prox)[act] for q, v, tau in jobs]
    )
    check = Check(
        "actuated accelerations vs M^-1 (F - C) of the reduced route (relative)",
        rel_error(qdd, ctx.qdd_ref),
        REFERENCE_RTOL,
    )

    def run():
        for q, v, tau in jobs:
            pin.constraintDynamics(model, data, q, v, tau, cms, cds, prox)

    return Prepared(run, len(jobs), len(jobs), check)


def _reference_mass_bias(ctx: BenchContext) -> Prepared:
    ref, s = ctx.reference, ctx.states
    derived = ctx.derived()
    pairs = list(zip(s.q, s.qd))
    M = np.array([ref.mass_matrix(q) for q, _ in pairs])
    C = np.array([ref.bias(q, qd) for q, qd in pairs])
    check = Check(
        "M, C vs the derived closed form (relative)", _mc_error_against(derived, s, M, C), REFERENCE_RTOL
    )

    def run():
        for q, qd in pairs:
            ref.mass_matrix(q)
            ref.bias(q, qd)

    return Prepared(run, len(pairs), len(pairs), check)


def _mc_error_against(model, s: BenchStates, M, C) -> float:
    M_d, C_d = model.dynamics(s.q, s.qd)
    return max(rel_error(M, M_d), rel_error(C, C_d))


def _reference_dynamics(ctx: BenchContext) -> Prepared:
    ref, s = ctx.reference, ctx.states
    pairs = list(zip(s.q, s.qd))
    out, run = per_state(ref.dynamics, pairs)
    M, C = np.array([o[0] for o in out]), np.array([o[1] for o in out])
    check = Check(
        "M, C vs the derived closed form (relative)",
        _mc_error_against(ctx.derived(), s, M, C),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(pairs), len(pairs), check)


def _reference_forward(ctx: BenchContext) -> Prepared:
    ref, s = ctx.reference, ctx.states
    jobs = list(zip(s.q, s.qd, s.F))
    out, run = per_state(ref.forward_dynamics, jobs)
    check = Check(
        "qdd vs M^-1 (F - C) of the reduced route (relative)",
        rel_error(np.array(out), ctx.qdd_ref),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(jobs), len(jobs), check)


def _reference_inverse(ctx: BenchContext) -> Prepared:
    ref, s = ctx.reference, ctx.states
    jobs = list(zip(s.q, s.qd, ctx.qdd_ref))
    out, run = per_state(ref.inverse_dynamics, jobs)
    check = Check(
        "F of inverse dynamics at qdd = M^-1 (F - C) vs F (relative)",
        rel_error(np.array(out), s.F),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(jobs), len(jobs), check)
