"""Rows of MuJoCo (optional peer): ``mj_forward`` at default and stiffest constraint settings.

MuJoCo's closures are soft, so the check is an acceleration tolerance measured against the exact
closed chain, not agreement to round-off.
"""

from __future__ import annotations

import numpy as np

from ..errors import OptionalDependencyError
from .core import BenchContext, Check, Prepared, Unavailable, _rows_rel_error

_MUJOCO_DEFAULT_RTOL = 0.2
"""Acceptable acceleration error of MuJoCo's default soft closures (measured: about 1e-1)."""
_MUJOCO_STIFFEST_RTOL = 2e-3
"""Acceptable acceleration error at MuJoCo's stiffest impedance (measured: about 1e-3)."""

__all__ = ["mujoco"]


def mujoco(ctx: BenchContext, stiffest: bool) -> Prepared:
    if not ctx.config.mujoco:
        raise Unavailable("MuJoCo rows switched off (--no-mujoco)")
    from ..paper.models.mujoco_model import MujocoModel, import_mujoco

    try:
        mj_model = MujocoModel.stiffest(ctx.params) if stiffest else MujocoModel(ctx.params)
    except OptionalDependencyError as exc:
        raise Unavailable(str(exc)) from exc
    mujoco = import_mujoco()
    s = ctx.states
    qdd = mj_model.forward_dynamics(s.q, s.qd, s.F)
    rel = _rows_rel_error(qdd, ctx.qdd_ref)
    tol = _MUJOCO_STIFFEST_RTOL if stiffest else _MUJOCO_DEFAULT_RTOL
    check = Check(
        "slider accelerations vs the exact closed chain, max over states of |a - a_ref| / |a_ref| "
        "(soft constraints)",
        float(np.max(rel)),
        tol,
    )
    m, d = mj_model.model, mj_model.data
    jobs = []
    for q, qd, F in zip(s.q, s.qd, s.F):
        mj_model.set_state(q, qd, F)
        jobs.append((d.qpos.copy(), d.qvel.copy(), d.qfrc_applied.copy()))
    forward = mujoco.mj_forward

    def run():
        # Writing the state is part of the call, as for constraintDynamics(q, v, tau).
        for qpos, qvel, qfrc in jobs:
            d.qpos[:] = qpos
            d.qvel[:] = qvel
            d.qfrc_applied[:] = qfrc
            forward(m, d)

    extra = {
        "mujoco_version": mj_model.version,
        "solref": list(mj_model.solref),
        "solimp": list(mj_model.solimp),
        "acceleration_rel_error_median": float(np.median(rel)),
        "acceleration_rel_error_max": float(np.max(rel)),
    }
    return Prepared(run, len(jobs), len(jobs), check, extra)
