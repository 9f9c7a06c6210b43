"""The sampled loop of eq. (18) linearised along the move predicts the simulated tracking error."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.control import (
    Encoder,
    Friction,
    JointTrajectory,
    PIDGains,
    Plant,
    simulate,
)
from ppm_pin.control.gains import discrete_error_matrix
from ppm_pin.control.loop_linearization import linearised_loop
from ppm_pin.control.moves import effort_limits, joint_move
from ppm_pin.control.sensing import IDEAL_ENCODER
from ppm_pin.errors import ArgumentTypeError, ParameterError
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.loop_study import loop_study, study_gains
from ppm_pin.paper.control.rig import paper_controller
from ppm_pin.paper.control.scenarios import scaled_inertia
from ppm_pin.paper.control.trajectory import quintic_move
from ppm_pin.paper.parameters import Parameters
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation import approve, validate
from ppm_pin.validation.gate import override

HORIZON = 0.12
"""Simulated time [s]: the 70 ms move and 50 ms of settling."""
PREDICT_REL = 1e-3
"""Allowed ``max |e_pred - e_sim| / max |e_sim|``. The linear loop neglects terms of second order in
the error: the change of M(q), C(q, qd) over the error itself, ``|e| / 30 mm`` (the length over
which M varies: d3 - d1 spans 2 l = 0.1 m) ~ 6 um / 30 mm = 2e-4 of the correction at 5 %
mismatch, and the variation of the plant Jacobians inside a period, ``T |dA/dt| / |A|`` times a
feedback correction that is itself ~1e-2 of the force; x5 margin. Measured: 4e-7 - 1e-6."""
LTI_RHO_ABS = 1e-4
"""Perfect model: the frozen-time spectral radius along the move may differ from the
double-integrator loop of gains.py only by the plant's own q- and qd-coupling inside a period,
``T^2 |dqdd/dq|`` ~ (5e-4)^2 x 50 1/s^2 ~ 1e-5; measured 5e-8."""

MECHANISMS = Path(__file__).parent / "mechanisms"
CHAIN_FILES = {  # n = 2 revolute, 1 revolute (through a 4:1 gear), 3 prismatic
    "fivebar": "fivebar.xml",
    "geared_fourbar": "geared_fourbar_urdfplus.urdf",
    "tripod": "tripod_yaml/robot.urdf",
}
CHAIN_STEP = {False: 0.2, True: 0.01}
"""Move of a coordinate [rad, m] (angle, length) over :data:`CHAIN_DURATION`: the first
coordinate by it, the others by half of it, alternating in sign (the tripod tilts)."""
CHAIN_DURATION, CHAIN_HORIZON = 0.1, 0.12
"""The move and the simulated time [s] (20 ms of settling)."""
CHAIN_PREDICT_FACTOR = 2.0
"""Allowed ``max |e_pred - e_sim| / max |e_sim|`` in units of ``T max_i(v_i / L_i)``.

The controller model is the plant's own file (``w_k = 0``): the error is the sampling residual of
the held forces, and the largest term the linear loop neglects is the variation of the plant's
Jacobians inside a period, ``T |dA/dt| / |A|`` ~ ``T v / L`` (``v`` the peak speed of a coordinate,
``L`` the distance over which the dynamics change: 1 rad for an angle, the chain's
``length_scale`` for a length); the error itself (<= 9 urad, 0.08 um) against ``L`` is 1e-5 or
less. The relative misfit scales as that estimate (measured: it halves with the period and with
the move's amplitude). Estimate: 1.9e-3 (the revolute moves, 3.75 rad/s), 3.7e-4 (the tripod,
0.19 m/s over 0.25 m); x2 margin. Measured: five-bar 1.5e-3, geared four-bar 9.3e-5,
tripod 3.3e-4."""


@pytest.fixture(scope="module")
def params():
    return Parameters.paper()


@pytest.fixture(scope="module")
def truth(params):
    return derived_model(params)


@pytest.fixture(scope="module")
def move(params):
    return paper_move(params)


def _controller(params, scale, **kw):
    hat = derived_model(scaled_inertia(params, scale)) if scale != 1.0 else derived_model(params)
    return paper_controller(override(hat, f"test: inertia x{scale:g}"), **kw)


def _simulated(move, controller, truth, **kw):
    r = simulate(move, controller, Plant(truth), horizon=HORIZON, encoder=IDEAL_ENCODER, **kw)
    return r.error[0]


def _rel(pred, sim):
    return float(np.abs(pred[: len(sim)] - sim).max() / np.abs(sim).max())


@pytest.mark.parametrize("scale", [1.01, 1.05])
def test_predicts_the_simulated_error_under_inertia_mismatch(params, truth, move, scale):
    ctl = _controller(params, scale)
    sim = _simulated(move, ctl, truth)
    loop = linearised_loop(ctl, truth, move, horizon=HORIZON)
    pred = loop.predict()
    assert np.abs(sim).max() > 5e-7  # the mismatch drives a real error (1 %: 1.1 um)
    assert _rel(pred.error, sim) < PREDICT_REL
    # with the model error of the wrong sign the prediction is off by about twice the error
    flipped = dataclasses.replace(loop, model_forcing=-loop.model_forcing).predict()
    assert _rel(flipped.error, sim) > 0.5


@pytest.mark.parametrize(("delay", "lag"), [(0.0005, None), (0.00035, 0.0003)])
def test_predicts_delayed_and_lagged_loops(params, truth, move, delay, lag):
    ctl = _controller(params, 1.05)
    sim = _simulated(move, ctl, truth, delay=delay, actuator_time_constant=lag or 0.0)
    loop = linearised_loop(ctl, truth, move, horizon=HORIZON, delay=delay, actuator_time_constant=lag)
    assert _rel(loop.predict().error, sim) < PREDICT_REL
    # the delayed feed-forward alone (no model error) predicts less than the full error here
    assert np.abs(loop.predict().from_model_error).max() > 0.3 * np.abs(sim).max()


def test_other_move_gains_and_filter(params, truth):
    """Not only the paper's move and defaults: a diagonal move, soft gains, no derivative filter."""
    tr = quintic_move((0.117, 0.0744), (0.111, 0.072), 0.05, params)  # back and down, 50 ms
    ctl = _controller(
        params, 0.97, gains=PIDGains.from_damping(0.8, 2 * np.pi * 30.0), derivative_cutoff=None
    )
    sim = _simulated(tr, ctl, truth)
    loop = linearised_loop(ctl, Plant(truth), tr, horizon=HORIZON)
    assert _rel(loop.predict().error, sim) < PREDICT_REL


def test_perfect_model_reduces_to_the_sampled_error_model(params, truth, move):
    ctl = _controller(params, 1.0)
    loop = linearised_loop(ctl, truth, move, horizon=HORIZON)
    rho = loop.spectral_radius()
    assert np.abs(rho - loop.lti_spectral_radius).max() < LTI_RHO_ABS
    assert np.all(loop.model_forcing == 0.0)
    # a frozen sample mid-move, restricted to one axis, against gains.discrete_error_matrix
    k = len(loop.t) // 3
    A = discrete_error_matrix(ctl.gains, ctl.period, ctl.derivative_cutoff, 0)
    axis = [0, 2, 4, 6, 8]  # dq1, dqd1, z1, e_prev1, s_prev1
    sign = np.array([-1.0, -1.0, 1.0, 1.0, 1.0])  # dq = -e
    phi = loop.phi[k][np.ix_(axis, axis)] * sign[:, None] * sign[None, :]
    np.testing.assert_allclose(phi, A, rtol=0, atol=1e-3 * np.abs(A).max())


def test_transition_growth_decays_for_a_stable_loop(params, truth, move):
    loop = linearised_loop(_controller(params, 1.05), truth, move, horizon=0.2)
    g = loop.transition_growth()
    assert g[-1] < 1e-5 < g.max()
    assert np.all(loop.spectral_radius() < 1.0)


def test_unstable_printed_model_is_flagged():
    from ppm_pin.paper.symbolic import paper_model

    cases = loop_study(
        [override(paper_model(), "test: the printed model")],
        gains=study_gains()[:1],
        effects=("ideal",),
        horizon=0.05,
    )
    assert cases[0].rho_min > 1.0 and cases[0].final_growth > 1e3


def test_study_covers_models_gains_effects(truth):
    cases = loop_study([override(truth, "test")], effects=("ideal", "delay"), horizon=0.03)
    assert len(cases) == 2 * len(study_gains())
    labels = {c.gains for c in cases}
    assert "wn = 50 Hz, zeta = 1" in labels and "wn = 10 Hz, zeta = 0.8" in labels
    assert all(c.rho_max < 1.0 for c in cases)


def test_bad_inputs(params, truth, move):
    ctl = _controller(params, 1.0)
    with pytest.raises(ParameterError, match="friction"):
        linearised_loop(ctl, Plant(truth, friction=Friction()), move, horizon=HORIZON)
    with pytest.raises(ArgumentTypeError, match="ComputedTorqueController"):
        linearised_loop(object(), truth, move, horizon=HORIZON)
    with pytest.raises(ArgumentTypeError, match="plant"):
        linearised_loop(ctl, object(), move, horizon=HORIZON)
    with pytest.raises(ParameterError, match="horizon"):
        linearised_loop(ctl, truth, move, horizon=float("nan"))
    with pytest.raises(ParameterError, match="delay"):
        linearised_loop(ctl, truth, move, horizon=HORIZON, delay=-1e-3)
    with pytest.raises(ParameterError, match="actuator_time_constant"):
        linearised_loop(ctl, truth, move, horizon=HORIZON, actuator_time_constant=-1.0)
    measured = _controller(params, 1.0, derivative_source="measurement")
    with pytest.raises(ParameterError, match="derivative_source"):
        linearised_loop(measured, truth, move, horizon=HORIZON)
    per_run = PIDGains.per_run(np.array([1.0, 0.9]), np.array([300.0, 310.0]), n=2)
    with pytest.raises(ParameterError, match="PIDGains"):
        linearised_loop(_controller(params, 1.0, gains=per_run), truth, move, horizon=HORIZON)
    per_run_cutoff = _controller(params, 1.0, derivative_cutoff=np.array([1500.0, np.inf]))
    with pytest.raises(ParameterError, match="per-run cutoff"):
        linearised_loop(per_run_cutoff, truth, move, horizon=HORIZON)
    with pytest.raises(ParameterError, match="effects"):
        loop_study([override(truth, "t")], effects=("friction",))
    with pytest.raises(ParameterError, match="x0"):
        linearised_loop(ctl, truth, move, horizon=0.01).predict(np.full(10, np.nan))


def test_sampled_feedforward_and_profile_velocity(params, truth, move):
    """The controller's other switches: feed-forward sampled at t_k, the profile's velocity in C."""
    ctl = _controller(params, 1.03, feedforward="sample", velocity_source="profile")
    sim = _simulated(move, ctl, truth)
    assert _rel(linearised_loop(ctl, truth, move, horizon=HORIZON).predict().error, sim) < PREDICT_REL


@pytest.mark.parametrize("name", list(CHAIN_FILES))
def test_predicts_the_simulated_error_of_loaded_mechanisms(name):
    """n = 1, 2, 3 coordinates, angles and lengths: a loaded file, its own model approved by the gate."""
    path = MECHANISMS / CHAIN_FILES[name]
    chain, model = ppm_pin.load(path), ppm_pin.load(path)
    approval = approve(model, validate(model, chain))
    limit = effort_limits(chain)
    ctl = paper_controller(approval, gains=PIDGains.from_damping(wn=2 * math.pi * 30.0), force_limit=limit)
    n = ctl.n
    step = np.array([CHAIN_STEP[lin] for lin in chain.linear_coordinates])
    step *= np.array([1.0, -0.5, 0.5, -0.5][:n])
    move = joint_move(chain, chain.reference_coordinates() + step, CHAIN_DURATION)
    plant = Plant(chain)
    sim = simulate(move, ctl, plant, horizon=CHAIN_HORIZON, encoder=Encoder(resolution=None)).error[0]
    loop = linearised_loop(ctl, plant, move, horizon=CHAIN_HORIZON)
    pred = loop.predict()
    assert pred.error.shape == (len(loop.t) + 1, n) and loop.coordinates == chain.coordinates
    assert np.abs(sim).max() > 1e-8  # the sampling residual drives a real error (0.08 um - 9 urad)
    assert loop.max_command < np.min(limit)  # no saturation: the linear model holds
    length = np.where(chain.linear_coordinates, chain.length_scale, 1.0)
    tolerance = CHAIN_PREDICT_FACTOR * ctl.period * float(np.max(move.peak_velocity / length))
    assert _rel(pred.error, sim) < tolerance
    rho = loop.spectral_radius()
    assert np.all(rho < 1.0)
    assert np.abs(rho - loop.lti_spectral_radius).max() < LTI_RHO_ABS  # a perfect model (measured 1e-5)
    other = JointTrajectory(np.zeros(n + 1), np.full(n + 1, 0.01), CHAIN_DURATION)
    with pytest.raises(ParameterError, match="coordinates"):
        linearised_loop(ctl, plant, other, horizon=CHAIN_HORIZON)
