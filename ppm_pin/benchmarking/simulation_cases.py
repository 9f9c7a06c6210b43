"""Rows of the paper's protocol in closed loop (0.2 s, 2 kHz control, 20 kHz RK4).

With the Pinocchio plant (one call of the compiled core per control period, or one per RK4
stage) and the closed-form plant, checked against the Pinocchio-plant run.
"""

from __future__ import annotations

import math

import numpy as np

from ..paper.control.rig import paper_controller
from .core import BenchContext, Check, Prepared

_PLANT_AGREEMENT_ATOL = 1e-9
"""Largest |q| difference [m] between the closed-form-plant and Pinocchio-plant closed loops."""
CLOSURE_ATOL = 1e-12
"""Largest loop-closure gap [m] of the Pinocchio plant during the simulation."""

__all__ = ["CLOSURE_ATOL"]


def _paper_simulation(ctx: BenchContext, plant_kind: str):
    """(runner, result) of the paper protocol with the Pinocchio or the closed-form plant."""
    from ..control import Plant, simulate
    from ..paper.control import paper_move
    from ..paper.control.rig import PAPER_ENCODER

    trajectory = paper_move(ctx.params)
    controller = paper_controller(ctx.approval())
    plant_model = {
        "pinocchio": lambda: ctx.reference,
        "pinocchio_stages": lambda: ctx.reference,
        "closed_form": ctx.derived,
    }[plant_kind]()
    plant = Plant(plant_model, held_periods=plant_kind != "pinocchio_stages")
    horizon = ctx.config.horizon

    def run():
        return simulate(trajectory, controller, plant, horizon=horizon, encoder=PAPER_ENCODER)

    return run, ctx.cached(f"simulation_{plant_kind}", run)


def _stage_evaluations(result) -> int:
    """Plant evaluations of one run: 4 RK4 stages per plant step."""
    steps = int(round(result.t_control.size * result.plant_rate / result.control_rate))
    return 4 * steps * result.n_runs


def _simulation_pinocchio(ctx: BenchContext, stages: bool = False) -> Prepared:
    """The Pinocchio plant (the compiled core, one call per control period), or stage by stage
    (``stages``: one core call per RK4 stage)."""
    kind = "pinocchio_stages" if stages else "pinocchio"
    run, result = _paper_simulation(ctx, kind)
    if kind == "pinocchio":
        gap = result.max_closure_gap()
        check = Check(
            "largest loop-closure gap of the plant over the run [m]",
            math.inf if gap is None else gap,
            CLOSURE_ATOL,
        )
    else:  # the same RK4 steps, another route: the same motion as the default plant's
        _, truth = _paper_simulation(ctx, "pinocchio")
        err = float(np.max(np.abs(result.q - truth.q)))
        check = Check("max |q - q_default_pinocchio_plant| over the run [m]", err, _PLANT_AGREEMENT_ATOL)
    simulated = float(result.t[-1])
    extra = {
        "simulated_s": simulated,
        "plant_rate_hz": result.plant_rate,
        "control_rate_hz": result.control_rate,
    }
    return Prepared(run, 1, _stage_evaluations(result), check, extra)


def _simulation_closed_form(ctx: BenchContext) -> Prepared:
    run, result = _paper_simulation(ctx, "closed_form")
    _, truth = _paper_simulation(ctx, "pinocchio")
    err = float(np.max(np.abs(result.q - truth.q)))
    check = Check("max |q - q_pinocchio_plant| over the run [m]", err, _PLANT_AGREEMENT_ATOL)
    extra = {
        "simulated_s": float(result.t[-1]),
        "plant_rate_hz": result.plant_rate,
        "control_rate_hz": result.control_rate,
    }
    return Prepared(run, 1, _stage_evaluations(result), check, extra)
