"""The sampled computed-torque loop of eq. (18) linearised along the move (time-varying error dynamics).

:mod:`.gains` models the loop as implemented with a *perfect* model and a double-integrator
plant: one constant matrix per coordinate. Along a move the plant is nonlinear
(``M(q)``, ``C(q, qd)``) and the controller's model ``M^, C^`` may be wrong, so here the whole
sampled loop is linearised about the desired motion at every control sample ``t_k = k T``.
It holds for any fully actuated model of ``n`` independent coordinates (``n`` =
:attr:`ComputedTorqueController.n`: the paper's robot ``d1, d3`` [m], a loaded mechanism its
joints); every quantity below is in each coordinate's unit (m or rad; N or N m):

* **Plant** (the truth, ``M qdd + C = F``, eq. (3)): linearised at ``(q^d_k, qd^d_k, Fbar_k)``
  as :func:`~ppm_pin.control.linearization.linearize` does it (the model's own
  ``forward_dynamics_derivatives``, else central differences) and propagated exactly over each
  hold interval (zero-order hold, the augmented matrix exponential of
  :func:`~ppm_pin.control.linearization.discretize_zoh`). ``Fbar_k = M(q^d_k) a_k +
  C(q^d_k, qd^d_k)`` is the force that the *true* model needs at the sample, with ``a_k`` the
  feed-forward acceleration the controller holds (:meth:`ComputedTorqueController.desired`).
* **Controller** (eq. (18) with its own model): ``F_k = M^(q_k) u_k + C^(q_k, qd^_k)`` with
  ``u_k = a_k + Kp e_k + Ki z_k + Kd s_k``, linearised through the controller model's own
  ``inverse_dynamics_derivatives`` at the same point:

  .. math::

      F_k \\approx Fbar_k - w_k - G_q\\,e_k - G_{\\dot q}\\,s_k + \\hat M (K_p e_k + K_i z_k + K_d s_k),
      \\qquad w_k = (M - \\hat M)\\,a_k + (C - \\hat C)

  (``G_q = d(M^ a + C^)/dq``, ``G_qd = dC^/dqd``; ``q_meas = q^d - e``, ``qd^ = qd^d - s``);
  ``w_k`` [N or N m] is the model-error forcing. The error-derivative filter ``s_k = s_{k-1} +
  alpha ((e_k - e_{k-1})/T - s_{k-1})``, the forward-Euler integral ``z_{k+1} = z_k + T e_k``,
  an actuation delay ``d = (n + f) T`` (the hold split at ``f T``, past commands in the state)
  and a first-order actuator lag are modelled as :func:`~ppm_pin.control.gains.discrete_error_matrix`
  models them, and as :func:`~ppm_pin.control.simulation.simulate` runs them.
* **Sampling residual** ``r_k``: the true plant started on the desired state under the held
  ``Fbar_k`` does not land exactly on the next desired state (the desired acceleration varies
  inside the period); ``r_k`` is that miss, integrated with the simulation's own RK4.

The result is the time-varying affine error dynamics

.. math::

    \\xi_{k+1} = \\Phi_k\\,\\xi_k + \\Gamma_k\\,w_k + h_k,

state ``xi = [dq (n), dqd (n), z (n), e_{k-1} (n), s_{k-1} (n), (a (n)), c_{k-1}, ..., c_{k-N} (n each)]``
with ``dq = q - q^d = -e`` [m or rad], ``dqd`` [m/s or rad/s], ``a`` the lagged force minus
``Fbar_k`` [N or N m] and ``c_j`` the past command deviations ``F_j - Fbar_j`` [N or N m] a delay
needs. ``h_k`` carries what does not depend on the model error (sampling residual, late
feed-forward of a delay, the lag's start from zero force). Neglected: terms of second order in
``(xi, w)`` and the variation of the plant's Jacobians inside one period (first order in ``xi``
times ``T |dA/dt| / |A|``). Saturation and anti-windup are outside a linear model:
:attr:`LinearisedLoop.max_command` says how close the nominal command comes to the force limit.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import ArgumentTypeError, ParameterError
from ..models import finite_differences
from .controller import ComputedTorqueController
from .gains import PIDGains, _delay_split, discrete_spectral_radius
from .linearization import linearize
from .moves import require_full_actuation
from .plant import Plant, rk4_step
from .simulation import DEFAULT_STEPS_PER_PERIOD
from .trajectory import JointTrajectory

__all__ = [
    "LinearisedLoop",
    "TrackingPrediction",
    "linearised_loop",
    "per_coordinate",
]


@dataclasses.dataclass(frozen=True)
class TrackingPrediction:
    """The tracking error the linearised loop predicts at the control samples.

    Attributes:
        t: Sample times ``t_k`` [s], ``(N + 1,)`` (the state after the last period included).
        error: ``e_k = q^d(t_k) - q(t_k)`` [m or rad], ``(N + 1, n)``.
        error_rate: ``qd^d(t_k) - qd(t_k)`` [m/s or rad/s], ``(N + 1, n)``.
        from_model_error: The part of ``error`` driven by the model-error forcing ``w_k`` alone,
            ``(N + 1, n)``.
    """

    t: np.ndarray
    error: np.ndarray
    error_rate: np.ndarray
    from_model_error: np.ndarray


@dataclasses.dataclass(frozen=True)
class LinearisedLoop:
    """``xi_{k+1} = Phi_k xi_k + Gamma_k w_k + h_k`` along a move (see the module docstring).

    Attributes:
        t: Sample times [s], ``(N,)``.
        phi: ``Phi_k``, ``(N, m, m)``.
        gamma: ``Gamma_k`` [state units / (N or N m)], ``(N, m, n)``.
        forcing: ``h_k``, ``(N, m)``.
        model_forcing: ``w_k = (M - M^) a_k + (C - C^)`` [N or N m], ``(N, n)``.
        state_names: Names of the ``m`` state entries (``"dq[d1]"``: block ``dq``, coordinate ``d1``).
        x0: Initial state ``xi_0``.
        state_scale: Factors turning each state entry into units of position error (positions 1,
            velocities ``1/wn``, the integral ``wn``, forces ``1/(M^_ii wn^2)`` at the start, with
            ``wn = sqrt(Kp)`` per coordinate): the norm in which :meth:`transition_growth` is measured.
        lti_spectral_radius: :func:`~ppm_pin.control.gains.discrete_spectral_radius` of the same
            gains, period, filter, delay and lag (the perfect-model, double-integrator loop).
        max_command: Largest ``|F|`` [N or N m] of the nominal commands ``Fbar_k - w_k`` (compare
            with the controller's force limit: a linear model holds only below it).
        coordinates: Names of the ``n`` coordinates (the controller's), in order.
    """

    t: np.ndarray
    phi: np.ndarray
    gamma: np.ndarray
    forcing: np.ndarray
    model_forcing: np.ndarray
    state_names: tuple[str, ...]
    x0: np.ndarray
    state_scale: np.ndarray
    lti_spectral_radius: float
    max_command: float
    coordinates: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return int(self.model_forcing.shape[-1])

    def spectral_radius(self) -> np.ndarray:
        """``max |eig(Phi_k)|`` at every sample [-], ``(N,)`` (a frozen-time stability indicator)."""
        return np.max(np.abs(np.linalg.eigvals(self.phi)), axis=-1)

    def transition_growth(self) -> np.ndarray:
        """Largest singular value of ``Phi_{k-1} ... Phi_0`` for ``k = 1..N`` [-], ``(N,)``.

        The worst-case amplification of an initial error over the first ``k`` periods, in the
        norm of :attr:`state_scale` (every entry in units of position error, so the mixed units
        do not decide it): what decides stability of a time-varying loop (frozen-time spectral radii
        below 1 do not by themselves); its k-th root is the mean contraction per period.
        """
        D = self.state_scale
        P = np.eye(self.phi.shape[-1])
        out = np.empty(len(self.t))
        for k, phi in enumerate(self.phi):
            P = (D[:, None] * phi / D[None, :]) @ P
            out[k] = np.linalg.norm(P, 2)
        return out

    def predict(self, x0=None) -> TrackingPrediction:
        """The error history from ``x0`` (default :attr:`x0`), and its model-error part alone."""
        x = np.array(self.x0 if x0 is None else x0, dtype=float)
        if x.shape != self.x0.shape or not np.isfinite(x).all():
            raise ParameterError(f"x0 must be a finite vector of shape {self.x0.shape}, got {np.shape(x0)}")
        n = len(self.t)
        xs = np.empty((n + 1, x.size))
        ys = np.empty((n + 1, x.size))  # driven by w only, from rest
        xs[0], ys[0] = x, 0.0
        y = np.zeros_like(x)
        for k in range(n):
            drive = self.gamma[k] @ self.model_forcing[k]
            x = self.phi[k] @ x + drive + self.forcing[k]
            y = self.phi[k] @ y + drive
            xs[k + 1], ys[k + 1] = x, y
        period = self.t[1] - self.t[0] if n > 1 else 0.0
        t = np.append(self.t, self.t[-1] + period)
        c = self.n
        return TrackingPrediction(
            t=t, error=-xs[:, 0:c], error_rate=-xs[:, c : 2 * c], from_model_error=-ys[:, 0:c]
        )


def per_coordinate(values: np.ndarray) -> tuple[float, ...]:
    """One value per coordinate (the paper's robot: d1, d3) as floats."""
    return tuple(float(v) for v in values)


def _plant_model(plant, controller: ComputedTorqueController, trajectory: JointTrajectory):
    """The true model, checked against the controller's coordinates and the move's."""
    if isinstance(plant, Plant):
        if plant.friction is not None or plant.disturbance is not None:
            raise ParameterError(
                "linearised_loop needs a plant without friction or disturbance (a smooth M qdd + C = F); "
                f"got friction={plant.friction!r}, disturbance={plant.disturbance!r}"
            )
        model = plant.model
    else:
        model = plant
    if not hasattr(model, "forward_dynamics") or not hasattr(model, "inverse_dynamics"):
        raise ArgumentTypeError(
            f"plant must be a Plant or a dynamics model with forward_dynamics and inverse_dynamics, got {plant!r}"
        )
    n, names = controller.n, tuple(controller.coordinates)
    n_move = getattr(trajectory, "n", None)
    if n_move is not None and n_move != n:
        raise ParameterError(f"the move has {n_move} coordinates, the controller {n} {list(names)}")
    own = getattr(model, "coordinates", None)  # a user's model may not say (its arrays will)
    if own is not None:
        own = tuple(str(c) for c in own)
        if own != names:
            raise ParameterError(
                f"the plant's coordinates {list(own)} are not the controller model's {list(names)} "
                "(in that order)"
            )
        require_full_actuation(model)
    return model


def _gains(controller: ComputedTorqueController) -> PIDGains:
    g = controller.gains
    if not isinstance(g, PIDGains) or g.n_runs is not None:
        raise ParameterError(
            "linearised_loop needs one set of PIDGains (take one run of per-run gains with .run(i)), "
            f"got {type(g).__name__} with {getattr(g, 'n_runs', None)} runs"
        )
    return g


def _expm(X: np.ndarray) -> np.ndarray:
    """Batched matrix exponential by scaling and squaring of a Taylor series.

    The hold-interval matrices are small in norm (``|A| T`` ~ 1e-3, ``T / tau_a`` ~ 3), so after
    scaling to ``|X| <= 1/4`` a 14-term series is exact to ``(1/4)^15 / 15! ~ 1e-21``;
    ``scipy.linalg.expm`` is about 1.5 ms per 6x6 matrix here (Pade, one call per matrix).
    """
    norm = float(np.max(np.sum(np.abs(X), axis=-2))) if X.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / 0.25))) if norm > 0.25 else 0
    Y = X / 2.0**squarings
    eye = np.broadcast_to(np.eye(X.shape[-1]), X.shape)
    E = eye + Y
    term = Y
    for j in range(2, 15):
        term = term @ Y / j
        E = E + term
    for _ in range(squarings):
        E = E @ E
    return E


def _inverse_derivatives(model, q, qd, qdd, method: str):
    """The controller model's ``dF/dq, dF/dqd, dF/dqdd`` (its own, or central differences)."""
    own = getattr(model, "inverse_dynamics_derivatives", None)
    if own is not None and method != "finite_difference":
        return own(q, qd, qdd)
    return finite_differences.inverse_dynamics_derivatives(model, q, qd, qdd)


def _residuals(model, q, qd, F, period: float, steps: int) -> np.ndarray:
    """``x(T) - x^d_{k+1}`` start: the state the true plant reaches from ``(q, qd)`` under held ``F``."""

    def f(_t, x):
        return x[1], model.forward_dynamics(x[0], x[1], F)

    x: tuple[np.ndarray, ...] = (q, qd)
    h = period / steps
    for _ in range(steps):
        x = rk4_step(f, 0.0, x, h)
    return np.concatenate(x, axis=-1)


def linearised_loop(
    controller: ComputedTorqueController,
    plant,
    trajectory: JointTrajectory,
    *,
    horizon: float,
    delay: float = 0.0,
    actuator_time_constant: float | None = None,
    plant_rate: float | None = None,
    q0=None,
    method: str = "auto",
    cache: dict | None = None,
) -> LinearisedLoop:
    """Linearise the sampled loop of eq. (18) along ``trajectory`` (module docstring).

    Args:
        controller: The :class:`ComputedTorqueController` (its model, gains, rate, derivative
            filter, feed-forward mode and velocity source are used; ``derivative_source`` must be
            ``"error"``).
        plant: The true mechanism: a :class:`Plant` without friction or disturbance, or a
            dynamics model (its ``forward_dynamics_derivatives`` when present, else central
            finite differences), fully actuated, with the controller's ``n`` coordinates.
        trajectory: The desired motion (``n`` coordinates).
        horizon: Time covered [s]; ``N = round(horizon * rate)`` samples.
        delay: Actuation delay [s] (as in :func:`~ppm_pin.control.simulation.simulate`).
        actuator_time_constant: First-order actuator lag [s], or None / 0 for none.
        plant_rate: RK4 rate [Hz] of the sampling residual (default, as the simulation's:
            :data:`~ppm_pin.control.simulation.DEFAULT_STEPS_PER_PERIOD` times the control rate).
        q0: Initial position ``(n,)`` [m or rad] (default the trajectory start; the loop starts
            at rest).
        method: Derivatives of :func:`~ppm_pin.control.linearization.linearize`.
        cache: Reused between calls (e.g. by :func:`~ppm_pin.paper.control.loop_study.loop_study`: the plant and controller-model terms
            along the move do not depend on the gains or the timing); keys hold object ids, so
            the dictionary must not outlive the models.

    Raises:
        ParameterError: unsupported controller options, a plant with friction, a plant or move
            with other coordinates than the controller's, bad timing values.
        UnactuatedCoordinatesError: a plant coordinate without an actuator.
        ArgumentTypeError: ``controller`` or ``plant`` of the wrong kind.
    """
    if not isinstance(controller, ComputedTorqueController):
        raise ArgumentTypeError(f"controller must be a ComputedTorqueController, got {controller!r}")
    if not isinstance(controller.derivative_source, str) or controller.derivative_source != "error":
        raise ParameterError(
            "linearised_loop models the error-derivative filter only (derivative_source='error'), "
            f"got {controller.derivative_source!r}"
        )
    if not isinstance(controller.velocity_source, str) or not isinstance(controller.feedforward, str):
        raise ParameterError(
            "linearised_loop needs one velocity_source and one feedforward mode, not per-run arrays"
        )
    truth = _plant_model(plant, controller, trajectory)
    gains = _gains(controller)
    n = controller.n
    T = controller.period
    if not (isinstance(horizon, (int, float)) and math.isfinite(horizon) and horizon >= 2 * T):
        raise ParameterError(
            f"horizon must be a finite number >= two control periods ({2 * T!r} s), got {horizon!r}"
        )
    if plant_rate is None:
        plant_rate = DEFAULT_STEPS_PER_PERIOD * float(controller.rate)
    steps = round(plant_rate * T)
    if steps < 1 or abs(plant_rate * T - steps) > 1e-6:
        raise ParameterError(
            f"plant_rate must be a whole multiple of the control rate, got {plant_rate!r} Hz"
        )
    cutoff = controller.derivative_cutoff
    if cutoff is not None and np.ndim(cutoff) != 0:
        raise ParameterError(
            "the linearised loop takes one controller (a scalar derivative_cutoff), got a per-run "
            f"cutoff of shape {np.shape(cutoff)}; linearise each run's controller on its own"
        )
    cutoff = None if cutoff is None or math.isinf(float(cutoff)) else float(cutoff)
    lag = None if not actuator_time_constant else float(actuator_time_constant)
    if lag is not None and not (math.isfinite(lag) and lag > 0.0):
        raise ParameterError(f"actuator_time_constant must be None or > 0 s, got {actuator_time_constant!r}")
    n_d, frac = _delay_split(float(delay), T)
    n_samples = round(horizon / T)
    t = np.arange(n_samples + 1) * T

    # nominal quantities at every sample (one extra for Fbar_{k+1})
    # desired() is vectorised over sample times (its annotation names the one-sample case)
    qd_s, vd_s, ad_s = (np.array(x, dtype=float) for x in controller.desired(t, trajectory))  # type: ignore[arg-type]
    key = (t.size, T, controller.feedforward, id(trajectory), method)
    cache = {} if cache is None else cache
    truth_key, hat_key = ("plant", id(truth), steps) + key, ("controller", id(controller.model)) + key
    if truth_key not in cache:
        F_bar = np.asarray(truth.inverse_dynamics(qd_s, vd_s, ad_s), dtype=float)
        A, B = linearize(truth, qd_s[:-1], vd_s[:-1], F_bar[:-1], method)
        reached = _residuals(truth, qd_s[:-1], vd_s[:-1], F_bar[:-1], T, steps)
        cache[truth_key] = (F_bar, A, B, reached - np.concatenate([qd_s[1:], vd_s[1:]], axis=-1))
    if hat_key not in cache:
        model_hat = controller.model
        F_hat = np.asarray(model_hat.inverse_dynamics(qd_s, vd_s, ad_s), dtype=float)
        derivatives = _inverse_derivatives(model_hat, qd_s, vd_s, ad_s, method)
        cache[hat_key] = (F_hat, *(np.asarray(x, dtype=float) for x in derivatives))
    F_bar, A, B, resid = cache[truth_key]
    F_hat, G_q, G_qd, M_hat = cache[hat_key]
    w = F_bar - F_hat  # (M - M^) a + (C - C^)
    if controller.velocity_source == "profile":
        G_qd = np.zeros_like(G_qd)

    # state layout: blocks of n, one entry per coordinate
    coords = tuple(controller.coordinates)
    blocks = ["dq", "dqd", "z", "e_prev", "s_prev"] + (["a"] if lag is not None else [])
    n_hist = n_d + (1 if frac > 0.0 else 0)
    base = n * len(blocks)  # index of c_{k-1}
    blocks += [f"c{j}" for j in range(1, n_hist + 1)]
    names = [f"{b}[{c}]" for b in blocks for c in coords]
    m = len(names)
    n_y = 2 * n if lag is None else 3 * n  # plant sub-state [dq, dqd, (a)]
    I_n = np.eye(n)
    S = {part: np.zeros((n, m)) for part in ("dq", "dqd", "z", "ep", "sp", "a")}
    for part, block in (("dq", 0), ("dqd", 1), ("z", 2), ("ep", 3), ("sp", 4), ("a", 5)):
        if part != "a" or lag is not None:
            S[part][:, n * block : n * (block + 1)] = I_n

    def hist(j: int) -> np.ndarray:
        sel = np.zeros((n, m))
        sel[:, base + n * (j - 1) : base + n * j] = I_n
        return sel

    alpha = 1.0 if cutoff is None else 1.0 - math.exp(-cutoff * T)  # the controller's filter, exact
    kp, ki, kd = np.diag(gains.kp), np.diag(gains.ki), np.diag(gains.kd)
    e_row = -S["dq"]
    s_row = (1.0 - alpha) * S["sp"] + (alpha / T) * (e_row - S["ep"])
    phi = np.zeros((n_samples, m, m))
    gamma = np.zeros((n_samples, m, n))
    forcing = np.zeros((n_samples, m))
    pieces_tau = [(frac * T, n_d + 1), ((1.0 - frac) * T, n_d)] if frac > 0.0 else [(T, n_d)]
    # zoh maps of every piece, batched over samples: y' = Ay y + By u, u the held force deviation
    # (with a lag the plant is driven by the delivered force a, and a by u)
    n_x, n_aug = 2 * n, n_y + n
    zoh = []
    for tau, _ in pieces_tau:
        big = np.zeros((n_samples, n_aug, n_aug))
        big[:, :n_x, :n_x] = A
        big[:, :n_x, n_x : n_x + n] = B
        if lag is not None:
            big[:, n_x : n_x + n, n_x : n_x + n] = -I_n / lag
            big[:, n_x : n_x + n, n_x + n : n_x + 2 * n] = I_n / lag
        E = _expm(big * tau)
        zoh.append((E[:, :n_y, :n_y], E[:, :n_y, n_y:]))
    for k in range(n_samples):
        Mh = M_hat[k]
        c_row = -G_q[k] @ e_row - G_qd[k] @ s_row + Mh @ (kp @ e_row + ki @ S["z"] + kd @ s_row)
        c_w = -I_n  # dc_k / dw_k
        # plant sub-state rows over xi, with w- and constant parts
        y_rows = np.vstack([S["dq"], S["dqd"]] + ([S["a"]] if lag is not None else []))
        y_w = np.zeros((n_y, n))
        y_c = np.zeros(n_y)
        for piece, (_tau, j_lag) in enumerate(pieces_tau):
            Ey, Eu = zoh[piece][0][k], zoh[piece][1][k]
            j = k - j_lag  # the command held over this piece
            if j_lag == 0:
                u_rows, u_w, u_c = c_row, c_w, F_bar[k] - F_bar[k]
            else:
                u_rows, u_w = hist(j_lag), np.zeros((n, n))
                u_c = (F_bar[j] if j >= 0 else np.zeros(n)) - F_bar[k]
            y_rows = Ey @ y_rows + Eu @ u_rows
            y_w = Ey @ y_w + Eu @ u_w
            y_c = Ey @ y_c + Eu @ u_c
        P, W, H = phi[k], gamma[k], forcing[k]
        P[:n_x], W[:n_x], H[:n_x] = y_rows[:n_x], y_w[:n_x], y_c[:n_x] + resid[k]
        P[n_x : 3 * n] = S["z"] + T * e_row
        P[3 * n : 4 * n] = e_row
        P[4 * n : 5 * n] = s_row
        if lag is not None:
            P[5 * n : 6 * n], W[5 * n : 6 * n] = y_rows[n_x:], y_w[n_x:]
            H[5 * n : 6 * n] = y_c[n_x:] + F_bar[k] - F_bar[k + 1]
        for jj in range(1, n_hist + 1):
            rows = slice(base + n * (jj - 1), base + n * jj)
            if jj == 1:
                P[rows], W[rows] = c_row, c_w
            else:
                P[rows] = hist(jj - 1)
    x0 = np.zeros(m)
    if q0 is not None:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (n,) or not np.isfinite(q0).all():
            raise ParameterError(
                f"q0 must be a finite ({n},) position, one per coordinate {list(coords)}, got {q0!r}"
            )
        x0[0:n] = q0 - qd_s[0]
    x0[n : 2 * n] = -vd_s[0]  # the loop starts at rest
    x0[3 * n : 4 * n] = -x0[0:n]  # the controller's first backward difference is zero
    if lag is not None:
        x0[5 * n : 6 * n] = -F_bar[0]  # the actuator starts at zero force
    wn = np.sqrt(gains.kp)
    force = 1.0 / (np.diag(M_hat[0]) * wn**2)
    scale = np.concatenate([np.ones(n), 1.0 / wn, wn, np.ones(n), 1.0 / wn])
    scale = np.concatenate([scale] + ([force] if lag is not None else []) + [force] * n_hist)
    rho_lti = discrete_spectral_radius(gains, T, cutoff, delay=float(delay), actuator_time_constant=lag)
    return LinearisedLoop(
        t=t[:-1],
        phi=phi,
        gamma=gamma,
        forcing=forcing,
        model_forcing=w[:-1],
        state_names=tuple(names),
        x0=x0,
        state_scale=scale,
        lti_spectral_radius=rho_lti,
        max_command=float(np.max(np.abs(F_hat[:-1]))),
        coordinates=coords,
    )
