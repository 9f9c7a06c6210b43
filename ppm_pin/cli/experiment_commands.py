"""The commands that run the closed loop: reproduce, montecarlo, identify.

``add_<command>`` adds the arguments with the library's defaults, ``run_<command>``
checks every argument and output (the move, the delay grid, the sampled loop's
stability, the output folder) before the controller models are validated or
anything is simulated.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

from .arguments import UsageError, integer, model_name, real
from .closed_loop import add_force_constant, check_horizon, run_identification
from .common import cleared_derived_model, emit_json, is_quiet, json_target, log, write_json_target
from .outputs import OutputFolder
from .terminal import count_callback, progress_bar, step_callback

# ----------------------------------------------------------------------------------------- reproduce


def add_reproduce(p: argparse.ArgumentParser) -> None:
    from ..control.scenarios import PRESETS
    from ..control.study import DEFAULT_HORIZON, MODEL_CHOICES, STUDY_EFFECTS, STUDY_WN_HZ
    from ..validation.sampling import DEFAULT_N_STATES

    p.add_argument(
        "--models",
        nargs="+",
        type=model_name(MODEL_CHOICES),
        default=list(MODEL_CHOICES),
        metavar="MODEL",
        help=f"controller models, the first drives the sweeps (default: all of {', '.join(MODEL_CHOICES)})",
    )
    p.add_argument(
        "--effects",
        nargs="*",
        choices=tuple(PRESETS),
        default=list(STUDY_EFFECTS),
        help=f"non-idealities of the sweeps (default {' '.join(STUDY_EFFECTS)})".replace("%", "%%"),
    )
    p.add_argument(
        "--wn-hz",
        nargs="*",
        type=real("Hz", 0.0, strict=True),
        default=list(STUDY_WN_HZ),
        help=f"extra natural frequencies [Hz] of the gain sweep (default {' '.join(f'{w:g}' for w in STUDY_WN_HZ)})",
    )
    p.add_argument(
        "--horizon-ms",
        type=real("ms", 0.0, strict=True),
        default=DEFAULT_HORIZON * 1e3,
        help=f"simulated time per case [ms] (default {DEFAULT_HORIZON * 1e3:g})",
    )
    p.add_argument(
        "--n-states",
        type=integer(1),
        default=DEFAULT_N_STATES,
        help=f"states per validation (default {DEFAULT_N_STATES})",
    )
    add_force_constant(p)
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

    folder = OutputFolder(args.output, "--output", args.force)
    folder.check(["report.md", "report.json"])
    if args.identify:
        folder.check(["identification/identification.md", "identification/identification.json"])
    json_out = json_target(args)
    from ..control.trajectory import paper_move
    from ..experiment import PAPER_EXPERIMENT
    from ..reports.identification_report import STORED_SEARCH, IdentificationFindings, read_identification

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
    check_horizon(args.horizon_ms * 1e-3, PAPER_EXPERIMENT.duration)
    import numpy as np

    from ..control.controller import DEFAULT_DERIVATIVE_CUTOFF, DEFAULT_FORCE_LIMIT
    from ..control.simulation import DEFAULT_PLANT_RATE
    from ..control.study import controller_models, paper_study
    from ..parameters import Parameters
    from ..reports.experiment_report import write_experiment_report

    t0 = time.perf_counter()
    params = Parameters.paper()
    paper_move(params)
    log.info("1/3 validation of the controller models (harness)")
    with progress_bar("validating", None, "model", is_quiet(args)) as bar:
        cleared = controller_models(
            args.models, params, n_states=args.n_states, progress=step_callback(bar, log.debug)
        )
    for c in cleared:
        log.info("  %s", c.approval.label)
    log.info("2/3 the paper's experiment (Section V) on the Pinocchio plant")
    with progress_bar("cases", None, "case", is_quiet(args)) as bar:
        cases = paper_study(
            [c.approval for c in cleared],
            params=params,
            effects=args.effects,
            wn_hz=args.wn_hz,
            horizon=args.horizon_ms * 1e-3,
            force_constant=args.force_constant,
            progress=step_callback(bar, log.debug),
        )
    from ..control.loop_linearization import LOOP_STUDY_EFFECTS, loop_study, study_gains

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
        "plant": f"Pinocchio closed chain, RK4 at {DEFAULT_PLANT_RATE:g} Hz",
        "error-derivative filter cutoff": f"{DEFAULT_DERIVATIVE_CUTOFF / (2 * np.pi):g} Hz",
        "derivative_cutoff_rad_s": DEFAULT_DERIVATIVE_CUTOFF,
        "force limit": f"{DEFAULT_FORCE_LIMIT:g} N per actuator (conditional-integration anti-windup)",
        "record": f"{args.horizon_ms:g} ms",
    }

    def write(stage):
        identification = stored
        if args.identify:
            from ..control.identification import SearchSettings

            log.info("identification of the unreported choices (Table II)")
            _, _, ident_paths = run_identification(
                SearchSettings(n_global=args.identify, n_elite=8, n_children=16),
                stage / "identification",
                n_checks=2,
                n_replicates=4,
                n_states=args.n_states,
                quiet=is_quiet(args),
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
    data = {
        "files": {k: str(v) for k, v in written.items()},
        "validation": [
            {"model": c.approval.label, "passed": getattr(c.report, "passed", None)} for c in cleared
        ],
        "cases": len(cases),
        "stopped_early": [f"{c.model_short} [{c.effects}]" for c in failed],
    }
    write_json_target(json_out, data)
    if not emit_json(args, data):
        print(f"wrote {written['markdown']}")
        print(f"wrote {written['json']}")
        print(f"wrote {len(written) - 2} figures into {written['markdown'].parent / 'figures'}")
        if failed:
            print(f"{len(failed)} case(s) stopped early (reported): " + ", ".join(data["stopped_early"]))
    return 0


# ---------------------------------------------------------------------------------------- montecarlo


def add_montecarlo(p: argparse.ArgumentParser) -> None:
    from ..control.montecarlo import MonteCarloSpec
    from ..studies.montecarlo import DEFAULT_CHAIN_CHUNK

    d = MonteCarloSpec()
    p.add_argument(
        "--n-runs",
        "--runs",
        dest="n_runs",
        type=integer(1),
        default=d.n_runs,
        help=f"number of runs (default {d.n_runs}); --runs is the older spelling",
    )
    p.add_argument(
        "--spread",
        type=real("-", 0.0, maximum=0.5),
        default=d.spread,
        help=f"relative parameter spread +-U [-], from 0 to 0.5 (default {d.spread:g})",
    )
    p.add_argument(
        "--wn-hz",
        nargs=2,
        type=real("Hz", 0.0, strict=True),
        default=list(d.wn_hz),
        metavar=("LO", "HI"),
        help=f"range of the loop natural frequency [Hz] (default {d.wn_hz[0]:g} {d.wn_hz[1]:g})",
    )
    p.add_argument(
        "--zeta",
        nargs=2,
        type=real("-", 0.0, strict=True),
        default=list(d.zeta),
        metavar=("LO", "HI"),
        help=f"range of the damping ratio [-] (default {d.zeta[0]:g} {d.zeta[1]:g})",
    )
    p.add_argument(
        "--horizon-ms",
        type=real("ms", 0.0, strict=True),
        default=None,
        help=f"simulated time per run [ms] (default {d.horizon * 1e3:g}; with FILE the move plus 100)",
    )
    p.add_argument(
        "--chunk",
        type=integer(1),
        default=None,
        help=f"runs advanced together (default {d.chunk}; with FILE {DEFAULT_CHAIN_CHUNK})",
    )
    p.add_argument(
        "--exact-encoder",
        "--exact-encoders",
        dest="exact_encoder",
        action="store_true",
        help="no 0.2 um quantisation (--exact-encoders: the older spelling)",
    )
    p.add_argument(
        "--noise-um", type=real("um", 0.0), default=0.0, help="encoder read noise, std [um] (default 0)"
    )
    p.add_argument(
        "--validate-runs",
        type=integer(0),
        default=3,
        help="runs re-simulated on the Pinocchio plant for comparison, an integer >= 0 (default 3)",
    )
    p.add_argument("--no-per-run-json", action="store_true", help="leave the per-run arrays out of the JSON")
    from ..studies.backends import BACKENDS
    from .file_moves import add_move_arguments
    from .robot_files import add_file_arguments

    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="with FILE: where the runs are computed: serial, joblib (local processes, the default) or dask",
    )
    p.add_argument("--jobs", type=integer(1), default=None, help="with FILE: processes (default: every core)")
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with FILE and --backend dask: a Dask scheduler (tcp://host:8786); default a local cluster",
    )
    p.add_argument(
        "--duration-ms",
        type=real("ms", 0.0, strict=True),
        default=None,
        help="with FILE: move duration [ms] (default 200)",
    )
    add_move_arguments(p)
    add_file_arguments(p, "Monte-Carlo of a move of it over its bodies' inertias and the gains")


def _montecarlo_file(args: argparse.Namespace) -> int:
    """``montecarlo FILE``: perturbed-inertia runs of a move of the file's mechanism."""
    from ..control.moves import require_full_actuation
    from ..reports.chain_montecarlo_report import chain_montecarlo_markdown, write_chain_montecarlo_report
    from ..studies.montecarlo import ChainMonteCarloSpec, run_chain_montecarlo
    from .file_moves import clear_file_model, file_trajectory, log_move
    from .robot_files import load_file, load_options

    given = [f for f, v in (("--noise-um", args.noise_um), ("--validate-runs", args.validate_runs != 3)) if v]
    if given:
        raise UsageError(f"{', '.join(given)}: apply to the paper's robot, not to a FILE ({args.file})")
    if args.scheduler is not None and (args.backend or "joblib") != "dask":
        raise UsageError("--scheduler: allowed only with --backend dask")
    folder = OutputFolder(args.output, "--output", args.force)
    folder.check(["montecarlo.png", "montecarlo.json", "montecarlo.md"])
    json_out = json_target(args)
    plant = load_file(args.file, args)
    plant.name = args.file
    require_full_actuation(plant)
    trajectory = file_trajectory(args, plant)
    log_move(trajectory, plant)
    horizon = None if args.horizon_ms is None else args.horizon_ms * 1e-3
    spec = ChainMonteCarloSpec(
        n_runs=args.n_runs,
        spread=args.spread,
        wn_hz=tuple(args.wn_hz),
        zeta=tuple(args.zeta),
        seed=args.seed,
        horizon=horizon,
        exact_encoder=args.exact_encoder,
        frame=args.frame,
        **({} if args.chunk is None else {"chunk": args.chunk}),
    )
    with progress_bar("validating", None, "model", is_quiet(args)):
        approval, _ = clear_file_model(args, plant, args.file, model=None, override=None)
    backend = args.backend or "joblib"
    with progress_bar("closed-loop runs", -(-spec.n_runs // spec.chunk), "chunk", is_quiet(args)) as bar:
        result = run_chain_montecarlo(
            args.file,
            trajectory,
            approval,
            spec,
            load_options=load_options(args),
            backend=backend,
            n_jobs=args.jobs,
            address=args.scheduler,
            progress=count_callback(bar),
        )
    written = folder.write_with(
        lambda stage: write_chain_montecarlo_report(result, stage, include_runs=not args.no_per_run_json)
    )
    for path in written.values():
        log.info("wrote %s", path)
    data = {"files": {k: str(v) for k, v in written.items()}, **result.to_dict(per_run=False)}
    write_json_target(json_out, data)
    if not emit_json(args, data):
        print(chain_montecarlo_markdown(result, figure=None))
    return 0 if not result.failed.any() else 1


def run_montecarlo(args: argparse.Namespace) -> int:
    if args.file is not None:
        return _montecarlo_file(args)
    from .robot_files import refuse_file_options

    refuse_file_options(args, {})
    file_only = [
        f
        for f, v in (
            ("--to", args.to),
            ("--frame", args.frame),
            ("--to-xyz", args.to_xyz),
            ("--backend", args.backend),
            ("--jobs", args.jobs),
            ("--scheduler", args.scheduler),
            ("--duration-ms", args.duration_ms),
        )
        if v
    ]
    if file_only:
        raise UsageError(f"{', '.join(file_only)}: allowed only with a FILE")
    folder = OutputFolder(args.output, "--output", args.force)
    folder.check(["montecarlo.png", "montecarlo.json", "montecarlo.md"])
    json_out = json_target(args)
    import numpy as np

    from ..control.montecarlo import MonteCarloSpec, validate_runs
    from ..control.montecarlo import run_montecarlo as run
    from ..control.sensing import Encoder
    from ..experiment import PAPER_EXPERIMENT
    from ..reports.montecarlo_report import montecarlo_dict, montecarlo_markdown, write_montecarlo_report

    spec = MonteCarloSpec(
        n_runs=args.n_runs,
        spread=args.spread,
        wn_hz=tuple(args.wn_hz),
        zeta=tuple(args.zeta),
        seed=args.seed,
        **({} if args.horizon_ms is None else {"horizon": args.horizon_ms * 1e-3}),
        **({} if args.chunk is None else {"chunk": args.chunk}),
        encoder=Encoder(
            resolution=None if args.exact_encoder else PAPER_EXPERIMENT.encoder_resolution,
            noise_std=args.noise_um * 1e-6,
        ),
    )
    approval = cleared_derived_model()
    with progress_bar("closed-loop runs", spec.n_runs, "run", is_quiet(args)) as bar:
        result = run(approval, spec, progress=count_callback(bar))
    if args.validate_runs > 0 and args.noise_um > 0:
        log.warning(
            "--noise-um: no re-simulation on the Pinocchio plant (a batch and a single run draw different noise)"
        )
    elif args.validate_runs > 0:
        picks = np.random.default_rng(spec.seed + 1).choice(
            spec.n_runs, min(args.validate_runs, spec.n_runs), replace=False
        )
        log.info("re-simulating runs %s on the Pinocchio plant ...", sorted(picks.tolist()))
        result = result.with_validation(validate_runs(approval, result, sorted(picks.tolist())))
    written = folder.write_with(
        lambda stage: write_montecarlo_report(result, stage, include_runs=not args.no_per_run_json)
    )
    for path in written.values():
        log.info("wrote %s", path)
    data = {"files": {k: str(v) for k, v in written.items()}, **montecarlo_dict(result, include_runs=False)}
    write_json_target(json_out, data)
    if not emit_json(args, data):
        print(montecarlo_markdown(result, figure=None))
    return 0


# ------------------------------------------------------------------------------------------ identify


def add_identify(p: argparse.ArgumentParser) -> None:
    from ..control.identification import SearchSettings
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
    from ..studies.backends import BACKENDS

    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="joblib",
        help="where the closed-loop batches run: serial (this process), joblib (local processes, the "
        "default) or dask (the numbers do not depend on it)",
    )
    p.add_argument(
        "--workers",
        "--jobs",
        dest="workers",
        type=integer(1),
        default=None,
        help="processes for the closed-loop batches (joblib; a local Dask cluster's workers; default: one "
        "per CPU; the numbers do not depend on it)",
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="with --backend dask: a Dask scheduler (tcp://host:8786); default a local cluster",
    )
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
    p.add_argument(
        "--n-states",
        type=integer(1),
        default=DEFAULT_N_STATES,
        help=f"states per validation (default {DEFAULT_N_STATES})",
    )


def run_identify(args: argparse.Namespace) -> int:
    folder = OutputFolder(args.output, "--output", args.force)
    folder.check(["identification.md", "identification.json"])
    json_out = json_target(args)
    from ..control.identification import SearchSettings

    if args.scheduler is not None and args.backend != "dask":
        raise UsageError("--scheduler: allowed only with --backend dask")
    settings = SearchSettings(
        n_global=args.samples,
        n_rounds=args.rounds,
        n_elite=args.elite,
        n_children=args.children,
        seed=args.seed,
        backend=args.backend,
        n_jobs=args.workers,
        address=args.scheduler,
    )
    target = None
    if args.shape == "on":
        from ..control.identification import TABLE_II_TARGET, ShapeTarget

        target = dataclasses.replace(TABLE_II_TARGET, shape=ShapeTarget(approach=tuple(args.approach)))
    elif tuple(args.approach) != ("any", "any"):
        raise UsageError("--approach needs --shape on")
    with folder.staging() as stage:
        result, checks, paths = run_identification(
            settings,
            stage,
            target=target,
            n_checks=args.check,
            n_replicates=args.replicates,
            n_states=args.n_states,
            quiet=is_quiet(args),
        )
        folder.commit(stage)
    written = folder.relocate(stage, paths)
    for path in written.values():
        log.info("wrote %s", path)
    report = json.loads(written["json"].read_text(encoding="utf-8"))
    write_json_target(json_out, report)
    if not emit_json(args, report):
        fits = result.fits("xy")
        print(
            f"{len(result.loss)} candidates in {result.seconds:.0f} s; {len(fits)} fit all four Table II numbers"
        )
        for path in written.values():
            print(f"wrote {path}")
    return 0
