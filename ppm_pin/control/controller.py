"""The PID computed-torque controller of eq. (18), sampled at a rate (the paper's DSP: 2 kHz).

.. math::

    F = M(q)\\left[\\ddot q^d + K_p e + K_i \\int e\\,dt + K_d \\dot e\\right] + C(q, \\dot q),
    \\qquad e = q^d - q \\qquad \\text{(eq. (18))}

with ``M`` and ``C`` from the controller's model evaluated at the measured
state. The model must come through the validation gate
(:class:`~ppm_pin.validation.gate.ModelApproval`); anything else raises
:class:`~ppm_pin.errors.UnvalidatedModelError`.

Implementation choices (the paper states only eq. (18) and the 2 kHz rate):

* **Error derivative**: backward difference of the sampled error
  ``(e_k - e_{k-1}) / T`` through a first-order low-pass filter (exact
  discretisation, cutoff :data:`DEFAULT_DERIVATIVE_CUTOFF`). Differentiating
  the *error* rather than the measured position keeps the filter lag off the
  large desired velocity (at 0.27 m/s peak a 0.9 ms lag on ``qd`` would read
  as a 0.01 m/s error); only the small error signal is delayed. The velocity
  in ``C(q, qd)`` is reconstructed as ``qd^d - edot_hat``.
  Alternatives (switches, for identification studies):
  ``derivative_source="measurement"`` differentiates the measured position
  instead (``qdot_hat`` = filtered backward difference of ``q_meas``,
  ``edot_hat = qd^d - qdot_hat``), so the filter lag acts on the whole
  velocity; ``velocity_source="profile"`` puts the desired velocity ``qd^d``
  into ``C(q, qd)`` instead of the estimate.
* **Saturation**: each actuator force is clipped to +-``force_limit``.
* **Anti-windup**: conditional integration: an axis whose force is saturated
  stops integrating while its error would push further into saturation.
* The integral is the forward-Euler sum ``z_{k+1} = z_k + T e_k``.

The arithmetic of the law (the filter, eq. (18), the saturation, the conditional integration and
the state between samples) is the compiled core's ``PidLaw`` (``cpp/control/pid_law.hpp``): the
one implementation, which this class calls around its model's ``M, C`` and which
:func:`~ppm_pin.control.simulation.simulate` runs beside the compiled plant when both are the
core's (:mod:`ppm_pin.control.compiled_loop`).

The law acts on the independent coordinates of any fully actuated model (the paper's robot:
the slider positions ``d1, d3`` [m] and forces ``F1, F3`` [N]; a loaded mechanism: its
joints, in the units of each, e.g. rad and N m). Every array here has a leading run dimension:
``(n_runs, n)`` with ``n = len(model.coordinates)``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._arrays import as_flag, as_real_array, real_scalar
from ..errors import ArgumentTypeError, ParameterError, UnvalidatedModelError
from ..models.chain_runs import PidLaw
from ..validation.gate import ModelApproval
from .gains import PIDGains
from .trajectory import JointTrajectory

__all__ = [
    "DEFAULT_DERIVATIVE_CUTOFF",
    "ComputedTorqueController",
    "ControlStep",
    "OpenLoopForces",
]

_FEEDFORWARD_MODES = ("period-mean", "sample")
"""How the desired acceleration enters eq. (18) at a sample (see :meth:`ComputedTorqueController.desired`)."""

_DERIVATIVE_SOURCES = ("error", "measurement")
"""What the derivative term of eq. (17) differentiates: the sampled error or the measured position."""

_VELOCITY_SOURCES = ("estimate", "profile")
"""Which velocity enters ``C(q, qd)`` of eq. (18): the controller's estimate or the desired profile's."""

DEFAULT_DERIVATIVE_CUTOFF = 2.0 * math.pi * 250.0
"""Default cutoff [rad/s] of the error-derivative low-pass filter: 250 Hz.

Five times the default loop frequency (50 Hz, 11 deg phase lag there) and a
quarter of the 1 kHz Nyquist frequency; it divides the encoder-differencing
noise (one 0.2 um count over 0.5 ms is 0.4 mm/s) by about 2.3 at 2 kHz."""


@dataclasses.dataclass(frozen=True)
class ControlStep:
    """What the controller computed at one sample, each ``(n_runs, n)``.

    Units are those of each coordinate (the paper's robot: m, N).

    Attributes:
        tau: Applied (saturated) generalised forces [N or N m].
        tau_demand: Forces of eq. (18) before saturation.
        error: Position error ``e = q^d - q_meas`` [m or rad].
        error_rate: Filtered estimate of ``de/dt`` [m/s or rad/s].
        integral: Integral of the error ``z`` used in this step [m s or rad s].
    """

    tau: np.ndarray
    tau_demand: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    integral: np.ndarray


def _switch(value, options: tuple[str, ...], name: str):
    """A switch: one option (str) or one option per run (a ``(n_runs,)`` numpy array of str)."""
    if not isinstance(value, np.ndarray):
        if not isinstance(value, str) or value not in options:
            raise ParameterError(
                f"{name} must be one of {options} (or a numpy array of them per run), got {value!r}"
            )
        return value
    arr = value.astype(object)
    bad = sorted({str(v) for v in arr.ravel() if v not in options})
    if arr.ndim != 1 or bad:
        raise ParameterError(
            f"{name} must be one of {options} or a 1-D array of them per run, got {bad or arr.shape}"
        )
    return arr


def _is(switch, option: str):
    """True / False for a single option; a ``(n_runs, 1)`` boolean mask for per-run options."""
    if isinstance(switch, str):
        return switch == option
    return (switch == option).astype(bool)[:, None]


def _per_run_cutoff(value: np.ndarray) -> np.ndarray:
    """Per-run derivative cutoffs [rad/s], ``(n_runs,)``, each > 0; ``inf`` = no filter for that run."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(f"derivative_cutoff must hold numbers [rad/s], got {value!r}") from exc
    if arr.ndim != 1 or arr.size == 0 or np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise ParameterError(
            "per-run derivative_cutoff must be a 1-D array of cutoffs > 0 rad/s (inf = no filter), "
            f"got shape {arr.shape}, values {arr.tolist()[:8]}"
        )
    return arr


def _c(a) -> np.ndarray:
    """``a`` as the compiled law reads it: a C-contiguous float64 array (no copy when it is one)."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous:
        return a
    return np.ascontiguousarray(a, dtype=float)


def _as_runs(value, name: str, n: int) -> np.ndarray:
    arr = _c(value)
    if arr.ndim != 2 or arr.shape[1] != n:
        raise ParameterError(
            f"{name} must have shape (n_runs, {n}) (one column per coordinate), got {arr.shape}"
        )
    return arr


def _force_limit(value, n: int, names: tuple[str, ...]) -> float | np.ndarray:
    """The saturation: one limit > 0 (or inf) for every coordinate, or one per coordinate ``(n,)``."""
    if np.ndim(value) == 0:
        limit = real_scalar(value, "force_limit", "N or N m")
        if not (limit > 0.0):
            raise ParameterError(f"force_limit must be > 0 (or inf), got {value!r}")
        return float(limit)
    arr = as_real_array(value, "force_limit", f"a number or one per coordinate ({n},)")
    if arr.shape != (n,) or np.any(np.isnan(arr)) or np.any(arr <= 0.0):
        raise ParameterError(
            f"force_limit must be a number or one limit > 0 (or inf) per coordinate {list(names)}, got {arr.tolist()}"
        )
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


class ComputedTorqueController:
    """Discrete PID computed-torque control, eq. (18).

    Args:
        approval: The model cleared by the validation gate
            (:func:`~ppm_pin.validation.gate.approve` or ``override``).
        gains: PID gains, one per coordinate (or one for all), shared or per run
            (:meth:`PIDGains.per_run`); default :meth:`PIDGains.from_damping` defaults.
        rate: Sampling frequency [Hz] (required; the paper's DSP: 2 kHz).
        force_limit: Actuator saturation [N or N m] (> 0, or ``inf`` for none, the default), one
            for every coordinate or one per coordinate (a loaded file: its effort limits, as
            :func:`~ppm_pin.control.moves.simulate_move` passes them; the paper's robot: 30 N).
        derivative_cutoff: Cutoff [rad/s] of the error-derivative filter, or
            ``None`` for the raw backward difference; or a ``(n_runs,)`` numpy
            array, one cutoff per run (``inf``: that run's raw difference).
        anti_windup: Use conditional integration when saturated (default True).
        feedforward: ``"period-mean"`` (default) or ``"sample"``: how the
            desired acceleration is taken from the profile (see :meth:`desired`).
        derivative_source: ``"error"`` (default) or ``"measurement"`` (see
            the module docstring).
        velocity_source: ``"estimate"`` (default) or ``"profile"``: the
            velocity used in ``C(q, qd)``.

    ``feedforward``, ``derivative_source`` and ``velocity_source`` also take
    a ``(n_runs,)`` numpy array of options, one per run (batched studies).

    Raises:
        UnvalidatedModelError: ``approval`` is not a ``ModelApproval``.
        ArgumentTypeError: ``gains`` are not :class:`PIDGains`.
        ParameterError: gains or limits for another number of coordinates.
    """

    def __init__(
        self,
        approval: ModelApproval,
        gains: PIDGains | None = None,
        *,
        rate: float,
        force_limit: float | np.ndarray = math.inf,
        derivative_cutoff: float | np.ndarray | None = DEFAULT_DERIVATIVE_CUTOFF,
        anti_windup: bool = True,
        feedforward: str = "period-mean",
        derivative_source: str = "error",
        velocity_source: str = "estimate",
    ) -> None:
        if not isinstance(approval, ModelApproval):
            raise UnvalidatedModelError(
                f"the controller needs a ModelApproval from ppm_pin.validation (approve(model, report) "
                f"or override(model, reason)), got {type(approval).__name__}: {approval!r}"
            )
        rate = real_scalar(rate, "control rate", "Hz")
        if not (math.isfinite(rate) and rate > 0.0):
            raise ParameterError(f"control rate must be a finite number > 0 Hz, got {rate!r}")
        coordinates = approval.coordinates
        n = len(coordinates)
        force_limit = _force_limit(force_limit, n, coordinates)
        if isinstance(derivative_cutoff, np.ndarray):
            derivative_cutoff = _per_run_cutoff(derivative_cutoff)
        elif derivative_cutoff is not None:
            derivative_cutoff = real_scalar(derivative_cutoff, "derivative_cutoff", "rad/s")
            if not (math.isfinite(derivative_cutoff) and derivative_cutoff > 0.0):
                raise ParameterError(
                    f"derivative_cutoff must be None or a finite number > 0 rad/s, got {derivative_cutoff!r}"
                )
        anti_windup = as_flag(anti_windup, "anti_windup")
        feedforward = _switch(feedforward, _FEEDFORWARD_MODES, "feedforward")
        derivative_source = _switch(derivative_source, _DERIVATIVE_SOURCES, "derivative_source")
        velocity_source = _switch(velocity_source, _VELOCITY_SOURCES, "velocity_source")
        if gains is not None and not isinstance(gains, PIDGains):
            raise ArgumentTypeError(
                "gains must be PIDGains (e.g. PIDGains.from_damping(zeta, wn) or PIDGains.per_run(zeta, wn)), "
                f"got {gains!r} ({type(gains).__name__})"
            )
        self.approval = approval
        self.feedforward = feedforward
        self.derivative_source = derivative_source
        self.velocity_source = velocity_source
        self.model = approval.model
        self.coordinates = coordinates
        """The names of the controlled (independent) coordinates, in order."""
        self.n = n
        self.gains = (PIDGains.from_damping() if gains is None else gains).for_axes(n, coordinates)
        self.rate = float(rate)
        self.period = 1.0 / self.rate
        self.force_limit = force_limit
        self.derivative_cutoff = derivative_cutoff
        self.anti_windup = anti_windup
        # filter gain per sample: 1 = the raw backward difference; one per run for per-run cutoffs
        self._alpha: float | np.ndarray
        if derivative_cutoff is None:
            self._alpha = 1.0
        elif isinstance(derivative_cutoff, np.ndarray):
            self._alpha = (1.0 - np.exp(-derivative_cutoff * self.period))[:, None]
        else:
            self._alpha = 1.0 - math.exp(-derivative_cutoff * self.period)
        self._law = self._make_law()
        # The profile sampled one period ahead by the last update, (trajectory, t + T, sample): the
        # next sample time is usually that very float (k T + T == (k + 1) T for most k), and then
        # its sample is that one (a JointTrajectory is immutable: the same time, the same arrays).
        self._ahead: tuple | None = None

    def _make_law(self) -> PidLaw:
        """The compiled law of these gains and options, with no state (as after :meth:`reset`)."""
        n = self.n
        kp, ki, kd = (np.asarray(g, dtype=float) for g in (self.gains.kp, self.gains.ki, self.gains.kd))
        rows = 1 if kp.ndim == 1 else int(kp.shape[0])
        alpha = np.ravel(self._alpha).tolist()
        limit = np.broadcast_to(np.asarray(self.force_limit, dtype=float), (n,)).tolist()

        def flags(switch, option: str) -> list[float]:
            return np.ravel(np.asarray(_is(switch, option), dtype=float)).tolist()

        return PidLaw(
            n,
            self.period,
            kp.ravel().tolist(),
            ki.ravel().tolist(),
            kd.ravel().tolist(),
            rows,
            alpha,
            isinstance(self._alpha, np.ndarray),
            limit,
            bool(self.anti_windup),
            flags(self.derivative_source, "error"),
            flags(self.velocity_source, "estimate"),
        )

    def __getstate__(self) -> dict:
        # the compiled law is rebuilt on unpickling: a copied controller starts afresh (as after reset())
        state = self.__dict__.copy()
        del state["_law"]
        state["_ahead"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._law = self._make_law()

    @property
    def pid_law(self) -> PidLaw:
        """The compiled law (``ppm_pin.models.chain_runs.PidLaw``) of these gains and options, holding
        the state between samples (the integral, the filter, the previous signal)."""
        return self._law

    @property
    def label(self) -> str:
        """The model label of the gate (flags overrides)."""
        return self.approval.label

    def reset(self) -> None:
        """Forget the integral and filter states (the next update starts afresh)."""
        self._law.reset()
        self._ahead = None

    # ----------------------------------------------------------------- law
    def _model_terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.model.dynamics(q, v)

    def law(self, q, v, e, edot, z, a_d) -> np.ndarray:
        """Eq. (18) before saturation, ``M(q, v) (a_d + Kp e + Ki z + Kd edot) + C(q, v)``; inputs ``(n_runs, n)``."""
        M, C = self._model_terms(q, v)
        return self._law.demand(*(_c(a) for a in (M, C, a_d, e, z, edot)))

    def _saturate(self, demand: np.ndarray) -> np.ndarray:
        return self._law.saturate(_c(demand))

    def integrate_mask(self, demand: np.ndarray, e: np.ndarray) -> np.ndarray:
        """Conditional integration: False where saturated and ``e`` pushes further out."""
        return self._law.integrate_mask(_c(demand), _c(e)) > 0.5

    # -------------------------------------------------------------- discrete
    def desired(self, t: float, trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired ``(q, qd, qdd_ff)`` used at sample time ``t`` [s].

        With ``feedforward="period-mean"`` the acceleration is the mean over the
        coming hold period, ``(qd^d(t + T) - qd^d(t)) / T``: the constant that
        makes the held acceleration reach the desired velocity exactly at the
        next sample. Sampling ``qdd^d(t)`` instead (``"sample"``) acts half a
        period late, which at the paper's jerk (1.7e3 m/s^3) leaves several um
        of tracking error.
        """
        ahead = self._ahead
        # one float time (desired also takes arrays); a nonzero float equal to the cached time has
        # its bits (0.0 and -0.0 compare equal)
        if ahead is not None and type(t) is float and ahead[0] is trajectory and ahead[1] == t and t != 0.0:
            q_d, qd_d, qdd_d = ahead[2]
        else:
            q_d, qd_d, qdd_d = trajectory.sample(t)
        mean = _is(self.feedforward, "period-mean")
        if mean is True or isinstance(mean, np.ndarray):
            t_next = t + self.period
            following = trajectory.sample(t_next)
            pure = type(trajectory) is JointTrajectory and type(t_next) is float
            self._ahead = (trajectory, t_next, following) if pure else None
            held = (following[1] - qd_d) / self.period
            qdd_d = held if mean is True else np.where(mean, held, qdd_d)
        return q_d, qd_d, qdd_d

    def update(self, t: float, q_meas, trajectory) -> ControlStep:
        """One sample (2 kHz in the paper): encoder readings in, forces out.

        Args:
            t: Sample time [s].
            q_meas: Encoder readings ``(n_runs, n)``.
            trajectory: The pre-computed desired motion (``sample(t) -> (q, qd, qdd)``).
        """
        q_meas = _as_runs(q_meas, "q_meas", self.n)
        bad = self._law.check_runs(q_meas.shape[0])
        if bad:
            raise ParameterError(bad)
        q_d, qd_d, qdd_d = self.desired(t, trajectory)
        law = self._law
        e, edot, v_model = law.pre(q_meas, _c(q_d), _c(qd_d), _c(qdd_d))
        M, C = self._model_terms(q_meas, v_model)
        force, demand, z = law.post(_c(M), _c(C))
        law.commit()
        return ControlStep(tau=force, tau_demand=demand, error=e, error_rate=edot, integral=z)

    # ------------------------------------------------------------ continuous
    def continuous_force(self, t: float, q, v, z, trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. (18) in continuous time with exact state feedback (the idealisation of eq. (19)).

        Returns the saturated force [N], the force before saturation [N] and
        ``dz/dt`` (the error, zeroed where anti-windup holds the integral).
        """
        q_d, v_d, a_d = trajectory.sample(t)
        e = q_d - q
        demand = self.law(q, v, e, v_d - v, z, a_d)
        return self._saturate(demand), demand, e * self._law.integrate_mask(demand, _c(e))


class OpenLoopForces:
    """A 'controller' that applies prescribed forces ``force(t) -> (n,)`` (open loop).

    Useful to check the plant (e.g. work-energy balance) with the same
    simulation loop. Holds each sample's force over the period (zero-order hold) of the
    sampling frequency ``rate`` [Hz].
    """

    label = "open loop"

    def __init__(self, force, rate: float) -> None:
        self.force = force
        self.rate = float(rate)
        self.period = 1.0 / self.rate

    def reset(self) -> None:
        """Nothing to forget (stateless)."""

    def update(self, t: float, q_meas, trajectory) -> ControlStep:
        """Forces ``force(t)`` for every run; the error is reported against ``trajectory``."""
        q_meas = np.asarray(q_meas, dtype=float)
        if q_meas.ndim != 2:
            raise ParameterError(f"q_meas must have shape (n_runs, n), got {q_meas.shape}")
        F = np.broadcast_to(np.asarray(self.force(t), dtype=float), q_meas.shape).copy()
        zero = np.zeros_like(q_meas)
        q_d, _, _ = trajectory.sample(t)
        return ControlStep(tau=F, tau_demand=F, error=q_d - q_meas, error_rate=zero, integral=zero)
