"""The general closed-chain engine on mechanisms written for these tests (ppm_pin/description/examples.py).

Independent routes: pin.constraintDynamics (point, weld and axis closures, free-flyer), the same
physical four-bar described three ways (point, axis, weld closures), a rigid KKT solution
from MuJoCo's own qM, qfrc_bias, efc_J and mj_jacDot, a closed form for the geared pair,
finite differences of the closure Jacobian (the drift of tests/oracle.py) and of M (Christoffel
symbols), energy in open-loop simulation.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.description import examples as em
from ppm_pin.description.mechanism import JointDynamics, MechanismDescription
from ppm_pin.errors import DescriptionError, InputShapeError, SingularConfigurationError
from ppm_pin.models import ClosedChainModel
from ppm_pin.models.closed_chain import SINGULARITY_TOLERANCE
from ppm_pin.models.pinocchio_constraints import pinocchio_constraints

from .oracle import Oracle

DYNAMICS_RTOL = 1e-9
SAME_MECHANISM_RTOL = 1e-9
DRIFT_RTOL = 1e-7  # central differences, step 1e-6
MUJOCO_RTOL = 1e-9
CHRISTOFFEL_RTOL = 1e-6
N_STATES = 6

BUILDERS = em.EXAMPLES


@pytest.fixture(scope="module")
def models():
    return {name: ClosedChainModel.from_description(build()) for name, build in BUILDERS.items()}


def _states(model, n, seed, spread=0.15):
    """Independent states around the reference: x (n, nx), u (n, nu), F (n, nu)."""
    rng = np.random.default_rng(seed)
    x0 = model.reference_coordinates()
    xs, us, Fs = [], [], []
    for _ in range(n):
        u = rng.uniform(-1.0, 1.0, model.nv)
        x = model.integrate(x0, rng.uniform(-spread, spread, model.nv), 1.0)
        xs.append(x)
        us.append(u)
        Fs.append(rng.uniform(-1.0, 1.0, model.nv))
    return np.array(xs), np.array(us), np.array(Fs)


def _rel(a, b):
    return np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300)


@pytest.mark.parametrize(
    "name, tree_dof, equations, rank, mobility, idle",
    [
        ("five_bar", 4, 3, 2, 2, ()),
        ("four_bar_point", 3, 3, 2, 1, ()),
        ("four_bar_axis", 5, 5, 4, 1, ()),
        ("four_bar_weld", 4, 6, 3, 1, ()),
        ("ball_rod", 5, 3, 3, 2, ("ball_x",)),
        ("geared_pair", 2, 1, 1, 1, ()),
        ("floating_leg", 10, 3, 2, 8, ()),
    ],
)
def test_mobility(models, name, tree_dof, equations, rank, mobility, idle):
    mob = models[name].mobility
    assert (mob.tree_dof, mob.closure_equations, mob.rank, mob.mobility) == (
        tree_dof,
        equations,
        rank,
        mobility,
    )
    assert mob.redundant_equations == equations - rank
    assert mob.idle_joints == idle
    assert len(mob.independent_velocity_indices) == mobility
    assert "mobility" in mob.summary()


@pytest.mark.parametrize(
    "name", ["five_bar", "four_bar_point", "four_bar_axis", "four_bar_weld", "ball_rod", "floating_leg"]
)
def test_constraint_dynamics_equals_reduced_dynamics(models, name):
    """Pinocchio's KKT solve (``pin.constraintDynamics`` on the same closures, an axis closure as two
    points on its axis) gives the accelerations of the reduced dynamics ``M_u^{-1} (F - C_u)``; ``M_u``
    is symmetric positive definite and the accelerations close the loops."""
    model = models[name]
    cms, cds, prox, _ = pinocchio_constraints(model)
    data = model.model.createData()
    pin.initConstraintDynamics(model.model, data, cms, cds)
    x, u, F = _states(model, N_STATES, seed=1)
    M, C = model.dynamics(x, u)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), atol=1e-14)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    qdd = model.forward_dynamics(x, u, F)
    assert _rel(qdd, np.linalg.solve(M, (F - C)[..., None])[..., 0]) < DYNAMICS_RTOL
    independent = model.independent_velocity_indices
    for xi, ui, Fi, qddi in zip(x, u, F, qdd):
        q, v = model.full_state(xi, ui)
        tau = np.zeros(model.model.nv)
        tau[independent] = Fi
        a = pin.constraintDynamics(model.model, data, q, v, tau, cms, cds, prox)
        assert _rel(qddi, a[independent]) < DYNAMICS_RTOL
    assert np.all(model.solve_constrained(x, u, F).acceleration_residual < 1e-9)


@pytest.mark.parametrize("name", list(BUILDERS))
def test_inverse_of_forward_dynamics_round_trips(models, name):
    model = models[name]
    x, u, F = _states(model, N_STATES, seed=2)
    qdd = model.forward_dynamics(x, u, F)
    np.testing.assert_allclose(model.inverse_dynamics(x, u, qdd), F, rtol=1e-9, atol=1e-9)


def test_dynamics_from_a_full_state_equal_the_assembled_route(models):
    for name in ("five_bar", "four_bar_axis", "ball_rod", "floating_leg"):
        model = models[name]
        x, u, _ = _states(model, 3, seed=3)
        for xi, ui in zip(x, u):
            q, v = model.full_state(xi, ui)
            M, C = model.dynamics_from_full_state(q, v)
            M2, C2 = model.dynamics(xi, ui)
            np.testing.assert_allclose(M, M2, rtol=1e-12, atol=1e-14)
            np.testing.assert_allclose(C, C2, rtol=1e-12, atol=1e-14)


def test_one_four_bar_three_ways_point_axis_weld(models):
    """The same physical four-bar with a point closure, an axis closure, a weld closure."""
    point, axis, weld = models["four_bar_point"], models["four_bar_axis"], models["four_bar_weld"]
    rng = np.random.default_rng(4)
    x0 = point.reference_coordinates()
    for _ in range(N_STATES):
        x, u = x0 + rng.uniform(-0.3, 0.3, 1), rng.uniform(-2, 2, 1)
        q = point.assemble(x)
        t1, t2, phi_r = q
        phi_r_abs = phi_r  # rocker angle from the ground pivot
        t3 = phi_r_abs + math.pi - t1 - t2  # rocker seen from the coupler tip, pointing to the pivot
        q_axis = axis.assemble(x, q_start=np.array([t1, 0.0, t2, 0.0, phi_r]))
        q_weld = weld.assemble(x, q_start=np.array([t1, t2, t3, -(t1 + t2 + t3)]))
        np.testing.assert_allclose(q_weld[:2], q[:2], atol=1e-12)
        np.testing.assert_allclose(q_axis[[0, 2, 4]], q, atol=1e-12)
        np.testing.assert_allclose(q_axis[[1, 3]], 0.0, atol=1e-12)
        M, C = point.dynamics(x, u)
        for other in (axis, weld):
            M2, C2 = other.dynamics(x, u)
            assert _rel(M2, M) < SAME_MECHANISM_RTOL
            assert _rel(C2, C) < SAME_MECHANISM_RTOL
        F = rng.uniform(-1, 1, 1)
        qdd = point.forward_dynamics(x, u, F)
        for other in (axis, weld):
            assert _rel(other.forward_dynamics(x, u, F), qdd) < SAME_MECHANISM_RTOL


@pytest.mark.parametrize(
    "name", ["four_bar_axis", "four_bar_weld", "ball_rod", "floating_leg", "geared_pair"]
)
def test_drift_is_the_time_derivative_of_the_closure_jacobian(models, name):
    """k = Kdot v for any (q, v): the drift of the closure rows (tests/oracle.py, the rows of the module
    docstring) against central differences of the model's ``closure_jacobian`` along v."""
    model = models[name]
    oracle = Oracle(model)
    rng = np.random.default_rng(5)
    x, _, _ = _states(model, 3, seed=5)
    h = 1e-6
    for xi in x:
        q = model.assemble(xi)
        v = rng.uniform(-1, 1, model.model.nv)
        K_plus = model.closure_jacobian(pin.integrate(model.model, q, h * v))
        K_minus = model.closure_jacobian(pin.integrate(model.model, q, -h * v))
        _, _, k = oracle.closure_rows(q, v)
        fd = (K_plus - K_minus) @ v / (2 * h)
        np.testing.assert_allclose(k, fd, rtol=DRIFT_RTOL, atol=DRIFT_RTOL * max(np.abs(fd).max(), 1.0))


def test_geared_pair_matches_its_closed_form(models):
    model = models["geared_pair"]
    r, o, g = em.GEAR_RATIO, em.GEAR_OFFSET, 9.81
    # wheel_a: 1 kg at 0.02 m, Iyy 3e-3, armature 1e-3; wheel_b: 2 kg at 0.03 m, Iyy 8e-3; spring 0.4 about 0.1.
    Ia, Ib = 3e-3 + 1.0 * 0.02**2 + 1e-3, 8e-3 + 2.0 * 0.03**2
    for qa, qda in [(0.2, 0.5), (-0.7, -1.3), (1.4, 2.0)]:
        qb = r * qa + o
        M, C = model.dynamics([qa], [qda])
        # Rotation about +y takes +x to -z: the COM height of a wheel at angle t is -e sin t.
        V_prime = -1.0 * g * 0.02 * math.cos(qa) - 2.0 * g * 0.03 * math.cos(qb) * r + 0.4 * (qa - 0.1)
        np.testing.assert_allclose(M, [[Ia + r * r * Ib]], rtol=1e-12)
        np.testing.assert_allclose(C, [V_prime], rtol=1e-12, atol=1e-14)


def test_coulomb_friction_is_refused_by_name():
    desc = em.geared_pair()
    bad = MechanismDescription(
        desc.model,
        desc.closures,
        desc.couplings,
        actuated_joints=("a",),
        joint_dynamics={"a": JointDynamics(friction=0.2)},
    )
    with pytest.raises(DescriptionError, match="joint 'a': Coulomb friction 0.2 is not supported"):
        ClosedChainModel.from_description(bad)


def test_idle_joint_needs_no_force_for_a_free_motion(models):
    model = models["ball_rod"]
    x, u, F = _states(model, N_STATES, seed=6)
    F[:, 1] = 0.0  # nothing drives the rod's spin
    qdd = model.forward_dynamics(x, u, F[:, :1])  # actuated forces only: the idle one is zero
    residual = model.inverse_dynamics(x, u, qdd)
    np.testing.assert_allclose(residual[:, 1], 0.0, atol=1e-10)
    qdd[:, 1] += 1.0  # a spin acceleration the rod cannot have for free
    assert np.all(np.abs(model.inverse_dynamics(x, u, qdd)[:, 1]) > 1e-6)


def test_floating_base_coordinates(models):
    model = models["floating_leg"]
    assert (model.nq, model.nv) == (9, 8)
    x = model.reference_coordinates()
    np.testing.assert_allclose(np.linalg.norm(x[3:7]), 1.0, atol=1e-12)
    bad = x.copy()
    bad[6] = 2.0
    with pytest.raises(InputShapeError, match="must be a unit quaternion"):
        model.mass_matrix(bad)
    # Free fall: with no force the base accelerates with gravity when the leg does not move relative to it.
    u = np.zeros(8)
    qdd = model.forward_dynamics(x, u, np.zeros(8))
    R = pin.Quaternion(x[6], x[3], x[4], x[5]).matrix()
    np.testing.assert_allclose(R @ qdd[:3], [0, 0, -9.81], atol=1e-9)
    np.testing.assert_allclose(qdd[3:], 0.0, atol=1e-9)


def _rk4_energy_drift(model, x, u, dt, steps):
    def f(x, u):
        return model.forward_dynamics(x, u, np.zeros(model.nv))

    def energy(x, u):
        return float(model.kinetic_energy(x, u) + model.potential_energy(x))

    E0 = energy(x, u)
    for _ in range(steps):
        k1u = f(x, u)
        x2, u2 = model.integrate(x, u, dt / 2), u + dt / 2 * k1u
        k2u = f(x2, u2)
        x3, u3 = model.integrate(x, u2, dt / 2), u + dt / 2 * k2u
        k3u = f(x3, u3)
        x4, u4 = model.integrate(x, u3, dt), u + dt * k3u
        k4u = f(x4, u4)
        x = model.integrate(x, (u + 2 * u2 + 2 * u3 + u4) / 6, dt)
        u = u + dt / 6 * (k1u + 2 * k2u + 2 * k3u + k4u)
    return abs(energy(x, u) - E0) / abs(E0)


@pytest.mark.parametrize("name, order", [("five_bar", 4), ("geared_pair", 4), ("ball_rod", 4)])
def test_energy_is_conserved_to_the_integrators_order(models, name, order):
    model = models[name]
    x = model.reference_coordinates()
    u = np.full(model.nv, 0.8)
    coarse = _rk4_energy_drift(model, x, u, 4e-3, 25)
    fine = _rk4_energy_drift(model, x, u, 2e-3, 50)
    assert fine < 1e-6
    if coarse > 1e-11:  # above round-off, the drift falls with the integrator's order
        assert coarse / fine > 2 ** (order - 0.5)


def test_floating_leg_energy_is_conserved(models):
    model = models["floating_leg"]
    x = model.reference_coordinates()
    u = np.array([0.1, 0.0, 0.2, 0.3, -0.5, 0.2, 0.8, -0.6])
    coarse = _rk4_energy_drift(model, x, u, 4e-3, 25)
    fine = _rk4_energy_drift(model, x, u, 2e-3, 50)
    assert fine < 1e-6
    assert coarse / fine > 3.0  # the Lie-group RK4 here is at least second order


def test_velocity_terms_are_christoffel_symbols(models):
    model = models["five_bar"]
    x, u, _ = _states(model, 4, seed=7)
    h = 1e-6
    for xi, ui in zip(x, u):
        dM = np.empty((2, 2, 2))
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            dM[..., k] = (model.mass_matrix(xi + e) - model.mass_matrix(xi - e)) / (2 * h)
        christoffel = np.einsum("ijk,j,k->i", dM, ui, ui) - 0.5 * np.einsum("jki,j,k->i", dM, ui, ui)
        C = model.bias(xi, ui) - model.bias(xi, 0 * ui)
        np.testing.assert_allclose(
            C, christoffel, rtol=CHRISTOFFEL_RTOL, atol=CHRISTOFFEL_RTOL * np.abs(C).max()
        )


def test_warm_start_follows_a_path_and_q_start_picks_the_branch(models):
    model = models["five_bar"]
    x0 = model.reference_coordinates()
    q_up = model.assemble(x0)
    # The other working mode of the right arm: mirror the distal joints about the tips' line.
    mirrored = q_up.copy()
    mirrored[[1, 3]] *= -1
    model.reset_warm_start()
    q_down = model.assemble(x0, q_start=mirrored)
    assert model.closure_residual(q_down).max() < 1e-12
    assert np.max(np.abs(q_down - q_up)) > 0.1
    # Continuation from the down mode stays on it along a path.
    for t in np.linspace(0.0, 0.3, 16):
        q = model.assemble(x0 + [t, -t])
        assert np.sign(q[1]) == np.sign(q_down[1])
    model.reset_warm_start()


def test_paper_manipulator_raises_at_singular_poses(params):
    loose = ReferenceModel(params, check_range=False)
    for q in ([0.1, 0.1], [0.1, 0.1 + 1e-5], [0.1, 0.1 + 2 * params.l]):
        with pytest.raises(SingularConfigurationError, match=r"smallest singular value .* < 0.001"):
            loose.mass_matrix(q)
    with pytest.raises(SingularConfigurationError):
        loose.forward_dynamics([0.1, 0.1 + 1e-5], [0.1, 0.0], [0.0, 0.0])


def test_paper_manipulator_is_accurate_wherever_it_does_not_raise(params):
    from . import independent_model

    loose = ReferenceModel(params, check_range=False)
    qd = np.array([0.1, -0.2])
    for gap in (5e-4, 1e-3, 2 * params.l - 1e-6):
        q = np.array([0.1, 0.1 + gap])
        M, C = loose.dynamics(q, qd)
        assert _rel(M, independent_model.mass_matrix(q, params)) < 1e-8
        assert _rel(C, independent_model.bias(q, qd, params)) < (1e-5 if gap < 1e-3 else 1e-8)
    assert SINGULARITY_TOLERANCE == 1e-3


# ------------------------------------------------------------------ MuJoCo's own matrices
FIVE_BAR_MJCF = """
<mujoco><option gravity="0 0 -9.81"/>
<worldbody>
 <body name="prox_l" pos="-0.1 0 0"><joint name="base_l" type="hinge" axis="0 1 0"/>
  <inertial pos="0.1 0 0" mass="0.4" diaginertia="4e-5 {ip} {ip}"/>
  <body name="dist_l" pos="0.2 0 0"><joint name="elbow_l" type="hinge" axis="0 1 0"/>
   <inertial pos="0.125 0 0" mass="0.3" diaginertia="3e-5 {id} {id}"/><site name="tip_l" pos="0.25 0 0"/></body></body>
 <body name="prox_r" pos="0.1 0 0"><joint name="base_r" type="hinge" axis="0 1 0"/>
  <inertial pos="0.1 0 0" mass="0.4" diaginertia="4e-5 {ip} {ip}"/>
  <body name="dist_r" pos="0.2 0 0"><joint name="elbow_r" type="hinge" axis="0 1 0"/>
   <inertial pos="0.125 0 0" mass="0.3" diaginertia="3e-5 {id} {id}"/><site name="tip_r" pos="0.25 0 0"/></body></body>
</worldbody>
<equality><connect site1="tip_l" site2="tip_r"/></equality>
</mujoco>
""".format(ip=0.4 * 0.2**2 / 12 + 4e-5, id=0.3 * 0.25**2 / 12 + 3e-5)


def test_five_bar_equals_a_rigid_kkt_solution_from_mujoco(models):
    """Rigid KKT from MuJoCo's qM, qfrc_bias, efc_J and Jdot v from mj_jacDot (no soft terms)."""
    mujoco = pytest.importorskip("mujoco")
    mj = mujoco.MjModel.from_xml_string(FIVE_BAR_MJCF)
    data = mujoco.MjData(mj)
    model = models["five_bar"]
    names = ["base_l", "elbow_l", "base_r", "elbow_r"]
    order = [mj.joint(n).qposadr[0] for n in names]
    pin_order = [model.model.joints[model.model.getJointId(n)].idx_v for n in names]
    x, u, F = _states(model, N_STATES, seed=8)
    for xi, ui, Fi in zip(x, u, F):
        q, v = model.full_state(xi, ui)
        data.qpos[order] = q[pin_order]
        data.qvel[order] = v[pin_order]
        mujoco.mj_forward(mj, data)
        M = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, data, M)
        J = data.efc_J.reshape(-1, mj.nv)[:3]
        jd = []
        for site in ("tip_l", "tip_r"):
            jac = np.zeros((3, mj.nv))
            mujoco.mj_jacDot(mj, data, jac, None, data.site(site).xpos, mj.site(site).bodyid[0])
            jd.append(jac)
        # efc rows of connect are body1 - body2 in the world frame.
        drift = (jd[0] - jd[1]) @ data.qvel
        tau = np.zeros(mj.nv)
        tau[[order[0], order[2]]] = Fi
        kkt = np.block([[M, J.T], [J, np.zeros((3, 3))]])
        sol = np.linalg.lstsq(kkt, np.concatenate([tau - data.qfrc_bias, -drift]), rcond=None)[0]
        qdd = model.forward_dynamics(xi, ui, Fi)
        np.testing.assert_allclose(
            sol[[order[0], order[2]]], qdd, rtol=MUJOCO_RTOL, atol=MUJOCO_RTOL * np.abs(qdd).max()
        )
