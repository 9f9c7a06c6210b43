"""The engine's default plant step (one RK4 step per control period for a smooth plant) against
the fine step, on the mechanisms of ``tests/mechanisms`` and the example five-bar; the rule's
bound on a stiff plant; the delay's grid; and the sampled loop's bookkeeping kept to the bit.

Tolerances are tied to what was measured (``ppm_pin.control.moves``, *The plant step*): one step
per period against forty left the states within 7e-8 encoder counts with exact readings, the
tracking and end-point errors within 5e-6 counts with the encoders; at the bound
``|lambda| h = 0.1`` (a stiff five-bar) within 3e-4 counts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.control.controller import ComputedTorqueController
from ppm_pin.control.moves import (
    _MAX_STEP_RATE,
    _NONSMOOTH_STEPS,
    DEFAULT_ANGLE_RESOLUTION,
    DEFAULT_LENGTH_RESOLUTION,
    _fastest_plant_rate,
    chain_encoder,
    frame_move,
    joint_move,
    plant_steps_per_period,
    simulate_move,
)
from ppm_pin.control.plant import Friction, Plant
from ppm_pin.control.simulation import simulate
from ppm_pin.control.trajectory import JointTrajectory
from ppm_pin.description.examples import example_file
from ppm_pin.errors import ParameterError
from ppm_pin.models.frames import frame_positions
from ppm_pin.paper.control.rig import PAPER_ENCODER, paper_controller
from ppm_pin.validation import approve, validate

HERE = Path(__file__).parent / "mechanisms"
RATE = 2000.0
STATE_COUNTS = 1e-6
"""|q(one step) - q(ten steps)| allowed with exact readings [encoder counts] (measured <= 7e-8)."""
METRIC_COUNTS = 1e-4
"""Tracking / end-point error difference allowed with the encoders [counts] (measured <= 5e-6)."""
BOUND_COUNTS = 1e-3
"""|q(the rule's steps) - q(forty)| allowed on the stiff five-bar [counts] (measured <= 3e-4)."""

# name: (file, actuated, frame, move: ("to", {coordinate: offset}) or ("xyz", frame offset [m]), duration)
MECHANISMS = {
    "example_five_bar": (example_file("five_bar"), None, None, ("to", {"base_l": 0.3, "base_r": -0.2}), 0.1),
    "fivebar": (HERE / "fivebar.xml", None, "tip_a", ("xyz", (-0.02, -0.01, 0.0)), 0.15),
    "tripod": (
        HERE / "tripod_yaml/robot.urdf",
        None,
        "tool",
        ("to", {"slide_1": 0.02, "slide_2": -0.01, "slide_3": 0.015}),
        0.15,
    ),
    "leg_rig": (
        HERE / "leg_rig_onshape.urdf",
        ["hip", "crank_joint"],
        "foot",
        ("xyz", (0.02, 0.0, 0.03)),
        0.15,
    ),
    "geared_fourbar": (
        HERE / "geared_fourbar_urdfplus.urdf",
        None,
        "knee/parent",
        ("to", {"motor": 1.2}),
        0.15,
    ),
}


def _setup(path, actuated=None, frame=None, move=None, duration=0.1):
    options = {"actuated": actuated} if actuated else {}
    plant, model = ppm_pin.load(path, **options), ppm_pin.load(path, **options)
    approval = approve(model, validate(model, plant, n_states=30))
    x0 = plant.reference_coordinates()
    kind, offset = move
    if kind == "to":
        trajectory = joint_move(
            plant, {c: x0[plant.coordinates.index(c)] + d for c, d in offset.items()}, duration
        )
    else:
        target = frame_positions(plant, x0, frame) + np.array(offset)
        trajectory = frame_move(plant, frame, target, duration)
    return plant, approval, trajectory


def _counts(chain) -> np.ndarray:
    return np.where(chain.linear_coordinates, DEFAULT_LENGTH_RESOLUTION, DEFAULT_ANGLE_RESOLUTION)


@pytest.mark.parametrize("name", list(MECHANISMS))
def test_one_step_per_period_tracks_as_the_fine_step(name):
    path, actuated, frame, move, duration = MECHANISMS[name]
    plant, approval, trajectory = _setup(path, actuated, frame, move, duration)
    assert plant_steps_per_period(plant, trajectory, RATE) == 1
    assert _fastest_plant_rate(plant, trajectory) / RATE < 0.2 * _MAX_STEP_RATE  # measured 0.004-0.0103
    counts = _counts(plant)
    horizon = duration + 0.1
    exact = chain_encoder(plant, None, None)
    coarse = simulate_move(plant, trajectory, approval, horizon=horizon, encoder=exact, frame=frame)
    fine = simulate_move(plant, trajectory, approval, horizon=horizon, encoder=exact, plant_rate=10 * RATE)
    assert coarse.result.plant_rate == RATE and fine.result.plant_rate == 10 * RATE
    assert coarse.result.q.shape == fine.result.q.shape  # recorded once per period either way
    assert np.all(np.max(np.abs(coarse.result.q[0] - fine.result.q[0]), axis=0) <= STATE_COUNTS * counts)
    # with the encoders: the measures a user reads
    a = simulate_move(plant, trajectory, approval, horizon=horizon, frame=frame).metrics
    b = simulate_move(plant, trajectory, approval, horizon=horizon, frame=frame, plant_rate=10 * RATE).metrics
    for field in ("max_tracking_error", "end_point_error"):
        assert np.all(np.abs(getattr(a, field) - getattr(b, field)) <= METRIC_COUNTS * counts), field
    np.testing.assert_array_equal(a.settling_time, b.settling_time)
    assert a.max_closure_gap < 1e-9


@pytest.fixture(scope="module")
def stiff_five_bar(tmp_path_factory):
    """The five-bar of tests/mechanisms with a stiff spring on a passive knee: |lambda| ~ 1.1e3 1/s."""
    text = (HERE / "fivebar.xml").read_text()
    knee = '<joint name="knee_a" type="hinge" axis="0 0 1"/>'
    assert knee in text
    path = tmp_path_factory.mktemp("stiff") / "stiff_fivebar.xml"
    path.write_text(text.replace(knee, knee.replace("/>", ' stiffness="1000"/>')))
    plant, model = ppm_pin.load(path), ppm_pin.load(path)
    approval = approve(model, validate(model, plant, n_states=30))
    x0 = plant.reference_coordinates()
    return plant, approval, joint_move(plant, {"hip_a": x0[0] + 0.1, "hip_b": x0[1] - 0.05}, 0.1)


def test_a_stiff_plant_takes_the_steps_of_the_bound(stiff_five_bar):
    plant, approval, trajectory = stiff_five_bar
    rate = _fastest_plant_rate(plant, trajectory)
    steps = plant_steps_per_period(plant, trajectory, RATE)
    assert steps == int(np.ceil(rate / (RATE * _MAX_STEP_RATE))) > 1  # measured: 1.06e3 1/s, 6 steps
    exact = chain_encoder(plant, None, None)

    def run(**options):
        plant.reset_warm_start()  # each run from a fresh start: the same bits for the same steps
        approval.model.reset_warm_start()
        return simulate_move(plant, trajectory, approval, horizon=0.2, encoder=exact, **options).result

    runs = {n: run(plant_rate=n * RATE).q[0] for n in (1, steps, 40)}
    default = run()
    assert default.plant_rate == steps * RATE
    np.testing.assert_array_equal(default.q[0], runs[steps])
    error = np.max(np.abs(runs[steps] - runs[40])) / DEFAULT_ANGLE_RESOLUTION
    assert error <= BOUND_COUNTS
    assert np.max(np.abs(runs[1] - runs[40])) / DEFAULT_ANGLE_RESOLUTION > 100 * error  # measured 0.38 counts


def test_friction_a_lag_or_a_disturbance_keep_ten_steps():
    path, actuated, frame, move, duration = MECHANISMS["example_five_bar"]
    plant, _, trajectory = _setup(path, actuated, frame, move, duration)
    assert plant_steps_per_period(plant, trajectory, RATE, friction=Friction(0.01, 0.01)) == _NONSMOOTH_STEPS
    assert plant_steps_per_period(plant, trajectory, RATE, actuator_time_constant=1e-4) == _NONSMOOTH_STEPS
    assert (
        plant_steps_per_period(plant, trajectory, RATE, disturbance=lambda t: np.zeros(2)) == _NONSMOOTH_STEPS
    )


@pytest.mark.parametrize(
    ("delay", "steps"), [(5e-4, 1), (1e-3, 1), (2.5e-4, 2), (7.5e-4, 2), (1e-4, 5), (5e-5, 10), (1.3e-4, 50)]
)
def test_a_delay_takes_the_coarsest_grid_it_falls_on(delay, steps):
    """The delay's resolution is the plant step T / n: the fewest steps whose grid holds it."""
    path, actuated, frame, move, duration = MECHANISMS["example_five_bar"]
    plant, _, trajectory = _setup(path, actuated, frame, move, duration)
    assert plant_steps_per_period(plant, trajectory, RATE, delay=delay) == steps
    # with friction at least ten, and then the first grid from ten on that holds the delay
    with_friction = plant_steps_per_period(plant, trajectory, RATE, delay=delay, friction=Friction(0.01))
    assert with_friction == max(_NONSMOOTH_STEPS, steps)


def test_a_delay_off_every_grid_is_refused():
    path, actuated, frame, move, duration = MECHANISMS["example_five_bar"]
    plant, _, trajectory = _setup(path, actuated, frame, move, duration)
    with pytest.raises(ParameterError, match=r"delay 0\.000314159.* give plant_rate"):
        plant_steps_per_period(plant, trajectory, RATE, delay=np.pi * 1e-4)
    with pytest.raises(ParameterError, match="rate_scale must be a finite number >= 1"):
        plant_steps_per_period(plant, trajectory, RATE, rate_scale=0.5)


def test_simulate_takes_any_whole_number_of_steps(ref):
    from ppm_pin.validation.gate import override

    x0 = ref.reference_coordinates()
    move = JointTrajectory(x0, x0 + np.array([1e-3, 5e-4]), 0.05)
    controller = paper_controller(override(ref, "test: the plant itself"), force_limit=30.0)
    one = simulate(move, controller, Plant(ref), horizon=0.01, plant_rate=2000.0, encoder=PAPER_ENCODER)
    assert one.q.shape[1] == 21 and one.plant_rate == 2000.0
    with pytest.raises(ParameterError, match=r"whole multiple \(1, 2, 3, \.\.\.\) of the control rate"):
        simulate(move, controller, Plant(ref), horizon=0.01, plant_rate=3000.0, encoder=PAPER_ENCODER)


class _Sampled:
    """A trajectory that is not a JointTrajectory (the controller's look-ahead memo stays off)."""

    def __init__(self, trajectory):
        self.trajectory = trajectory

    def sample(self, t):
        return self.trajectory.sample(t)


def test_the_look_ahead_sample_changes_no_bit():
    """The controller reuses the profile sampled one period ahead at the next sample time: the
    same run as a trajectory sampled afresh at every call."""
    path, actuated, frame, move, duration = MECHANISMS["example_five_bar"]
    plant, approval, trajectory = _setup(path, actuated, frame, move, duration)
    runs = []
    for traj in (trajectory, _Sampled(trajectory)):
        plant.reset_warm_start()
        approval.model.reset_warm_start()
        controller = ComputedTorqueController(approval, rate=RATE, force_limit=np.inf)
        runs.append(
            simulate(
                traj, controller, Plant(plant), horizon=0.15, plant_rate=RATE, encoder=chain_encoder(plant)
            )
        )
    for field in ("q", "v", "tau", "tau_demand", "error", "error_rate", "integral", "closure_gap"):
        np.testing.assert_array_equal(getattr(runs[0], field), getattr(runs[1], field), err_msg=field)
