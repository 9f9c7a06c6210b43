"""RK4 with the force held over an interval (ClosedChainModel.rk4_held, the compiled plant step).

The compiled interval (one core call, assembly warm-started from stage to stage) against the same
RK4 written in Python (:func:`ppm_pin.models.integration.rk4_held`) on the oracle's forward dynamics
(tests/oracle.py) on the paper's manipulator and the example mechanisms; the simulation with and
without it; the actuator box and the typed errors.
"""

import numpy as np
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.control import Plant, simulate
from ppm_pin.description import examples as em
from ppm_pin.errors import (
    ActuatorRangeError,
    ArgumentTypeError,
    InputShapeError,
    NonFiniteInputError,
    ParameterError,
)
from ppm_pin.models import ClosedChainModel
from ppm_pin.models.integration import rk4_held, rk4_step
from ppm_pin.paper.control import paper_move
from ppm_pin.paper.control.rig import PAPER_ENCODER, paper_controller
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation.gate import override

from .oracle import Oracle

RK4_RTOL = 1e-11  # compiled interval vs Python RK4 on the oracle: same steps, assembly to 1e-13, 10 steps
SIM_ATOL = 1e-12  # [m] simulated slider positions, compiled plant step vs per-stage RK4


def _model(name):
    return ReferenceModel() if name == "ppm" else ClosedChainModel.from_description(em.EXAMPLES[name]())


VECTOR_SPACE = ["ppm", *(n for n in em.EXAMPLES if n != "floating_leg")]


@pytest.mark.parametrize("name", VECTOR_SPACE)
def test_compiled_interval_equals_rk4_of_the_oracle(name):
    """``rk4_held`` equals classical RK4 in Python on the oracle's forward dynamics (two runs of ten
    steps); one run given as ``(nu,)`` or ``(1, nu)`` vectors gives the same steps."""
    model = _model(name)
    rng = np.random.default_rng(3)
    if name == "ppm":
        x = np.array([[0.0795, 0.1395], [0.085, 0.142]])
        u = rng.uniform(-0.3, 0.3, (2, 2))
        F = rng.uniform(-5.0, 5.0, (2, 2))
        h = 5e-5
    else:
        x0 = model.reference_coordinates()
        x = x0 + rng.uniform(-0.1, 0.1, (2, model.nv))
        u = rng.uniform(-1.0, 1.0, (2, model.nv))
        F = rng.uniform(-0.5, 0.5, (2, model.nv))
        h = 1e-3
    qs, qds = model.rk4_held(x, u, F, h, 10)
    assert qs.shape == qds.shape == (2, 10, model.nv)
    ref_q, ref_qd = rk4_held(Oracle(model), x, u, F, h, 10)
    dq = np.max(np.abs(qs - ref_q)) / max(np.max(np.abs(ref_q)), 1e-300)
    dv = np.max(np.abs(qds - ref_qd)) / max(np.max(np.abs(ref_qd - u[:, None])), np.max(np.abs(u)))
    assert dq <= RK4_RTOL and dv <= RK4_RTOL, (dq, dv)
    model.reset_warm_start()
    q1, qd1 = model.rk4_held(x[0], u[0], F[0], h, 10)
    assert q1.shape == qd1.shape == (10, model.nv)
    np.testing.assert_allclose(q1, qs[0], rtol=0, atol=1e-14 * max(1.0, float(np.max(np.abs(qs)))))
    model.reset_warm_start()
    q2, qd2 = model.rk4_held(x[:1], u[:1], F[:1], h, 10)  # one run as the simulation passes it
    assert q2.shape == qd2.shape == (1, 10, model.nv)
    np.testing.assert_allclose(q2[0], q1, rtol=0, atol=1e-15 * max(1.0, float(np.max(np.abs(qs)))))
    np.testing.assert_allclose(qd2[0], qd1, rtol=0, atol=1e-14 * max(1.0, float(np.max(np.abs(qds)))))


def test_rk4_step_is_the_held_interval():
    """The generic rk4_held is rk4_step applied n times with F held (same arithmetic)."""
    model = ReferenceModel()
    x, u, F = np.array([[0.08, 0.14]]), np.array([[0.1, -0.2]]), np.array([[1.0, -2.0]])
    qs, qds = rk4_held(model, x, u, F, 1e-4, 3)
    state = (x, u)
    for i in range(3):
        state = rk4_step(lambda t, s: (s[1], model.forward_dynamics(s[0], s[1], F)), 0.0, state, 1e-4)
        np.testing.assert_array_equal(qs[:, i], state[0])
        np.testing.assert_array_equal(qds[:, i], state[1])


def test_simulation_with_the_compiled_step_equals_per_stage_rk4():
    params = ReferenceModel().params
    controller = paper_controller(override(derived_model(params), "test: the plant step is compared"))
    move = paper_move(params)
    results = []
    for compiled in (True, False):
        plant = Plant(ReferenceModel(), held_periods=compiled)  # False: stage by stage with rk4_step
        results.append(simulate(move, controller, plant, horizon=0.02, encoder=PAPER_ENCODER, seed=1))
    a, b = results
    assert np.max(np.abs(a.q - b.q)) <= SIM_ATOL
    assert np.max(np.abs(a.v - b.v)) <= 1e-9
    np.testing.assert_array_equal(a.tau_applied, b.tau_applied)


def test_leaving_the_actuator_box_raises_as_the_python_loop():
    """A force that drives the sliders out of their range: the ActuatorRangeError the Python RK4 loop
    on ``forward_dynamics`` raises, with the same message (the stage that left the box)."""
    model = ReferenceModel()
    p = model.params
    x = np.array([[p.d1_max - 1e-5, 0.14]])
    u = np.array([[0.5, 0.0]])
    F = np.array([[30.0, 0.0]])
    errors = []
    for run in (model.rk4_held, lambda *a: rk4_held(model, *a)):
        with pytest.raises(ActuatorRangeError) as info:
            run(x, u, F, 1e-4, 20)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    # range checks off: the core integrates through (the closure still holds)
    free = ReferenceModel(check_range=False)
    qs, _ = free.rk4_held(x, u, F, 1e-4, 20)
    assert qs[-1, -1, 0] > p.d1_max


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"dt": 0.0}, ParameterError),
        ({"dt": -1e-4}, ParameterError),
        ({"dt": float("nan")}, ParameterError),
        ({"dt": "1e-4"}, ArgumentTypeError),
        ({"n_steps": 0}, ParameterError),
        ({"n_steps": 2.0}, ParameterError),
        ({"n_steps": True}, ParameterError),
    ],
)
def test_bad_arguments_are_refused_by_name(kwargs, error):
    model = ReferenceModel()
    args = {"dt": 1e-4, "n_steps": 2, **kwargs}
    with pytest.raises(error) as info:
        model.rk4_held([0.08, 0.14], [0.0, 0.0], [0.0, 0.0], args["dt"], args["n_steps"])
    assert ("dt" in str(info.value)) or ("n_steps" in str(info.value))


def test_bad_states_are_refused():
    model = ReferenceModel()
    with pytest.raises(InputShapeError, match=r"rk4_held takes \(nv,\) or \(n_runs, nv\) states"):
        model.rk4_held(np.full((2, 2, 2), 0.1), [0.0, 0.0], [0.0, 0.0], 1e-4, 2)
    with pytest.raises(
        NonFiniteInputError, match="^v must be finite"
    ):  # NaN velocity: the input check names it
        model.rk4_held(np.array([[0.08, 0.14]]), np.array([[np.nan, 0.0]]), np.zeros((1, 2)), 1e-4, 2)


def test_plant_held_periods_option_is_checked():
    with pytest.raises(ArgumentTypeError, match="held_periods"):
        Plant(ReferenceModel(), held_periods="yes")
    plant = Plant(ReferenceModel(), held_periods=False)
    assert plant.rk4_held(np.array([[0.08, 0.14]]), np.zeros((1, 2)), np.zeros((1, 2)), 1e-4, 2) is None


def test_floating_root_is_refused():
    leg = ClosedChainModel.from_description(em.EXAMPLES["floating_leg"]())
    x = leg.reference_coordinates()
    with pytest.raises(ParameterError, match="free-flyer"):
        leg.rk4_held(x, np.zeros(leg.nv), np.zeros(leg.nv), 1e-3, 2)


def test_a_run_that_leaves_the_box_within_the_interval_raises():
    """A free run that crosses the lower slider limit between two steps raises ActuatorRangeError,
    given as one run ``(1, nu)`` (the simulation's call) or as ``(nu,)`` vectors, as the Python loop."""
    model = ReferenceModel()
    p = model.params
    x = np.array([[p.d1_min + 1e-5, 0.1395]])
    u = np.array([[-2.0, 0.0]])  # leaves the range within the interval
    F = np.zeros((1, 2))
    with pytest.raises(ActuatorRangeError):
        rk4_held(model, x, u, F, 5e-5, 40)
    with pytest.raises(ActuatorRangeError):
        model.rk4_held(x, u, F, 5e-5, 40)
    with pytest.raises(ActuatorRangeError):
        model.rk4_held(x[0], u[0], F[0], 5e-5, 40)
