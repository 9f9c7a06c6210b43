"""Bad input gets a typed error naming the value: the cases a fuzz of the public API found.

Each case here returned a silently wrong answer (complex input cast to real,
NaN or inf from finite input, an approval for no model, NaN trajectory
samples) or raised a bare ``TypeError``/``AttributeError`` before.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from ppm_pin import ReferenceModel, in_workspace, inverse_kinematics, jacobian
from ppm_pin.control import Encoder, JointTrajectory, PIDGains, Plant, simulate
from ppm_pin.control.simulation import UnstableLoopWarning
from ppm_pin.errors import (
    ArgumentTypeError,
    InputShapeError,
    InputTypeError,
    ModelEvaluationError,
    NonFiniteInputError,
    ParameterError,
    PPMError,
    TrajectoryError,
    ValidationError,
)
from ppm_pin.paper.control import paper_move, quintic_move
from ppm_pin.paper.control.rig import PAPER_ENCODER, paper_controller
from ppm_pin.paper.control.scenarios import scaled_inertia
from ppm_pin.paper.experiment import PAPER_EXPERIMENT
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.paper.validation import validate
from ppm_pin.validation import override

from .states import box_states

Q = [0.0795, 0.1395]  # the middle of the actuator box [m]
CLOSURE_TOL = 1e-10  # [m] loop-closure residual of an assembled state
HUGE_SPEED = 1e200  # [m/s]: finite, its square overflows float64


@pytest.fixture(scope="module")
def derived():
    return derived_model()


@pytest.fixture(scope="module", params=["derived", "reference"])
def model(request, derived, ref):
    return derived if request.param == "derived" else ref


@pytest.fixture(scope="module")
def approval(derived):
    return override(derived, "argument checks of the control API")


# ------------------------------------------------------------------ arrays
@pytest.mark.parametrize(
    "bad",
    [
        np.array([0.0795 + 1e-9j, 0.1395]),
        [0.0795, 0.1395 + 2j],
        np.array([True, False]),
        np.array([0.0795, None], dtype=object),
        np.array([0.0795, 1j], dtype=object),
        [0.0795, "0.1395"],
        "abc",
    ],
)
def test_dynamics_refuse_values_that_are_not_real_numbers(model, bad):
    for call in (
        lambda: model.mass_matrix(bad),
        lambda: model.bias(Q, bad),
        lambda: model.forward_dynamics(Q, [0.1, -0.1], bad),
        lambda: model.inverse_dynamics(bad, [0.1, -0.1], [1.0, 2.0]),
    ):
        with pytest.raises(InputTypeError) as info:
            call()
        assert isinstance(info.value, TypeError) and isinstance(info.value, InputShapeError)


@pytest.mark.parametrize("fn", [inverse_kinematics, jacobian, in_workspace])
def test_kinematics_refuse_complex_with_an_imaginary_part(fn):
    arg = [0.11 + 1e-12j, 0.073] if fn is inverse_kinematics else [0.0795 + 1e-12j, 0.1395]
    with pytest.raises(InputTypeError, match="complex value"):
        fn(arg)


def test_complex_and_object_arrays_are_refused_even_when_their_values_are_real(model):
    """Issue 24: complex, object, text and bool inputs get a typed error, never a silent cast."""
    for value in (np.array(Q, dtype=complex), np.array(Q, dtype=object), [Q[0], Q[1] + 0j]):
        with pytest.raises(InputTypeError, match=r"complex|object array"):
            model.mass_matrix(value)


def test_other_real_dtypes_and_layouts_give_the_float64_answer(model):
    expected = model.mass_matrix(np.array(Q))
    for value in (
        np.asfortranarray(np.array([Q, Q]))[:, ::-1][:, ::-1][0],
        np.array(Q, dtype=">f8"),
        np.array(Q, dtype=np.longdouble),
    ):
        np.testing.assert_array_equal(model.mass_matrix(value), expected)
    single = np.array(Q, dtype=np.float32)
    np.testing.assert_array_equal(model.mass_matrix(single), model.mass_matrix(single.astype(np.float64)))
    ints = np.array([[1, 2]])  # integer metres: outside the box, refused for its range, not its dtype
    with pytest.raises(PPMError, match="outside the actuator ranges"):
        model.mass_matrix(ints)


def test_read_only_and_non_contiguous_inputs_are_read_not_written(model):
    q, qd = box_states(6, seed=5)
    q_ro = np.repeat(q, 2, axis=0)[::2]  # non-contiguous view
    q_ro.setflags(write=False)
    qd_ro = qd.copy()
    qd_ro.setflags(write=False)
    before = q_ro.copy()
    C = model.bias(q_ro, qd_ro)
    np.testing.assert_allclose(C, model.bias(np.ascontiguousarray(q), qd), rtol=0, atol=0)
    np.testing.assert_array_equal(q_ro, before)


# ---------------------------------------------------------- finite results
def test_finite_inputs_whose_results_overflow_raise_naming_the_state(model):
    with pytest.raises(ModelEvaluationError, match=r"not finite at state 0 .*1e\+200"):
        model.bias(Q, [HUGE_SPEED, 0.0])
    with pytest.raises(ModelEvaluationError, match="not finite at state 2"):
        model.bias([Q, Q, Q], [[0.1, 0.1], [0.2, 0.2], [0.0, HUGE_SPEED]])
    with pytest.raises(ModelEvaluationError):
        model.dynamics(Q, [0.0, -HUGE_SPEED])
    with pytest.raises(ModelEvaluationError, match=r"not finite at state 0 .*1.7e\+308"):
        model.forward_dynamics(Q, [0.0, 0.0], [1.7e308, -1.7e308])  # qdd ~ F / 0.6 kg overflows


def test_absurd_masses_overflow_into_an_error_not_inf(params):
    heavy = params.replace(m1=1e300, m3=1e300, mp=1e300)
    model = derived_model(heavy)
    with pytest.raises(ModelEvaluationError, match="inverse dynamics"):
        model.inverse_dynamics(np.array([Q, Q]), np.zeros((2, 2)), np.full((2, 2), 1e10))


# ------------------------------------------------------------- control API
def _sim(**changes):
    derived = derived_model()
    args = dict(
        trajectory=paper_move(),
        controller=paper_controller(override(derived, "argument checks")),
        plant=Plant(derived),
        horizon=0.001,
        encoder=PAPER_ENCODER,
    )
    args.update(changes)
    return simulate(**args)


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"trajectory": None}, "trajectory must be a JointTrajectory"),
        ({"controller": None}, "controller must be a ComputedTorqueController"),
        ({"plant": None}, "plant must be a Plant"),
        ({"encoder": None}, "encoder must be an Encoder"),
        ({"progress": 5}, "progress must be None or a callable"),
        ({"horizon": "0.07"}, "horizon"),
        ({"plant_rate": "20e3"}, "plant_rate"),  # None is the default: 10 steps per control period
    ],
)
def test_simulate_checks_its_arguments_first(changes, match):
    with pytest.raises(ArgumentTypeError, match=match):
        _sim(**changes)


def test_simulate_refuses_negative_seeds_and_bool_run_counts():
    with pytest.raises(ParameterError, match="seed"):
        _sim(seed=-1)
    with pytest.raises(ParameterError, match="n_runs"):
        _sim(n_runs=True)


@pytest.mark.parametrize(
    "changes, error, match",
    [
        ({"q0": "abc"}, InputTypeError, "q0 must be a numeric array"),
        ({"q0": [0.08 + 1j, 0.14]}, InputTypeError, "q0 must be real"),
        ({"q0": [0.08, 0.14, 0.1]}, ParameterError, "q0 must broadcast"),
        ({"v0": [None, 0.0]}, InputTypeError, "v0 must be a numeric array"),
        ({"delay": 1e300}, ParameterError, "delay must not exceed the horizon"),
        ({"delay": [1e300]}, ParameterError, "delay must not exceed the horizon"),
        ({"horizon": 1e15}, ParameterError, "more than half this machine's memory"),
    ],
)
def test_simulate_refuses_bad_starts_delays_and_sizes_with_typed_errors(changes, error, match):
    """Issue 24: a string or complex q0 ended in a bare ValueError/TypeError, delay=1e300 in numpy's
    "Maximum allowed dimension exceeded"; now each names the argument."""
    with pytest.raises(error, match=match):
        _sim(**changes)


@pytest.mark.parametrize("tau", [1e-300, 5e-324, 1e-100, 1e300])
def test_extreme_actuator_lags_simulate_and_approach_their_limits(tau, derived):
    """Issue 24: actuator_time_constant=1e-300 ended in LinAlgError (scipy's expm of entries h/tau).

    The hold map is closed-form now, and the run is finite for any lag > 0. A lag far below the
    plant step tracks the lag-free run within one encoder count (0.2 um; what remains is RK4's first
    stage of the step after each sample, which still sees the previous delivered force); a lag far
    above the run is an actuator that never moves: no force delivered, the sliders stay at rest.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnstableLoopWarning)  # 1e300 s: the loop is open
        run = _sim(actuator_time_constant=tau, horizon=0.01)
    assert np.all(np.isfinite(run.q))
    if tau < 1e-20:
        free = _sim(horizon=0.01)
        np.testing.assert_allclose(run.q, free.q, rtol=0, atol=PAPER_ENCODER.resolution)
    else:
        np.testing.assert_array_equal(run.tau_applied, 0.0)
        np.testing.assert_array_equal(run.q, np.broadcast_to(run.q[:, :1], run.q.shape))


@pytest.mark.parametrize(
    "call, error",
    [
        (lambda: PIDGains.from_damping("abc", 100.0, 0.1), InputTypeError),
        (lambda: PIDGains.from_damping(1.0, 1 + 2j, 0.1), InputTypeError),
        (lambda: PIDGains.from_damping(True, 100.0, 0.1), InputTypeError),
        (lambda: PIDGains.from_damping(None, 100.0, 0.1), InputTypeError),
        (lambda: PIDGains(kp="1", ki=[1.0, 1.0], kd=[1.0, 1.0]), InputTypeError),
        (lambda: PIDGains(kp=[1e4, 1e4], ki=[1.0, 1.0], kd=[100.0 + 0j, 100.0]), InputTypeError),
        (lambda: quintic_move("abc", [0.11, 0.075], 0.07), InputTypeError),
        (lambda: quintic_move([0.11 + 1j, 0.073], [0.11, 0.075], 0.07), InputTypeError),
        (lambda: quintic_move(None, [0.11, 0.075], 0.07), InputTypeError),
        (lambda: quintic_move([0.11, 0.073, 0.0], [0.11, 0.075], 0.07), InputShapeError),
    ],
    ids=[
        "zeta text",
        "wn complex",
        "zeta bool",
        "zeta None",
        "kp text",
        "kd complex",
        "start text",
        "start complex",
        "start None",
        "start 3 values",
    ],
)
def test_gains_and_moves_refuse_what_is_not_real_numbers(call, error):
    """Issue 24: these ended in bare ValueError/TypeError (or took a complex gain's real part)."""
    with pytest.raises(error):
        call()


@pytest.mark.parametrize("n", [0, -1, 1.5, "3", True])
def test_validate_refuses_bad_parameter_set_counts(derived, n):
    """Issue 24: n_parameter_sets=0 or negative was accepted (and unused until a finding needed it)."""
    with pytest.raises(ParameterError, match="n_parameter_sets"):
        validate(derived, n_states=16, n_parameter_sets=n)


def test_a_user_model_returning_text_gives_a_validation_error(derived):
    """Issue 24: a user model whose mass matrix is a string ended in a bare ValueError."""

    class Text:
        name = "text"
        params = derived.params

        def mass_matrix(self, q):
            return "abc"

        def bias(self, q, qd):
            return derived.bias(q, qd)

        def dynamics(self, q, qd):
            return self.mass_matrix(q), self.bias(q, qd)

    with pytest.raises(ValidationError, match="model 'text' returned values that are not real numbers"):
        validate(Text(), n_states=16)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"rate": "2000"}, ArgumentTypeError, "control rate"),
        ({"rate": True}, ArgumentTypeError, "control rate"),
        ({"gains": "x"}, ArgumentTypeError, "gains must be PIDGains"),
        ({"force_limit": None}, ArgumentTypeError, "force_limit"),
        ({"derivative_cutoff": "fast"}, ArgumentTypeError, "derivative_cutoff"),
        ({"anti_windup": "yes"}, ArgumentTypeError, "anti_windup"),
        ({"feedforward": ["sample"]}, ParameterError, "feedforward"),
    ],
)
def test_controller_checks_its_arguments_at_construction(approval, kwargs, error, match):
    with pytest.raises(error, match=match):
        paper_controller(approval, **kwargs)


def test_plant_encoder_and_inertia_scale_check_types(params, derived):
    with pytest.raises(ArgumentTypeError, match="Plant needs a dynamics model"):
        Plant(None)
    with pytest.raises(ArgumentTypeError, match="friction"):
        Plant(derived, friction=0.1)
    with pytest.raises(ArgumentTypeError, match="resolution"):
        Encoder(resolution="0.2e-6")
    with pytest.raises(ArgumentTypeError, match="inertia scale"):
        scaled_inertia(params, "2")
    with pytest.raises(ArgumentTypeError, match="params must be Parameters"):
        scaled_inertia("paper", 2.0)


@pytest.mark.parametrize("model", [None, "derived", 3.0])
def test_override_needs_a_model(model):
    with pytest.raises(ArgumentTypeError, match="override\\(\\) needs a dynamics model"):
        override(model, "no model at all")


class _MassAndBiasOnly:
    """A model with M and C but not the rest of the common interface."""

    name = "mass-and-bias-only"

    def __init__(self, model):
        self.params = model.params
        self.mass_matrix, self.bias = model.mass_matrix, model.bias


def test_validate_and_the_gate_need_the_whole_interface(derived):
    partial = _MassAndBiasOnly(derived)
    with pytest.raises(ArgumentTypeError, match="validate\\(\\) needs a dynamics model.*dynamics"):
        validate(partial)
    with pytest.raises(ArgumentTypeError, match="override\\(\\) needs a dynamics model.*\\['dynamics'\\]"):
        override(partial, "no dynamics(q, qd)")


# ------------------------------------------------------ trajectories, ranges
@pytest.mark.parametrize("t", [math.nan, [0.01, math.inf], np.array([0.0, -math.inf])])
def test_trajectory_sample_refuses_non_finite_times(t):
    with pytest.raises(NonFiniteInputError, match="t must be finite"):
        paper_move().sample(t)


@pytest.mark.parametrize("t", [-0.01, 0.0, 1e-9, 0.0123456, 0.035, 0.07, 0.07 + 1e-12, 0.2])
def test_trajectory_sample_of_one_float_time_is_the_array_path_bit_for_bit(t):
    move = paper_move()
    for one, arr in zip(move.sample(t), move.sample(np.array(t))):
        assert one.shape == arr.shape == (2,)
        np.testing.assert_array_equal(one, arr)


def test_trajectory_sample_refuses_complex_times():
    with pytest.raises(InputTypeError):
        paper_move().sample(0.01 + 1e-3j)


@pytest.mark.parametrize("duration", [1e-300, 1e-9, 1e300, 1e7, math.nan, -0.07])
def test_quintic_move_bounds_its_duration(duration):
    e = PAPER_EXPERIMENT
    with pytest.raises(TrajectoryError, match="duration must be a finite number in"):
        quintic_move(e.start_xy, e.goal_xy, duration)


def test_quintic_move_at_the_duration_bounds_is_finite():
    e = PAPER_EXPERIMENT
    for duration in (1e-6, 1e6):
        traj = quintic_move(e.start_xy, e.goal_xy, duration)
        q, qd, qdd = traj.sample(np.linspace(0.0, duration, 7))
        assert np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(qdd).all()
    with pytest.raises(ArgumentTypeError):
        quintic_move(e.start_xy, e.goal_xy, "0.07")
    with pytest.raises(InputShapeError, match="q0"):
        JointTrajectory([0.08, 0.14, 0.0], [0.09, 0.15], 0.07)


@pytest.mark.parametrize("tol", [math.nan, -1e-9, math.inf])
def test_in_workspace_refuses_bad_tolerances(tol):
    with pytest.raises(ParameterError, match="tol must be a finite number >= 0"):
        in_workspace(Q, tol=tol)
    with pytest.raises(ArgumentTypeError):
        in_workspace(Q, tol="1e-9")


def test_kinematics_refuse_params_that_are_not_parameters():
    with pytest.raises(ArgumentTypeError, match="params must be None"):
        jacobian(Q, params="paper")


@pytest.mark.parametrize("q", [[0.150, 0.095], [0.0, 0.15]], ids=["crossed", "too-far"])
def test_the_reference_without_range_check_refuses_what_the_kinematics_refuses(params, q):
    """Issue 24: check_range=False with d1 >= d3 gave finite dynamics where eq. (2) says no assembly.

    Both sliders run on the X axis (Section II): they cannot pass each other, and at d3 - d1 > 2 l
    the links do not reach. The reference, the closed forms and the kinematics now agree (the
    singular poses between, d1 = d3 and d3 - d1 = 2 l, are test_closed_chain_engine's).
    """
    from ppm_pin import forward_kinematics
    from ppm_pin.errors import AssemblyError

    ref = ReferenceModel(params, check_range=False)
    far = [0.0, 2.0 * params.l + 0.01]
    q = far if q == [0.0, 0.15] else q
    for call in (
        lambda: ref.mass_matrix(q),
        lambda: ref.bias(q, [0.1, -0.2]),
        lambda: ref.forward_dynamics(np.array(q), np.zeros(2), np.zeros(2)),
        lambda: ref.assemble([q, [0.08, 0.14]]),
        lambda: derived_model(params, check_range=False).mass_matrix(q),
        lambda: forward_kinematics(q, params, check_range=False),
    ):
        with pytest.raises(AssemblyError, match="d3 - d1"):
            call()
    # the paper's assembly outside the actuator box is still accepted without the range check
    inside = [params.d1_min - 0.01, params.d1_min + 0.05]
    full = ref.assemble(inside)
    assert np.max(np.abs(ref.closure_residual(full))) < CLOSURE_TOL


@pytest.mark.parametrize("qd_max", [1.7976931348623157e308, 1e308])
def test_a_sampling_width_that_overflows_is_refused_by_name(qd_max):
    """`validate --qd-max 1.797e308` ended in numpy's raw OverflowError (the draw's width 2 qd_max)."""
    from ppm_pin.paper.validation.sampling import SampleSpec

    with pytest.raises(ParameterError, match="qd_max must be a finite number > 0 and at most"):
        SampleSpec(qd_max=qd_max)


@pytest.mark.parametrize(("time_scale", "fps"), [(1e300, 30), (1e6, 100_000)])
def test_an_animation_of_too_many_frames_is_refused(time_scale, fps):
    """`view --time-scale 1e300` raised linspace's raw ValueError; 1e6 at 100 000 fps ran for minutes."""
    from ppm_pin.viewer.base import _MAX_FRAMES, SceneViewer

    with pytest.raises(TrajectoryError, match=f"more than {_MAX_FRAMES}"):
        SceneViewer._frame_times(0.0, 0.2, time_scale, fps)
    assert len(SceneViewer._frame_times(0.0, 0.2, 1.0, 30)) == 7


def test_gains_that_overflow_are_one_typed_error_without_numpy_warnings():
    """from_damping(wn = 2 pi 1e300) printed numpy's RuntimeWarning before the typed error."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(PPMError, match="finite"):
            PIDGains.from_damping(1.0, 2 * math.pi * 1e300, 0.1)


def test_a_delay_beyond_the_sampled_loop_models_reach_is_refused_there_and_warned_in_simulate(derived):
    """A delay of many periods built an (N + 6)-square matrix per check: `simulate --delay-ms 1e5`
    with a long horizon used 10 GB and ran for minutes in the CLI search. The model stops at
    MAX_DELAY_PERIODS with a typed error; simulate warns that it cannot predict and runs."""
    from ppm_pin.control.gains import MAX_DELAY_PERIODS, discrete_error_matrix

    gains = PIDGains.from_damping()
    T = 1.0 / 2000.0
    assert (
        discrete_error_matrix(gains, T, None, delay=MAX_DELAY_PERIODS * T).shape
        == (MAX_DELAY_PERIODS + 5,) * 2
    )
    with pytest.raises(ParameterError, match="MAX_DELAY_PERIODS"):
        discrete_error_matrix(gains, T, None, delay=(MAX_DELAY_PERIODS + 1) * T)
    with pytest.warns(UnstableLoopWarning, match="not predicted"):
        run = _sim(delay=(MAX_DELAY_PERIODS + 1) * T, horizon=(MAX_DELAY_PERIODS + 2) * T)
    assert np.all(np.isfinite(run.q))
