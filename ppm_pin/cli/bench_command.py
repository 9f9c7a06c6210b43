"""``ppm-pin bench [FILE]``: check, then time the dynamics queries, validation and simulation
beside ``pin.constraintDynamics`` (and MuJoCo); exit code 1 if a check fails.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from .arguments import UsageError, _add_n_states, integer
from .common import _is_quiet, _json_target, log
from .outputs import _OutputFile
from .robot_files import (
    _add_load_options,
    _checked_file,
    _load_file,
)
from .terminal import _progress_bar, _step_callback


def add_bench(p: argparse.ArgumentParser) -> None:
    from ..benchmarking import BenchConfig

    d = BenchConfig()
    p.add_argument(
        "--quick",
        action="store_true",
        help="tiny sizes (seconds; a smoke test: its timings say nothing about the targets)",
    )
    _add_n_states(p, None, "states of the per-call rows", shown=d.n_states)
    p.add_argument(
        "--n-vectorised",
        type=integer(1),
        default=None,
        help=f"states of the batched rows (default {d.n_vectorised})",
    )
    p.add_argument(
        "--n-harness",
        type=integer(1),
        default=None,
        help=f"states of the harness rows (default {d.n_harness})",
    )
    p.add_argument("--rounds", type=integer(1), default=None, help=f"timing rounds (default {d.rounds})")
    p.add_argument(
        "--heavy-rounds",
        type=integer(1),
        default=None,
        help=f"rounds of simulations and harness (default {d.heavy_rounds})",
    )
    p.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo rows")
    p.add_argument(
        "--identification",
        action="store_true",
        help="also time the Table II identification: one batch and the default search (minutes)",
    )
    p.add_argument(
        "--closed-form-detail",
        action="store_true",
        help="also run the bare closed-form kernels (benchmarks/bench_closed_form.py) and report them",
    )
    p.add_argument("--markdown", metavar="PATH", default=None, help="also write the Markdown table to PATH")
    p.add_argument(
        "--model",
        metavar="FILE",
        default=None,
        help="benchmark the closed-chain engine on this robot file instead (URDF+, URDF + robot.yaml, "
        "onshape URDF, MJCF): its constraintDynamics anchor, dynamics from full states, warm-started "
        "dynamics, forward and inverse dynamics, derivatives, each checked first (default: the paper's robot)",
    )
    p.add_argument(
        "file",
        nargs="?",
        default=None,
        metavar="FILE",
        help="a robot file: the same as --model FILE (bench FILE)",
    )
    _add_load_options(p, "--model FILE")


def run_bench(args: argparse.Namespace) -> int:
    md_file = None if args.markdown is None else _OutputFile(args.markdown, "--markdown", args.force)
    json_out = _json_target(args)
    from ..benchmarking import BenchConfig, run_benchmarks, to_json, to_markdown

    base = BenchConfig.tiny() if args.quick else BenchConfig()
    changes = {
        k: v
        for k, v in (
            ("n_states", args.n_states),
            ("n_vectorised", args.n_vectorised),
            ("n_harness", args.n_harness),
            ("rounds", args.rounds),
            ("heavy_rounds", args.heavy_rounds),
        )
        if v is not None
    }
    if args.file is not None:
        if args.model is not None and args.model != args.file:
            raise UsageError(f"FILE {args.file} and --model {args.model}: give the robot file once")
        args.model = args.file
    model_file = _checked_file(args, "--model")
    cases = None
    if model_file is not None:
        if args.closed_form_detail:
            raise UsageError("--closed-form-detail: applies to the paper's robot, not to --model FILE")
        if args.identification:
            raise UsageError("--identification: applies to the paper's robot, not to --model FILE")
        from ..benchmarking.cases_closed_chain import file_cases

        chain = _load_file(model_file, args)  # a file that does not load is bad input (exit 2)
        cases = file_cases(model_file, model=chain)
    elif args.identification:
        from ..benchmarking.cases import default_cases
        from ..benchmarking.identification_cases import identification_cases

        cases = default_cases() + identification_cases()
    config = dataclasses.replace(
        base, mujoco=not args.no_mujoco, identification=args.identification, seed=args.seed, **changes
    )
    log.info("checking, then timing, every row (%s)", "quick sizes" if args.quick else "full sizes")
    with _progress_bar("bench", None, "step", _is_quiet(args)) as bar:
        result = run_benchmarks(config, cases=cases, progress=_step_callback(bar, log.debug))
    if args.closed_form_detail:
        from ..benchmarking.closed_form_detail import closed_form_detail
        from ..errors import BenchmarkUnavailableError

        log.info("running the bare closed-form kernels ...")
        try:
            result.extra["closed_form_detail"] = closed_form_detail(config.n_vectorised, config.rounds)
        except BenchmarkUnavailableError as exc:
            log.warning("closed-form detail not available: %s", exc)
    markdown = to_markdown(result)
    text_json = to_json(result) + "\n"
    if md_file is not None:  # files first: a closed stdout pipe must not lose them
        md_file.write_text(markdown)
        log.info("wrote %s", md_file.path)
    if json_out is not None:
        json_out.write_text(text_json)
        log.info("wrote %s", json_out.path)
    if args.json == "-":
        sys.stdout.write(text_json)
    else:
        print(markdown)
    return 0 if result.all_checks_passed else 1
