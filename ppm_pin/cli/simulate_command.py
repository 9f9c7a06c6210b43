"""``ppm-pin simulate [FILE]``: one closed-loop run of eq. (18) on the Pinocchio plant (the paper's
move, or a move of a FILE's mechanism), every argument, the sampled loop's stability and the
output checked before the controller model is validated; exit code 1 when the run fails or the
loop is unstable.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import warnings

from .arguments import UsageError, real
from .closed_loop import (
    _add_effects,
    _add_encoder,
    _add_force_constant,
    _add_horizon_ms,
    _add_wn_hz,
    _add_zeta,
    _check_horizon,
)
from .common import _emit_json, _is_quiet, _json_target, _write_json_target, log
from .outputs import _OutputFolder
from .terminal import _fraction_callback, _progress_bar, _step_callback, fmt, table


def add_simulate(p: argparse.ArgumentParser) -> None:
    from ..control.gains import DEFAULT_KI_RATIO, DEFAULT_ZETA
    from ..paper.control.rig import PAPER_FORCE_LIMIT
    from ..paper.control.study import DEFAULT_HORIZON, MODEL_CHOICES, default_wn_hz
    from ..paper.experiment import PAPER_EXPERIMENT as E
    from .file_moves import _add_move_arguments
    from .robot_files import _add_file_arguments, _model_or_spec

    p.add_argument(
        "--model",
        type=_model_or_spec(MODEL_CHOICES),
        default=None,
        metavar="MODEL",
        help=f"controller model: one of {', '.join(MODEL_CHOICES)} (default derived); with FILE: reference "
        "(the file's own, the default) or your own PATH.py:NAME / MODULE:NAME, validated against the file",
    )
    p.add_argument(
        "--override",
        metavar="REASON",
        default=None,
        help="run a model that fails validation anyway (the reason is shown in every report)",
    )
    _add_wn_hz(p, default_wn_hz())
    _add_zeta(p, DEFAULT_ZETA)
    p.add_argument(
        "--ki-ratio",
        type=real("-", 0.0, strict=True, maximum=1.0, maximum_strict=True),
        default=DEFAULT_KI_RATIO,
        help=f"Ki / (Kd Kp) [-], in (0, 1) (default {DEFAULT_KI_RATIO:g})",
    )
    _add_effects(
        p, None, "non-ideality preset of the paper's robot (default quantisation: the 0.2 um encoders)"
    )
    _add_encoder(p, "0.2 um steps (with FILE: 0.2 um / 20-bit encoders)", None)
    p.add_argument(
        "--friction",
        nargs=2,
        type=real("N, N s/m", 0.0),
        default=None,
        metavar=("FC", "B"),
        help="Coulomb [N] and viscous [N s/m] friction per slider (with FILE: per coordinate, in its units)",
    )
    p.add_argument(
        "--mass-scale",
        type=real("-", 0.0, strict=True),
        default=None,
        help="plant masses and inertias x this factor [-]",
    )
    p.add_argument(
        "--disturbance",
        nargs=2,
        type=real("N"),
        default=None,
        metavar=("F1", "F3"),
        help="constant force on the sliders [N]",
    )
    p.add_argument(
        "--delay-ms",
        type=real("ms", 0.0),
        default=None,
        help="actuation delay [ms], a multiple of the 0.05 ms plant step (0.5 = one 2 kHz sample)",
    )
    p.add_argument(
        "--actuator-lag-ms",
        type=real("ms", 0.0),
        default=None,
        help="first-order actuator (current-loop) time constant [ms] (0 = none)",
    )
    p.add_argument(
        "--allow-unstable",
        action="store_true",
        help="simulate even when the sampled loop (gains, delay, lag) is predicted unstable (exit code 1)",
    )
    p.add_argument(
        "--force-limit",
        type=real("N", 0.0, strict=True),
        default=None,
        help=f"actuator force limit [N] (default {PAPER_FORCE_LIMIT:g}; with FILE: the file's effort "
        "limits, in N or N m)",
    )
    _add_force_constant(p)
    start_mm = " ".join(f"{1e3 * v:g}" for v in E.start_xy)
    goal_mm = " ".join(f"{1e3 * v:g}" for v in E.goal_xy)
    p.add_argument(
        "--start-mm",
        "--start",
        dest="start_mm",
        nargs=2,
        type=real("mm"),
        default=None,
        metavar=("X", "Y"),
        help=f"start of G [mm] (default {start_mm}); --start is the older spelling, also in mm",
    )
    p.add_argument(
        "--goal-mm",
        "--goal",
        dest="goal_mm",
        nargs=2,
        type=real("mm"),
        default=None,
        metavar=("X", "Y"),
        help=f"goal of G [mm] (default {goal_mm}); --goal is the older spelling, also in mm",
    )
    _add_horizon_ms(
        p, DEFAULT_HORIZON * 1e3, "simulated time", ", longer than the move plus the 20 ms accuracy window"
    )
    _add_move_arguments(p, paper_ms=E.duration * 1e3)
    _add_file_arguments(p, "simulate a move of it under eq. (18), its own closed chain as the plant")


def _checked_loop(args: argparse.Namespace, n: int, period: float, *, delay, lag, horizon: float):
    """The gains of ``--wn-hz --zeta --ki-ratio`` for ``n`` coordinates and the sampled loop's spectral
    radius (None: unstable, run only with ``--allow-unstable``), checked before any long work.

    Errors name the options they come from (``--wn-hz 1e300``: Kp = wn^2 overflows).
    """
    from ..control.controller import DEFAULT_DERIVATIVE_CUTOFF
    from ..control.gains import PIDGains, check_sampled_stability
    from ..errors import ParameterError, PPMError, UnstableGainsError

    if not delay < horizon:  # before the stability check, whose matrix grows with the delay
        raise UsageError(
            f"--delay-ms {delay * 1e3:g}: allowed: < {horizon * 1e3:g} ms, the simulated horizon "
            "(--horizon-ms); no command would act in the run"
        )
    options = f"--wn-hz {args.wn_hz:g} --zeta {args.zeta:g} --ki-ratio {args.ki_ratio:g}"
    try:
        gains = PIDGains.from_damping(
            zeta=args.zeta, wn=2 * math.pi * args.wn_hz, ki_ratio=args.ki_ratio, n=n
        )
    except PPMError as exc:
        raise UsageError(f"{options}: {exc}") from None
    options += f" --delay-ms {delay * 1e3:g}" if delay else ""
    options += f" --actuator-lag-ms {lag * 1e3:g}" if lag else ""
    try:
        return gains, check_sampled_stability(
            gains, period, DEFAULT_DERIVATIVE_CUTOFF, delay=delay, actuator_time_constant=lag or None
        )
    except UnstableGainsError as exc:
        if not args.allow_unstable:
            raise UnstableGainsError(f"{options}: {exc}; --allow-unstable simulates it anyway") from None
        log.warning("%s; simulating it anyway (--allow-unstable)", exc)
        return gains, None
    except ParameterError as exc:  # e.g. a delay of more than MAX_DELAY_PERIODS control periods
        raise UsageError(f"{options}: {exc}") from None


def _simulate_plan(args: argparse.Namespace, params):
    """Every argument of ``simulate`` checked and turned into library objects, before any long work."""
    import numpy as np

    from ..control.plant import Friction, StepDisturbance
    from ..control.simulation import delay_steps
    from ..errors import PPMError, TrajectoryError
    from ..paper.control.rig import PAPER_PLANT_RATE
    from ..paper.control.scenarios import PRESETS
    from ..paper.control.study import DEFAULT_HORIZON
    from ..paper.control.trajectory import quintic_move
    from ..paper.experiment import PAPER_EXPERIMENT as E

    start = np.array(args.start_mm) * 1e-3 if args.start_mm else np.array(E.start_xy)
    goal = np.array(args.goal_mm) * 1e-3 if args.goal_mm else np.array(E.goal_xy)
    duration = E.duration if args.duration_ms is None else args.duration_ms * 1e-3
    horizon = DEFAULT_HORIZON if args.horizon_ms is None else args.horizon_ms * 1e-3
    _check_horizon(horizon, duration)
    try:
        trajectory = quintic_move(start, goal, duration, params)
    except TrajectoryError as exc:  # the library speaks in m: say which flags, in their unit
        move = " -> ".join(f"({1e3 * p[0]:g}, {1e3 * p[1]:g})" for p in (start, goal))
        raise TrajectoryError(f"--start-mm/--goal-mm: the move {move} mm is not allowed: {exc}") from None
    changes: dict = {}
    if args.exact_encoder:
        changes["quantisation"] = False
    if args.noise_um is not None:
        changes["noise_std"] = args.noise_um * 1e-6
    if args.friction is not None:
        changes["friction"] = Friction(coulomb=args.friction[0], viscous=args.friction[1])
    if args.mass_scale is not None:
        changes["mass_scale"] = args.mass_scale
    if args.disturbance is not None:
        changes["disturbance"] = StepDisturbance(force=tuple(args.disturbance))
    if args.delay_ms is not None:
        changes["delay"] = args.delay_ms * 1e-3
    if args.actuator_lag_ms is not None:
        changes["actuator_time_constant"] = args.actuator_lag_ms * 1e-3
    preset = args.effects or "quantisation"
    effects = dataclasses.replace(PRESETS[preset], **changes) if changes else PRESETS[preset]
    effects_arg = effects if changes else preset
    if args.mass_scale is not None:
        try:
            effects.plant_params(params)
        except PPMError as exc:  # e.g. --mass-scale 1e-300: a mass underflows to 0
            raise UsageError(f"--mass-scale {args.mass_scale:g}: {exc}") from None
    try:
        n_delay = delay_steps(effects.delay, PAPER_PLANT_RATE)
    except Exception as exc:
        raise UsageError(f"--delay-ms: {exc}") from None
    gains, rho = _checked_loop(
        args,
        2,
        1.0 / E.control_rate,
        delay=n_delay / PAPER_PLANT_RATE,
        lag=effects.actuator_time_constant,
        horizon=horizon,
    )
    plan = {
        "start": start,
        "goal": goal,
        "duration": duration,
        "horizon": horizon,
        "trajectory": trajectory,
        "effects": effects_arg,
        "gains": gains,
        "zeta": args.zeta,
        "ki_ratio": args.ki_ratio,
        "stable": rho is not None,
        "spectral_radius": rho,
    }
    return plan


def _metrics_rows(m) -> tuple[list[list[str]], list[list[str]]]:
    """The terminal tables of :class:`~ppm_pin.paper.control.metrics.ExperimentMetrics`: quantity, X/F1, Y/F3
    (the end effector's rows, then the actuators')."""
    rows = [
        ["settling time [ms]", fmt(1e3 * m.settling_time[0], 1), fmt(1e3 * m.settling_time[1], 1)],
        ["end-point accuracy [um]", fmt(1e6 * m.accuracy[0], 3), fmt(1e6 * m.accuracy[1], 3)],
        [
            "max tracking error [um]",
            fmt(1e6 * m.max_tracking_error[0], 3),
            fmt(1e6 * m.max_tracking_error[1], 3),
        ],
        ["apparent mass at G [kg]", fmt(m.apparent_mass[0], 3), fmt(m.apparent_mass[1], 3)],
    ]
    rows2 = [
        ["max joint error [um]", fmt(1e6 * m.max_joint_error[0], 3), fmt(1e6 * m.max_joint_error[1], 3)],
        ["peak force [N]", fmt(m.peak_force[0], 2), fmt(m.peak_force[1], 2)],
        ["peak power [W]", fmt(m.peak_power[0], 2), fmt(m.peak_power[1], 2)],
    ]
    if m.peak_current is not None:
        rows2.append(["peak current [A]", fmt(m.peak_current[0], 2), fmt(m.peak_current[1], 2)])
    return rows, rows2


def format_case(case, plan: dict) -> str:
    """A simulated case as labelled tables (units in the row names)."""
    mm = " -> ".join(f"({1e3 * p[0]:.3f}, {1e3 * p[1]:.3f})" for p in (plan["start"], plan["goal"]))
    lines = [
        f"controller model  {case.model_label}",
        f"non-idealities    {case.effects_description}",
        f"move of G [mm]    {mm} in {1e3 * plan['duration']:g} ms; {1e3 * plan['horizon']:g} ms simulated",
        f"gains             wn = {case.wn_hz:g} Hz, zeta = {plan['zeta']:g}, Ki/(Kd Kp) = {plan['ki_ratio']:g}"
        + (
            ""
            if plan["spectral_radius"] is None
            else f"; sampled-loop spectral radius {plan['spectral_radius']:.4f}"
        ),
    ]
    if not plan["stable"]:
        lines.append("loop              UNSTABLE (sampled spectral radius >= 1)")
    if not case.ok:
        lines += ["", f"run failed: {case.failure}"]
        return "\n".join(lines)
    m = case.metrics
    rows, rows2 = _metrics_rows(m)
    lines += ["", table(["G", "X", "Y"], rows), "", table(["actuators", "F1 (d1)", "F3 (d3)"], rows2), ""]
    lines.append(f"moving mass (total) [kg]  {m.moving_mass:.3f}")
    if m.max_closure_gap is not None:
        lines.append(f"max closure gap [m]       {m.max_closure_gap:.2e}")
    return "\n".join(lines)


def run_simulate(args: argparse.Namespace) -> int:
    if args.file is not None:
        return _simulate_file(args)
    from .robot_files import _refuse_file_options

    _refuse_file_options(args, {})
    file_only = [f for f, v in (("--to", args.to), ("--frame", args.frame), ("--to-xyz", args.to_xyz)) if v]
    if file_only:
        raise UsageError(
            f"{', '.join(file_only)}: allowed only with a FILE (the paper's move is --start-mm/--goal-mm)"
        )
    from .user_model import _is_model_spec

    if args.model is not None and _is_model_spec(args.model):
        raise UsageError(
            f"--model {args.model}: a model of your own drives a FILE's mechanism (simulate FILE --model ...); "
            "for the paper's robot choose a built-in model"
        )
    folder = None if args.output is None else _OutputFolder(args.output, "--output", args.force)
    if folder is not None:
        folder.check(["report.md", "report.json"])
    json_out = _json_target(args)
    from ..control.simulation import UnstableLoopWarning
    from ..paper.control.rig import PAPER_FORCE_LIMIT
    from ..paper.control.study import controller_models, run_case
    from ..paper.parameters import Parameters

    params = Parameters.paper()
    plan = _simulate_plan(args, params)
    with _progress_bar("validating", None, "model", _is_quiet(args)) as bar:
        cleared = controller_models(
            [args.model or "derived"],
            params,
            on_failure="override" if args.override else "raise",
            reason=args.override or "",
            progress=_step_callback(bar, log.debug),
        )[0]
    log.info("simulating %g ms with %s", plan["horizon"] * 1e3, cleared.approval.label)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableLoopWarning)  # checked and reported above
        with _progress_bar("closed loop", 100, "%", _is_quiet(args)) as bar:
            case = run_case(
                cleared.approval,
                plan["effects"],
                trajectory=plan["trajectory"],
                params=params,
                gains=plan["gains"],
                horizon=plan["horizon"],
                force_limit=PAPER_FORCE_LIMIT if args.force_limit is None else args.force_limit,
                force_constant=args.force_constant,
                seed=args.seed,
                progress=_fraction_callback(bar),
            )
    written = {}
    if folder is not None:
        from ..paper.reports.experiment_report import write_experiment_report

        written = folder.write_with(
            lambda stage: write_experiment_report(
                [case],
                stage,
                params=params,
                gains=plan["gains"],
                validations=[(cleared.approval.label, cleared.report)],
                settings={"command": args.command_line, "horizon_ms": plan["horizon"] * 1e3},
            )
        )
        log.info("wrote %s and %s (%d figures)", written["markdown"], written["json"], len(written) - 2)
    data = {
        "model": case.model_label,
        "effects": case.effects_description,
        "start_G_mm": plan["start"] * 1e3,
        "goal_G_mm": plan["goal"] * 1e3,
        "duration_ms": plan["duration"] * 1e3,
        "horizon_ms": plan["horizon"] * 1e3,
        "gains": plan["gains"].to_dict(),
        "wn_hz": case.wn_hz,
        "sampled_loop_stable": plan["stable"],
        "sampled_spectral_radius": plan["spectral_radius"],
        "completed": case.ok,
        "failure": case.failure or None,
        "metrics": None if case.metrics is None else case.metrics.to_dict(),
        "files": {k: str(v) for k, v in written.items()},
    }
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        print(format_case(case, plan))
    if not case.ok:
        log.error("the run failed: %s", case.failure)
        return 1
    if not plan["stable"]:
        log.error("the sampled loop is unstable with these gains, delay and lag")
        return 1
    return 0


def _simulate_file(args: argparse.Namespace) -> int:
    """``simulate FILE``: a move of the file's mechanism under eq. (18), its own closed chain the plant."""
    import numpy as np

    from ..control.moves import DEFAULT_SETTLE_TIME, chain_encoder, require_full_actuation, simulate_move
    from ..control.plant import Friction
    from ..control.simulation import UnstableLoopWarning, delay_steps
    from .file_moves import _clear_file_model, _file_trajectory, log_move
    from .robot_files import _load_file

    paper_only = {
        "--start-mm/--goal-mm": args.start_mm is not None or args.goal_mm is not None,
        "--effects": args.effects is not None,
        "--mass-scale": args.mass_scale is not None,
        "--disturbance": args.disturbance is not None,
        "--noise-um": args.noise_um is not None,
        "--force-constant": args.force_constant is not None,
    }
    given = [k for k, v in paper_only.items() if v]
    if given:
        raise UsageError(f"{', '.join(given)}: apply to the paper's robot, not to a FILE ({args.file})")
    folder = None if args.output is None else _OutputFolder(args.output, "--output", args.force)
    if folder is not None:
        folder.check(["move.md", "move.json", "move_tracking.png"])
    json_out = _json_target(args)
    plant = _load_file(args.file, args)
    plant.name = args.file
    require_full_actuation(plant)
    trajectory = _file_trajectory(args, plant)
    log_move(trajectory, plant)
    if args.frame is not None:
        from ..models.frames import frame_id

        frame_id(plant, args.frame)
    horizon = None if args.horizon_ms is None else args.horizon_ms * 1e-3
    if horizon is not None:
        _check_horizon(horizon, trajectory.duration)
    plant_rate = 10.0 * 2000.0
    delay = 0.0 if args.delay_ms is None else args.delay_ms * 1e-3
    try:
        delay_steps(delay, plant_rate)
    except Exception as exc:
        raise UsageError(f"--delay-ms: {exc}") from None
    lag = 0.0 if args.actuator_lag_ms is None else args.actuator_lag_ms * 1e-3
    move_horizon = trajectory.duration + DEFAULT_SETTLE_TIME if horizon is None else horizon
    gains, rho = _checked_loop(args, plant.nv, 1.0 / 2000.0, delay=delay, lag=lag, horizon=move_horizon)
    with _progress_bar("validating", None, "model", _is_quiet(args)):
        approval, report = _clear_file_model(args, plant, args.file, model=args.model, override=args.override)
    log.info("controller model: %s", approval.label)
    friction = None if args.friction is None else Friction(coulomb=args.friction[0], viscous=args.friction[1])
    encoder = chain_encoder(plant, None, None) if args.exact_encoder else chain_encoder(plant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableLoopWarning)  # checked and reported above
        with _progress_bar("closed loop", 100, "%", _is_quiet(args)) as bar:
            run = simulate_move(
                plant,
                trajectory,
                approval,
                gains=gains,
                horizon=horizon,
                encoder=encoder,
                friction=friction,
                delay=delay,
                actuator_time_constant=lag,
                force_limit=args.force_limit,
                frame=args.frame,
                seed=args.seed,
                on_error="truncate",
                progress=_fraction_callback(bar),
            )
    written = {}
    if folder is not None:
        from ..reports.move_report import write_move_report

        written = folder.write_with(
            lambda stage: write_move_report(
                run, stage, chain=plant, source=args.file, validation=report, command=args.command_line
            )
        )
        log.info("wrote %s, %s and %s", written["markdown"], written["json"], written["tracking"])
    from ..reports.move_report import format_move_table

    data = {
        "file": args.file,
        "model": run.controller_label,
        "validation_passed": bool(report.passed),
        "coordinates": list(plant.coordinates),
        "settings": run.settings,
        "gains": gains.to_dict(),
        "sampled_loop_stable": rho is not None,
        "sampled_spectral_radius": rho,
        "completed": run.completed,
        "failure": run.result.failure or None,
        "metrics": None if run.metrics is None else run.metrics.to_dict(),
        "files": {k: str(v) for k, v in written.items()},
    }
    _write_json_target(json_out, data)
    if not _emit_json(args, data):
        goal = ", ".join(f"{n} = {v:.6g}" for n, v in zip(plant.coordinates, np.asarray(trajectory.q1)))
        print(f"mechanism         {args.file}: coordinates {', '.join(plant.coordinates)}")
        print(f"controller model  {run.controller_label}")
        print(f"move              to {goal} in {1e3 * trajectory.duration:g} ms")
        print(
            f"gains             wn = {args.wn_hz:g} Hz, zeta = {args.zeta:g}, Ki/(Kd Kp) = {args.ki_ratio:g}"
            + ("" if rho is None else f"; sampled-loop spectral radius {rho:.4f}")
        )
        print()
        print(format_move_table(run))
    if not run.completed:
        log.error("the run failed: %s", run.result.failure)
        return 1
    if rho is None:
        log.error("the sampled loop is unstable with these gains, delay and lag")
        return 1
    return 0
