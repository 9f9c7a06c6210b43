"""``ppm-pin montecarlo [FILE]``: batched closed-loop runs of a move over plant-parameter (a FILE:
its bodies' inertias) and gain uncertainty, and the distribution of settling time and accuracy.
"""

from __future__ import annotations

import argparse

from .arguments import UsageError, integer, real
from .closed_loop import _add_backend, _add_encoder, _add_horizon_ms, _add_wn_hz, _add_zeta, _check_scheduler
from .common import _cleared_derived_model, _emit_json, _is_quiet, _json_target, _write_json_target, log
from .outputs import _OutputFolder
from .terminal import _count_callback, _progress_bar


def add_montecarlo(p: argparse.ArgumentParser) -> None:
    from ..paper.control.montecarlo import MonteCarloSpec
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
    _add_wn_hz(p, d.wn_hz, "range of the loop natural frequency", span="range")
    _add_zeta(p, d.zeta, "range of the damping ratio", span="range")
    _add_horizon_ms(p, d.horizon * 1e3)
    p.add_argument(
        "--chunk",
        type=integer(1),
        default=None,
        help=f"runs advanced together (default {d.chunk}; with FILE {DEFAULT_CHAIN_CHUNK})",
    )
    _add_encoder(p, "0.2 um steps (with FILE: 0.2 um / 20-bit encoders)", 0.0)
    p.add_argument(
        "--validate-runs",
        type=integer(0),
        default=3,
        help="runs re-simulated on the Pinocchio plant for comparison, an integer >= 0 (default 3)",
    )
    p.add_argument("--no-per-run-json", action="store_true", help="leave the per-run arrays out of the JSON")
    from .file_moves import _add_move_arguments
    from .robot_files import _add_file_arguments

    _add_backend(p, "runs", None, only="with FILE")
    _add_move_arguments(p)
    _add_file_arguments(p, "Monte-Carlo of a move of it over its bodies' inertias and the gains")


def _montecarlo_file(args: argparse.Namespace) -> int:
    """``montecarlo FILE``: perturbed-inertia runs of a move of the file's mechanism."""
    from ..control.moves import require_full_actuation
    from ..reports.chain_montecarlo_report import chain_montecarlo_markdown, write_chain_montecarlo_report
    from ..studies.montecarlo import ChainMonteCarloSpec, run_chain_montecarlo
    from .file_moves import _clear_file_model, _file_trajectory, log_move
    from .robot_files import _load_file, load_options

    given = [f for f, v in (("--noise-um", args.noise_um), ("--validate-runs", args.validate_runs != 3)) if v]
    if given:
        raise UsageError(f"{', '.join(given)}: apply to the paper's robot, not to a FILE ({args.file})")
    backend = _check_scheduler(args)
    folder = _OutputFolder(args.output, "--output", args.force)
    folder.check(["montecarlo.png", "montecarlo.json", "montecarlo.md"])
    json_out = _json_target(args)
    plant = _load_file(args.file, args)
    plant.name = args.file
    require_full_actuation(plant)
    trajectory = _file_trajectory(args, plant)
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
    with _progress_bar("validating", None, "model", _is_quiet(args)):
        approval, _ = _clear_file_model(args, plant, args.file, model=None, override=None)
    with _progress_bar("closed-loop runs", -(-spec.n_runs // spec.chunk), "chunk", _is_quiet(args)) as bar:
        result = run_chain_montecarlo(
            args.file,
            trajectory,
            approval,
            spec,
            load_options=load_options(args),
            backend=backend,
            n_jobs=args.jobs,
            address=args.scheduler,
            progress=_count_callback(bar),
        )
    written = folder.write_with(
        lambda stage: write_chain_montecarlo_report(result, stage, include_runs=not args.no_per_run_json)
    )
    for path in written.values():
        log.info("wrote %s", path)
    data = {"files": {k: str(v) for k, v in written.items()}, **result.to_dict(per_run=False)}
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print(chain_montecarlo_markdown(result, figure=None))
    return 0 if not result.failed.any() else 1


def run_montecarlo(args: argparse.Namespace) -> int:
    if args.file is not None:
        return _montecarlo_file(args)
    from .robot_files import _refuse_file_options

    _refuse_file_options(args, {})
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
    folder = _OutputFolder(args.output, "--output", args.force)
    folder.check(["montecarlo.png", "montecarlo.json", "montecarlo.md"])
    json_out = _json_target(args)
    import numpy as np

    from ..control.sensing import Encoder
    from ..paper.control.montecarlo import MonteCarloSpec, validate_runs
    from ..paper.control.montecarlo import run_montecarlo as run
    from ..paper.experiment import PAPER_EXPERIMENT
    from ..paper.reports.montecarlo_report import (
        montecarlo_dict,
        montecarlo_markdown,
        write_montecarlo_report,
    )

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
    approval = _cleared_derived_model()
    with _progress_bar("closed-loop runs", spec.n_runs, "run", _is_quiet(args)) as bar:
        result = run(approval, spec, progress=_count_callback(bar))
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
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print(montecarlo_markdown(result, figure=None))
    return 0
