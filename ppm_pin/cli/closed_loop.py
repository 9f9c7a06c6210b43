"""What the commands that run closed loops share: their options, declared once here, and the
horizon check (``simulate``, ``montecarlo``, ``reproduce``), the backend of batched runs
(``montecarlo FILE``, ``identify``), the identification search with its checks on the Pinocchio
plant (``identify``, ``reproduce --identify``).

Each ``add_*`` function declares one option (or one group) with its type, unit and range; what
really differs between commands (one value, a ``LO HI`` range or a list; the default; what the
value is for in that command) is a parameter, so ``--wn-hz`` is one option with one check in
every command that takes it.
"""

from __future__ import annotations

import argparse
import time

from .arguments import UsageError, integer, real
from .common import log
from .terminal import _progress_bar

__all__: list[str] = []

_SPANS = {"value": (None, None), "range": (2, ("LO", "HI")), "list": ("*", None)}
"""How many values a gain option takes: one, a ``LO HI`` range (Monte-Carlo draws), or a list (a sweep)."""


def _add_positive(p: argparse.ArgumentParser, flag: str, unit: str, default, what: str, span: str) -> None:
    nargs, metavar = _SPANS[span]
    shown = " ".join(f"{v:g}" for v in (default if nargs is not None else [default]))
    p.add_argument(
        flag,
        nargs=nargs,
        type=real(unit, 0.0, strict=True),
        default=list(default) if nargs is not None else default,
        metavar=metavar,
        help=f"{what} [{unit}] (default {shown})",
    )


def _add_wn_hz(
    p: argparse.ArgumentParser, default, what: str = "natural frequency wn", span: str = "value"
) -> None:
    """``--wn-hz`` [Hz], > 0: the loop's natural frequency, from which the eq. (18) gains follow.

    ``span``: ``"value"`` (one), ``"range"`` (``LO HI``) or ``"list"`` (any number); ``default``
    is one number or a sequence to match; ``what`` says what the value is in this command.
    """
    _add_positive(p, "--wn-hz", "Hz", default, what, span)


def _add_zeta(p: argparse.ArgumentParser, default, what: str = "damping ratio", span: str = "value") -> None:
    """``--zeta`` [-], > 0: the loop's damping ratio (``span``, ``default``, ``what`` as in :func:`_add_wn_hz`)."""
    _add_positive(p, "--zeta", "-", default, what, span)


def _add_horizon_ms(
    p: argparse.ArgumentParser,
    paper_ms: float,
    what: str = "simulated time per run",
    note: str = "",
    *,
    with_file: bool = True,
) -> None:
    """``--horizon-ms`` [ms], > 0: the simulated time (checked against the move by :func:`_check_horizon`).

    ``paper_ms`` is the default for the paper's robot; ``note`` follows the unit in the help;
    ``with_file``: the command takes a FILE, whose default is its move plus the settling time
    (the option then defaults to None).
    """
    default = f"{paper_ms:g}"
    if with_file:
        from ..control.moves import DEFAULT_SETTLE_TIME

        default += f"; with FILE the move plus {DEFAULT_SETTLE_TIME * 1e3:g}"
    p.add_argument(
        "--horizon-ms",
        type=real("ms", 0.0, strict=True),
        default=None if with_file else paper_ms,
        help=f"{what} [ms]{note} (default {default})",
    )


def _add_encoder(p: argparse.ArgumentParser, exact: str, noise_default: float | None) -> None:
    """``--exact-encoder`` (``exact``: what it replaces) and ``--noise-um`` [um], >= 0 (read noise, std)."""
    p.add_argument(
        "--exact-encoder",
        "--exact-encoders",
        dest="exact_encoder",
        action="store_true",
        help=f"exact encoder readings instead of {exact}; --exact-encoders is another spelling",
    )
    shown = "" if noise_default is None else f" (default {noise_default:g})"
    p.add_argument(
        "--noise-um", type=real("um", 0.0), default=noise_default, help=f"encoder read noise, std [um]{shown}"
    )


def _add_effects(p: argparse.ArgumentParser, default, what: str, *, many: bool = False) -> None:
    """``--effects``: the paper's non-ideality presets (:data:`ppm_pin.paper.control.scenarios.PRESETS`),
    one (``many=False``) or any number of them."""
    from ..paper.control.scenarios import PRESETS

    p.add_argument(
        "--effects",
        nargs="*" if many else None,
        choices=tuple(PRESETS),
        default=list(default) if many else default,
        help=what.replace("%", "%%"),
    )


def _add_backend(p: argparse.ArgumentParser, runs: str, default: str | None, *, only: str = "") -> None:
    """``--backend``, ``--jobs`` (``--workers``) and ``--scheduler`` of batched ``runs``
    (:func:`ppm_pin.studies.backends.map_chunks`); ``only``: a condition they need (``"with FILE"``)."""
    from ..studies.backends import BACKENDS

    lead = f"{only}: " if only else ""
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=default,
        help=f"{lead}where the {runs} are computed: serial (this process), joblib (local processes, the default) "
        "or dask (the numbers do not depend on it)",
    )
    p.add_argument(
        "--jobs",
        "--workers",
        dest="jobs",
        type=integer(1),
        default=None,
        help=f"{lead}processes for the {runs} (joblib; a local Dask cluster's workers; default: one per CPU; "
        "the numbers do not depend on it); --workers is another spelling",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help=f"{only + ' and' if only else 'with'} --backend dask: a Dask scheduler (tcp://host:8786); "
        "default a local cluster",
    )


def _check_scheduler(args: argparse.Namespace) -> str:
    """The backend of :func:`_add_backend`'s options (``joblib`` when none was given); a
    :class:`UsageError` for ``--scheduler`` without ``--backend dask``."""
    backend = args.backend or "joblib"
    if args.scheduler is not None and backend != "dask":
        raise UsageError("--scheduler: allowed only with --backend dask")
    return backend


def _add_force_constant(p: argparse.ArgumentParser) -> None:
    """``--force-constant`` [N/A] (currents in the metrics when given), as simulate and reproduce take it."""
    p.add_argument(
        "--force-constant",
        type=real("N/A", 0.0, strict=True),
        default=None,
        help="motor force constant [N/A] for currents",
    )


def _check_horizon(horizon: float, duration: float, option: str = "--horizon-ms") -> None:
    from ..control.metrics import DEFAULT_ACCURACY_WINDOW

    shortest = duration + DEFAULT_ACCURACY_WINDOW
    if not horizon > shortest:
        raise UsageError(
            f"{option} {horizon * 1e3:g}: allowed: > {shortest * 1e3:g} ms (the {duration * 1e3:g} ms move "
            f"plus the {DEFAULT_ACCURACY_WINDOW * 1e3:g} ms end-point accuracy window)"
        )


def _run_identification(
    settings, output, *, n_checks: int, n_replicates: int, n_states: int, quiet: bool, target=None
):
    """Search, check the best fits on the Pinocchio plant, write the report into ``output``.

    Returns ``(result, checks, paths)``.
    """
    import numpy as np

    from ..paper.control.identification import (
        DEFAULT_SPACE,
        TABLE_II_TARGET,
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
    with _progress_bar("closed-loop runs", settings.n_runs, "run", quiet) as bar:

        def progress(done: int, total: int) -> None:
            bar.update(done - bar.n)

        result = search(
            TABLE_II_TARGET if target is None else target,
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
