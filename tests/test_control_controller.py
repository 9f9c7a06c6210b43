"""The eq. (18) controller: the validation gate, the law, saturation and anti-windup, sensing."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ppm_pin.control import ComputedTorqueController, Encoder, PIDGains
from ppm_pin.control.trajectory import JointTrajectory
from ppm_pin.errors import ParameterError, UnvalidatedModelError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.rig import PAPER_ENCODER, PAPER_FORCE_LIMIT, paper_controller
from ppm_pin.paper.experiment import PAPER_EXPERIMENT
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation.gate import override

FORCE_ATOL = 1e-12
"""Absolute tolerance [N] on forces recomputed by another route."""


@pytest.fixture(scope="module")
def model(params):
    return derived_model(params)


@pytest.fixture(scope="module")
def approval(model):
    return override(model, "unit tests of the controller mechanics")


def test_raw_models_are_refused(model):
    with pytest.raises(UnvalidatedModelError, match="ModelApproval"):
        ComputedTorqueController(model, rate=PAPER_EXPERIMENT.control_rate)
    with pytest.raises(UnvalidatedModelError):
        ComputedTorqueController(None, rate=PAPER_EXPERIMENT.control_rate)


def test_the_engine_has_no_paper_defaults(approval):
    """The engine's controller takes its rate and saturates nowhere unless told; its encoder reads
    exactly; the paper's 2 kHz, 30 N and 0.2 um are paper_controller's and PAPER_ENCODER's."""
    with pytest.raises(TypeError, match="rate"):
        ComputedTorqueController(approval)
    c = ComputedTorqueController(approval, rate=1000.0)
    assert c.rate == 1000.0 and np.all(np.isinf(c.force_limit))
    p = paper_controller(approval)
    assert (p.rate, p.force_limit) == (PAPER_EXPERIMENT.control_rate, PAPER_FORCE_LIMIT) == (2000.0, 30.0)
    assert Encoder().resolution is None and PAPER_ENCODER.resolution == 0.2e-6


def test_override_is_flagged_in_the_label(approval):
    c = paper_controller(approval)
    assert "OVERRIDE" in c.label


def test_law_is_eq_18_with_the_model_at_the_measured_state(approval, model):
    rng = np.random.default_rng(3)
    c = paper_controller(approval, gains=PIDGains.from_damping(wn=200.0))
    tr = paper_move()
    q = tr.q0 + rng.uniform(-1e-4, 1e-4, size=(4, 2))
    qd = rng.uniform(-0.2, 0.2, size=(4, 2))
    e, edot, z, qdd_d = (rng.normal(size=(4, 2)) * s for s in (1e-5, 1e-3, 1e-8, 5.0))
    g = c.gains
    u = qdd_d + g.kp * e + g.ki * z + g.kd * edot
    expected = model.inverse_dynamics(q, qd, u)  # M u + C: eq. (18) by the model's other route
    assert_allclose(c.law(q, qd, e, edot, z, qdd_d), expected, atol=FORCE_ATOL)


def test_first_sample_on_the_profile_gives_the_feedforward_force(approval, model):
    tr = paper_move()
    c = paper_controller(approval)
    step = c.update(0.0, tr.q0[None], tr)
    _, qd_next, _ = tr.sample(c.period)
    expected = model.inverse_dynamics(tr.q0, [0.0, 0.0], qd_next / c.period)
    assert_allclose(step.tau[0], expected, atol=FORCE_ATOL)
    assert_allclose(step.error, 0.0)


def test_saturation_and_conditional_integration(approval):
    hold = JointTrajectory(paper_move().q0, paper_move().q0, 0.07)
    c = paper_controller(approval, force_limit=2.0)
    far = hold.q0 - np.array([[2e-3, -2e-3]])  # 2 mm error: demands far beyond 2 N
    first = c.update(0.0, far, hold)
    assert np.all(np.abs(first.tau_demand) > 2.0)
    assert_allclose(np.abs(first.tau), 2.0)
    second = c.update(c.period, far, hold)
    assert_allclose(second.integral, 0.0)  # error pushes further into saturation: no integration
    free = paper_controller(approval, force_limit=2.0, anti_windup=False)
    free.update(0.0, far, hold)
    assert_allclose(free.update(free.period, far, hold).integral, free.period * (hold.q0 - far))


def test_error_derivative_is_the_filtered_difference(approval):
    hold = JointTrajectory(paper_move().q0, paper_move().q0, 0.07)
    c = paper_controller(approval, derivative_cutoff=None)
    c.update(0.0, hold.q0[None], hold)
    step = c.update(c.period, (hold.q0 - [1e-6, 2e-6])[None], hold)
    assert_allclose(step.error_rate[0], np.array([1e-6, 2e-6]) / c.period)
    filt = paper_controller(approval)  # first-order low-pass: a fraction 1 - exp(-wc T) of the step
    filt.update(0.0, hold.q0[None], hold)
    step = filt.update(filt.period, (hold.q0 - [1e-6, 2e-6])[None], hold)
    a = 1 - np.exp(-filt.derivative_cutoff * filt.period)
    assert_allclose(step.error_rate[0], a * np.array([1e-6, 2e-6]) / filt.period)


def test_bad_settings_raise(approval):
    with pytest.raises(ParameterError, match="force_limit"):
        paper_controller(approval, force_limit=0.0)
    with pytest.raises(ParameterError, match="feedforward"):
        paper_controller(approval, feedforward="future")
    with pytest.raises(ParameterError, match="resolution"):
        Encoder(resolution=-1.0)


def test_encoder_quantises_to_counts():
    rng = np.random.default_rng(0)
    q = rng.uniform(0.06, 0.16, size=(100, 2))
    enc = Encoder(resolution=PAPER_EXPERIMENT.encoder_resolution)
    read = enc.measure(q)
    counts = read / enc.resolution
    assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.max(np.abs(read - q)) <= 0.5 * enc.resolution * (1 + 1e-9)
    noisy = Encoder(noise_std=1e-6, resolution=PAPER_EXPERIMENT.encoder_resolution).measure(
        q, np.random.default_rng(1)
    )
    assert 0.5e-6 < np.std(noisy - q) < 2e-6
