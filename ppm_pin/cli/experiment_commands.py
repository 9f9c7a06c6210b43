"""The commands that run the closed loop: simulate, reproduce, montecarlo, identify.

``add_<command>`` adds the arguments with the library's defaults, ``run_<command>``
checks every argument and output (the move, the delay grid, the sampled loop's
stability, the output folder) before the controller models are validated or
anything is simulated.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
import warnings

from .arguments import UsageError, integer, model_name, real
from .common import cleared_derived_model, emit_json, is_quiet, json_target, log, write_json_target
from .outputs import OutputFolder
from .terminal import count_callback, fmt, fraction_callback, progress_bar, step_callback, table

# ------------------------------------------------------------------------------------------ shared


def add_force_constant(p: argparse.ArgumentParser) -> None:
    """``--force-constant`` [N/A] (currents in the metrics when given), as simulate and reproduce take it."""
    p.add_argument(
        "--force-constant",
        type=real("N/A", 0.0, strict=True),
        default=None,
        help="motor force constant [N/A] for currents",
    )


# ------------------------------------------------------------------------------------------ simulate


def add_simulate(p: argparse.ArgumentParser) -> None:
    from ..control.controller import DEFAULT_FORCE_LIMIT
    from ..control.gains import DEFAULT_KI_RATIO, DEFAULT_ZETA
    from ..control.scenarios import PRESETS
    from ..control.study import DEFAULT_HORIZON, MODEL_CHOICES, default_wn_hz
    from ..experiment import PAPER_EXPERIMENT as E
    from .file_moves import add_move_arguments
    from .robot_files import add_file_arguments, model_or_spec

    p.add_argument(
        "--model",
        type=model_or_spec(MODEL_CHOICES),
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
    p.add_argument(
        "--wn-hz",
        type=real("Hz", 0.0, strict=True),
        default=default_wn_hz(),
        help=f"natural frequency wn [Hz] (default {default_wn_hz():g})",
    )
    p.add_argument(
        "--zeta",
        type=real("-", 0.0, strict=True),
        default=DEFAULT_ZETA,
        help=f"damping ratio [-] (default {DEFAULT_ZETA:g})",
    )
    p.add_argument(
        "--ki-ratio",
        type=real("-", 0.0, strict=True, maximum=1.0, maximum_strict=True),
        default=DEFAULT_KI_RATIO,
        help=f"Ki / (Kd Kp) [-], in (0, 1) (default {DEFAULT_KI_RATIO:g})",
    )
    p.add_argument(
        "--effects",
        choices=tuple(PRESETS),
        default=None,
        help="non-ideality preset of the paper's robot (default quantisation: the 0.2 um encoders)",
    )
    p.add_argument(
        "--exact-encoder",
        action="store_true",
        help="no quantisation (with FILE: exact readings instead of 0.2 um / 20-bit encoders)",
    )
    p.add_argument("--noise-um", type=real("um", 0.0), default=None, help="encoder read noise, std [um]")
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
        help=f"actuator force limit [N] (default {DEFAULT_FORCE_LIMIT:g}; with FILE: the file's effort "
        "limits, in N or N m)",
    )
    add_force_constant(p)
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
    p.add_argument(
        "--duration-ms",
        type=real("ms", 0.0, strict=True),
        default=None,
        help=f"move duration [ms] (default {E.duration * 1e3:g}; with FILE 200)",
    )
    p.add_argument(
        "--horizon-ms",
        type=real("ms", 0.0, strict=True),
        default=None,
        help=f"simulated time [ms], longer than the move plus the 20 ms accuracy window "
        f"(default {DEFAULT_HORIZON * 1e3:g}; with FILE the move plus 100)",
    )
    p.add_argument(
        "--output", "-o", metavar="DIR", default=None, help="write figures, Markdown and JSON into DIR"
    )
    add_move_arguments(p)
    add_file_arguments(p, "simulate a move of it under eq. (18), its own closed chain as the plant")


def _check_horizon(horizon: float, duration: float, option: str = "--horizon-ms") -> None:
    from ..control.metrics import DEFAULT_ACCURACY_WINDOW

    shortest = duration + DEFAULT_ACCURACY_WINDOW
    if not horizon > shortest:
        raise UsageError(
            f"{option} {horizon * 1e3:g}: allowed: > {shortest * 1e3:g} ms (the {duration * 1e3:g} ms move "
            f"plus the {DEFAULT_ACCURACY_WINDOW * 1e3:g} ms end-point accuracy window)"
        )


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
    from ..control.scenarios import PRESETS
    from ..control.simulation import DEFAULT_PLANT_RATE, delay_steps
    from ..control.study import DEFAULT_HORIZON
    from ..control.trajectory import quintic_move
    from ..errors import PPMError, TrajectoryError
    from ..experiment import PAPER_EXPERIMENT as E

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
        n_delay = delay_steps(effects.delay, DEFAULT_PLANT_RATE)
    except Exception as exc:
        raise UsageError(f"--delay-ms: {exc}") from None
    gains, rho = _checked_loop(
        args,
        2,
        1.0 / E.control_rate,
        delay=n_delay / DEFAULT_PLANT_RATE,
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


def _metrics_rows(m) -> list[list[str]]:
    """The terminal table of :class:`~ppm_pin.control.metrics.ExperimentMetrics`: quantity, X/F1, Y/F3."""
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
    from .robot_files import refuse_file_options

    refuse_file_options(args, {})
    file_only = [f for f, v in (("--to", args.to), ("--frame", args.frame), ("--to-xyz", args.to_xyz)) if v]
    if file_only:
        raise UsageError(
            f"{', '.join(file_only)}: allowed only with a FILE (the paper's move is --start-mm/--goal-mm)"
        )
    from .user_model import is_model_spec

    if args.model is not None and is_model_spec(args.model):
        raise UsageError(
            f"--model {args.model}: a model of your own drives a FILE's mechanism (simulate FILE --model ...); "
            "for the paper's robot choose a built-in model"
        )
    folder = None if args.output is None else OutputFolder(args.output, "--output", args.force)
    if folder is not None:
        folder.check(["report.md", "report.json"])
    json_out = json_target(args)
    from ..control.controller import DEFAULT_FORCE_LIMIT
    from ..control.simulation import UnstableLoopWarning
    from ..control.study import controller_models, run_case
    from ..parameters import Parameters

    params = Parameters.paper()
    plan = _simulate_plan(args, params)
    with progress_bar("validating", None, "model", is_quiet(args)) as bar:
        cleared = controller_models(
            [args.model or "derived"],
            params,
            on_failure="override" if args.override else "raise",
            reason=args.override or "",
            progress=step_callback(bar, log.debug),
        )[0]
    log.info("simulating %g ms with %s", plan["horizon"] * 1e3, cleared.approval.label)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableLoopWarning)  # checked and reported above
        with progress_bar("closed loop", 100, "%", is_quiet(args)) as bar:
            case = run_case(
                cleared.approval,
                plan["effects"],
                trajectory=plan["trajectory"],
                params=params,
                gains=plan["gains"],
                horizon=plan["horizon"],
                force_limit=DEFAULT_FORCE_LIMIT if args.force_limit is None else args.force_limit,
                force_constant=args.force_constant,
                seed=args.seed,
                progress=fraction_callback(bar),
            )
    written = {}
    if folder is not None:
        from ..reports.experiment_report import write_experiment_report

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
    write_json_target(json_out, data)
    if not emit_json(args, data):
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
    from .file_moves import clear_file_model, file_trajectory, log_move
    from .robot_files import load_file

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
    folder = None if args.output is None else OutputFolder(args.output, "--output", args.force)
    if folder is not None:
        folder.check(["move.md", "move.json", "move_tracking.png"])
    json_out = json_target(args)
    plant = load_file(args.file, args)
    plant.name = args.file
    require_full_actuation(plant)
    trajectory = file_trajectory(args, plant)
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
    gains, rho = _checked_loop(args, plant.nu, 1.0 / 2000.0, delay=delay, lag=lag, horizon=move_horizon)
    with progress_bar("validating", None, "model", is_quiet(args)):
        approval, report = clear_file_model(args, plant, args.file, model=args.model, override=args.override)
    log.info("controller model: %s", approval.label)
    friction = None if args.friction is None else Friction(coulomb=args.friction[0], viscous=args.friction[1])
    encoder = chain_encoder(plant, None, None) if args.exact_encoder else chain_encoder(plant)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableLoopWarning)  # checked and reported above
        with progress_bar("closed loop", 100, "%", is_quiet(args)) as bar:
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
                progress=fraction_callback(bar),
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
    write_json_target(json_out, data)
    if not emit_json(args, data):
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
    _check_horizon(args.horizon_ms * 1e-3, PAPER_EXPERIMENT.duration)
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


def run_identification(
    settings, output, *, n_checks: int, n_replicates: int, n_states: int, quiet: bool, target=None
):
    """Search, check the best fits on the Pinocchio plant, write the report into ``output``.

    Returns ``(result, checks, paths)``.
    """
    import numpy as np

    from ..control.identification import DEFAULT_SPACE, ControllerApprovals, check_fits, plausibility, search
    from ..parameters import Parameters
    from ..reports.identification_report import write_identification_report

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
