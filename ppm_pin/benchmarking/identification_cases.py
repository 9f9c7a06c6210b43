"""Rows of the Table II identification (``ppm-pin bench --identification``): one batch, the default search.

:func:`identification_cases` is not among the default rows: the default search takes minutes and
the runner times every row once untimed first, so these rows are asked for. They run on the
controller models the search uses (the derived model cleared as in :meth:`BenchContext.approval`,
the printed model through the study's override, validated on ``n_states`` states).

- ``identification_batch``: one batch of the default search's global stage (1600 runs, one
  controller model, the categorical choices mixed per run), per run; ``extra`` holds the default
  search's cost scaled from it on one process.
- ``identification_default_search``: :func:`~ppm_pin.paper.control.identification.search` with the
  default settings (seed 0), on :func:`~ppm_pin.paper.control.identification.default_workers` processes.

Both check before timing that a small search gives the same numbers on one process and on two
(seeded batches) and that its best candidate re-run on the Pinocchio plant equals the batched plant.
With :meth:`~.core.BenchConfig.tiny` the sizes shrink to a few runs (targets are not judged).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .core import BenchContext, Case, Check, Prepared, Target, Unavailable

__all__ = ["identification_cases"]

_IDENTIFICATION_Q_ATOL = 1e-9
"""Largest |q| difference [m] between the batched and the Pinocchio plant on a search's best fit."""

_STAGES_PER_RUN = 4 * 4000  # RK4 stages of one 0.2 s run at 20 kHz: plant evaluations per run


def _full_size(ctx: BenchContext) -> bool:
    return ctx.config.judge_targets


def _approvals(ctx: BenchContext):
    from ..paper.control.identification import ControllerApprovals

    def build():
        return ControllerApprovals(
            ctx.params, n_states=ctx.config.n_states, known={"derived": ctx.approval()}
        )

    return ctx.cached("identification_approvals", build)


def _check(ctx: BenchContext) -> Check:
    """A small search on one and on two processes (bitwise), and its best fit on the Pinocchio plant."""

    def build():
        from ..paper.control.identification import SearchSettings, check_fits, search

        approvals = _approvals(ctx)
        if _full_size(ctx):
            settings = SearchSettings(
                n_global=8, n_rounds=1, n_elite=1, n_children=4, seed=1, chunk=4, workers=1
            )
        else:
            settings = SearchSettings(n_global=2, n_rounds=0, seed=1, chunk=1, workers=1)
        one = search(settings=settings, params=ctx.params, approvals=approvals)
        two = search(
            settings=dataclasses.replace(settings, workers=2), params=ctx.params, approvals=approvals
        )
        same = all(
            np.array_equal(getattr(one.evaluation, k), getattr(two.evaluation, k))
            for k in ("settling_ms", "accuracy_um", "peak_force_n")
        ) and np.array_equal(one.loss, two.loss)
        if not same:
            return Check("one process vs two: the same numbers (0 = equal)", math.inf, 0.0)
        finite = np.flatnonzero(np.isfinite(one.loss))
        if not len(finite):
            return Check("batched vs Pinocchio plant on the best fit: no candidate completed", math.inf, 0.0)
        fit = check_fits(
            one, one.best(1, among=finite), params=ctx.params, approvals=approvals, n_replicates=0
        )
        return Check(
            "one process vs two equal; max |q_batched - q_pinocchio| on the best fit [m]",
            fit[0].max_q_difference,
            _IDENTIFICATION_Q_ATOL,
        )

    return ctx.cached("identification_check", build)


def identification_batch(ctx: BenchContext) -> Prepared:
    from ..paper.control.identification import (
        CATEGORICAL,
        DEFAULT_SPACE,
        SearchSettings,
        evaluate,
        latin_hypercube,
    )

    if not ctx.config.identification:
        raise Unavailable("identification rows not asked for (ppm-pin bench --identification)")
    check = _check(ctx)
    d = SearchSettings()
    n = d.n_global // 2 if _full_size(ctx) else 4  # one controller model's share of the global stage
    rng = np.random.default_rng(ctx.config.seed)
    space = DEFAULT_SPACE
    unit = latin_hypercube(n, len(space.free), rng)
    values = {dim.name: dim.from_unit(unit[:, j]) for j, dim in enumerate(space.free)}
    combos = [c for c in space.combos() if c["model"] == "derived"]
    pick = rng.permutation(np.arange(n) % len(combos))
    choices = {k: np.array([combos[c][k] for c in pick], dtype=object) for k in CATEGORICAL}
    approvals = _approvals(ctx)

    def run():
        return evaluate(
            values, choices, space=space, params=ctx.params, approvals=approvals, chunk=n, workers=1
        )

    extra = {"runs_per_batch": n, "default_search_runs": d.n_runs}
    return Prepared(run, n, n * _STAGES_PER_RUN, check, extra)


def identification_default_search(ctx: BenchContext) -> Prepared:
    from ..paper.control.identification import SearchSettings, default_workers, search

    if not ctx.config.identification:
        raise Unavailable("identification rows not asked for (ppm-pin bench --identification)")
    check = _check(ctx)
    settings = SearchSettings()
    if not _full_size(ctx):
        settings = dataclasses.replace(settings, n_global=4, n_rounds=1, n_elite=1, n_children=2, chunk=2)
    approvals = _approvals(ctx)

    def run():
        return search(settings=settings, params=ctx.params, approvals=approvals)

    extra = {
        "runs": settings.n_runs,
        "workers": settings.workers or default_workers(),
        "chunk": settings.chunk,
    }
    return Prepared(run, 1, settings.n_runs * _STAGES_PER_RUN, check, extra, warm_up=False)


def identification_cases() -> list[Case]:
    """The identification rows (asked for with ``BenchConfig(identification=True)``)."""
    return [
        Case(
            "identification_batch",
            "Table II identification: one batch of 1600 closed loops (derived controller model)",
            "run",
            identification_batch,
            heavy=True,
        ),
        Case(
            "identification_default_search",
            "Table II identification: the default search (5120 closed loops, seed 0)",
            "search",
            identification_default_search,
            heavy=True,
            target=Target(
                300e9,
                "< 5 min per default search on this 2-core machine",
                "the Python work of the 16 000 RK4 stages of each batch (friction with stiction, the "
                "per-run closed form) and ~7 ms per run; two worker processes at most on 2 cores",
            ),
        ),
    ]
