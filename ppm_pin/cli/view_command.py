"""``ppm-pin view [FILE]``: the mechanism in meshcat (a local server until Ctrl-C, or a
self-contained HTML file with ``--export``), still, animating a move or a closed-loop run.
"""

from __future__ import annotations

import argparse

from .arguments import UsageError, integer, real
from .common import _cleared_derived_model, _is_quiet, log
from .outputs import _OutputFile
from .robot_files import (
    _add_file_arguments,
    _refuse_file_options,
    load_options,
)
from .terminal import _fraction_callback, _progress_bar

VIEW_REPEAT = 100
"""How many times ``ppm-pin view`` plays an animation (the library plays it once)."""


def add_view(p: argparse.ArgumentParser) -> None:
    from ..paper.viewer import DEFAULT_FPS, DEFAULT_TIME_SCALE

    motion = p.add_mutually_exclusive_group()
    motion.add_argument(
        "--q-mm",
        "--q",
        dest="q_mm",
        nargs=2,
        type=real("mm"),
        default=None,
        metavar=("D1", "D3"),
        help="actuator positions [mm] (default: the experiment's start point through eq. (2)); "
        "--q is the older spelling, also in mm",
    )
    motion.add_argument(
        "--animate",
        action="store_true",
        help="animate the paper's 70 ms move (Section V); with FILE the move of --to or --frame/--to-xyz",
    )
    motion.add_argument(
        "--simulate",
        action="store_true",
        help="animate a closed-loop simulation of the paper's move (with FILE: of the --to or --to-xyz move)",
    )
    p.add_argument(
        "--time-scale",
        type=real("-", 0.0, strict=True),
        default=DEFAULT_TIME_SCALE,
        help=f"slow-motion factor [-] (default {DEFAULT_TIME_SCALE:g})",
    )
    p.add_argument(
        "--fps",
        type=integer(1),
        default=DEFAULT_FPS,
        help=f"animation frames per second (default {DEFAULT_FPS})",
    )
    p.add_argument(
        "--repeat",
        type=integer(1),
        default=VIEW_REPEAT,
        help=f"how many times the animation plays (default {VIEW_REPEAT})",
    )
    p.add_argument(
        "--no-workspace", dest="workspace", action="store_false", help="do not draw G's reachable workspace"
    )
    p.add_argument("--export", metavar="PATH", default=None, help="write a self-contained HTML file and exit")
    p.add_argument(
        "--open",
        action="store_true",
        help="open the viewer (or the --export file) in the default web browser",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address the viewer's page listens on (default 127.0.0.1; others are unauthenticated: "
        "prefer an SSH tunnel, see docs/notebooks.md)",
    )
    p.add_argument(
        "--port",
        type=integer(1),
        default=None,
        help="web port, an integer >= 1 (default: the first free from 7000)",
    )
    from .file_moves import _add_move_arguments

    _add_move_arguments(p)
    _add_file_arguments(p, "show it, with a marker on each side of every loop closure")


def _file_motion(args: argparse.Namespace, chain):
    """``(times, x)`` of ``view FILE --animate`` (the planned move) or ``--simulate`` (a closed-loop run)."""
    import numpy as np

    from .file_moves import _clear_file_model, _file_trajectory, log_move

    trajectory = _file_trajectory(args, chain)
    log_move(trajectory, chain)
    if args.animate:
        t = np.linspace(0.0, trajectory.duration, 201)
        return t, trajectory.sample(t)[0]
    from ..control.moves import require_full_actuation, simulate_move
    from ..errors import TrajectoryError

    require_full_actuation(chain)
    approval, _ = _clear_file_model(args, chain, args.file, model=None, override=None)
    with _progress_bar("simulating the move", 100, "%", _is_quiet(args)) as bar:
        run = simulate_move(chain, trajectory, approval, frame=args.frame, progress=_fraction_callback(bar))
    if not run.completed:
        raise TrajectoryError(f"the simulated run failed: {run.result.failure}")
    log.info("simulated %.0f ms of the eq. (18) loop on %s", run.result.t[-1] * 1e3, args.file)
    return run.result.t, run.result.q[0]


def _view_file(args: argparse.Namespace, target: _OutputFile | None) -> int:
    from ..viewer import view_file

    moving = args.animate or args.simulate
    if not moving:
        given = [
            f
            for f, v in (("--to", args.to), ("--to-xyz", args.to_xyz), ("--duration-ms", args.duration_ms))
            if v
        ]
        if given:
            raise UsageError(f"{', '.join(given)}: allowed only with --animate or --simulate")
    view = view_file(args.file, host=args.host, port=args.port, **load_options(args))
    try:
        if moving:
            times, x = _file_motion(args, view.model)
            view.animate(
                times,
                x,
                time_scale=args.time_scale,
                fps=args.fps,
                repetitions=args.repeat,
                path_frame=args.frame,
            )
        if target is not None:
            with target.staged() as tmp:
                view.export_html(tmp)
            log.info("wrote %s (self-contained; open it in a browser)", target.path)
            return 0
        print(f"meshcat viewer: {view.url}", flush=True)
        print("press Ctrl-C to stop", flush=True)
        view.wait()
    finally:
        view.close()
    return 0


def run_view(args: argparse.Namespace) -> int:
    import numpy as np

    target = None if args.export is None else _OutputFile(args.export, "--export", args.force)
    _refuse_file_options(args, {"--q-mm": args.q_mm is not None})
    if args.file is not None:
        return _view_file(args, target)
    file_only = [
        f
        for f, v in (
            ("--to", args.to),
            ("--frame", args.frame),
            ("--to-xyz", args.to_xyz),
            ("--duration-ms", args.duration_ms),
        )
        if v
    ]
    if file_only:
        raise UsageError(f"{', '.join(file_only)}: allowed only with a FILE")
    from ..errors import ActuatorRangeError
    from ..paper.parameters import Parameters
    from ..paper.viewer import export_html, show

    params = Parameters.paper()
    q = None if args.q_mm is None else np.array(args.q_mm, dtype=float) * 1e-3
    motion = None
    if args.simulate:
        motion = _simulated_motion(params, _is_quiet(args))
    elif args.animate:
        from ..paper.control import paper_move

        motion = paper_move(params)
    options = {}
    if motion is not None:
        options = {"time_scale": args.time_scale, "fps": args.fps, "repetitions": args.repeat}
    try:
        if target is not None:
            with target.staged() as tmp:
                export_html(tmp, q, motion=motion, params=params, workspace=args.workspace, **options)
            log.info("wrote %s (self-contained; open it in a browser, no server needed)", target.path)
            if args.open:
                import webbrowser

                webbrowser.open(target.path.resolve().as_uri(), new=2)
            return 0
        # Ctrl-C while starting: the viewer stops its server; main() reports it (exit 130)
        view = show(
            q,
            motion=motion,
            params=params,
            workspace=args.workspace,
            host=args.host,
            port=args.port,
            **options,
        )
    except ActuatorRangeError as exc:
        if args.q_mm is None:
            raise
        raise ActuatorRangeError(f"{exc} (note: --q-mm takes D1 D3 in mm)") from exc
    import signal

    # Ctrl-C stops the viewer from the moment its URL is printed, also in a process started with
    # SIGINT ignored (a job in the background of a script); wait() then takes over until SIGINT/SIGTERM.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        print(f"meshcat viewer: {view.url}", flush=True)
        print("press Ctrl-C to stop", flush=True)
        if args.open:
            view.open()
        view.wait()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGINT, previous)
        log.info("stopping the viewer")
        view.close()
    return 0


def _simulated_motion(params, quiet: bool):
    """(times [s], q [m]) of a closed-loop run of the paper's move, for ``view --simulate``.

    The eq. (18) controller at 2 kHz with 0.2 um encoders on the Pinocchio
    plant (:func:`ppm_pin.paper.control.study.run_case`, preset ``quantisation``),
    its model the derived closed form cleared by the validation gate.
    """
    import numpy as np

    from ..errors import TrajectoryError
    from ..paper.control.study import run_case

    approval = _cleared_derived_model(params)
    with _progress_bar("simulating the paper's move", 100, "%", quiet) as bar:
        case = run_case(approval, "quantisation", params=params, progress=_fraction_callback(bar))
    if not case.ok:
        raise TrajectoryError(f"the simulated run failed: {case.failure}")
    result = case.result
    error = np.max(np.abs(result.q[0] - result.q_des))  # q_des: (K, 2), shared by the runs
    log.info(
        "simulated %.0f ms of the eq. (18) loop (%s) on the Pinocchio plant; largest tracking error %.2f um",
        result.t[-1] * 1e3,
        case.model_label,
        error * 1e6,
    )
    return result.t, result.q[0]
