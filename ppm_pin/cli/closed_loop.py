"""What the commands that run the paper's closed loop share: ``--force-constant`` and the
horizon check (``simulate``, ``reproduce``), the identification search with its checks on the
Pinocchio plant (``identify``, ``reproduce --identify``).
"""

from __future__ import annotations

import argparse
import time

from .arguments import UsageError, real
from .common import log
from .terminal import progress_bar

__all__ = ["add_force_constant", "check_horizon", "run_identification"]


def add_force_constant(p: argparse.ArgumentParser) -> None:
    """``--force-constant`` [N/A] (currents in the metrics when given), as simulate and reproduce take it."""
    p.add_argument(
        "--force-constant",
        type=real("N/A", 0.0, strict=True),
        default=None,
        help="motor force constant [N/A] for currents",
    )


def check_horizon(horizon: float, duration: float, option: str = "--horizon-ms") -> None:
    from ..control.metrics import DEFAULT_ACCURACY_WINDOW

    shortest = duration + DEFAULT_ACCURACY_WINDOW
    if not horizon > shortest:
        raise UsageError(
            f"{option} {horizon * 1e3:g}: allowed: > {shortest * 1e3:g} ms (the {duration * 1e3:g} ms move "
            f"plus the {DEFAULT_ACCURACY_WINDOW * 1e3:g} ms end-point accuracy window)"
        )


def run_identification(
    settings, output, *, n_checks: int, n_replicates: int, n_states: int, quiet: bool, target=None
):
    """Search, check the best fits on the Pinocchio plant, write the report into ``output``.

    Returns ``(result, checks, paths)``.
    """
    import numpy as np

    from ..paper.control.identification import (
        DEFAULT_SPACE,
        ControllerApprovals,
        check_fits,
        plausibility,
        search,
    )
    from ..paper.parameters import Parameters
    from ..paper.reports.identification_report import write_identification_report

    params = Parameters.paper()
    approvals = ControllerApprovals(params, progress=log.info, n_states=n_states)
    t0 = time.perf_counter()
    for key in DEFAULT_SPACE.categorical["model"]:  # validated before the search's clock starts
        approvals(key)
    log.info("controller models validated in %.0f s", time.perf_counter() - t0)
    with progress_bar("closed-loop runs", settings.n_runs, "run", quiet) as bar:

        def progress(done: int, total: int) -> None:
            bar.update(done - bar.n)

        result = search(
            *(() if target is None else (target,)),
            settings=settings,
            params=params,
            approvals=approvals,
            progress=progress,
        )
    fits = result.fits("xy")
    pool = fits if len(fits) else np.arange(len(result.loss))
    why = plausibility(result.evaluation, pool)
    plausible = [int(i) for i, w in zip(pool, why) if not w]
    rows = list(result.best(n_checks, among=plausible)) if plausible else []
    rows += [int(i) for i in result.best(n_checks, among=pool) if int(i) not in rows][
        : max(0, n_checks - len(rows))
    ]
    log.info("checking %d candidate(s) on the Pinocchio plant", len(rows))
    checks = check_fits(result, rows, params=params, approvals=approvals, n_replicates=n_replicates)
    paths = write_identification_report(result, output, checks, overwrite=True)  # a fresh staging folder
    return result, checks, paths
