"""Analytical derivatives of the closed forms against complex step and finite differences; linearize."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
import sympy as sp
from numpy.testing import assert_allclose

import ppm_pin
from ppm_pin.control.linearization import discretize_zoh, linearize
from ppm_pin.errors import (
    InputShapeError,
    ModelEvaluationError,
    NonFiniteInputError,
    ParameterError,
    PPMError,
)
from ppm_pin.models import finite_differences
from ppm_pin.models.interface import DifferentiableModel
from ppm_pin.paper.models import ClosedFormModel
from ppm_pin.paper.symbolic import derived_model, paper_model
from ppm_pin.paper.symbolic import symbols as S
from ppm_pin.paper.symbolic.derivatives import _PARTIALS

from .states import box_states

COMPLEX_STEP_RTOL = 1e-12  # analytical vs complex step: both exact to round-off
FD_RTOL = 1e-7  # analytical vs central finite differences (truncation ~1e-10)
COMPLEX_STEP = 1e-30
FD_STEP = (2e-7, 1e-6, 1e-5)  # [m], [m/s], [N]: q within a few mm of the singular edge needs a small step
FALLBACK_RTOL = 1e-6  # the library's fallback: its documented truncation near the singular edge
FD_ROUNDOFF = 1e-15  # a few machine epsilons: the relative round-off of one dynamics evaluation
FORCE_MAX = 10.0  # [N]

OTHER_PARAMS = ppm_pin.Parameters.paper().replace(l=0.09, r2=0.03, r4=0.05, mp=0.3, I4=2e-4, m1=0.5)
MODELS = [
    pytest.param(derived_model, None, id="derived"),
    pytest.param(paper_model, None, id="paper"),
    pytest.param(derived_model, OTHER_PARAMS, id="derived-other-params"),
]


def _states(n, seed, params=None):
    q, qd = box_states(n, seed=seed, params=params)
    F = np.random.default_rng(seed + 1).uniform(-FORCE_MAX, FORCE_MAX, q.shape)
    return q, qd, F


def _complex_dynamics(model):
    """M(q), C(q, qd) lambdified from the model's ORIGINAL sympy entries (not the rewritten form)."""
    entries = {e: S.substitute_parameters(x, model.params) for e, x in model.entries().items()}
    fn = sp.lambdify((S.d1, S.d3, S.d1dot, S.d3dot), list(entries.values()), modules="numpy")

    def dyn(q, qd):
        vals = [np.broadcast_to(np.asarray(v), q.shape[:1]) for v in fn(q[:, 0], q[:, 1], qd[:, 0], qd[:, 1])]
        M = np.stack(vals[:4], -1).reshape(-1, 2, 2)
        return M, np.stack(vals[4:], -1)

    return dyn


def _solve2(M, r):
    """2x2 solve by Cramer's rule (works in extended precision, unlike numpy.linalg)."""
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    return np.stack(
        [
            (M[:, 1, 1] * r[:, 0] - M[:, 0, 1] * r[:, 1]) / det,
            (M[:, 0, 0] * r[:, 1] - M[:, 1, 0] * r[:, 0]) / det,
        ],
        -1,
    )


def _complex_step(fn, args, index):
    """d fn / d args[index] by complex step, (N, m, 2), in extended precision.

    The original expressions are not simplified and cancel (about 1e-12 relative in double
    precision at some states); long-double complex arithmetic keeps the reference's own
    round-off well below the tolerance.
    """
    cols = []
    for j in range(2):
        moved = [a.astype(np.clongdouble) for a in args]
        moved[index][:, j] += 1j * COMPLEX_STEP
        cols.append((np.imag(fn(*moved)) / COMPLEX_STEP).astype(float))
    return np.stack(cols, -1)


def _central(fn, args, index):
    cols, h = [], FD_STEP[index]
    for j in range(2):
        hi, lo = [a.copy() for a in args], [a.copy() for a in args]
        hi[index][:, j] += h
        lo[index][:, j] -= h
        cols.append((fn(*hi) - fn(*lo)) / (2 * h))
    return np.stack(cols, -1)


def _rel_close(actual, expected, rtol, atol=0.0):
    """Per state, relative to the largest entry of the state's matrix (entries cancel to ~0).

    ``atol`` (per state, broadcast) is the round-off floor of a finite difference,
    ``eps |f| / h``: where the derivative itself is near zero (dqdd/dqd at qd1 ~ qd3) no
    difference quotient can resolve it relatively.
    """
    scale = np.abs(expected).max(axis=(-2, -1), keepdims=True)
    err = np.abs(actual - expected) - np.asarray(atol)[..., None, None]
    worst = (np.maximum(err, 0.0) / scale).max()
    assert worst <= rtol, f"max relative error {worst:.2e} > {rtol:.0e}"


def _fd_floor(values, step):
    """Round-off floor of a central difference of ``values`` (N, 2) with step ``step``, per state."""
    return FD_ROUNDOFF * np.abs(values).max(axis=-1) / np.asarray(step)


@pytest.mark.parametrize("make, params", MODELS)
def test_forward_derivatives_match_complex_step_of_the_original_expressions(make, params):
    model = make(params)
    q, qd, F = _states(60, seed=71, params=model.params)
    dyn = _complex_dynamics(model)

    def qdd(q, qd, F):
        M, C = dyn(q, qd)
        return _solve2(M, F - C)

    got = model.forward_dynamics_derivatives(q, qd, F)
    for k in range(3):
        _rel_close(got[k], _complex_step(qdd, [q, qd, F], k), COMPLEX_STEP_RTOL)
    assert_allclose(got[2], np.linalg.inv(model.mass_matrix(q)), rtol=1e-13)


@pytest.mark.parametrize("make, params", MODELS)
def test_inverse_derivatives_match_complex_step_of_the_original_expressions(make, params):
    model = make(params)
    q, qd, _ = _states(60, seed=72, params=model.params)
    qdd = np.random.default_rng(73).uniform(-20, 20, q.shape)
    dyn = _complex_dynamics(model)

    def force(q, qd, qdd):
        M, C = dyn(q, qd)
        return np.einsum("nij,nj->ni", M, qdd) + C

    got = model.inverse_dynamics_derivatives(q, qd, qdd)
    for k in range(3):
        _rel_close(got[k], _complex_step(force, [q, qd, qdd], k), COMPLEX_STEP_RTOL)


@pytest.mark.parametrize("make, params", MODELS)
def test_derivatives_match_central_differences_of_the_model(make, params):
    model = make(params)
    q, qd, F = _states(40, seed=74, params=model.params)
    q = np.clip(q, np.array(model.params.actuator_lower) + 1e-6, np.array(model.params.actuator_upper) - 1e-6)
    qdd = model.forward_dynamics(q, qd, F)
    got = model.forward_dynamics_derivatives(q, qd, F)
    for k in range(3):
        fd = _central(model.forward_dynamics, [q, qd, F], k)
        _rel_close(got[k], fd, FD_RTOL, _fd_floor(qdd, FD_STEP[k]))
    got = model.inverse_dynamics_derivatives(q, qd, qdd)
    for k in range(3):
        fd = _central(model.inverse_dynamics, [q, qd, qdd], k)
        _rel_close(got[k], fd, FD_RTOL, _fd_floor(F, FD_STEP[k]))
    # The library's fallback agrees too (its step: STEP_SCALE in SI units).
    fallback = finite_differences.forward_dynamics_derivatives(model, q, qd, F)
    lib_floor = _fd_floor(qdd, finite_differences._STEP_SCALE * finite_differences._STEP_FLOOR)
    for a, b in zip(fallback, model.forward_dynamics_derivatives(q, qd, F)):
        _rel_close(a, b, FALLBACK_RTOL, lib_floor)


def test_partials_of_the_entries_match_complex_step():
    model = derived_model()
    q, qd, _ = _states(30, seed=75)
    dyn = _complex_dynamics(model)

    def entries(q, qd):
        M, C = dyn(q, qd)
        return np.concatenate([M.reshape(-1, 4), C], -1)

    dq = _complex_step(entries, [q, qd], 0)  # (N, 6, 2)
    dqd = _complex_step(entries, [q, qd], 1)
    got = model.partials(q, qd)
    assert tuple(got) == _PARTIALS
    for i, e in enumerate(("M11", "M12", "M21", "M22", "C1", "C2")):
        for j, v in enumerate(("d1", "d3")):
            assert_allclose(got[f"d{e}_d{v}"], dq[:, i, j], rtol=1e-11, atol=1e-12 * np.abs(dq[:, i]).max())
    for i, e in enumerate(("C1", "C2")):
        for j, v in enumerate(("d1dot", "d3dot")):
            assert_allclose(got[f"d{e}_d{v}"], dqd[:, 4 + i, j], rtol=1e-11, atol=1e-12)


def test_single_state_and_batched_paths_agree_and_shapes_follow_the_inputs():
    model = derived_model()
    q, qd, F = _states(12, seed=76)
    batch = model.forward_dynamics_derivatives(q, qd, F)
    for i in (0, 5, 11):
        one = model.forward_dynamics_derivatives(q[i], qd[i], F[i])
        for a, b in zip(one, batch):
            assert a.shape == (2, 2)
            assert_allclose(a, b[i], rtol=1e-14, atol=1e-14 * np.abs(b[i]).max())
        one = model.inverse_dynamics_derivatives(list(q[i]), tuple(qd[i]), F[i])
        for a, b in zip(one, model.inverse_dynamics_derivatives(q, qd, F)):
            assert_allclose(a, b[i], rtol=1e-14, atol=1e-14 * np.abs(b[i]).max())
    grid = model.forward_dynamics_derivatives(q.reshape(3, 4, 2), qd.reshape(3, 4, 2), F[0])
    assert all(g.shape == (3, 4, 2, 2) for g in grid)
    assert_allclose(grid[0].reshape(12, 2, 2)[7], model.forward_dynamics_derivatives(q[7], qd[7], F[0])[0])
    assert isinstance(model, DifferentiableModel)


def test_derivative_inputs_are_checked():
    model = derived_model()
    with pytest.raises(NonFiniteInputError):
        model.forward_dynamics_derivatives([0.08, 0.14], [np.nan, 0.0], [0.0, 0.0])
    with pytest.raises(InputShapeError, match="^v must be real"):
        model.forward_dynamics_derivatives([0.08, 0.14], np.array([0.1j, 0.0]), [0.0, 0.0])
    with pytest.raises(ppm_pin.errors.ActuatorRangeError):
        model.inverse_dynamics_derivatives([0.01, 0.14], [0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ModelEvaluationError, match="not finite"):  # finite input, overflowing result
        model.forward_dynamics_derivatives([0.08, 0.14], [1e200, -1e200], [0.0, 0.0])
    with pytest.raises(ModelEvaluationError, match="state 1"):
        model.forward_dynamics([[0.08, 0.14], [0.08, 0.14]], [[0.0, 0.0], [1e200, 0.0]], [0.0, 0.0])


# --- a mechanism of our own: a two-link arm (not the paper's robot) --------------------------------
class TwoLinkArm(ClosedFormModel):
    """Planar two-link arm (point masses at the link ends, unit lengths), q = joint angles.

    ``M = [[a + 2 b cos q2, b + b cos q2], [b + b cos q2, b]]`` with ``a = m1 + 2 m2``, ``b = m2``,
    ``C = b sin q2 [-(2 q1' q2' + q2'^2), q1'^2]``. No analytical derivatives: linearize must
    fall back to finite differences.
    """

    name = "two-link arm"

    def __init__(self):
        super().__init__(check_range=False)
        self.a, self.b = 3.0, 1.0

    def _inputs(self, arrays, names):  # not the PPM: no actuator box, any angles
        from ppm_pin._arrays import as_state_array, broadcast_states

        arrays = broadcast_states(*(as_state_array(a, n) for a, n in zip(arrays, names)), names=tuple(names))
        return arrays[0].shape[:-1], [np.ascontiguousarray(a.reshape(-1, 2)) for a in arrays]

    def _mass_matrix_kernel(self, q1, q2):
        c = np.cos(q2)
        return self.a + 2 * self.b * c, self.b * (1 + c), self.b * (1 + c), self.b + 0 * c

    def _bias_kernel(self, q1, q2, w1, w2):
        s = self.b * np.sin(q2)
        return -s * (2 * w1 * w2 + w2**2), s * w1**2


def _arm_derivatives(q, qd, F):
    """Analytical dqdd/dq, dqdd/dqd of the arm (by hand, for the test)."""
    arm = TwoLinkArm()
    M = arm.mass_matrix(q)
    qdd = arm.forward_dynamics(q, qd, F)
    s, c = np.sin(q[:, 1]), np.cos(q[:, 1])
    b = arm.b
    dM2 = np.stack([np.stack([-2 * b * s, -b * s], -1), np.stack([-b * s, 0 * s], -1)], -2)
    w1, w2 = qd[:, 0], qd[:, 1]
    dC2 = np.stack([-b * c * (2 * w1 * w2 + w2**2), b * c * w1**2], -1)
    dC_dw = np.stack(
        [np.stack([-b * s * 2 * w2, -b * s * (2 * w1 + 2 * w2)], -1), np.stack([2 * b * s * w1, 0 * s], -1)],
        -2,
    )
    Minv = np.linalg.inv(M)
    d_q = np.zeros((len(q), 2, 2))
    d_q[:, :, 1] = -np.einsum("nij,nj->ni", Minv, np.einsum("nij,nj->ni", dM2, qdd) + dC2)
    return d_q, -Minv @ dC_dw, Minv


def test_linearize_falls_back_to_finite_differences_on_a_model_without_derivatives():
    arm = TwoLinkArm()
    rng = np.random.default_rng(77)
    q, qd, F = rng.uniform(-2, 2, (20, 2)), rng.uniform(-1, 1, (20, 2)), rng.uniform(-5, 5, (20, 2))
    assert not isinstance(arm, DifferentiableModel)
    A, B = linearize(arm, q, qd, F)
    d_q, d_qd, d_F = _arm_derivatives(q, qd, F)
    assert A.shape == (20, 4, 4) and B.shape == (20, 4, 2)
    assert_allclose(A[:, :2, :2], 0.0) and assert_allclose(
        A[:, :2, 2:], np.broadcast_to(np.eye(2), (20, 2, 2))
    )
    floor = _fd_floor(
        arm.forward_dynamics(q, qd, F), finite_differences._STEP_SCALE * finite_differences._STEP_FLOOR
    )
    _rel_close(A[:, 2:, :2], d_q, FD_RTOL, floor)
    _rel_close(A[:, 2:, 2:], d_qd, FD_RTOL, floor)
    _rel_close(B[:, 2:], d_F, FD_RTOL, floor)
    assert_allclose(B[:, :2], 0.0)
    with pytest.raises(ParameterError, match="has no forward_dynamics_derivatives"):
        linearize(arm, q, qd, F, method="analytic")
    with pytest.raises(ParameterError, match="method must be one of"):
        linearize(arm, q, qd, F, method="newton")


def test_finite_differences_step_inside_at_the_actuator_bounds():
    model = derived_model()
    p = model.params
    q = np.array([[p.d1_min, p.d3_max], [p.d1_max, p.d3_min]])  # corners: a central step leaves the box
    qd, F = np.array([[0.3, -0.2], [0.1, 0.4]]), np.array([[2.0, -1.0], [0.5, 3.0]])
    with pytest.raises(PPMError):
        model.forward_dynamics(q + [-1e-6, 1e-6], qd, F)
    fd = finite_differences.forward_dynamics_derivatives(model, q, qd, F)
    floor = _fd_floor(
        model.forward_dynamics(q, qd, F), finite_differences._STEP_SCALE * finite_differences._STEP_FLOOR
    )
    for a, b in zip(fd, model.forward_dynamics_derivatives(q, qd, F)):
        _rel_close(a, b, FALLBACK_RTOL, floor)


def test_linearize_uses_the_analytical_derivatives_and_matches_finite_differences():
    model = derived_model()
    q, qd, F = _states(10, seed=78)
    A, B = linearize(model, q, qd, F)
    A_fd, B_fd = linearize(model, q, qd, F, method="finite_difference")
    floor = _fd_floor(
        model.forward_dynamics(q, qd, F), finite_differences._STEP_SCALE * finite_differences._STEP_FLOOR
    )
    _rel_close(A[:, 2:], A_fd[:, 2:], FALLBACK_RTOL, floor)
    _rel_close(B, B_fd, FALLBACK_RTOL, floor)
    A1, B1 = linearize(model, q[3], qd[3], F[3], method="analytic")
    assert A1.shape == (4, 4) and B1.shape == (4, 2)
    assert_allclose(A1, A[3], rtol=1e-14, atol=1e-14 * np.abs(A[3]).max())


def test_zero_order_hold_matches_integrating_the_linear_system():
    model = derived_model()
    q, qd, F = _states(3, seed=79)
    A, B = linearize(model, q, qd, F)
    dt = 5e-4  # the paper's 2 kHz sample
    Ad, Bd = discretize_zoh(A, B, dt)
    assert Ad.shape == (3, 4, 4) and Bd.shape == (3, 4, 2)
    x0, u = np.array([1e-4, -2e-4, 3e-3, 1e-3]), np.array([0.5, -0.2])
    for i in range(3):
        # Independent route: the variation-of-constants integral by composite Simpson on expm(A s).
        s = np.linspace(0.0, dt, 201)
        vals = np.array([scipy.linalg.expm(A[i] * (dt - t)) @ B[i] @ u for t in s])
        w = np.ones(201)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        x1 = scipy.linalg.expm(A[i] * dt) @ x0 + (dt / 600.0) * w @ vals
        assert_allclose(Ad[i] @ x0 + Bd[i] @ u, x1, rtol=1e-10, atol=1e-16)
    small = discretize_zoh(A[0], B[0], 1e-9)
    assert_allclose(small[0], np.eye(4) + A[0] * 1e-9, rtol=1e-12, atol=1e-15)
    for bad in (0.0, -1e-3, np.nan, "0.001", True):
        with pytest.raises(ParameterError):
            discretize_zoh(A, B, bad)
    with pytest.raises(InputShapeError):
        discretize_zoh(A, B[:, :3], dt)


SINGLE_STATE_CALLS = {
    "mass_matrix": lambda m, q, qd, x: m.mass_matrix(q),
    "bias": lambda m, q, qd, x: m.bias(q, qd),
    "dynamics": lambda m, q, qd, x: m.dynamics(q, qd),
    "forward_dynamics": lambda m, q, qd, x: m.forward_dynamics(q, qd, x),
    "inverse_dynamics": lambda m, q, qd, x: m.inverse_dynamics(q, qd, x),
    "forward_dynamics_derivatives": lambda m, q, qd, x: m.forward_dynamics_derivatives(q, qd, x),
    "inverse_dynamics_derivatives": lambda m, q, qd, x: m.inverse_dynamics_derivatives(q, qd, x),
}
GOOD = (np.array([0.08, 0.14]), np.array([0.1, -0.2]), np.array([1.0, -2.0]))
BAD_SINGLE_STATES = [
    ((np.array([[0.08], [0.14]]), GOOD[1], GOOD[2]), InputShapeError),  # (2, 1)
    ((np.array(0.08), GOOD[1], GOOD[2]), InputShapeError),  # 0-d
    ((np.array([0.08, 0.14, 0.2]), GOOD[1], GOOD[2]), InputShapeError),
    ((GOOD[0], np.array([np.nan, 0.0]), GOOD[2]), NonFiniteInputError),
    ((GOOD[0], GOOD[1], np.array([np.inf, 0.0])), NonFiniteInputError),
    ((np.array([np.nan, 0.14]), GOOD[1], GOOD[2]), NonFiniteInputError),
    ((np.array([0.08 + 1e-3j, 0.14]), GOOD[1], GOOD[2]), InputShapeError),
    ((GOOD[0], np.array([0.1, 0.2j]), GOOD[2]), InputShapeError),
    ((np.array([0.01, 0.14]), GOOD[1], GOOD[2]), ppm_pin.errors.ActuatorRangeError),
]


@pytest.mark.parametrize("call", SINGLE_STATE_CALLS)
@pytest.mark.parametrize("bad, error", BAD_SINGLE_STATES)
def test_the_single_state_fast_path_keeps_every_check(call, bad, error):
    model = derived_model()
    fn = SINGLE_STATE_CALLS[call]
    uses = {"mass_matrix": 1, "bias": 2, "dynamics": 2}.get(call, 3)
    if all(b is g for b, g in zip(bad[:uses], GOOD[:uses])):
        pytest.skip("this call does not take the bad argument")
    with pytest.raises(error):
        fn(model, *bad)


@pytest.mark.parametrize("call", SINGLE_STATE_CALLS)
def test_the_single_state_fast_path_equals_the_batched_path(call):
    model = derived_model()
    fn = SINGLE_STATE_CALLS[call]
    one = fn(model, *GOOD)
    batch = fn(model, *(g[None] for g in GOOD))
    ints = fn(model, GOOD[0], [0, 0], [1, 2])  # ints and lists take the generic checks
    flat = [np.ravel(x) for x in (one if isinstance(one, tuple) else (one,))]
    for a, b in zip(flat, [np.ravel(x) for x in (batch if isinstance(batch, tuple) else (batch,))]):
        assert_allclose(a, b, rtol=1e-14, atol=1e-15)
    assert all(np.all(np.isfinite(x)) for x in (ints if isinstance(ints, tuple) else (ints,)))
    lifted = derived_model(check_range=False)
    assert_allclose(np.ravel(fn(lifted, *GOOD)[0] if isinstance(one, tuple) else fn(lifted, *GOOD)), flat[0])


@pytest.mark.parametrize("file", ["tripod_urdfplus.urdf", "geared_fourbar_urdfplus.urdf"])
def test_linearize_takes_any_number_of_coordinates_and_its_routes_agree(file):
    """A loaded mechanism of n = 3 (the tripod) or n = 1 (the geared four-bar): (A, B) of size 2n,
    the core's analytic derivatives against central differences of its forward dynamics."""
    from pathlib import Path

    from ppm_pin import load

    chain = load(Path(__file__).parent / "mechanisms" / file)
    n = len(chain.coordinates)
    rng = np.random.default_rng(22)
    q = chain.independent_coordinates(chain.q_reference) + 0.01 * chain.length_scale * rng.standard_normal(n)
    qd, F = rng.uniform(-0.2, 0.2, n), rng.uniform(-1.0, 1.0, n)
    A, B = linearize(chain, q, qd, F, method="analytic")
    A_fd, B_fd = linearize(chain, q, qd, F, method="finite_difference")
    assert A.shape == (2 * n, 2 * n) and B.shape == (2 * n, n)
    np.testing.assert_array_equal(A[:n, n:], np.eye(n))
    # central differences: about 1e-7 relative where the dynamics vary on the state's scale (module doc)
    scale = max(1.0, float(np.max(np.abs(A))))
    np.testing.assert_allclose(A, A_fd, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(B, B_fd, rtol=0, atol=1e-6 * max(1.0, float(np.max(np.abs(B)))))
