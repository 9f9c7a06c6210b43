"""PID gains of the computed-torque loop and their stability checks (Section III, eq. (19)).

With a perfect model the computed-torque law of eq. (18) leaves, per axis, the
linear error dynamics (with ``z = \\int e\\,dt``)

.. math:: \\dddot z + K_d \\ddot z + K_p \\dot z + K_i z = 0,
          \\qquad \\Delta_c(s) = s^3 + K_d s^2 + K_p s + K_i \\qquad \\text{(eq. (19))}.

Routh-Hurwitz: all roots in the open left half-plane iff ``Kd > 0``,
``Ki > 0`` and ``Ki < Kd Kp`` (the paper's bound). The paper designs the gains
from a damping ratio and a natural frequency, ``Kp = wn^2``, ``Kd = 2 zeta wn``,
``Ki < Kd Kp``, and gives no numbers; the defaults here are chosen and
justified in :data:`DEFAULT_WN`, :data:`DEFAULT_ZETA`, :data:`DEFAULT_KI_RATIO`.

Because the controller runs at 2 kHz, :func:`discrete_error_matrix` also
builds the exact sampled-data error dynamics (zero-order hold, filtered
backward-difference derivative, forward-Euler integral) so the spectral
radius of the loop actually implemented can be checked as well. Eq. (19)
says nothing about an actuation delay or an actuator lag; the sampled model
includes both (state augmented with the delayed corrections and the lag),
and :func:`check_sampled_stability` raises when they destabilise the loop
(e.g. wn = 100 Hz: stable at 2 kHz without delay, unstable with one sample).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._arrays import as_real_array
from ..errors import ArgumentTypeError, InputShapeError, ParameterError, UnstableGainsError

__all__ = [
    "DEFAULT_KI_RATIO",
    "DEFAULT_WN",
    "DEFAULT_ZETA",
    "MAX_DELAY_PERIODS",
    "PIDGains",
    "check_sampled_stability",
    "discrete_error_matrix",
    "discrete_spectral_radius",
]

DEFAULT_WN = 2.0 * math.pi * 50.0
"""Default natural frequency [rad/s]: 50 Hz, 1/40 of the 2 kHz sampling rate.

``wn T = 0.157`` keeps the sampled loop close to its continuous design (the
spectral radius of the sampled loop, :func:`discrete_spectral_radius`, is
within 1 % of ``exp(max Re(s) T)``) while the slowest closed-loop pole
(-0.31 wn = -97 1/s, time constant 10 ms) is fast enough for settling well
inside the paper's ~35 ms."""

DEFAULT_ZETA = 1.0
"""Default damping ratio [-] of the ``s^2 + 2 zeta wn s + wn^2`` design (critical)."""

MAX_DELAY_PERIODS = 1000
"""Longest actuation delay [control periods] :func:`discrete_error_matrix` models (its state holds
one past correction per period: a ``(N + 6)``-square matrix; 0.5 s at 2 kHz)."""

DEFAULT_KI_RATIO = 0.1
"""Default ``Ki / (Kd Kp)`` [-]: ten times inside the Routh-Hurwitz bound ``Ki < Kd Kp``.

With ``zeta = 1`` this puts the poles at ``-1.38 wn`` and a well damped pair
``(-0.31 +- 0.22 j) wn`` (damping 0.81), so the integral action removes a
steady force error (friction, mismatch) without overshoot-prone slow poles."""


def _gain_array(value, name: str) -> np.ndarray:
    """A gain as a float array of one row per coordinate ``(n,)`` or per run and coordinate ``(n_runs, n)``."""
    arr = np.array(as_real_array(value, name, "shape (n,) or (n_runs, n)"))  # an own copy, frozen later
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim > 2 or arr.size == 0:
        raise InputShapeError(
            f"{name} must have shape (n,) (one gain per coordinate) or (n_runs, n), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise UnstableGainsError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _check_routh_hurwitz(kp: np.ndarray, ki: np.ndarray, kd: np.ndarray) -> None:
    """Raise :class:`UnstableGainsError` where eq. (19) is not asymptotically stable.

    Routh-Hurwitz of ``s^3 + Kd s^2 + Kp s + Ki``: ``Kd > 0``, ``Ki > 0`` and ``Ki < Kd Kp``,
    checked elementwise over gains of any (common) shape; the message names the first
    offending coordinate (and run) and the violated condition.
    """
    kp, ki, kd = np.broadcast_arrays(*(as_real_array(a, n) for a, n in ((kp, "kp"), (ki, "ki"), (kd, "kd"))))
    for test, need in (
        (kd > 0.0, "Kd > 0"),
        (ki > 0.0, "Ki > 0"),
        (ki < kd * kp, "Ki < Kd Kp"),
    ):
        bad = np.argwhere(~test)
        if bad.size:
            at = tuple(int(i) for i in bad[0])
            where = (
                f"coordinate {at[-1]}" if len(at) == 1 else f"run {at[0]}, coordinate {at[1]}"
            ) + f" (Kp={float(kp[at])!r} 1/s^2, Ki={float(ki[at])!r} 1/s^3, Kd={float(kd[at])!r} 1/s)"
            bound = f" = {float(kd[at] * kp[at])!r} 1/s^3" if need == "Ki < Kd Kp" else ""
            raise UnstableGainsError(
                f"eq. (19) not asymptotically stable on {where}: Routh-Hurwitz needs {need}{bound}"
            )


def _positive(value, name: str, unit: str) -> np.ndarray:
    arr = as_real_array(value, name, "a scalar or one per coordinate")
    if np.any(~np.isfinite(arr)) or np.any(arr <= 0.0):
        raise UnstableGainsError(f"{name} must be finite and > 0{unit}, got {np.asarray(value).tolist()}")
    return arr


def _ki_ratio(ki_ratio) -> float:
    if isinstance(ki_ratio, bool) or not isinstance(ki_ratio, (int, float, np.integer, np.floating)):
        raise ArgumentTypeError(f"ki_ratio must be a number in (0, 1), got {ki_ratio!r}")
    if not (math.isfinite(ki_ratio) and 0.0 < ki_ratio < 1.0):
        raise UnstableGainsError(
            f"ki_ratio = Ki/(Kd Kp) must lie in (0, 1) (Routh-Hurwitz, eq. (19)), got {ki_ratio!r}"
        )
    return float(ki_ratio)


def _count(n, what: str = "n") -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(f"{what} (the number of coordinates) must be an integer >= 1, got {n!r}")
    return int(n)


@dataclasses.dataclass(frozen=True)
class PIDGains:
    """Diagonal gains ``Kp`` [1/s^2], ``Ki`` [1/s^3], ``Kd`` [1/s] of eq. (17), one per coordinate.

    Each of ``kp``, ``ki``, ``kd`` is ``(n,)`` (one gain per independent coordinate, shared by
    every run) or ``(n_runs, n)`` (one row per run, for batched studies). Gains of one
    coordinate, ``(1,)``, apply to every coordinate (:meth:`for_axes`). Construction checks the
    closed loop of eq. (19) for every coordinate and run (:func:`_check_routh_hurwitz`) and raises
    :class:`~ppm_pin.errors.UnstableGainsError` naming the gains and the violated condition.
    """

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray

    def __post_init__(self) -> None:
        kp, ki, kd = (_gain_array(getattr(self, n), n) for n in ("kp", "ki", "kd"))
        if not kp.shape == ki.shape == kd.shape:
            raise InputShapeError(
                f"kp, ki and kd must have one shape, got {kp.shape}, {ki.shape}, {kd.shape}"
            )
        _check_routh_hurwitz(kp, ki, kd)
        for name, a in (("kp", kp), ("ki", ki), ("kd", kd)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def from_damping(
        cls,
        zeta: float = DEFAULT_ZETA,
        wn: float = DEFAULT_WN,
        ki_ratio: float = DEFAULT_KI_RATIO,
        n: int | None = None,
    ) -> PIDGains:
        """The paper's design: ``Kp = wn^2``, ``Kd = 2 zeta wn``, ``Ki = ki_ratio Kd Kp``.

        Args:
            zeta: Damping ratio [-] (> 0); scalar or one per coordinate.
            wn: Natural frequency [rad/s] (> 0); scalar or one per coordinate.
            ki_ratio: ``Ki / (Kd Kp)`` [-]; must lie in (0, 1) for stability.
            n: Number of coordinates (default: the length of ``zeta``/``wn`` when one is an
                array, else 1: the same gains for every coordinate).
        """
        wn_arr = _positive(wn, "wn", " rad/s")
        zeta_arr = _positive(zeta, "zeta", "")
        ratio = _ki_ratio(ki_ratio)
        if wn_arr.ndim > 1 or zeta_arr.ndim > 1:
            raise InputShapeError(
                f"wn and zeta must be scalars or one per coordinate (1-D), got {wn_arr.shape}, {zeta_arr.shape}"
            )
        size = max(wn_arr.size, zeta_arr.size) if n is None else _count(n)
        try:
            wn_arr, zeta_arr = (np.broadcast_to(a, (size,)) for a in (wn_arr, zeta_arr))
        except ValueError:
            raise InputShapeError(
                f"wn {wn_arr.shape} and zeta {zeta_arr.shape} do not give {size} coordinate(s)"
            ) from None
        with np.errstate(over="ignore"):  # an overflow is the typed "must be finite" of PIDGains
            kp = wn_arr**2
            kd = 2.0 * zeta_arr * wn_arr
            ki = ratio * kd * kp
        return cls(kp=kp, ki=ki, kd=kd)

    @classmethod
    def per_run(cls, zeta, wn, ki_ratio: float = DEFAULT_KI_RATIO, n: int = 1) -> PIDGains:
        """The design of :meth:`from_damping` per run: ``zeta`` [-], ``wn`` [rad/s] of shape ``(n_runs,)``.

        Every coordinate of a run gets that run's gains; the result has ``(n_runs, n)`` gains.
        """
        wn_arr = _positive(wn, "wn", " rad/s")
        zeta_arr = _positive(zeta, "zeta", "")
        ratio = _ki_ratio(ki_ratio)
        if wn_arr.ndim != 1 or zeta_arr.shape != wn_arr.shape:
            raise InputShapeError(
                f"per-run wn and zeta must both have shape (n_runs,), got {wn_arr.shape}, {zeta_arr.shape}"
            )
        ones = np.ones(_count(n))
        wn2, zeta2 = wn_arr[:, None] * ones, zeta_arr[:, None] * ones
        with np.errstate(over="ignore"):  # an overflow is the typed "must be finite" of PIDGains
            kp = wn2**2
            kd = 2.0 * zeta2 * wn2
            ki = ratio * kd * kp
        return cls(kp=kp, ki=ki, kd=kd)

    @property
    def n_axes(self) -> int:
        """Number of coordinates the gains are given for (1: the same for every coordinate)."""
        return int(self.kp.shape[-1])

    @property
    def n_runs(self) -> int | None:
        """Number of runs with their own gains, or None when one set serves every run."""
        return int(self.kp.shape[0]) if self.kp.ndim == 2 else None

    def for_axes(self, n: int, names: tuple[str, ...] | None = None) -> PIDGains:
        """These gains for ``n`` coordinates: themselves, or gains of one coordinate repeated.

        Raises :class:`~ppm_pin.errors.ParameterError` when they are given for another number
        of coordinates (naming them, when ``names`` are given).
        """
        n = _count(n)
        if self.n_axes == n:
            return self
        if self.n_axes != 1:
            which = f" {list(names)}" if names else ""
            raise ParameterError(
                f"the gains are given for {self.n_axes} coordinates, the model has {n}{which}; give "
                f"one gain per coordinate or one for all (PIDGains.from_damping(..., n={n}))"
            )
        shape = self.kp.shape[:-1] + (n,)
        return PIDGains(*(np.broadcast_to(getattr(self, k), shape).copy() for k in ("kp", "ki", "kd")))

    def take(self, runs) -> PIDGains:
        """The gains of a subset (slice or index array) of runs (per-run gains only)."""
        self._need_runs("take")
        return PIDGains(self.kp[runs], self.ki[runs], self.kd[runs])

    def run(self, i: int) -> PIDGains:
        """Run ``i``'s gains, shared form ``(n,)`` (for a single-run simulation)."""
        self._need_runs("run")
        return PIDGains(kp=self.kp[i].copy(), ki=self.ki[i].copy(), kd=self.kd[i].copy())

    def _need_runs(self, what: str) -> None:
        if self.n_runs is None:
            raise ParameterError(
                f"PIDGains.{what}() needs per-run gains (PIDGains.per_run), these are shared"
            )

    def __len__(self) -> int:
        """Number of runs of per-run gains (shared gains have no length)."""
        self._need_runs("__len__")
        return int(self.kp.shape[0])

    def __bool__(self) -> bool:
        return True

    def closed_loop_poles(self) -> np.ndarray:
        """Roots of eq. (19) per coordinate [1/s], shape ``(n, 3)`` (complex; shared gains)."""
        if self.n_runs is not None:
            raise ParameterError("closed_loop_poles() is per coordinate: take one run first (gains.run(i))")
        return np.array([np.roots([1.0, self.kd[a], self.kp[a], self.ki[a]]) for a in range(self.n_axes)])

    def slowest_decay_rate(self) -> float:
        """``-max Re(s)`` over the coordinates [1/s]: the slowest error mode's decay rate."""
        return float(-np.max(self.closed_loop_poles().real))

    def to_dict(self) -> dict:
        """Plain-number form for reports."""
        return {"kp": self.kp.tolist(), "ki": self.ki.tolist(), "kd": self.kd.tolist()}


def _delay_split(delay: float, period: float) -> tuple[int, float]:
    """``delay = (n + f) T`` -> ``(n, f)`` with ``0 <= f < 1`` (``f`` snapped to 0 or 1 within 1e-9)."""
    if not (math.isfinite(delay) and delay >= 0.0):
        raise ParameterError(f"delay must be a finite number >= 0 s, got {delay!r}")
    ratio = delay / period
    n = math.floor(ratio + 1e-9)
    f = ratio - n
    return n, (0.0 if f < 1e-9 else f)


def _hold_map(tau: float, lag: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Exact ``(Phi, Gamma)`` of the error sub-state over ``tau`` [s] under a held correction ``u``.

    Without lag the sub-state is ``s = [e, edot]`` with ``eddot = -u``; with a
    first-order actuator lag ``tau_a`` it is ``s = [e, edot, a]`` with
    ``eddot = -a`` and ``tau_a adot = u - a`` (``a`` = the correction the
    actuator actually delivers). ``s(t + tau) = Phi s(t) + Gamma u``.
    """
    if lag is None:
        return np.array([[1.0, tau], [0.0, 1.0]]), np.array([-0.5 * tau * tau, -tau])
    # The exponential of [[Ac, Bc]] in closed form, with x = tau / tau_a: a(t) = u + (a0 - u) E,
    # E = exp(-x); edot and e integrate it. Written with h(x) = (1 - E)/x and
    # g(x) = (x - 1 + E)/x^2 it stays exact for every tau_a > 0: 1e-300 s is the no-lag loop
    # (x -> inf: g, h -> 0, E -> 0), 1e300 s a frozen actuator (x -> 0: g -> 1/2, h -> 1, E -> 1);
    # scipy's expm of the matrix with entries tau / tau_a overflowed there.
    x = tau / lag
    E = math.exp(-x)
    h = -math.expm1(-x) / x if x > 0.0 else 1.0
    g, half_minus_g = _phi2(x)
    t2 = tau * tau
    Phi = np.array([[1.0, tau, -t2 * g], [0.0, 1.0, -tau * h], [0.0, 0.0, E]])
    # -t^2/2 + t^2 g and -tau + tau h = -tau (1 - h), 1 - h = x g, without the cancellation of the sums
    one_minus_h = x * g if x < 1e150 else 1.0 - h  # (x g is inf * 0 at x = inf)
    Gamma = np.array([-t2 * half_minus_g, -tau * one_minus_h, -math.expm1(-x)])
    return Phi, Gamma


def _phi2(x: float) -> tuple[float, float]:
    """``g = (x - 1 + exp(-x)) / x^2`` and ``1/2 - g`` for ``x >= 0``.

    Below 0.5 from the series ``g = sum (-x)^k / (k + 2)!`` (no cancellation; ``g(0) = 1/2``).
    """
    if x < 0.5:
        term, rest = 0.5, 0.0
        for k in range(1, 24):
            term *= -x / (k + 2)
            rest += term
        return 0.5 + rest, -rest
    if x > 1e150:  # x * x would overflow; g is 1/x to double precision there
        return 1.0 / x, 0.5 - 1.0 / x
    g = (x + math.expm1(-x)) / (x * x)
    return g, 0.5 - g


def discrete_error_matrix(
    gains: PIDGains,
    period: float,
    velocity_cutoff: float | None,
    axis: int = 0,
    *,
    delay: float = 0.0,
    actuator_time_constant: float | None = None,
) -> np.ndarray:
    """Sampled-data error dynamics of one axis as implemented by the controller.

    State ``x_k = [e, edot, z, e_{k-1}, w]`` with ``w`` the filtered error
    derivative. At each sample ``w_k = w_{k-1} + a ((e_k - e_{k-1})/T - w_{k-1})``
    (``a = 1 - exp(-wc T)``; ``a = 1`` without filter), the acceleration
    correction is ``v_k = Kp e_k + Ki z_k + Kd w_k`` and, with a perfect model,
    the error obeys ``eddot = -v`` for the held ``v`` (zero-order hold);
    ``z_{k+1} = z_k + T e_k``.

    **Actuation delay** ``d = (n + f) T`` (``0 <= f < 1``): the correction
    computed at ``t_k`` acts over ``[t_k + d, t_{k+1} + d)``, so over
    ``[t_k, t_k + f T)`` the held value is ``v_{k-n-1}`` and over
    ``[t_k + f T, t_{k+1})`` it is ``v_{k-n}``. The state is augmented with the
    ``N = n`` (``f = 0``) or ``n + 1`` past corrections
    ``[v_{k-1}, ..., v_{k-N}]`` (zero before the first sample: the actuator
    starts at rest). **Actuator lag** ``tau_a``: the delivered correction ``a``
    follows ``tau_a adot = v_held - a``; ``a`` joins the state after ``w``.
    Each hold interval is propagated exactly (:func:`_hold_map`).

    Args:
        gains: The PID gains.
        period: Control period T [s].
        velocity_cutoff: Low-pass cutoff wc [rad/s] of the derivative filter, or None for none.
        axis: The coordinate (0, 1, ... ``gains.n_axes - 1``).
        delay: Actuation (computation + transport) delay d [s], >= 0.
        actuator_time_constant: First-order actuator lag tau_a [s] (> 0), or None / 0 for none.

    Returns:
        ``A`` (m, m) with ``x_{k+1} = A x_k``; ``m = 5`` without delay or lag,
        ``5 + (1 if lag) + N`` otherwise, state
        ``[e, edot, z, e_{k-1}, w, (a), v_{k-1}, ..., v_{k-N}]``.
    """
    if gains.n_runs is not None:
        raise ParameterError("discrete_error_matrix() needs shared gains: take one run first (gains.run(i))")
    T = float(period)
    lag = None if not actuator_time_constant else float(actuator_time_constant)
    if lag is not None and not (math.isfinite(lag) and lag > 0.0):
        raise ParameterError(
            f"actuator_time_constant must be None or a finite number > 0 s, got {actuator_time_constant!r}"
        )
    n, f = _delay_split(float(delay), T)
    if n > MAX_DELAY_PERIODS:
        raise ParameterError(
            f"delay {float(delay)!r} s is {n} control periods of {T!r} s; the sampled-loop model holds one "
            f"past correction per period and takes at most MAX_DELAY_PERIODS = {MAX_DELAY_PERIODS}"
        )
    a = 1.0 if velocity_cutoff is None else 1.0 - math.exp(-float(velocity_cutoff) * T)
    if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or axis < 0:
        raise ParameterError(f"axis must be a coordinate index >= 0, got {axis!r}")
    if gains.n_axes > 1 and axis >= gains.n_axes:
        raise ParameterError(f"axis {axis} is not one of the gains' {gains.n_axes} coordinates")
    ax = axis if gains.n_axes > 1 else 0  # gains of one coordinate serve every coordinate
    kp, ki, kd = gains.kp[ax], gains.ki[ax], gains.kd[ax]
    if n == 0 and f == 0.0 and lag is None:
        # the undelayed loop, in closed form
        w_new = np.array([a / T, 0.0, 0.0, -a / T, 1.0 - a])
        v = np.array([kp, 0.0, ki, 0.0, 0.0]) + kd * w_new
        A = np.zeros((5, 5))
        A[0] = np.array([1.0, T, 0.0, 0.0, 0.0]) - 0.5 * T * T * v
        A[1] = np.array([0.0, 1.0, 0.0, 0.0, 0.0]) - T * v
        A[2] = [T, 0.0, 1.0, 0.0, 0.0]
        A[3] = [1.0, 0.0, 0.0, 0.0, 0.0]
        A[4] = w_new
        return A

    n_s = 2 if lag is None else 3  # error sub-state [e, edot, (a)]
    n_hist = n + (1 if f > 0.0 else 0)
    base = 5 + (n_s - 2)  # index of v_{k-1}
    m = base + n_hist
    S = np.zeros((n_s, m))  # selects [e, edot, (a)] from x
    S[0, 0] = S[1, 1] = 1.0
    if lag is not None:
        S[2, 5] = 1.0
    w_new = np.zeros(m)
    w_new[[0, 3, 4]] = [a / T, -a / T, 1.0 - a]
    v_now = np.zeros(m)
    v_now[0], v_now[2] = kp, ki
    v_now = v_now + kd * w_new

    def past(j: int) -> np.ndarray:
        """Row selecting v_{k-j} from x (j = 0: computed now)."""
        if j == 0:
            return v_now
        row = np.zeros(m)
        row[base + j - 1] = 1.0
        return row

    # hold intervals of period k: (duration, row of the held correction)
    pieces = [(f * T, past(n + 1)), ((1.0 - f) * T, past(n))] if f > 0.0 else [(T, past(n))]
    s_rows = S
    for tau, u_row in pieces:
        Phi, Gam = _hold_map(tau, lag)
        s_rows = Phi @ s_rows + np.outer(Gam, u_row)
    A = np.zeros((m, m))
    A[:2] = s_rows[:2]
    A[2, 0], A[2, 2] = T, 1.0
    A[3, 0] = 1.0
    A[4] = w_new
    if lag is not None:
        A[5] = s_rows[2]
    for j in range(n_hist):  # shift register of past corrections
        A[base + j] = v_now if j == 0 else past(j)
    return A


def discrete_spectral_radius(
    gains: PIDGains,
    period: float,
    velocity_cutoff: float | None,
    *,
    delay: float = 0.0,
    actuator_time_constant: float | None = None,
) -> float:
    """Largest ``|eigenvalue|`` of :func:`discrete_error_matrix` over the coordinates (< 1: stable)."""
    return max(
        float(
            np.max(
                np.abs(
                    np.linalg.eigvals(
                        discrete_error_matrix(
                            gains,
                            period,
                            velocity_cutoff,
                            a,
                            delay=delay,
                            actuator_time_constant=actuator_time_constant,
                        )
                    )
                )
            )
        )
        for a in range(gains.n_axes)
    )


def check_sampled_stability(
    gains: PIDGains,
    period: float,
    velocity_cutoff: float | None,
    *,
    delay: float = 0.0,
    actuator_time_constant: float | None = None,
) -> float:
    """Spectral radius of the sampled (delayed, lagged) loop; raise if it is not below 1.

    Eq. (19) is a continuous, delay-free loop; a sample of delay or an
    actuator lag can destabilise gains it accepts. This checks the loop as
    implemented (:func:`discrete_error_matrix`).

    Returns:
        The spectral radius (< 1).

    Raises:
        UnstableGainsError: the sampled loop is unstable, naming the gains, delay and lag.
    """
    rho = discrete_spectral_radius(
        gains, period, velocity_cutoff, delay=delay, actuator_time_constant=actuator_time_constant
    )
    if not rho < 1.0:
        raise UnstableGainsError(
            f"sampled loop unstable: spectral radius {rho:.6g} >= 1 with Kp={gains.kp.tolist()} 1/s^2, "
            f"Ki={gains.ki.tolist()} 1/s^3, Kd={gains.kd.tolist()} 1/s, T={period!r} s, "
            f"delay={delay!r} s, actuator lag={actuator_time_constant!r} s, derivative cutoff={velocity_cutoff!r} rad/s"
        )
    return rho
