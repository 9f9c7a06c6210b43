"""The closed loop: exact cancellation, the linear error dynamics of eq. (19), energy, drift, batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

from ppm_pin.control import ComputedTorqueController, OpenLoopForces, PIDGains, Plant, simulate
from ppm_pin.control.gains import discrete_error_matrix
from ppm_pin.control.sensing import IDEAL_ENCODER
from ppm_pin.control.trajectory import JointTrajectory
from ppm_pin.errors import ParameterError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.rig import PAPER_ENCODER, paper_controller
from ppm_pin.paper.experiment import PAPER_EXPERIMENT
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation.gate import override

CANCELLATION_TOL = 1e-9
"""Tracking error [m] allowed with a perfect model (the issue's bound)."""
CLOSURE_TOL = 1e-9
"""Loop-closure gap [m] allowed through a run."""
RK4_REL = 1e-6
"""Relative error of RK4 at 20 kHz on these smooth runs: (|lambda| h)^4 ~ (430/s x 50 us)^4 = 2e-7."""
ZOH_REL = 1e-5
"""Relative mismatch allowed between the sampled loop and its linear discrete model: M(q) and
C(q, qd) vary inside a hold period (|dq| ~ 1e-6 m against the 30 mm scale of M(q): ~3e-5 per
period on the correction, itself a fraction of the error). A model without the derivative
filter is off by 5e-2."""


@pytest.fixture(scope="module")
def perfect(ref):
    """The plant's own model in the controller (an override: the reference is not a candidate)."""
    return override(ref, "test: the plant model itself, a perfect model")


@pytest.fixture(scope="module")
def hold():
    q = paper_move().q1
    return JointTrajectory(q, q, 0.07)


def test_perfect_model_cancels_the_dynamics(ref, perfect):
    """Continuous-time eq. (18) with the plant's own M, C: the error stays at round-off."""
    tr = paper_move()
    c = paper_controller(perfect)
    r = simulate(tr, c, Plant(ref), horizon=0.02, continuous=True, record_stride=1)
    assert np.max(np.abs(r.q[0] - r.q_des)) < CANCELLATION_TOL
    assert np.max(np.abs(r.v[0] - r.v_des)) < CANCELLATION_TOL / 1e-3  # 1e-6 m/s
    assert r.max_closure_gap() < CLOSURE_TOL


def test_sampling_error_of_the_2khz_loop_shrinks_with_the_period(ref, perfect):
    """At 2 kHz with ideal sensors the only error left is the hold's, O(T^2): halving T quarters it."""
    tr = paper_move()
    errors = []
    for rate in (2000.0, 4000.0):
        c = ComputedTorqueController(perfect, rate=rate, derivative_cutoff=None)
        r = simulate(tr, c, Plant(ref), horizon=0.02, plant_rate=10 * rate, encoder=IDEAL_ENCODER)
        errors.append(np.max(np.abs(r.q[0] - r.q_des)))
    assert errors[0] < 1e-7  # 0.1 um at 2 kHz: far inside the 10 um band
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_continuous_error_follows_eq_19(ref, perfect, hold):
    """Perturbed start against the analytic response of z''' + Kd z'' + Kp z' + Ki z = 0."""
    g = PIDGains.from_damping(wn=2 * math.pi * 40, n=2)
    c = paper_controller(perfect, gains=g)
    dq0 = np.array([15e-6, -8e-6])
    dv0 = np.array([-2e-3, 1e-3])
    r = simulate(
        hold, c, Plant(ref), horizon=0.02, continuous=True, q0=hold.q0 + dq0, v0=dv0, record_stride=2
    )
    e = hold.q0 - r.q[0]
    for axis in range(2):
        A = np.array([[0, 1, 0], [0, 0, 1], [-g.ki[axis], -g.kp[axis], -g.kd[axis]]])
        x0 = np.array([0.0, -dq0[axis], -dv0[axis]])
        analytic = np.array([(scipy.linalg.expm(A * t) @ x0)[1] for t in r.t])
        assert_allclose(e[:, axis], analytic, rtol=0, atol=RK4_REL * np.max(np.abs(analytic)))


def test_sampled_error_follows_its_discrete_linear_model(ref, perfect, hold):
    """The 2 kHz loop with exact encoders: errors at the samples are A^k x0 of discrete_error_matrix."""
    g = PIDGains.from_damping()
    c = paper_controller(perfect, gains=g)
    dq0 = np.array([12e-6, -6e-6])
    r = simulate(hold, c, Plant(ref), horizon=0.04, encoder=IDEAL_ENCODER, q0=hold.q0 + dq0)
    for axis in range(2):
        A = discrete_error_matrix(g, c.period, c.derivative_cutoff, axis)
        x = np.array([-dq0[axis], 0.0, 0.0, -dq0[axis], 0.0])
        predicted = []
        for _ in range(len(r.t_control)):
            predicted.append(x[0])
            x = A @ x
        assert_allclose(r.error[0, :, axis], predicted, rtol=0, atol=ZOH_REL * abs(dq0[axis]))


def test_open_loop_work_equals_kinetic_energy_change(ref):
    """sum_k F_k . (q_{k+1} - q_k) is the exact work of held forces; it must equal dT (no friction)."""
    tr = paper_move()

    def force(t):
        return np.array([3.0 * math.sin(2 * math.pi * 25 * t), -2.0 + 40.0 * t])

    ol = OpenLoopForces(force, rate=PAPER_EXPERIMENT.control_rate)
    r = simulate(tr, ol, Plant(ref), horizon=0.03, encoder=IDEAL_ENCODER)
    q, v = r.q[0], r.v[0]  # recorded at the control samples
    work = np.sum(r.tau[0] * np.diff(q, axis=0))
    dT = ref.kinetic_energy(q[-1], v[-1]) - ref.kinetic_energy(q[0], v[0])
    assert abs(work) > 1e-3  # the test must move something
    assert_allclose(work, dT, rtol=RK4_REL)


def test_closed_form_plant_batches_and_matches_pinocchio(ref, params):
    """Runs batched on the closed-form plant equal the single Pinocchio runs (1e-9 m)."""
    derived = derived_model(params)
    approval = override(derived, "test: batched plant")
    tr = paper_move()
    offsets = np.array([[0.0, 0.0], [3e-6, -2e-6], [-5e-6, 4e-6]])
    batch = simulate(
        tr,
        paper_controller(approval),
        Plant(derived),
        horizon=0.01,
        encoder=PAPER_ENCODER,
        n_runs=3,
        q0=tr.q0 + offsets,
    )
    assert batch.q.shape == (3, len(batch.t), 2) and batch.closure_gap is None
    single = simulate(
        tr,
        paper_controller(approval),
        Plant(ref),
        horizon=0.01,
        encoder=PAPER_ENCODER,
        q0=tr.q0 + offsets[2],
    )
    assert_allclose(batch.q[2], single.q[0], rtol=0, atol=1e-9)
    assert single.max_closure_gap() < CLOSURE_TOL


def test_leaving_the_box_is_truncated_or_raised(ref, perfect):
    tr = paper_move()
    push = OpenLoopForces(lambda t: np.array([-40.0, 0.0]), rate=PAPER_EXPERIMENT.control_rate)
    r = simulate(tr, push, Plant(ref), horizon=0.2, on_error="truncate", encoder=PAPER_ENCODER)
    assert not r.completed and "ActuatorRangeError" in r.failure
    assert len(r.t_control) < 400 and r.q.shape[1] == len(r.t)
    with pytest.raises(Exception, match="outside the actuator ranges"):
        simulate(tr, push, Plant(ref), horizon=0.2, encoder=PAPER_ENCODER)


def test_bad_rates_raise(ref, perfect):
    c = paper_controller(perfect)
    with pytest.raises(ParameterError, match="whole multiple"):
        simulate(paper_move(), c, Plant(ref), horizon=0.01, plant_rate=5000.0, encoder=PAPER_ENCODER)
    with pytest.raises(ParameterError, match="record_stride"):
        simulate(paper_move(), c, Plant(ref), horizon=0.01, record_stride=3, encoder=PAPER_ENCODER)
