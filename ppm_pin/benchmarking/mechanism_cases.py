"""Rows of a loaded mechanism in closed loop and in Monte-Carlo studies (the example five-bar file).

- ``mech_five_bar_period``: one control period of the eq. (18) loop (the encoder, the law's sample,
  the controller model's M, C and the plant's held RK4 steps at the engine's default step, one
  per period for this five-bar (:func:`~ppm_pin.control.moves.plant_steps_per_period`), with the
  period's closure gap: the whole run's periods in one call of the compiled core,
  :mod:`ppm_pin.control.compiled_loop`) on the five-bar of :func:`ppm_pin.example_file`, per
  period (the run's set-up, metrics and profile sampling included),
  against one bare ``pin.constraintDynamics`` call on the same mechanism
  (``cc_five_bar_anchor``). Target: <= 6x.
- ``mech_five_bar_montecarlo_joblib``: runs of a 0.2 s move at 2 kHz (inertias and gains drawn
  per run), on the joblib backend with 2 processes, per run (each chunk's runs, their controller
  and plants, in one core call for the whole move). Target: 1e4 runs in <= 60 s, i.e. 6 ms per run.
- ``mech_five_bar_montecarlo_dask``: the same runs on a 2-worker Dask ``LocalCluster`` (started
  before timing, as joblib's process pool is), against the joblib row. Target: <= 1.3x.
"""

from __future__ import annotations

import math

import numpy as np

from .core import BenchContext, Case, Check, Prepared, Target, Unavailable, _ratio_target

__all__ = ["mechanism_cases"]

_MOVE_DURATION = 0.1
"""The five-bar's move [s]; with 0.1 s of settling the record is the 0.2 s of the target."""
_MC_RUNS, _MC_RUNS_TINY = 200, 4
"""Monte-Carlo runs per round (a full run; the tiny configuration of the tests)."""
MC_CHUNK = 25
CLOSURE_ATOL = 1e-9
"""Largest loop-closure gap of the plant [m] (the core closes to 1e-10 at every RK4 stage)."""
PERIOD_LIMITED_BY = (
    "the core's one RK4 step (4 reduced forward dynamics, ~8 us), the period's closure gap and the "
    "controller model's M, C (~3 us), beside the run's Python set-up and metrics spread over its periods; "
    "docs/benchmarks.md"
)

MC_LIMITED_BY = (
    "per run and period the core's RK4 stages (4 reduced forward dynamics, ~8 us) and the controller "
    "model's M, C, then per run the perturbed model's construction and its metrics; docs/benchmarks.md"
)


def _five_bar(ctx: BenchContext):
    def build():
        from ..control.moves import joint_move
        from ..description.examples import example_file
        from ..models.loader import load
        from ..validation import approve, validate

        path = example_file("five_bar")
        plant, model = load(path), load(path)
        approval = approve(model, validate(model, plant, n_states=30))
        x0 = plant.reference_coordinates()
        move = joint_move(plant, {"base_l": x0[0] + 0.3, "base_r": x0[1] - 0.2}, _MOVE_DURATION)
        return path, plant, approval, move

    return ctx.cached("mechanism:five_bar_file", build)


def _period(ctx: BenchContext) -> Prepared:
    from ..control.moves import simulate_move

    _, plant, approval, move = _five_bar(ctx)
    horizon = _MOVE_DURATION + max(ctx.config.horizon, 0.03)

    def run():
        return simulate_move(plant, move, approval, horizon=horizon)

    out = run()
    periods = len(out.result.t_control)
    gap = out.metrics.max_closure_gap if out.metrics is not None else math.inf
    check = Check("largest loop-closure gap of the plant over the run [m]", gap, CLOSURE_ATOL)
    steps = round(out.result.plant_rate / out.result.control_rate)
    return Prepared(run, periods, periods, check, {"periods": periods, "rk4_steps_per_period": steps})


def _montecarlo(ctx: BenchContext, backend: str) -> Prepared:
    from ..studies.montecarlo import ChainMonteCarloSpec, run_chain_montecarlo

    path, _, approval, move = _five_bar(ctx)
    tiny = not ctx.config.judge_targets
    n = _MC_RUNS_TINY if tiny else _MC_RUNS
    spec = ChainMonteCarloSpec(
        n_runs=n, chunk=min(MC_CHUNK, n // 2), horizon=_MOVE_DURATION + 0.1, seed=ctx.config.seed
    )
    options: dict = {"backend": backend, "n_jobs": 2}
    if backend == "dask":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - the test extra installs it
            raise Unavailable("dask.distributed is not installed (pip install 'ppm_pin[dask]')") from exc

        def start():
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
            return cluster, Client(cluster)

        cluster, client = ctx.cached("dask_local_cluster", start)
        options = {"backend": "dask", "client": client}

    def run():
        return run_chain_montecarlo(path, move, approval, spec, **options)

    def on_joblib():
        return run_chain_montecarlo(path, move, approval, spec, backend="joblib", n_jobs=2)

    result = run()  # starts the workers and loads the file in each
    failed = int(result.failed.sum())
    if backend == "dask":  # the same seed: the same numbers as on joblib
        joblib = ctx.cached("mc_joblib_result", on_joblib)
        same = float(np.nanmax(np.abs(result.end_point_error - joblib.end_point_error)))
        check = Check("max |end-point error, dask - joblib| over the runs (the same seed) [rad]", same, 0.0)
    else:
        ctx.cached("mc_joblib_result", lambda: result)
        check = Check("failed runs", float(failed), 0.0)
    return Prepared(run, n, n, check, {"runs": n, "chunk": spec.chunk, "failed": failed}, warm_up=False)


def mechanism_cases() -> list[Case]:
    """The rows of this module."""
    return [
        Case(
            "mech_five_bar_period",
            "five-bar file: one control period (eq. (18) sample + the default plant step)",
            "period",
            _period,
            # not heavy: a run is ~10 ms, so it gets the anchor's rounds (7, not 3) and its median
            # covers the same stretch of the machine's load as the anchor's median does
            anchor="cc_five_bar_anchor",
            target=_ratio_target(6.0, "constraintDynamics", PERIOD_LIMITED_BY),
        ),
        Case(
            "mech_five_bar_montecarlo_joblib",
            "five-bar file: Monte-Carlo run of a 0.2 s move, joblib 2 processes",
            "run",
            lambda c: _montecarlo(c, "joblib"),
            heavy=True,
            target=Target(6e6, "1e4 runs <= 60 s on 2 cores (6 ms per run)", MC_LIMITED_BY),
        ),
        Case(
            "mech_five_bar_montecarlo_dask",
            "five-bar file: the same runs, Dask LocalCluster of 2 workers",
            "run",
            lambda c: _montecarlo(c, "dask"),
            heavy=True,
            anchor="mech_five_bar_montecarlo_joblib",
            target=_ratio_target(1.3, "the joblib row"),
        ),
    ]
