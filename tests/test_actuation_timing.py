"""Actuation delay and actuator lag in the closed loop: exact at zero, the augmented discrete model, stability."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from ppm_pin.control import PIDGains, Plant, simulate
from ppm_pin.control.controller import ControlStep
from ppm_pin.control.gains import check_sampled_stability, discrete_error_matrix, discrete_spectral_radius
from ppm_pin.control.sensing import IDEAL_ENCODER
from ppm_pin.control.simulation import UnstableLoopWarning, delay_steps
from ppm_pin.control.trajectory import JointTrajectory
from ppm_pin.errors import ParameterError, UnstableGainsError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.rig import PAPER_ENCODER, paper_controller
from ppm_pin.paper.control.scenarios import PRESETS
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation.gate import override

T = 1.0 / 2000.0
"""Control period [s] (2 kHz)."""
LINEAR_REL = 1e-6
"""Relative mismatch allowed between a perturbed start and the augmented discrete model: with a
1e-8 m start offset the neglected variation of M(q) and C(q, qd) inside a period is ~1e-8 / 3e-2
~ 3e-7 of the correction (the 12 um start of test_simulation needs 1e-5); RK4 adds (wn h)^4 ~ 1e-10."""
FF_REL = 5e-3
"""Relative mismatch allowed between the delayed paper move and its linear prediction (driven by
the late feed-forward alone): the prediction neglects the change of M(q) and C(q, qd) between the
sample and the delayed application, |dM/dt| T / |M| ~ 0.27 m/s x 0.5 ms / 30 mm ~ 5e-3 of the
feed-forward force, whose mismatch (jerk x T) is itself only part of what drives the error."""


@pytest.fixture(scope="module")
def model():
    return derived_model()


@pytest.fixture(scope="module")
def perfect(model):
    return override(model, "test: the plant model itself, a perfect model")


@pytest.fixture(scope="module")
def hold():
    q = paper_move().q1
    return JointTrajectory(q, q, 0.07)


class OneSampleLate:
    """Wraps a controller so each sample returns the previous sample's force (0 N first)."""

    def __init__(self, inner):
        self.inner, self.rate, self.period, self.label = inner, inner.rate, inner.period, inner.label
        self._prev = None

    def reset(self):
        self.inner.reset()
        self._prev = None

    def update(self, t, q_meas, trajectory):
        step = self.inner.update(t, q_meas, trajectory)
        F = np.zeros_like(step.tau) if self._prev is None else self._prev
        self._prev = step.tau
        return ControlStep(F, F, step.error, step.error_rate, step.integral)


def test_one_period_delay_is_the_previous_samples_force_bit_for_bit(model, perfect):
    """The FIFO at one control period equals an undelayed loop fed the previous command."""
    tr = paper_move()
    q0 = tr.q0 + np.array([[3e-6, -2e-6], [0.0, 1e-6]])
    kw = dict(horizon=0.05, n_runs=2, q0=q0, record_stride=1, encoder=PAPER_ENCODER)
    delayed = simulate(tr, paper_controller(perfect), Plant(model), delay=T, **kw)
    late = simulate(tr, OneSampleLate(paper_controller(perfect)), Plant(model), **kw)
    assert_array_equal(delayed.q, late.q)
    assert_array_equal(delayed.v, late.v)
    assert_array_equal(delayed.tau_applied, late.tau_applied)
    assert delayed.delay == T


def test_zero_delay_and_lag_is_the_default_loop(model, perfect):
    tr = paper_move()
    a = simulate(tr, paper_controller(perfect), Plant(model), horizon=0.03, encoder=PAPER_ENCODER)
    b = simulate(
        tr,
        paper_controller(perfect),
        Plant(model),
        horizon=0.03,
        delay=0.0,
        actuator_time_constant=0.0,
        encoder=PAPER_ENCODER,
    )
    assert_array_equal(a.q, b.q)
    assert_array_equal(a.tau_applied, b.tau_applied)


@pytest.mark.parametrize(
    "delay, lag",
    [(T, 0.0), (0.5 * T, 0.0), (2 * T, 0.0), (0.0, 2e-4), (T, 2e-4), (0.3 * T, 5e-4)],
)
def test_perturbed_start_follows_the_augmented_discrete_model(model, perfect, hold, delay, lag):
    """Errors at the samples are A^k x0 of discrete_error_matrix(delay, lag), to 1e-6 relative."""
    g = PIDGains.from_damping()
    c = paper_controller(perfect, gains=g)
    dq0 = np.array([1.2e-8, -0.6e-8])
    r = simulate(
        hold,
        c,
        Plant(model),
        horizon=0.06,
        encoder=IDEAL_ENCODER,
        q0=hold.q0 + dq0,
        delay=delay,
        actuator_time_constant=lag,
    )
    for axis in range(2):
        A = discrete_error_matrix(
            g, c.period, c.derivative_cutoff, axis, delay=delay, actuator_time_constant=lag or None
        )
        x = np.zeros(A.shape[0])
        x[0] = x[3] = -dq0[axis]  # at rest, error -dq0, no past corrections, actuator at 0
        predicted = []
        for _ in range(len(r.t_control)):
            predicted.append(x[0])
            x = A @ x
        predicted = np.array(predicted)
        assert_allclose(r.error[0, :, axis], predicted, rtol=0, atol=LINEAR_REL * np.max(np.abs(predicted)))


def test_delayed_paper_move_follows_the_late_feedforward_prediction(model, perfect):
    """One sample of delay, exact model and sensors: the tracking error is the linear sampled loop
    driven by the feed-forward acting one period late (derived here independently)."""
    tr = paper_move()
    g = PIDGains.from_damping(n=2)
    c = paper_controller(perfect, gains=g)
    r = simulate(tr, c, Plant(model), horizon=0.1, encoder=IDEAL_ENCODER, delay=T)
    n = len(r.t_control)
    t = np.arange(n + 1) * T
    q_d, qd_d, _ = tr.sample(t)
    a_ff = (qd_d[1:] - qd_d[:-1]) / T  # the controller's period-mean feed-forward at each sample
    alpha = 1.0 - math.exp(-c.derivative_cutoff * T)
    for axis in range(2):
        kp, ki, kd = g.kp[axis], g.ki[axis], g.kd[axis]
        e = edot = z = w = 0.0
        e_prev = 0.0
        pending = 0.0  # acceleration (feed-forward + correction) computed one sample ago
        predicted = np.empty(n)
        for k in range(n):
            predicted[k] = e
            w = w + alpha * ((e - e_prev) / T - w)
            now = a_ff[k, axis] + kp * e + ki * z + kd * w
            applied = pending  # zero force over the first period
            # desired motion over the period is exact (quintic); the plant's is the held acceleration
            dq_des = q_d[k + 1, axis] - q_d[k, axis] - T * qd_d[k, axis]
            dqd_des = qd_d[k + 1, axis] - qd_d[k, axis]
            e_prev, z = e, z + T * e
            e, edot = e + T * edot + dq_des - 0.5 * T * T * applied, edot + dqd_des - T * applied
            pending = now
        sim = r.error[0, :, axis]
        assert np.max(np.abs(predicted)) > 1e-6  # the delay's error is of um order, not round-off
        assert_allclose(sim, predicted, rtol=0, atol=FF_REL * np.max(np.abs(predicted)))


def test_predicted_unstable_delay_diverges_and_stable_converges(model, perfect, hold):
    """At wn = 100 Hz the undelayed 2 kHz loop is stable, one sample of delay is not."""
    g = PIDGains.from_damping(wn=2 * math.pi * 100)
    cutoff = paper_controller(perfect, gains=g).derivative_cutoff
    assert discrete_spectral_radius(g, T, cutoff) < 1.0
    assert discrete_spectral_radius(g, T, cutoff, delay=T) > 1.0
    with pytest.raises(UnstableGainsError, match="delay=0.0005"):
        check_sampled_stability(g, T, cutoff, delay=T)
    dq0 = np.array([1e-6, -1e-6])
    kw = dict(horizon=0.1, encoder=IDEAL_ENCODER, q0=hold.q0 + dq0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        stable = simulate(hold, paper_controller(perfect, gains=g), Plant(model), **kw)
    with pytest.warns(UnstableLoopWarning, match="spectral radius"):
        unstable = simulate(hold, paper_controller(perfect, gains=g), Plant(model), delay=T, **kw)
    e_stable = np.abs(stable.error[0])
    e_unstable = np.abs(unstable.error[0])
    assert np.max(e_stable[-20:]) < 1e-3 * np.max(dq0)
    assert np.max(e_unstable[-20:]) > 10 * np.max(dq0)


@pytest.mark.parametrize("delay", [-T, 0.33e-4, math.nan, math.inf, "0.5"])
def test_bad_delays_raise_naming_value_and_step(model, perfect, delay):
    with pytest.raises(ParameterError, match="delay"):
        simulate(
            paper_move(),
            paper_controller(perfect),
            Plant(model),
            horizon=0.01,
            delay=delay,
            encoder=PAPER_ENCODER,
        )


def test_bad_lag_and_continuous_delay_raise(model, perfect):
    c = paper_controller(perfect)
    with pytest.raises(ParameterError, match="actuator_time_constant"):
        simulate(
            paper_move(), c, Plant(model), horizon=0.01, actuator_time_constant=-1e-4, encoder=PAPER_ENCODER
        )
    with pytest.raises(ParameterError, match="continuous"):
        simulate(paper_move(), c, Plant(model), horizon=0.01, continuous=True, delay=T)


def test_delay_steps_names_the_allowed_grid():
    assert delay_steps(0.0, 20_000.0) == 0
    assert delay_steps(5e-4, 20_000.0) == 10
    assert delay_steps(1.5e-4, 20_000.0) == 3
    with pytest.raises(ParameterError, match=r"plant step h = 0.05 ms .*got 0.12 ms"):
        delay_steps(1.2e-4, 20_000.0)


def test_discrete_model_is_continuous_in_the_delay():
    """A fractional delay tends to its integer neighbours (no jump in the hold split)."""
    g = PIDGains.from_damping()
    rho = [
        discrete_spectral_radius(g, T, 2 * math.pi * 250, delay=d)
        for d in (T * (1 - 1e-7), T, T * (1 + 1e-7))
    ]
    assert_allclose(rho, rho[1], rtol=1e-5)
    lag_small = discrete_spectral_radius(g, T, 2 * math.pi * 250, actuator_time_constant=1e-9)
    assert_allclose(lag_small, discrete_spectral_radius(g, T, 2 * math.pi * 250), rtol=1e-6)


def test_presets_carry_the_delay():
    assert PRESETS["delay"].delay == T
    assert PRESETS["delay+lag"].delay == T and PRESETS["delay+lag"].actuator_time_constant > 0.0
    assert "delay 0.5 ms" in PRESETS["delay"].describe()
