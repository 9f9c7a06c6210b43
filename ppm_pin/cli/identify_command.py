"""``ppm-pin identify``: search the paper's unreported choices (gains, sampling, delay, friction,
sensing) for the configurations that reproduce Table II; write the identification report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from .arguments import UsageError, _add_n_states, integer
from .closed_loop import _add_backend, _check_scheduler, _run_identification
from .common import _emit_json, _is_quiet, _json_target, _write_json_target, log
from .outputs import _OutputFolder


def add_identify(p: argparse.ArgumentParser) -> None:
    from ..paper.control.identification import SearchSettings
    from ..validation.sampling import DEFAULT_N_STATES

    d = SearchSettings()
    p.add_argument(
        "--samples",
        type=integer(1),
        default=d.n_global,
        help=f"Latin-hypercube samples (default {d.n_global})",
    )
    p.add_argument(
        "--rounds", type=integer(0), default=d.n_rounds, help=f"refinement rounds (default {d.n_rounds})"
    )
    p.add_argument(
        "--elite",
        type=integer(1),
        default=d.n_elite,
        help=f"candidates refined per round (default {d.n_elite})",
    )
    p.add_argument(
        "--children",
        type=integer(1),
        default=d.n_children,
        help=f"new candidates per refined one (default {d.n_children})",
    )
    p.add_argument(
        "--check", type=integer(0), default=3, help="best fits re-run on the Pinocchio plant (default 3)"
    )
    p.add_argument("--replicates", type=integer(1), default=8, help="noise seeds per checked fit (default 8)")
    _add_backend(p, "closed-loop batches", "joblib")
    p.add_argument(
        "--shape",
        choices=("off", "on"),
        default="off",
        help="add the Figs. 13-14 shapes of Section V (out of the band at 70 ms, one entry at the settling "
        "time) to the ranking loss (default off: the report says which fits have them either way)",
    )
    p.add_argument(
        "--approach",
        nargs=2,
        metavar=("X", "Y"),
        choices=("any", "short", "beyond"),
        default=("any", "any"),
        help="with --shape on: the side each axis enters the band from (short of the goal, beyond it "
        "after an overshoot, any; default any any: Section V does not say)",
    )
    _add_n_states(p, DEFAULT_N_STATES)


def run_identify(args: argparse.Namespace) -> int:
    folder = _OutputFolder(args.output, "--output", args.force)
    folder.check(["identification.md", "identification.json"])
    json_out = _json_target(args)
    from ..paper.control.identification import SearchSettings

    _check_scheduler(args)
    settings = SearchSettings(
        n_global=args.samples,
        n_rounds=args.rounds,
        n_elite=args.elite,
        n_children=args.children,
        seed=args.seed,
        backend=args.backend,
        n_jobs=args.jobs,
        address=args.scheduler,
    )
    target = None
    if args.shape == "on":
        from ..paper.control.identification import TABLE_II_TARGET, ShapeTarget

        target = dataclasses.replace(TABLE_II_TARGET, shape=ShapeTarget(approach=tuple(args.approach)))
    elif tuple(args.approach) != ("any", "any"):
        raise UsageError("--approach needs --shape on")
    with folder.staging() as stage:
        result, checks, paths = _run_identification(
            settings,
            stage,
            target=target,
            n_checks=args.check,
            n_replicates=args.replicates,
            n_states=args.n_states,
            quiet=_is_quiet(args),
        )
        folder.commit(stage)
    written = folder.relocate(stage, paths)
    for path in written.values():
        log.info("wrote %s", path)
    report = json.loads(written["json"].read_text(encoding="utf-8"))
    _write_json_target(json_out, report)
    if not _emit_json(args, report):
        fits = result.fits("xy")
        print(
            f"{len(result.loss)} candidates in {result.seconds:.0f} s; {len(fits)} fit all four Table II numbers"
        )
        for path in written.values():
            print(f"wrote {path}")
    return 0
