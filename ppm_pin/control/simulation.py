"""Closed-loop simulation: sampled controller, zero-order hold, RK4 plant.

Timing (Section V): the controller samples the encoders every ``T = 1/rate``
(0.5 ms at 2 kHz), computes the forces of eq. (18) and holds them over the
period (zero-order hold); the plant is integrated with classical RK4 at
``plant_rate``, any whole multiple of the control rate (default :data:`DEFAULT_STEPS_PER_PERIOD`
steps per period: 20 kHz at 2 kHz; a loaded mechanism's default in :func:`~ppm_pin.control.moves.simulate_move` is
:func:`~ppm_pin.control.moves.plant_steps_per_period`: one step per period for a smooth plant,
whose ODE under the held force is smooth inside the period). Every array carries a
leading run dimension ``n_runs`` so a batch of runs (different initial
offsets, noise draws, plants) advances together: a closed-form plant does so
vectorised, the Pinocchio plant loops over runs inside each call.

``continuous=True`` evaluates the control law at every RK4 stage with exact
state feedback and integrates the error integral with the plant: the
idealised continuous-time loop that eq. (19) describes.

Actuation timing of a PC-DSP controller (both off by default):

* **delay** ``d``: the force computed from the encoder sample at ``t_k``
  reaches the actuators at ``t_k + d`` (computation, D/A, transport). It is
  implemented exactly at *plant-step* resolution, ``d = n_d h`` with
  ``h = 1/plant_rate``: a FIFO of the commanded forces hands the plant step
  ``[m h, (m + 1) h)`` the command held at ``(m - n_d) h``. The plant-step
  grid (not the control period) is the natural resolution because fractions
  of a sample are the realistic case (a computation that takes part of the
  0.5 ms period) and the ZOH force is then still piecewise constant on the
  RK4 grid, so the integration stays 4th order with no interpolation.
  Before the first command arrives the actuators deliver 0 N.
* **actuator lag** ``tau_a``: a first-order current loop / amplifier,
  ``tau_a dF_a/dt = F_cmd - F_a``, with ``F_a(0) = 0``. Over a plant step the
  (delayed) command is constant, so ``F_a`` is known in closed form,
  ``F_a(t) = F_cmd + (F_a(t_j) - F_cmd) exp(-(t - t_j)/tau_a)``; RK4 samples
  it at its stages (exact input, no extra state to integrate).

:func:`~ppm_pin.control.gains.discrete_error_matrix` models both exactly
for the linear sampled loop; :func:`simulate` checks that loop's spectral
radius and warns when it is unstable.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections import deque
from collections.abc import Callable
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from .._arrays import as_real_array, real_scalar
from ..errors import ArgumentTypeError, ParameterError, PPMError, UnstableGainsError
from .compiled_loop import _run_compiled_periods, compiled_route
from .gains import MAX_DELAY_PERIODS, PIDGains, check_sampled_stability
from .plant import Plant, rk4_step
from .sensing import IDEAL_ENCODER, Encoder
from .trajectory import JointTrajectory

__all__ = ["DEFAULT_STEPS_PER_PERIOD", "SimulationResult", "UnstableLoopWarning", "delay_steps", "simulate"]

DEFAULT_STEPS_PER_PERIOD = 10
"""RK4 steps of the plant per control period when :func:`simulate` is given no ``plant_rate``
(the paper's 2 kHz loop: 20 kHz; :func:`~ppm_pin.control.moves.plant_steps_per_period` finds the
fewest a loaded mechanism needs)."""


class UnstableLoopWarning(RuntimeWarning):
    """The sampled loop (with its delay and lag) is predicted unstable; the run goes ahead."""


def _is_real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def delay_steps(delay: float, plant_rate: float) -> int:
    """The actuation delay as a whole number of plant steps ``n_d = delay * plant_rate``.

    Raises:
        ParameterError: ``delay`` is negative, not finite or not a whole
            multiple of the plant step ``1/plant_rate`` (to 1e-6 of a step).
    """
    h = 1.0 / plant_rate
    if not (_is_real(delay) and math.isfinite(delay) and delay >= 0.0):
        raise ParameterError(f"delay must be a finite number >= 0 s, got {delay!r}")
    n = round(delay / h)
    if abs(delay / h - n) > 1e-6:
        raise ParameterError(
            f"delay must be a whole multiple of the plant step h = {h * 1e3:g} ms (plant_rate {plant_rate:g} Hz): "
            f"0, {h * 1e3:g}, {2 * h * 1e3:g}, ... ms; got {delay * 1e3:.9g} ms"
        )
    return int(n)


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """A closed-loop run (or a batch of runs).

    ``n`` is the number of independent coordinates; units are each coordinate's (the paper's
    robot: m and N; a revolute joint: rad and N m).

    Names as Pinocchio's: ``q`` positions, ``v`` velocities, ``tau`` generalised forces of the
    independent coordinates.

    Plant-rate records (every ``record_stride`` RK4 steps), ``(n_runs, K, n)``:
    ``t`` (K,) [s], ``q``, ``v``, ``tau_applied`` (the force on the actuators over the
    step ending at each record: the held command, delayed; with an actuator lag, the lagged
    force at the record), ``q_des``/``v_des`` (K, n).

    Control-rate records, ``(n_runs, N, n)``: ``t_control`` (N,) [s],
    ``q_meas``, ``tau`` (commanded, saturated; it reaches the actuators
    ``delay`` later) and ``tau_demand`` (before saturation),
    ``error``, ``error_rate``, ``integral``.

    ``closure_gap`` (n_runs, N) is the plant's largest loop-closure gap at
    each sample (None for a plant without closures).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau_applied: np.ndarray
    q_des: np.ndarray
    v_des: np.ndarray
    t_control: np.ndarray
    q_meas: np.ndarray
    tau: np.ndarray
    tau_demand: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    integral: np.ndarray
    closure_gap: np.ndarray | None
    trajectory: JointTrajectory
    controller_label: str
    plant_label: str
    control_rate: float
    plant_rate: float
    continuous: bool
    failure: str = ""
    delay: float | np.ndarray = 0.0
    actuator_time_constant: float | np.ndarray = 0.0

    @property
    def completed(self) -> bool:
        """False when the run stopped early (see ``failure``)."""
        return self.failure == ""

    @property
    def n_runs(self) -> int:
        return self.q.shape[0]

    @property
    def saturated_fraction(self) -> np.ndarray:
        """Fraction of samples with a saturated actuator, per run and coordinate, ``(n_runs, n)``."""
        return np.mean(np.abs(self.tau_demand) > np.abs(self.tau) + 1e-12, axis=1)

    @property
    def n(self) -> int:
        """Number of independent coordinates."""
        return int(self.q.shape[-1])

    def max_closure_gap(self) -> float | None:
        """Largest closure gap over all runs and samples (None without closures)."""
        return None if self.closure_gap is None else float(np.max(self.closure_gap))


def _per_run_timing(
    delay, lag, plant_rate: float, n_runs: int, horizon: float
) -> tuple[np.ndarray, np.ndarray]:
    """Per-run delays (whole plant steps) and lags [s], each ``(n_runs,)``; checked like the scalars."""
    out = []
    for value, name in ((delay, "delay"), (lag, "actuator_time_constant")):
        arr = as_real_array(value, name, f"shape (n_runs,) = ({n_runs},)")
        try:
            arr = np.broadcast_to(arr, (n_runs,)).copy()
        except ValueError as exc:
            raise ParameterError(
                f"per-run {name} must broadcast to (n_runs,) = ({n_runs},), got {arr.shape}"
            ) from exc
        if not np.all(np.isfinite(arr) & (arr >= 0.0)):
            raise ParameterError(f"{name} must be finite and >= 0 s for every run, got {arr.tolist()}")
        if name == "delay" and arr.size and float(arr.max()) > horizon:
            raise ParameterError(
                f"delay must not exceed the horizon {horizon!r} s (no command would act in the run), "
                f"got {float(arr.max())!r} s"
            )
        out.append(arr)
    steps = np.array([delay_steps(float(d), plant_rate) for d in out[0]], dtype=int)
    return steps, out[1]


def _physical_memory() -> int:
    """Bytes of physical memory (8 GiB where the platform does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):  # pragma: no cover - not POSIX
        return 8 << 30


def _check_record_size(n_runs: int, n_rec: int, n_periods: int, n: int, record: str) -> None:
    """Refuse a run whose records would not fit in half the physical memory (before allocating)."""
    doubles = 3 * n_runs * n_rec * n + (6 * n_runs * n_periods * n if record == "all" else 0)
    need = 8 * doubles
    limit = _physical_memory() // 2
    if need > limit:
        raise ParameterError(
            f"this run would record {need / 2**30:.3g} GiB ({n_runs} run(s) x {float(n_rec):.3g} samples x {n} "
            f"coordinates), more than half this machine's memory ({limit / 2**30:.3g} GiB): shorten the "
            "horizon, record less often (record_stride) or record='state'"
        )


def _runs(value, n_runs: int, n: int, name: str) -> np.ndarray:
    arr = as_real_array(value, name, f"shape (n,) or (n_runs, n) = ({n_runs}, {n})")
    try:
        out = np.broadcast_to(arr, (n_runs, n)).copy()
    except ValueError as exc:
        raise ParameterError(
            f"{name} must broadcast to (n_runs, n) = ({n_runs}, {n}), got {arr.shape}"
        ) from exc
    if not np.all(np.isfinite(out)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}")
    return out


_CONTROLLER_API = ("rate", "period", "reset", "update")
_PLANT_API = ("acceleration", "has_closure", "closure_gap", "label")


def _check_simulation_objects(trajectory, controller, plant, encoder, progress) -> None:
    """Typed errors for the objects :func:`simulate` needs, before any work."""
    if not callable(getattr(trajectory, "sample", None)):
        raise ArgumentTypeError(
            "trajectory must be a JointTrajectory (e.g. quintic_move(start_xy, goal_xy, duration)) or "
            f"have sample(t) -> (q, qd, qdd), got {trajectory!r} ({type(trajectory).__name__})"
        )
    missing = [n for n in _CONTROLLER_API if not hasattr(controller, n)]
    if missing:
        raise ArgumentTypeError(
            "controller must be a ComputedTorqueController (or have rate, period, reset() and "
            f"update(t, q_meas, trajectory)), got {controller!r} ({type(controller).__name__}), "
            f"which lacks {missing}"
        )
    rate = controller.rate
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)) or not rate > 0:
        raise ArgumentTypeError(f"controller.rate must be a number > 0 Hz, got {rate!r}")
    missing = [n for n in _PLANT_API if not hasattr(plant, n)]
    if missing:
        raise ArgumentTypeError(
            f"plant must be a Plant (e.g. Plant(ReferenceModel())), got {plant!r} ({type(plant).__name__}), "
            f"which lacks {missing}"
        )
    if not callable(getattr(encoder, "measure", None)):
        raise ArgumentTypeError(
            "encoder must be an Encoder (e.g. IDEAL_ENCODER or Encoder(resolution=...)), got "
            f"{encoder!r} ({type(encoder).__name__})"
        )
    if progress is not None and not callable(progress):
        raise ArgumentTypeError(
            f"progress must be None or a callable taking the completed fraction, got {progress!r}"
        )


def simulate(
    trajectory: JointTrajectory,
    controller,
    plant: Plant,
    *,
    horizon: float,
    plant_rate: float | None = None,
    encoder: Encoder = IDEAL_ENCODER,
    n_runs: int = 1,
    q0=None,
    v0=None,
    seed: int | None = 0,
    record_stride: int | None = None,
    continuous: bool = False,
    on_error: str = "raise",
    record: str = "all",
    progress: Callable[[float], None] | None = None,
    delay: ArrayLike = 0.0,
    actuator_time_constant: ArrayLike = 0.0,
) -> SimulationResult:
    """Run the closed loop from ``t = 0`` to ``horizon``.

    Args:
        trajectory: The desired joint motion (e.g. :func:`paper_move`).
        controller: A :class:`ComputedTorqueController` (or anything with
            ``rate``, ``period``, ``label``, ``reset()`` and
            ``update(t, q_meas, trajectory) -> ControlStep``).
        plant: The simulated manipulator.
        horizon: Simulated time [s] (a whole number of control periods is used).
        plant_rate: RK4 rate [Hz] (default :data:`DEFAULT_STEPS_PER_PERIOD` times the control rate);
            a whole multiple (1, 2, 3, ...) of the control rate (how few
            steps are accurate enough: :func:`~ppm_pin.control.moves.plant_steps_per_period`).
        encoder: Position sensing (quantisation, noise); default exact readings
            (:data:`~ppm_pin.control.sensing.IDEAL_ENCODER`).
        n_runs: Number of runs advanced together.
        q0: Initial position(s) of the independent coordinates, ``(n,)`` or ``(n_runs, n)``
            (default: the trajectory start).
        v0: Initial velocity(ies), ``(n,)`` or ``(n_runs, n)`` (default: at rest).
        seed: Seed of the measurement-noise generator.
        record_stride: Record the plant state every this many RK4 steps
            (default: once per control period).
        continuous: Continuous-time control law with exact state feedback
            (see module docstring); the encoder is then not used. The
            recorded ``tau_applied`` is then the force at the last sample.
        record: ``"all"`` (default) or ``"state"``: with ``"state"`` the
            control-rate arrays (``q_meas``, ``tau``, ``tau_demand``, ``error``,
            ``error_rate``, ``integral``) and closure gaps are not kept (they
            are empty), which divides the memory of a large batch by three.
        on_error: ``"raise"`` (default) or ``"truncate"``: when the plant or
            the controller raises a :class:`~ppm_pin.errors.PPMError` (e.g. the
            sliders leave the actuator box), return the record up to the last
            complete period with ``failure`` set.
        progress: Called with the completed fraction in [0, 1] now and then.
        delay: Actuation delay d [s] (default 0): the force computed at
            ``t_k`` acts from ``t_k + d``; a whole multiple of the plant step
            ``1/plant_rate`` (e.g. 0, 0.05, ..., 0.5 ms at 20 kHz), else
            :class:`~ppm_pin.errors.ParameterError`.
        actuator_time_constant: First-order actuator lag tau_a [s] (default
            0 = none), integrated exactly over each plant step.

    ``delay`` and ``actuator_time_constant`` may also be ``(n_runs,)`` arrays,
    one value per run (batched identification studies); the sampled-loop
    stability check is then skipped and the result holds the arrays.

    When the controller has :class:`~ppm_pin.control.gains.PIDGains` (one
    set for all runs) and a ``derivative_cutoff``, the
    spectral radius of the sampled loop with this delay and lag
    (:func:`~ppm_pin.control.gains.check_sampled_stability`) is checked first;
    an unstable loop issues an :class:`UnstableLoopWarning` and still runs.

    Returns:
        :class:`SimulationResult`.
    """
    _check_simulation_objects(trajectory, controller, plant, encoder, progress)
    if plant_rate is None:
        plant_rate = DEFAULT_STEPS_PER_PERIOD * float(controller.rate)
    plant_rate = real_scalar(plant_rate, "plant_rate", "Hz")
    horizon = real_scalar(horizon, "horizon", "s")
    if not (math.isfinite(plant_rate) and plant_rate > 0.0):
        raise ParameterError(f"plant_rate must be a finite number > 0 Hz, got {plant_rate!r}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ParameterError(f"seed must be None or an integer >= 0, got {seed!r}")
    if record_stride is not None and (
        isinstance(record_stride, bool) or not isinstance(record_stride, (int, np.integer))
    ):
        raise ArgumentTypeError(f"record_stride must be None or an integer, got {record_stride!r}")
    T = controller.period
    ratio = plant_rate / controller.rate
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-9:
        raise ParameterError(
            f"plant_rate must be a whole multiple (1, 2, 3, ...) of the control rate {controller.rate!r} Hz, "
            f"got {plant_rate!r} Hz"
        )
    if not (math.isfinite(horizon) and horizon > 0.0):
        raise ParameterError(f"horizon must be a finite number > 0 s, got {horizon!r}")
    if isinstance(n_runs, bool) or not (isinstance(n_runs, (int, np.integer)) and n_runs >= 1):
        raise ParameterError(f"n_runs must be an integer >= 1, got {n_runs!r}")
    stride = substeps if record_stride is None else int(record_stride)
    if stride < 1 or substeps % stride:
        raise ParameterError(
            f"record_stride must divide the {substeps} RK4 steps per period, got {record_stride!r}"
        )
    if record not in ("all", "state"):
        raise ParameterError(f"record must be 'all' or 'state', got {record!r}")
    if on_error not in ("raise", "truncate"):
        raise ParameterError(f"on_error must be 'raise' or 'truncate', got {on_error!r}")
    if continuous and not hasattr(controller, "continuous_force"):
        raise ParameterError(
            f"continuous=True needs a controller with continuous_force(), got {controller!r}"
        )
    per_run = np.ndim(delay) > 0 or np.ndim(actuator_time_constant) > 0
    if per_run:
        n_delay_runs, tau_runs = _per_run_timing(delay, actuator_time_constant, plant_rate, n_runs, horizon)
        n_delay, tau_a = int(n_delay_runs.max()), float(tau_runs.max())
    else:  # both are scalars here (np.ndim == 0); delay_steps and the check below type-check them
        n_delay = delay_steps(cast(float, delay), plant_rate)
        tau_a = cast(float, actuator_time_constant)
    if not (_is_real(tau_a) and math.isfinite(tau_a) and tau_a >= 0.0):
        raise ParameterError(
            f"actuator_time_constant must be a finite number >= 0 s (0 = no lag), got {tau_a!r}"
        )
    if n_delay / plant_rate > horizon:
        raise ParameterError(
            f"delay must not exceed the horizon {horizon!r} s (no command would act in the run), "
            f"got {n_delay / plant_rate!r} s"
        )
    if continuous and (n_delay or tau_a):
        raise ParameterError(
            f"continuous=True is the delay-free ideal of eq. (19); got delay={delay!r} s, "
            f"actuator_time_constant={tau_a!r} s (use the sampled loop)"
        )
    if (
        isinstance(getattr(controller, "gains", None), PIDGains)
        and controller.gains.n_runs is None  # per-run gains: no single loop to check
        and hasattr(controller, "derivative_cutoff")
        and np.ndim(controller.derivative_cutoff) == 0  # per-run cutoffs: no single loop to check
        and not continuous
        and not per_run
    ):
        if n_delay / plant_rate > MAX_DELAY_PERIODS * controller.period:
            warnings.warn(
                f"the sampled loop's stability is not predicted for a delay of {n_delay / plant_rate!r} s "
                f"(more than {MAX_DELAY_PERIODS} control periods); the run goes ahead",
                UnstableLoopWarning,
                stacklevel=2,
            )
        else:
            try:
                check_sampled_stability(
                    controller.gains,
                    controller.period,
                    controller.derivative_cutoff,
                    delay=n_delay / plant_rate,
                    actuator_time_constant=tau_a or None,
                )
            except UnstableGainsError as exc:
                warnings.warn(str(exc), UnstableLoopWarning, stacklevel=2)

    h = T / substeps
    n_periods = math.ceil(horizon / T - 1e-9)
    per_period = substeps // stride
    n_rec = n_periods * per_period + 1
    rng = np.random.default_rng(seed)

    q_start, _, _ = trajectory.sample(0.0)
    n = int(np.shape(q_start)[-1])
    _check_record_size(n_runs, n_rec, n_periods, n, record)
    expected = getattr(controller, "n", n)
    if expected != n:
        raise ParameterError(
            f"the trajectory has {n} coordinates, the controller {expected} "
            f"{list(getattr(controller, 'coordinates', ()))}"
        )
    q = _runs(q_start if q0 is None else q0, n_runs, n, "q0")
    qd = _runs(0.0 if v0 is None else v0, n_runs, n, "v0")
    z = np.zeros((n_runs, n))

    t_rec = np.arange(n_rec) * h * stride
    q_rec = np.empty((n_runs, n_rec, n))
    qd_rec = np.empty_like(q_rec)
    f_rec = np.zeros_like(q_rec)
    keep = record == "all"
    n_ctl = n_periods if keep else 0
    t_ctl = np.arange(n_ctl) * T
    ctl = {
        k: np.empty((n_runs, n_ctl, n))
        for k in ("q_meas", "tau", "tau_demand", "error", "error_rate", "integral")
    }
    ctl_records = tuple(ctl.values())
    gaps = np.empty((n_runs, n_periods)) if plant.has_closure and keep else None

    controller.reset()
    q_rec[:, 0], qd_rec[:, 0] = q, qd

    def held(F):
        def f(t, x):
            return (x[1], plant.acceleration(t, x[0], x[1], F))

        return f

    def lagged(F_cmd, F_a0, t0):
        def f(t, x):
            F = F_cmd + (F_a0 - F_cmd) * math.exp(-(t - t0) / tau_a)
            return (x[1], plant.acceleration(t, x[0], x[1], F))

        return f

    # FIFO of commanded forces: sample k's command, then the one that acts on plant step m
    # is commands[(m - n_delay) // substeps] (zero before the first arrives).
    timed = bool(n_delay or tau_a)
    commands: deque = deque(maxlen=n_delay // substeps + 2)
    zero_force = np.zeros((n_runs, n))
    F_act = np.zeros((n_runs, n))  # lagged actuator force
    decay = math.exp(-h / tau_a) if tau_a else 0.0

    def closed_loop(t, x):
        qt, qdt, zt = x
        F, _, zdot = controller.continuous_force(t, qt, qdt, zt, trajectory)
        return (qdt, plant.acceleration(t, qt, qdt, F), zdot)

    if per_run:
        runs = np.arange(n_runs)
        lagged_runs = tau_runs > 0.0
        tau_safe = np.where(lagged_runs, tau_runs, 1.0)[:, None]
        decay_runs = np.where(lagged_runs, np.exp(-h / np.where(lagged_runs, tau_runs, 1.0)), 0.0)[:, None]

        def lagged_runs_f(F_cmd, F_a0, t0):
            def f(t, x):
                w = np.where(lagged_runs[:, None], np.exp(-(t - t0) / tau_safe), 0.0)
                return (x[1], plant.acceleration(t, x[0], x[1], F_cmd + (F_a0 - F_cmd) * w))

            return f

    held_period = getattr(plant, "held_period", None)
    one_call = held_period is not None and not (continuous or timed)
    report_every = max(1, n_periods // 20)
    failure = ""
    completed = 0
    # the whole period in the compiled core where it is the same computation (compiled_loop): the
    # periods it takes, then this loop from the first it did not (none, or one that failed there)
    route = (
        None if (continuous or timed) else compiled_route(trajectory, controller, plant, encoder, n_runs, n)
    )
    if route is not None:
        completed, q, qd = _run_compiled_periods(
            route,
            controller,
            trajectory,
            encoder,
            rng,
            q,
            qd,
            n_periods=n_periods,
            h=h,
            substeps=substeps,
            stride=stride,
            records=(q_rec, qd_rec, f_rec),
            control_records=ctl_records if keep else None,
            gaps=gaps,
            progress=progress,
            report_every=report_every,
        )
    try:
        for k in range(completed, n_periods):
            t_k = k * T
            if continuous:
                q_d, qd_d, _ = trajectory.sample(t_k)
                F, demand, _ = controller.continuous_force(t_k, q, qd, z, trajectory)
                if keep:  # in the order of ctl_records
                    values = (q, F, demand, q_d - q, qd_d - qd, z)
            else:
                q_meas = encoder.measure(q, rng)
                step = controller.update(t_k, q_meas, trajectory)
                F = step.tau
                if keep:
                    values = (q_meas, F, step.tau_demand, step.error, step.error_rate, step.integral)
            if keep:
                for record_k, value in zip(ctl_records, values):
                    record_k[:, k] = value
            # the whole period in one call where the plant can (the same RK4 steps, compiled): with
            # the closure gap first where the plant does both at once (its held_period)
            fused = (
                held_period(q, qd, F, h, substeps, gaps is not None)
                if one_call and held_period is not None
                else None
            )
            if fused is not None:
                period = fused[:2]
                if gaps is not None:
                    gaps[:, k] = fused[2]
            else:
                if gaps is not None:
                    gaps[:, k] = plant.closure_gap(q)
                if timed:
                    commands.append(F)
                period = plant.rk4_held(q, qd, F, h, substeps) if not (continuous or timed) else None
            if period is not None:  # its records in one write each: the states every stride steps
                qs, qds = period
                rows = slice(k * per_period + 1, (k + 1) * per_period + 1)
                q_rec[:, rows] = qs[:, stride - 1 :: stride]
                qd_rec[:, rows] = qds[:, stride - 1 :: stride]
                f_rec[:, rows] = np.asarray(F)[..., None, :]
                q, qd = qs[:, -1], qds[:, -1]
            f = held(F) if period is None else None
            for j in range(0 if period is not None else substeps):
                t = t_k + j * h
                F_step = F
                if continuous:
                    q, qd, z = rk4_step(closed_loop, t, (q, qd, z), h)
                elif not timed:
                    q, qd = rk4_step(f, t, (q, qd), h)
                elif per_run:
                    if j == 0:
                        stack = np.stack(list(commands))  # oldest first; the last is sample k's
                    source = (k * substeps + j - n_delay_runs) // substeps
                    pick = np.clip(len(commands) - 1 + source - k, 0, len(commands) - 1)
                    F_cmd = np.where((source < 0)[:, None], 0.0, stack[pick, runs])
                    q, qd = rk4_step(lagged_runs_f(F_cmd, F_act, t), t, (q, qd), h)
                    F_act = np.where(lagged_runs[:, None], F_cmd + (F_act - F_cmd) * decay_runs, F_cmd)
                    F_step = F_act
                else:
                    source = (k * substeps + j - n_delay) // substeps  # sample whose command acts now
                    F_cmd = zero_force if source < 0 else commands[source - k - 1]
                    if tau_a:
                        q, qd = rk4_step(lagged(F_cmd, F_act, t), t, (q, qd), h)
                        F_act = F_cmd + (F_act - F_cmd) * decay
                        F_step = F_act
                    else:
                        q, qd = rk4_step(held(F_cmd), t, (q, qd), h)
                        F_step = F_cmd
                if (j + 1) % stride == 0:
                    r = k * per_period + (j + 1) // stride
                    q_rec[:, r], qd_rec[:, r] = q, qd
                    # the force on the actuators over the step that ends at this record
                    f_rec[:, r] = F_step
            if k == 0:
                f_rec[:, 0] = 0.0 if timed else F
            if progress is not None and (k + 1) % report_every == 0:
                progress((k + 1) / n_periods)
            completed = k + 1
    except PPMError as exc:
        if on_error == "raise":
            raise
        failure = f"stopped at t = {completed * T:.4f} s: {type(exc).__name__}: {exc}"
    if completed < n_periods:
        n_keep = completed * per_period + 1
        t_rec, q_rec, qd_rec, f_rec = t_rec[:n_keep], q_rec[:, :n_keep], qd_rec[:, :n_keep], f_rec[:, :n_keep]
        t_ctl = t_ctl[:completed]
        ctl = {k: v[:, : min(completed, v.shape[1])] for k, v in ctl.items()}
        gaps = None if gaps is None else gaps[:, :completed]

    q_des, v_des, _ = trajectory.sample(t_rec)
    label = getattr(controller, "label", type(controller).__name__)
    if continuous:
        label = f"{label}, continuous-time ideal"
    return SimulationResult(
        t=t_rec,
        q=q_rec,
        v=qd_rec,
        tau_applied=f_rec,
        q_des=q_des,
        v_des=v_des,
        t_control=t_ctl,
        closure_gap=gaps,
        trajectory=trajectory,
        controller_label=label,
        plant_label=plant.label,
        control_rate=controller.rate,
        plant_rate=float(plant_rate),
        continuous=bool(continuous),
        failure=failure,
        delay=n_delay_runs / float(plant_rate) if per_run else n_delay / float(plant_rate),
        actuator_time_constant=tau_runs if per_run else float(tau_a),
        **ctl,
    )
