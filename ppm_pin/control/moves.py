"""Moves of any loaded mechanism: define, run in closed loop, measure.

The engine's version of the paper's Section V experiment, for a fully actuated closed chain
(:func:`ppm_pin.load`):

- :func:`joint_move`: a quintic rest-to-rest move of the independent coordinates to named
  targets; :func:`frame_move`: one to a target **position of a frame** (the end effector),
  the goal solved through the closed chain's inverse kinematics
  (:func:`~ppm_pin.models.frames.solve_frame_position`).
- :func:`simulate_move`: the sampled PID computed-torque loop of eq. (18) on the independent
  coordinates (a controller model cleared by the validation gate), encoders, delay, actuator
  lag and friction per coordinate, on the Pinocchio closed chain of the file as the plant (the
  loops re-closed at every RK4 stage: the gap is reported).
- :class:`MoveMetrics`: per coordinate, tracking and end-point error, settling time into a
  band, peak force; for a named frame the same in metres. The paper's Table II/III figures are
  these measures for the paper's robot (:mod:`ppm_pin.control.metrics`, in its terms).
- :func:`plant_steps_per_period`: the plant's RK4 steps per control period that
  :func:`simulate_move` takes by default (below).

**The plant step.** Under the zero-order-held force of eq. (18) the plant's ODE is smooth inside
a control period, so RK4's error there is set by the plant's own time scales, not by the
controller's: with ``|lambda|`` the fastest rate of the plant's linearisation along the move
(:func:`~ppm_pin.control.linearization.linearize` under the move's own forces) and ``h`` the
step, the step's relative error on that mode is about ``(|lambda| h)^5 / 120`` and the
global error scales as ``h^4``. The default takes the fewest steps per period with
``|lambda| h <=`` :data:`_MAX_STEP_RATE` (0.1). Measured on the five-bar example file and on the
five-bar, spatial tripod, four-bar leg and geared four-bar of ``tests/mechanisms`` (moves of
100-150 ms at 2 kHz, ``|lambda|`` 8-21 1/s, so ``|lambda| T`` = 0.004-0.010 at one step per
0.5 ms period): one step per period against forty left the recorded states within 7e-8 encoder
counts with exact readings and 5e-6 counts with the 20-bit / 0.2 um encoders, the tracking and
end-point errors within 5e-6 counts and the settling times equal; ten steps (the previous rule)
were within 5e-10 counts. The error scales as ``h^4`` (two steps: 16x smaller); at the bound
itself (stiff variants of the five-bar at ``|lambda| h`` = 0.08-0.10) it was 6e-5 to 3e-4
counts. One step per period is the default for such files (a tenth of the plant evaluations of
ten). Friction (a ``tanh`` steep near rest), a disturbance or an
actuator lag put a fast or non-smooth input inside the period: with any of them the default
keeps :data:`_NONSMOOTH_STEPS` (10) steps per period, the previous rule, more if the bound asks.
An actuation delay acts on the plant-step grid (:func:`~ppm_pin.control.simulation.delay_steps`):
the default then takes the fewest steps, at least those, on whose grid the delay falls (0.5 ms at
2 kHz: one; 0.25 ms: two; 0.1 ms: five; 0.05 ms: ten), so the delay's resolution is the plant step
``T / n`` and every delay of the previous 20 kHz grid still runs with at most ten steps.

Units are each coordinate's own: rad and N m for a revolute joint, m and N for a prismatic one.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping

import numpy as np

from .._arrays import as_state_array, real_scalar
from ..errors import ParameterError, PPMError, UnknownNameError
from ..models.frames import frame_id, frame_positions, solve_frame_position
from ..validation.gate import ModelApproval
from .controller import ComputedTorqueController
from .gains import PIDGains
from .linearization import linearize
from .metrics import DEFAULT_ACCURACY_WINDOW, end_point_accuracy, settling_time
from .plant import Friction, Plant
from .sensing import Encoder
from .simulation import SimulationResult, delay_steps, simulate
from .trajectory import JointTrajectory

__all__ = [
    "DEFAULT_ANGLE_BAND",
    "DEFAULT_ANGLE_RESOLUTION",
    "DEFAULT_FRAME_BAND",
    "DEFAULT_LENGTH_BAND",
    "DEFAULT_LENGTH_RESOLUTION",
    "DEFAULT_SETTLE_TIME",
    "MoveMetrics",
    "MoveRun",
    "UnactuatedCoordinatesError",
    "chain_encoder",
    "effort_limits",
    "frame_move",
    "joint_move",
    "move_metrics",
    "plant_steps_per_period",
    "require_full_actuation",
    "simulate_move",
]

DEFAULT_LENGTH_BAND = 10e-6
"""Settling band of a length coordinate [m]: 10 um (the paper's accuracy band)."""
DEFAULT_ANGLE_BAND = 1e-4
"""Settling band of an angle coordinate [rad]: 0.1 mrad (15 um at the tip of a 0.15 m crank)."""
DEFAULT_FRAME_BAND = 20e-6
"""Settling band of a frame's position error [m] (its distance to the desired position): 20 um."""
DEFAULT_LENGTH_RESOLUTION = 0.2e-6
"""Encoder count of a length coordinate [m]: 0.2 um, the paper's linear encoders."""
DEFAULT_ANGLE_RESOLUTION = 2.0 * math.pi / 2**20
"""Encoder count of an angle coordinate [rad]: a 20-bit absolute rotary encoder (6.0 urad)."""
DEFAULT_SETTLE_TIME = 0.1
"""Simulated time after the move by default [s]: settling, then the end-point window."""
_MAX_STEP_RATE = 0.1
"""Largest ``|lambda| h`` [-] of the default plant step: ``|lambda|`` [1/s] the fastest rate of the
plant's linearisation along the move, ``h`` [s] the RK4 step (module docstring, *The plant step*)."""
_NONSMOOTH_STEPS = 10
"""Fewest RK4 steps per control period by default with friction, a disturbance or an actuator lag."""
MAX_STEPS = 1000
"""Most RK4 steps per control period the default looks through for a delay's grid."""
RATE_POINTS = 9
"""Points of the move (evenly in time, both ends included) where the plant's rates are evaluated."""


class UnactuatedCoordinatesError(ParameterError):
    """The mechanism has independent coordinates without an actuator: computed torque cannot drive it."""


def require_full_actuation(chain) -> None:
    """Raise :class:`UnactuatedCoordinatesError` naming the independent coordinates with no actuator.

    Computed-torque control of eq. (18) commands a force on every independent coordinate; a
    free-flyer root or an idle joint (a rod's free spin, an unactuated toe) has none.
    """
    names = tuple(chain.coordinates)
    actuated = set(getattr(chain, "actuated_joints", names))
    missing = [n for n in names if n not in actuated]
    if missing:
        raise UnactuatedCoordinatesError(
            f"{getattr(chain, 'name', 'the mechanism')!r}: computed-torque control needs an actuator on every "
            f"independent coordinate; {missing} have none (actuated: {sorted(actuated)}). Declare them "
            "actuated (load(..., actuated=[...])) or fix the root, when the mechanism allows it"
        )


def _targets(chain, targets, what: str) -> np.ndarray:
    names = tuple(chain.coordinates)
    if isinstance(targets, Mapping):
        unknown = [k for k in targets if k not in names]
        if unknown:
            raise UnknownNameError(
                f"{what}: {unknown} are not independent coordinates; they are {list(names)}"
            )
        return np.array([float(targets[n]) if n in targets else np.nan for n in names])
    arr = as_state_array(targets, what, len(names))
    if arr.shape != (len(names),):
        raise ParameterError(
            f"{what} must give one value per coordinate {list(names)}, got shape {arr.shape}"
        )
    return arr


def _start(chain, start) -> np.ndarray:
    if start is None:
        return np.asarray(chain.reference_coordinates(), dtype=float)
    x = _targets(chain, start, "start")
    if np.any(np.isnan(x)):  # a partial mapping: the rest at the reference
        ref = np.asarray(chain.reference_coordinates(), dtype=float)
        x = np.where(np.isnan(x), ref, x)
    return x


def joint_move(chain, targets, duration: float, start=None) -> JointTrajectory:
    """A quintic rest-to-rest move of the independent coordinates.

    Args:
        chain: A loaded mechanism (fully actuated, no free-flyer root).
        targets: The goal: ``{coordinate name: value}`` (coordinates not named stay where they
            start) or one value per coordinate, each in its unit (rad, m).
        duration: Move duration [s].
        start: Start configuration, the same way (default: the chain's reference configuration).

    Raises:
        UnknownNameError: a name that is not a coordinate.
        AssemblyError: the loops do not close at the start or the goal.
    """
    x0 = _start(chain, start)
    goal = _targets(chain, targets, "targets")
    x1 = np.where(np.isnan(goal), x0, goal)
    chain.assemble(x0)  # both ends must close (the error names the state)
    chain.assemble(x1)
    return JointTrajectory(x0, x1, duration)


def frame_move(chain, frame: str, target, duration: float, start=None) -> JointTrajectory:
    """A quintic move of the independent coordinates that takes ``frame`` to position ``target`` [m].

    The goal configuration is found by the inverse kinematics of the closed chain from the start
    (:func:`~ppm_pin.models.frames.solve_frame_position`: the same assembly branch); between
    the ends the coordinates follow the quintic, so the frame's path is not a straight line.

    Raises:
        UnreachablePointError: the frame cannot reach ``target`` from this start.
    """
    x0 = _start(chain, start)
    solution = solve_frame_position(chain, frame, target, x0)
    return JointTrajectory(x0, solution.q, duration)


def effort_limits(chain) -> np.ndarray:
    """The file's actuator limits per independent coordinate [N or N m]; ``inf`` where it gives none.

    Pinocchio's ``effortLimit`` (URDF ``<limit effort>``, MJCF ``forcerange``/``actuatorfrcrange``);
    values <= 0 or above 1e10 (a reader's "no limit") count as none.
    """
    lim = np.asarray(chain.model.effortLimit, dtype=float)[np.asarray(chain.independent_velocity_indices)]
    return np.where((lim > 0.0) & (lim < 1e10), lim, np.inf)


def chain_encoder(
    chain,
    length_resolution: float | None = DEFAULT_LENGTH_RESOLUTION,
    angle_resolution: float | None = DEFAULT_ANGLE_RESOLUTION,
    noise_std: float = 0.0,
) -> Encoder:
    """Encoders on every independent coordinate: one count of ``length_resolution`` [m] on a
    length, ``angle_resolution`` [rad] on an angle (``None`` for both: exact readings)."""
    if (length_resolution is None) != (angle_resolution is None):
        raise ParameterError("give both encoder resolutions, or None for both (exact readings)")
    if length_resolution is None or angle_resolution is None:
        return Encoder(resolution=None, noise_std=noise_std)
    res = np.where(np.array(chain.linear_coordinates), float(length_resolution), float(angle_resolution))
    return Encoder(resolution=res, noise_std=noise_std)


@dataclasses.dataclass(frozen=True)
class MoveMetrics:
    """Measures of a simulated move (one run), per coordinate and for a frame.

    Attributes:
        coordinates: The coordinates' names; ``linear``: True for a length.
        max_tracking_error: ``max |q - q_d|`` over the record, per coordinate.
        end_point_error: ``max |q - q_d|`` over the last ``window`` [s] of the record.
        settling_time: Time after the move until ``|q - q_d|`` stays within ``bands`` [s]
            (``inf``: not settled in the record).
        bands: The settling band per coordinate.
        peak_force: Largest ``|force|`` applied per coordinate [N or N m].
        frame: The frame measured (None: none).
        frame_max_tracking_error: Largest distance [m] of the frame from where the desired
            coordinates put it; ``frame_end_point_error`` over the last window;
            ``frame_settling_time`` into ``frame_band`` [m].
        max_closure_gap: Largest loop-closure residual of the plant over the run.
        window: The end-point window [s].
    """

    coordinates: tuple[str, ...]
    linear: tuple[bool, ...]
    max_tracking_error: np.ndarray
    end_point_error: np.ndarray
    settling_time: np.ndarray
    bands: np.ndarray
    peak_force: np.ndarray
    window: float
    frame: str | None = None
    frame_max_tracking_error: float | None = None
    frame_end_point_error: float | None = None
    frame_settling_time: float | None = None
    frame_band: float | None = None
    max_closure_gap: float | None = None

    def to_dict(self) -> dict:
        """Plain numbers: per coordinate in its unit (rad or m), frame errors in m, times in s."""

        def per(values):
            return {n: float(v) for n, v in zip(self.coordinates, values)}

        out: dict = {
            "coordinates": list(self.coordinates),
            "units": {n: ("m" if lin else "rad") for n, lin in zip(self.coordinates, self.linear)},
            "max_tracking_error": per(self.max_tracking_error),
            "end_point_error": per(self.end_point_error),
            "settling_time_s": per(self.settling_time),
            "settling_band": per(self.bands),
            "peak_force": per(self.peak_force),
            "end_point_window_s": self.window,
            "max_closure_gap": self.max_closure_gap,
        }
        if self.frame is not None:
            out["frame"] = {
                "name": self.frame,
                "max_tracking_error_m": self.frame_max_tracking_error,
                "end_point_error_m": self.frame_end_point_error,
                "settling_time_s": self.frame_settling_time,
                "settling_band_m": self.frame_band,
            }
        return out


def _bands(chain, length_band: float, angle_band: float) -> np.ndarray:
    for value, name in ((length_band, "length_band"), (angle_band, "angle_band")):
        v = real_scalar(value, name)
        if not (math.isfinite(v) and v > 0.0):
            raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
    return np.where(np.array(chain.linear_coordinates), float(length_band), float(angle_band))


def move_metrics(
    result: SimulationResult,
    chain,
    *,
    frame: str | None = None,
    length_band: float = DEFAULT_LENGTH_BAND,
    angle_band: float = DEFAULT_ANGLE_BAND,
    frame_band: float = DEFAULT_FRAME_BAND,
    window: float = DEFAULT_ACCURACY_WINDOW,
    run: int = 0,
) -> MoveMetrics:
    """:class:`MoveMetrics` of run ``run`` of ``result``, a move of ``chain``'s coordinates.

    Settling is counted from the end of the move (the trajectory's duration); the frame's
    desired path is where the desired coordinates put it (its positions at ``q_d(t)``).
    """
    bands = _bands(chain, length_band, angle_band)
    t = result.t
    t_end = float(result.trajectory.duration)
    err = result.q[run] - result.q_des  # (K, n)
    e_t = err.T  # time last
    settle = np.array([settling_time(t, e_t[i], t_end, float(bands[i])) for i in range(err.shape[1])])
    accuracy = np.atleast_1d(end_point_accuracy(t, e_t, window))
    metrics = {
        "coordinates": tuple(chain.coordinates),
        "linear": tuple(chain.linear_coordinates),
        "max_tracking_error": np.max(np.abs(err), axis=0),
        "end_point_error": accuracy,
        "settling_time": settle,
        "bands": bands,
        "peak_force": np.max(np.abs(result.tau_applied[run]), axis=0),
        "window": float(window),
        "max_closure_gap": result.max_closure_gap(),
    }
    if frame is not None:
        fb = real_scalar(frame_band, "frame_band", "m")
        if not (math.isfinite(fb) and fb > 0.0):
            raise ParameterError(f"frame_band must be a finite number > 0 m, got {frame_band!r}")
        frame_id(chain, frame)
        p = frame_positions(chain, result.q[run], frame)
        p_d = frame_positions(chain, result.q_des, frame)
        dist = np.linalg.norm(p - p_d, axis=-1)
        metrics.update(
            frame=frame,
            frame_max_tracking_error=float(np.max(dist)),
            frame_end_point_error=float(end_point_accuracy(t, dist, window)),
            frame_settling_time=float(settling_time(t, dist, t_end, fb)),
            frame_band=fb,
        )
    return MoveMetrics(**metrics)


def _scratch_data(chain) -> dict:
    """``data=`` of a workspace of ``chain``'s own (its default data's warm start stays as it was)."""
    make = getattr(chain, "create_data", None)
    return {} if make is None else {"data": make()}


def _fastest_plant_rate(chain, trajectory: JointTrajectory, points: int = RATE_POINTS) -> float:
    """The largest ``|lambda|`` [1/s] of the plant's linearisation ``x' = A x`` at ``points`` states
    of the move, each under the forces that make the desired motion there (inverse dynamics).

    ``A = [[0, I], [dqdd/dq, dqdd/dqd]]`` from the chain's analytical derivatives, else central
    finite differences (:func:`~ppm_pin.control.linearization.linearize`).
    """
    t = np.linspace(0.0, float(trajectory.duration), points)
    q, qd, qdd = trajectory.sample(t)
    data = _scratch_data(chain)
    F = chain.inverse_dynamics(q, qd, qdd, **data)
    try:
        a_q, a_qd, _ = chain.forward_dynamics_derivatives(q, qd, F, **data)
        n = a_q.shape[-1]
        A = np.zeros((points, 2 * n, 2 * n))
        A[:, :n, n:] = np.eye(n)
        A[:, n:, :n], A[:, n:, n:] = a_q, a_qd
    except PPMError:  # joints the analytical derivatives do not take
        A, _ = linearize(chain, q, qd, F, method="finite_difference")
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def plant_steps_per_period(
    chain,
    trajectory: JointTrajectory,
    rate: float,
    *,
    friction: Friction | None = None,
    disturbance: Callable[[float], np.ndarray] | None = None,
    delay: float = 0.0,
    actuator_time_constant: float = 0.0,
    rate_scale: float = 1.0,
) -> int:
    """RK4 steps of the plant per control period that :func:`simulate_move` takes by default.

    The fewest with ``|lambda| h <=`` :data:`_MAX_STEP_RATE` (:func:`_fastest_plant_rate`, ``h = T /
    steps``, ``T = 1 / rate``): one for the mechanisms measured (module docstring, *The plant
    step*); at least :data:`_NONSMOOTH_STEPS` with friction, a disturbance or an actuator lag; and
    with a delay, the fewest (at least those) whose step divides it. ``rate_scale`` (>= 1)
    multiplies the rate found: the plants of a study whose inertias differ from ``chain``'s
    (a mode's rate scales at most as an inertia ratio: a stiffness, a gravity or a velocity term
    over the mass matrix).

    Raises:
        ParameterError: a delay that is not a whole multiple of ``T / n`` for any ``n`` up to
            :data:`MAX_STEPS` (give ``plant_rate``).
    """
    rate = real_scalar(rate, "rate", "Hz")
    if not (math.isfinite(rate) and rate > 0.0):
        raise ParameterError(f"rate must be a finite number > 0 Hz, got {rate!r}")
    smooth = friction is None and disturbance is None and not actuator_time_constant
    fewest = 1 if smooth else _NONSMOOTH_STEPS
    scale = real_scalar(rate_scale, "rate_scale")
    if not (math.isfinite(scale) and scale >= 1.0):
        raise ParameterError(f"rate_scale must be a finite number >= 1, got {rate_scale!r}")
    fastest = scale * _fastest_plant_rate(chain, trajectory)
    steps = max(fewest, math.ceil(fastest / (rate * _MAX_STEP_RATE) - 1e-9))
    if not delay:
        return steps
    for n in range(steps, max(steps, MAX_STEPS) + 1):
        try:
            delay_steps(delay, n * rate)
        except ParameterError:
            continue
        return n
    raise ParameterError(
        f"the delay {delay!r} s is not a whole multiple of T / n for any n <= {MAX_STEPS} steps per "
        f"control period (T = {1e3 / rate:g} ms): give plant_rate, with the delay a whole multiple of "
        "its step 1/plant_rate"
    )


@dataclasses.dataclass(frozen=True)
class MoveRun:
    """A simulated move: the closed-loop record, its measures and how it was set up."""

    result: SimulationResult
    metrics: MoveMetrics | None
    gains: PIDGains
    controller_label: str
    settings: dict

    @property
    def completed(self) -> bool:
        return self.result.completed


def simulate_move(
    chain,
    trajectory: JointTrajectory,
    approval: ModelApproval,
    *,
    gains: PIDGains | None = None,
    rate: float = 2000.0,
    plant_rate: float | None = None,
    horizon: float | None = None,
    encoder: Encoder | None = None,
    friction: Friction | None = None,
    disturbance: Callable[[float], np.ndarray] | None = None,
    delay: float = 0.0,
    actuator_time_constant: float = 0.0,
    force_limit=None,
    frame: str | None = None,
    seed: int | None = 0,
    on_error: str = "raise",
    progress: Callable[[float], None] | None = None,
    **metric_options,
) -> MoveRun:
    """Run ``trajectory`` in closed loop on ``chain`` (the plant) under eq. (18) with ``approval``'s model.

    Args:
        chain: The plant: a loaded mechanism, fully actuated (:func:`require_full_actuation`).
        trajectory: The move (:func:`joint_move`, :func:`frame_move`).
        approval: The controller model, cleared by the gate (``approve(model, validate(model,
            chain))``, or ``override``); its coordinates must be the chain's.
        gains: PID gains (default :meth:`PIDGains.from_damping` defaults on every coordinate).
        rate: Control rate [Hz]; ``plant_rate``: RK4 rate [Hz], a whole multiple of ``rate``
            (default: :func:`plant_steps_per_period` steps per period).
        horizon: Simulated time [s] (default: the move plus :data:`DEFAULT_SETTLE_TIME`).
        encoder: Position sensing (default :func:`chain_encoder` of the chain).
        friction: On the independent coordinates (see :class:`Plant`).
        disturbance: On the independent coordinates (see :class:`Plant`).
        delay: Actuation delay [s]; ``actuator_time_constant``: first-order lag [s].
        force_limit: Actuator saturation, one or one per coordinate (default: the file's
            :func:`effort_limits`).
        frame: A frame to measure (the end effector), or None.
        seed: As for :func:`~ppm_pin.control.simulation.simulate`.
        on_error: As for :func:`~ppm_pin.control.simulation.simulate`.
        progress: As for :func:`~ppm_pin.control.simulation.simulate`.
        **metric_options: ``length_band``, ``angle_band``, ``frame_band``, ``window`` of
            :func:`move_metrics`.

    Returns:
        :class:`MoveRun` (``metrics`` is None for a run that stopped early).
    """
    require_full_actuation(chain)
    if not isinstance(approval, ModelApproval):
        from ..errors import UnvalidatedModelError

        raise UnvalidatedModelError(
            f"simulate_move needs a ModelApproval (approve(model, validate(model, chain)) or "
            f"override(model, reason)), got {type(approval).__name__}"
        )
    if tuple(approval.coordinates) != tuple(chain.coordinates):
        raise ParameterError(
            f"the controller model's coordinates {list(approval.coordinates)} are not the plant's "
            f"{list(chain.coordinates)} (in that order)"
        )
    if trajectory.n != chain.nv:
        raise ParameterError(
            f"the move has {trajectory.n} coordinates, the mechanism {chain.nv} {list(chain.coordinates)}"
        )
    if frame is not None:
        frame_id(chain, frame)
    gains = (
        PIDGains.from_damping(n=chain.nv) if gains is None else gains.for_axes(chain.nv, chain.coordinates)
    )
    limit = effort_limits(chain) if force_limit is None else force_limit
    controller = ComputedTorqueController(approval, gains=gains, rate=rate, force_limit=limit)
    # the run starts fresh on both sides: the plant on a workspace of its own (below), the controller
    # model from its initial guess (a warm start left by earlier calls, e.g. a validation's states,
    # may sit on another assembly branch than the move's)
    reset = getattr(approval.model, "reset_warm_start", None)
    if callable(reset):
        reset()
    plant = Plant(
        chain,
        friction=friction,
        disturbance=disturbance,
        label=f"{getattr(chain, 'name', 'mechanism')} (Pinocchio closed chain)",
        **_scratch_data(chain),  # the run's own workspace: it starts fresh, whatever the chain did before
    )
    horizon = (
        float(trajectory.duration) + DEFAULT_SETTLE_TIME
        if horizon is None
        else real_scalar(horizon, "horizon", "s")
    )
    if not horizon > float(trajectory.duration):
        raise ParameterError(f"horizon must exceed the move's {trajectory.duration:g} s, got {horizon!r} s")
    if plant_rate is None:
        plant_rate = controller.rate * plant_steps_per_period(
            chain,
            trajectory,
            controller.rate,
            friction=friction,
            disturbance=disturbance,
            delay=delay,
            actuator_time_constant=actuator_time_constant,
        )
    result = simulate(
        trajectory,
        controller,
        plant,
        horizon=horizon,
        plant_rate=plant_rate,
        encoder=chain_encoder(chain) if encoder is None else encoder,
        seed=seed,
        on_error=on_error,
        progress=progress,
        delay=delay,
        actuator_time_constant=actuator_time_constant,
    )
    metrics = move_metrics(result, chain, frame=frame, **metric_options) if result.completed else None
    settings = {
        "rate_hz": controller.rate,
        "plant_rate_hz": result.plant_rate,
        "horizon_s": horizon,
        "duration_s": float(trajectory.duration),
        "start": dict(zip(chain.coordinates, map(float, trajectory.q0))),
        "goal": dict(zip(chain.coordinates, map(float, trajectory.q1))),
        "force_limit": np.broadcast_to(np.asarray(limit, dtype=float), (chain.nv,)).tolist(),
        "delay_s": float(np.max(result.delay)),
        "actuator_time_constant_s": float(np.max(result.actuator_time_constant)),
        "frame": frame,
    }
    return MoveRun(
        result=result, metrics=metrics, gains=gains, controller_label=controller.label, settings=settings
    )
