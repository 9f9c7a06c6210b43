"""RK4 with the force held over an interval (ClosedChainModel.rk4_held, the compiled plant step).

The compiled interval (one C call, assembly warm-started from stage to stage) against the same
RK4 on the Python path (forward_dynamics per stage) on the paper's manipulator and the example
mechanisms; the simulation with and without it; the actuator box and the typed errors.
"""

import numpy as np
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.control import ComputedTorqueController, Plant, paper_move, simulate
from ppm_pin.control.sensing import PAPER_ENCODER
from ppm_pin.description import examples as em
from ppm_pin.errors import (
    ActuatorRangeError,
    ArgumentTypeError,
    DimensionError,
    NonFiniteInputError,
    ParameterError,
)
from ppm_pin.models import ClosedChainModel
from ppm_pin.models import kernel as kn
from ppm_pin.models.integration import rk4_held, rk4_step
from ppm_pin.symbolic import derived_model
from ppm_pin.validation.gate import override

RK4_RTOL = 1e-11  # compiled vs Python interval: same steps, assembly to 1e-13, rounding over 10-40 stages
SIM_ATOL = 1e-12  # [m] simulated slider positions, compiled plant step vs per-stage RK4


@pytest.fixture(scope="module")
def kernel_lib():
    if not kn.enabled() or kn.library() is None:
        pytest.skip("the compiled kernel is not available here")
    return kn.library()


def _pair(name):
    if name == "ppm":
        fast, slow = ReferenceModel(), ReferenceModel()
    else:
        fast = ClosedChainModel.from_description(em.EXAMPLES[name]())
        slow = ClosedChainModel.from_description(em.EXAMPLES[name]())
    slow.use_kernel = False
    return fast, slow


VECTOR_SPACE = ["ppm", *(n for n in em.EXAMPLES if n != "floating_leg")]


@pytest.mark.parametrize("name", VECTOR_SPACE)
def test_compiled_interval_equals_python_rk4(kernel_lib, name):
    fast, slow = _pair(name)
    rng = np.random.default_rng(3)
    if name == "ppm":
        x = np.array([[0.0795, 0.1395], [0.085, 0.142]])
        u = rng.uniform(-0.3, 0.3, (2, 2))
        F = rng.uniform(-5.0, 5.0, (2, 2))
        h = 5e-5
    else:
        x0 = fast.reference_coordinates()
        x = x0 + rng.uniform(-0.1, 0.1, (2, fast.nu))
        u = rng.uniform(-1.0, 1.0, (2, fast.nu))
        F = rng.uniform(-0.5, 0.5, (2, fast.nu))
        h = 1e-3
    qs, qds = fast.rk4_held(x, u, F, h, 10)
    assert qs.shape == qds.shape == (2, 10, fast.nu)
    qs_py, qds_py = slow.rk4_held(x, u, F, h, 10)
    ref_q, ref_qd = rk4_held(slow, x, u, F, h, 10)  # the generic loop (another warm-start history)
    np.testing.assert_allclose(qs_py, ref_q, rtol=0, atol=1e-13 * max(1.0, float(np.max(np.abs(ref_q)))))
    np.testing.assert_allclose(qds_py, ref_qd, rtol=0, atol=1e-12 * max(1.0, float(np.max(np.abs(ref_qd)))))
    dq = np.max(np.abs(qs - qs_py)) / max(np.max(np.abs(qs_py)), 1e-300)
    dv = np.max(np.abs(qds - qds_py)) / max(np.max(np.abs(qds_py - u[:, None])), np.max(np.abs(u)))
    assert dq <= RK4_RTOL and dv <= RK4_RTOL, (dq, dv)
    # one run given as (nu,) vectors: (n, nu) back
    q1, qd1 = fast.rk4_held(x[0], u[0], F[0], h, 10)
    assert q1.shape == (10, fast.nu)
    np.testing.assert_allclose(q1, qs[0], rtol=0, atol=1e-14 * max(1.0, float(np.max(np.abs(qs)))))


def test_rk4_step_is_the_held_interval():
    """The generic rk4_held is rk4_step applied n times with F held (same arithmetic)."""
    model = ReferenceModel()
    model.use_kernel = False
    x, u, F = np.array([[0.08, 0.14]]), np.array([[0.1, -0.2]]), np.array([[1.0, -2.0]])
    qs, qds = rk4_held(model, x, u, F, 1e-4, 3)
    state = (x, u)
    for i in range(3):
        state = rk4_step(lambda t, s: (s[1], model.forward_dynamics(s[0], s[1], F)), 0.0, state, 1e-4)
        np.testing.assert_array_equal(qs[:, i], state[0])
        np.testing.assert_array_equal(qds[:, i], state[1])


def test_simulation_with_the_compiled_step_equals_per_stage_rk4(kernel_lib):
    params = ReferenceModel().params
    controller = ComputedTorqueController(override(derived_model(params), "test: the plant step is compared"))
    move = paper_move(params)
    results = []
    for compiled in (True, False):
        plant = Plant(ReferenceModel(), held_periods=compiled)  # False: stage by stage with rk4_step
        results.append(simulate(move, controller, plant, horizon=0.02, encoder=PAPER_ENCODER, seed=1))
    a, b = results
    assert np.max(np.abs(a.q - b.q)) <= SIM_ATOL
    assert np.max(np.abs(a.qd - b.qd)) <= 1e-9
    np.testing.assert_array_equal(a.force_applied, b.force_applied)


def test_leaving_the_actuator_box_raises_as_the_python_path(kernel_lib):
    """A force that drives the sliders out of their range: the same ActuatorRangeError on both paths."""
    fast, slow = _pair("ppm")
    p = fast.params
    x = np.array([[p.d1_max - 1e-5, 0.14]])
    u = np.array([[0.5, 0.0]])
    F = np.array([[30.0, 0.0]])
    errors = []
    for model in (fast, slow):
        with pytest.raises(ActuatorRangeError) as info:
            model.rk4_held(x, u, F, 1e-4, 20)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    # range checks off: the kernel integrates through (the closure still holds)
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
    with pytest.raises(DimensionError):
        model.rk4_held(np.full((2, 2, 2), 0.1), [0.0, 0.0], [0.0, 0.0], 1e-4, 2)
    with pytest.raises(NonFiniteInputError, match="qd_a"):  # NaN velocity: the input check names it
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
        leg.rk4_held(x, np.zeros(leg.nu), np.zeros(leg.nu), 1e-3, 2)


@pytest.mark.parametrize("name", VECTOR_SPACE)
def test_one_run_cpython_entry_equals_the_ctypes_route(kernel_lib, name):
    """One run given as (1, nu) arrays (the simulation's call) takes the CPython entry; the same
    run through ctypes (the entry switched off on a second model) gives the same numbers bit for bit."""
    fast, _ = _pair(name)
    other, _ = _pair(name)
    if fast._kernel_ready().ext_rk4 is None:
        pytest.skip("the kernel was built for ctypes only (no Python or numpy headers)")
    other._kernel_ready().ext_rk4 = None
    rng = np.random.default_rng(17)
    x = np.array([[0.08, 0.14]]) if name == "ppm" else fast.reference_coordinates()[None] + 0.02
    u = rng.uniform(-0.3, 0.3, (1, fast.nu))
    F = rng.uniform(-1.0, 1.0, (1, fast.nu))
    for model in (fast, other):
        model.reset_warm_start()
    q1, qd1 = fast.rk4_held(x, u, F, 5e-5, 10)
    q2, qd2 = other.rk4_held(x, u, F, 5e-5, 10)
    assert q1.shape == (1, 10, fast.nu) and qd1.shape == (1, 10, fast.nu)
    np.testing.assert_array_equal(q1, q2)
    np.testing.assert_array_equal(qd1, qd2)
    one_q, one_qd = fast.rk4_held(x[0], u[0], F[0], 5e-5, 10)  # one run as (nu,) arrays
    assert one_q.shape == (10, fast.nu)
    np.testing.assert_allclose(one_q, q1[0], rtol=0, atol=1e-15)


def test_one_run_cpython_entry_out_of_range_raises(kernel_lib):
    """A run that leaves the actuator box through the CPython entry raises ActuatorRangeError
    (the run is redone on the general route), as the Python path does."""
    fast, slow = _pair("ppm")
    p = fast.params
    x = np.array([[p.d1_min + 1e-5, 0.1395]])
    u = np.array([[-2.0, 0.0]])  # leaves the range within the interval
    F = np.zeros((1, 2))
    with pytest.raises(ActuatorRangeError):
        slow.rk4_held(x, u, F, 5e-5, 40)
    with pytest.raises(ActuatorRangeError):
        fast.rk4_held(x, u, F, 5e-5, 40)
