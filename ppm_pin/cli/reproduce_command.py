"""``ppm-pin reproduce``: validate the controller models, run the paper's Section V experiment
with each (and the non-idealities and gains study), write report.md, report.json and Figs. 6-14.
"""

from __future__ import annotations

import argparse

from .arguments import UsageError, _add_n_states, integer, model_name
from .closed_loop import (
    _add_effects,
    _add_force_constant,
    _add_horizon_ms,
    _add_wn_hz,
    _check_horizon,
    _run_identification,
)
from .common import _emit_json, _is_quiet, _json_target, _write_json_target, log
from .outputs import _OutputFolder
from .terminal import _progress_bar, _step_callback


def add_reproduce(p: argparse.ArgumentParser) -> None:
    from ..paper.control.study import DEFAULT_HORIZON, MODEL_CHOICES, STUDY_EFFECTS, STUDY_WN_HZ
    from ..validation.sampling import DEFAULT_N_STATES

    p.add_argument(
        "--models",
        nargs="+",
        type=model_name(MODEL_CHOICES),
        default=list(MODEL_CHOICES),
        metavar="MODEL",
        help=f"controller models, the first drives the sweeps (default: all of {', '.join(MODEL_CHOICES)})",
    )
    _add_effects(
        p, STUDY_EFFECTS, f"non-idealities of the sweeps (default {' '.join(STUDY_EFFECTS)})", many=True
    )
    _add_wn_hz(p, STUDY_WN_HZ, "extra natural frequencies of the gain sweep", span="list")
    _add_horizon_ms(p, DEFAULT_HORIZON * 1e3, "simulated time per case", with_file=False)
    _add_n_states(p, DEFAULT_N_STATES)
    _add_force_constant(p)
    p.add_argument(
        "--identify",
        type=integer(0),
        default=0,
        metavar="SAMPLES",
        help="also run the Table II identification with this many Latin-hypercube samples (0 = no)",
    )
    p.add_argument(
        "--identification",
        metavar="DIR",
        default=None,
        help="the folder of a `ppm-pin identify` report whose findings the report gives beside Table II "
        "(default: the project's stored default search, benchmarks/identification, in a source tree; "
        "read, not re-run)",
    )


def run_reproduce(args: argparse.Namespace) -> int:
    import time

    folder = _OutputFolder(args.output, "--output", args.force)
    folder.check(["report.md", "report.json"])
    if args.identify:
        folder.check(["identification/identification.md", "identification/identification.json"])
    json_out = _json_target(args)
    from ..paper.control.trajectory import paper_move
    from ..paper.experiment import PAPER_EXPERIMENT
    from ..paper.reports.identification_report import (
        STORED_SEARCH,
        IdentificationFindings,
        read_identification,
    )

    if args.identify and args.identification is not None:
        raise UsageError(
            "--identification DIR and --identify SAMPLES: give one (a stored search or a new one)"
        )
    # what identification found, read before the run so that a bad DIR fails early
    stored: "IdentificationFindings | str | None" = None
    if args.identification is not None:
        stored = read_identification(args.identification)
    elif not args.identify:
        stored = (
            read_identification(STORED_SEARCH)
            if (STORED_SEARCH / "identification.json").is_file()
            else "no identification report was given (--identification DIR) and none is stored in this installation"
        )
    _check_horizon(args.horizon_ms * 1e-3, PAPER_EXPERIMENT.duration)
    import numpy as np

    from ..control.controller import DEFAULT_DERIVATIVE_CUTOFF
    from ..paper.control.rig import PAPER_FORCE_LIMIT, PAPER_PLANT_RATE
    from ..paper.control.study import controller_models, paper_study
    from ..paper.parameters import Parameters
    from ..paper.reports.experiment_report import write_experiment_report

    t0 = time.perf_counter()
    params = Parameters.paper()
    paper_move(params)
    log.info("1/3 validation of the controller models (harness)")
    with _progress_bar("validating", None, "model", _is_quiet(args)) as bar:
        cleared = controller_models(
            args.models, params, n_states=args.n_states, progress=_step_callback(bar, log.debug)
        )
    for c in cleared:
        log.info("  %s", c.approval.label)
    log.info("2/3 the paper's experiment (Section V) on the Pinocchio plant")
    with _progress_bar("cases", None, "case", _is_quiet(args)) as bar:
        cases = paper_study(
            [c.approval for c in cleared],
            params=params,
            effects=args.effects,
            wn_hz=args.wn_hz,
            horizon=args.horizon_ms * 1e-3,
            force_constant=args.force_constant,
            progress=_step_callback(bar, log.debug),
        )
    from ..paper.control.loop_study import LOOP_STUDY_EFFECTS, loop_study, study_gains

    log.info("the sampled loop linearised along the move, every controller model and gain set")
    loop_cases = loop_study(
        [c.approval for c in cleared],
        params=params,
        gains=study_gains(args.wn_hz),
        effects=("ideal", *(e for e in args.effects if e in LOOP_STUDY_EFFECTS and e != "ideal")),
        horizon=args.horizon_ms * 1e-3,
    )
    log.info("3/3 writing the report")
    settings = {
        "command": args.command_line,
        "control rate": f"{PAPER_EXPERIMENT.control_rate:g} Hz (zero-order hold)",
        "plant": f"Pinocchio closed chain, RK4 at {PAPER_PLANT_RATE:g} Hz",
        "error-derivative filter cutoff": f"{DEFAULT_DERIVATIVE_CUTOFF / (2 * np.pi):g} Hz",
        "derivative_cutoff_rad_s": DEFAULT_DERIVATIVE_CUTOFF,
        "force limit": f"{PAPER_FORCE_LIMIT:g} N per actuator (conditional-integration anti-windup)",
        "record": f"{args.horizon_ms:g} ms",
    }

    def write(stage):
        identification = stored
        if args.identify:
            from ..paper.control.identification import SearchSettings

            log.info("identification of the unreported choices (Table II)")
            _, _, ident_paths = _run_identification(
                SearchSettings(n_global=args.identify, n_elite=8, n_children=16),
                stage / "identification",
                n_checks=2,
                n_replicates=4,
                n_states=args.n_states,
                quiet=_is_quiet(args),
            )
            identification = read_identification(
                ident_paths["json"], origin=f"this command's search (--identify {args.identify})", fresh=True
            )
        return write_experiment_report(
            cases,
            stage,
            params=params,
            validations=[(c.approval.label, c.report) for c in cleared],
            settings=settings,
            loop_cases=loop_cases,
            identification=identification,
        )

    written = folder.write_with(write)
    log.info("wrote %s", written["markdown"])
    log.info("wrote %s", written["json"])
    log.info("wrote %d figures into %s", len(written) - 2, written["markdown"].parent / "figures")
    if args.identify:
        log.info("wrote %s", folder.path / "identification" / "identification.md")
    log.info("(%.0f s)", time.perf_counter() - t0)
    failed = [c for c in cases if not c.ok]
    stopped_early = [f"{c.model_short} [{c.effects}]" for c in failed]
    data = {
        "files": {k: str(v) for k, v in written.items()},
        "validation": [
            {"model": c.approval.label, "passed": getattr(c.report, "passed", None)} for c in cleared
        ],
        "cases": len(cases),
        "stopped_early": stopped_early,
    }
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print(f"wrote {written['markdown']}")
        print(f"wrote {written['json']}")
        print(f"wrote {len(written) - 2} figures into {written['markdown'].parent / 'figures'}")
        if failed:
            print(f"{len(failed)} case(s) stopped early (reported): " + ", ".join(stopped_early))
    return 0
