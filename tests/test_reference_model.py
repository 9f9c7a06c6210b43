"""The Pinocchio reference model: closure, reduced dynamics, both directions, bad input."""

import numpy as np
import pinocchio as pin
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.errors import ActuatorRangeError, AssemblyError, InputShapeError, NonFiniteInputError
from ppm_pin.models.pinocchio_constraints import pinocchio_constraints
from ppm_pin.paper.urdf import JOINT_NAMES

from . import independent_model
from .states import box_corners_and_centre, box_states

CLOSURE_ATOL = 1e-12  # [m]
DYNAMICS_RTOL = 1e-10
INDEPENDENT_RTOL = 1e-12
FD_STEP = 1e-6  # [m] central differences of M_p
CHRISTOFFEL_RTOL = 1e-7  # truncation ~ step^2, round-off ~ eps / step
FORCE_SCALE = 5.0  # [N]


@pytest.fixture(scope="module")
def states(params):
    q, qd = box_states(60, seed=11, params=params)
    q = np.vstack([q, box_corners_and_centre(params)])
    qd = np.vstack([qd, np.full((5, 2), 0.4) * [1, -1]])
    return q, qd


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_assembled_states_close_the_loops(ref, states):
    full = ref.assemble(states[0])
    assert full.shape == (len(states[0]), ref.model.nq)
    assert np.max(ref.closure_residual(full)) < CLOSURE_ATOL


def test_assembled_velocities_close_the_loops(ref, states):
    """The full velocities of ``full_state`` satisfy the closures' velocity equations ``K v = 0``."""
    for qa, qda in zip(*states):
        q, v = ref.full_state(qa, qda)
        J = ref.closure_jacobian(q)
        assert np.linalg.norm(J @ v) < 1e-13


def test_mass_matrix_symmetric_positive_definite_over_the_box(ref, params):
    d1 = np.linspace(params.d1_min, params.d1_max, 9)
    d3 = np.linspace(params.d3_min, params.d3_max, 9)
    grid = np.stack(np.meshgrid(d1, d3, indexing="ij"), -1).reshape(-1, 2)
    M = ref.mass_matrix(grid)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(M) > 0.5)  # [kg]: the sliders alone weigh 0.7 kg


def test_open_tree_puts_every_table_i_mass_where_fig_1_does(ref, params, states):
    """The URDF's tree (before closure) against Fig. 1 by hand: slider i carries m_i and its link,
    the hinges carry the links' inertias about the hinge, the platform slides carry mp, and a slider
    couples to its link through the COM's lever ``x_com = d1 + r2 cos(theta2)``."""
    iv = {n: ref.model.joints[ref.model.getJointId(n)].idx_v for n in JOINT_NAMES}
    p = params
    for qa in states[0][:10]:
        q = ref.assemble(qa)
        M = pin.crba(ref.model, ref.data, q)
        theta2 = q[ref.model.joints[ref.model.getJointId("hinge2")].idx_q]
        theta4 = np.pi - q[ref.model.joints[ref.model.getJointId("hinge4")].idx_q]
        expected = {
            ("slider1", "slider1"): p.m1 + p.m2,
            ("slider3", "slider3"): p.m3 + p.m4,
            ("hinge2", "hinge2"): p.I2 + p.m2 * p.r2**2,
            ("hinge4", "hinge4"): p.I4 + p.m4 * p.r4**2,
            ("platform_x", "platform_x"): p.mp,
            ("platform_y", "platform_y"): p.mp,
            ("slider1", "hinge2"): -p.m2 * p.r2 * np.sin(theta2),
            ("slider3", "hinge4"): -p.m4 * p.r4 * np.sin(np.pi - theta4),
            ("slider1", "slider3"): 0.0,
            ("slider1", "platform_x"): 0.0,
        }
        for (a, b), value in expected.items():
            assert M[iv[a], iv[b]] == pytest.approx(value, rel=INDEPENDENT_RTOL, abs=1e-15), (a, b)


def test_matches_an_independent_derivation(ref, params, states):
    q, qd = states
    M, C = ref.dynamics(q, qd)
    assert _rel(M, independent_model.mass_matrix(q, params)) < INDEPENDENT_RTOL
    assert _rel(C, independent_model.bias(q, qd, params)) < INDEPENDENT_RTOL


def test_constraint_dynamics_equals_reduced_model(ref, states):
    q, qd = states
    rng = np.random.default_rng(12)
    F = rng.uniform(-FORCE_SCALE, FORCE_SCALE, size=q.shape)
    M, C = ref.dynamics(q, qd)
    qdd_reduced = np.linalg.solve(M, (F - C)[..., None])[..., 0]
    qdd = ref.forward_dynamics(q, qd, F)
    assert _rel(qdd, qdd_reduced) < DYNAMICS_RTOL


def test_velocity_terms_are_christoffel_symbols_of_the_mass_matrix(ref, params):
    q, qd = box_states(15, seed=13, params=params, margin=2 * FD_STEP)
    C = ref.bias(q, qd)
    dM = np.empty(q.shape + (2,))  # dM[n, i, j, k] = d M_ij / d q_k
    dM = np.empty((len(q), 2, 2, 2))
    for k in range(2):
        e = np.zeros(2)
        e[k] = FD_STEP
        dM[..., k] = (ref.mass_matrix(q + e) - ref.mass_matrix(q - e)) / (2 * FD_STEP)
    christoffel = np.einsum("nijk,nj,nk->ni", dM, qd, qd) - 0.5 * np.einsum("njki,nj,nk->ni", dM, qd, qd)
    np.testing.assert_allclose(C, christoffel, rtol=CHRISTOFFEL_RTOL, atol=CHRISTOFFEL_RTOL * np.abs(C).max())


def test_velocity_terms_are_quadratic_and_nonzero(ref, params):
    q, qd = box_states(5, seed=14, params=params)
    C = ref.bias(q, qd)
    assert np.all(np.abs(C) > 0)
    np.testing.assert_allclose(ref.bias(q, 2 * qd), 4 * C, rtol=1e-12)
    np.testing.assert_allclose(ref.bias(q, 0 * qd), 0, atol=1e-18)


def test_kinetic_energy_is_the_reduced_quadratic_form(ref, states):
    q, qd = states
    M = ref.mass_matrix(q)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd)
    np.testing.assert_allclose(ref.kinetic_energy(q, qd), T, rtol=1e-13)


def test_inverse_then_forward_dynamics_round_trips(ref, params):
    q, qd = box_states(30, seed=15, params=params)
    qdd = np.random.default_rng(16).uniform(-20, 20, size=q.shape)
    F = ref.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(ref.forward_dynamics(q, qd, F), qdd, rtol=DYNAMICS_RTOL, atol=1e-9)


def test_constraint_forces_balance_the_tree_equations(ref, params):
    """``M a + h = tau + J_c^T lambda_c`` with Pinocchio's own constraint Jacobian ``J_c`` of the two
    point closures (``pin.getConstraintsJacobian``, LOCAL frames of the closure's parent frame): the
    world-frame closure forces of ``solve_constrained``, rotated into those frames
    (``lambda_c = R_1^T lambda``, since the world rows are ``K = R_1 J_c``)."""
    q, qd = box_states(10, seed=17, params=params)
    F = np.random.default_rng(18).uniform(-FORCE_SCALE, FORCE_SCALE, size=q.shape)
    sol = ref.solve_constrained(q, qd, F)
    assert sol.constraint_forces.shape == (10, 6)
    assert np.max(sol.acceleration_residual) < 1e-10
    cms, cds, prox, _ = pinocchio_constraints(ref)
    model = ref.model
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    parents = [model.getFrameId(f"{c.name}/parent") for c in ref.closures]
    for n in range(len(q)):
        qf, v = ref.full_state(q[n], qd[n])
        tau = np.zeros(model.nv)
        tau[ref.actuated_velocity_indices] = F[n]
        pin.constraintDynamics(model, data, qf, v, tau, cms, cds, prox)
        Jc = pin.getConstraintsJacobian(model, data, cms, cds)
        pin.framesForwardKinematics(model, data, qf)
        lam = sol.constraint_forces[n].reshape(-1, 3)
        lam_local = np.concatenate([data.oMf[f].rotation.T @ f_world for f, f_world in zip(parents, lam)])
        lhs = pin.crba(model, data, qf) @ sol.a_tree[n] + pin.nonLinearEffects(model, data, qf, v)
        np.testing.assert_allclose(lhs, tau + Jc.T @ lam_local, atol=1e-10)


def test_one_state_and_batches_agree(ref, states):
    q, qd = states
    M = ref.mass_matrix(q)
    assert ref.mass_matrix(q[3]).shape == (2, 2)
    np.testing.assert_array_equal(ref.mass_matrix(q[3]), M[3])
    grid = ref.bias(q[:6].reshape(2, 3, 2), qd[:6].reshape(2, 3, 2))
    assert grid.shape == (2, 3, 2)
    np.testing.assert_allclose(grid.reshape(6, 2), ref.bias(q[:6], qd[:6]), rtol=1e-15)
    # One configuration broadcast against many velocities.
    assert ref.bias(q[0], qd[:4]).shape == (4, 2)


def test_out_of_range_actuators_raise(ref):
    with pytest.raises(ActuatorRangeError, match=r"q = \[0.05, 0.1395\] m .* outside the actuator ranges"):
        ref.mass_matrix([0.05, 0.1395])
    with pytest.raises(ActuatorRangeError):
        ref.forward_dynamics([[0.0795, 0.1395], [0.0795, 0.2]], [0, 0], [0, 0])
    for bad in ([[0.05, 0.1395]], [[0.0795, 0.2]]):  # a batch of one, as the plant passes it
        with pytest.raises(ActuatorRangeError, match="outside the actuator ranges"):
            ref.forward_dynamics(np.array(bad), np.zeros((1, 2)), np.zeros((1, 2)))


def test_full_state_checks_its_input(ref):
    with pytest.raises(ActuatorRangeError):
        ref.full_state([0.05, 0.1395], [0.0, 0.0])
    with pytest.raises(InputShapeError, match="full_state takes one state"):
        ref.full_state([[0.0795, 0.1395]], [0.0, 0.0])


def test_unassemblable_state_raises_without_range_check(params):
    loose = ReferenceModel(params, check_range=False)
    with pytest.raises(AssemblyError):
        loose.assemble([0.01, 0.2])  # d3 - d1 > 2 l: the links cannot reach


@pytest.mark.parametrize(
    "call, error",
    [
        (lambda r: r.mass_matrix([0.08]), InputShapeError),
        (lambda r: r.bias([0.08, 0.14], [0.1, 0.2, 0.3]), InputShapeError),
        (lambda r: r.bias([0.08, 0.14], [np.nan, 0.0]), NonFiniteInputError),
        (lambda r: r.forward_dynamics([0.08, 0.14], [0.0, 0.0], [np.inf, 0.0]), NonFiniteInputError),
        (
            lambda r: r.inverse_dynamics(np.zeros((3, 2)) + [0.08, 0.14], np.zeros((4, 2)), np.zeros((3, 2))),
            InputShapeError,
        ),
    ],
)
def test_bad_input_raises(ref, call, error):
    with pytest.raises(error):
        call(ref)
