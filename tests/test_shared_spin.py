"""An idle spin shared by two ball joints: a rod ball-jointed at both ends, both balls tree joints.

The mechanism (written here as MJCF): a crank about z (0.08 m) carries the rod on ball joint
``ball_a``; the rod (0.30 m) carries a small cap on ball joint ``ball_b`` at its far end; the cap is
welded to a slider on a rail along x. The rod's spin about its own axis moves both balls at once
(``ball_b`` turns back by what ``ball_a`` turns), so neither ball is free alone. ``ppm_pin.load``
rewrites ``ball_a`` (whose share of the motion is the rod's axis, constant in the rod's frame) as
three revolute joints with the spin last; ``ball_b`` stays a quaternion joint, dependent.

Independent routes: ``pin.constraintDynamics`` on the file's own tree (two quaternion balls, the weld
as a Pinocchio ``CONTACT_6D`` constraint) at the same physical states (crank and slider
accelerations, the rod's and the cap's world accelerations, kinetic energy); energy conserved in an
open-loop RK4 run with the rod spinning; the analytical derivatives against central differences.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.errors import DescriptionError
from ppm_pin.models import mobility

from .test_spin_joints import PROXIMAL, ball_angles, original_tree, to_original

SEED = 20240612
KKT_RTOL = 1e-9  # null-space reduction of the rewritten tree vs Pinocchio's KKT on the quaternion tree
ENERGY_RTOL = 1e-7  # RK4 at 1 ms over 0.2 s: the drift is O(dt^4)
DERIVATIVE_RTOL = 1e-6  # central differences with h = 1e-6: O(h^2) truncation, O(eps/h) round-off
N_STATES = 6
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CRANK, ROD, YAW = 0.08, 0.30, 0.20712604828434825  # [m], [m], crank angle at the file's zero [rad]
SLIDER = (0.05, 0.10)  # rail's y and z [m]


def shared_spin_mjcf(folder: Path) -> Path:
    """The crank-rod-slider with a ball joint at each end of the rod, closed at qpos0."""
    tip = CRANK * np.array([np.cos(YAW), np.sin(YAW), 0.0])
    dy, dz = SLIDER[0] - tip[1], SLIDER[1] - tip[2]
    sx = float(tip[0] + np.sqrt(ROD**2 - dy**2 - dz**2))
    d = np.array([sx, *SLIDER]) - tip
    along = pin.rpy.rpyToMatrix(0.0, 0.0, YAW).T @ d / ROD  # the rod's axis in the crank frame
    y = np.cross([0.0, 0.0, 1.0], along)
    y /= np.linalg.norm(y)
    q = pin.Quaternion(np.column_stack([along, y, np.cross(along, y)]))
    quat = " ".join(repr(float(v)) for v in (q.w, q.x, q.y, q.z))
    path = folder / "shared_spin.xml"
    path.write_text(f"""<mujoco model="shared_spin">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="crank" euler="0 0 {YAW!r}">
      <joint name="crank_joint" type="hinge" axis="0 0 1"/>
      <inertial pos="{CRANK / 2} 0 0" mass="0.3" diaginertia="3e-05 0.00019 0.00019"/>
      <body name="rod" pos="{CRANK} 0 0" quat="{quat}">
        <joint name="ball_a" type="ball"/>
        <inertial pos="{ROD / 2} 0 0" mass="0.6" diaginertia="6e-05 0.00456 0.00456"/>
        <body name="cap" pos="{ROD} 0 0">
          <joint name="ball_b" type="ball"/>
          <inertial pos="0.01 0.005 0" mass="0.05" diaginertia="2e-05 3e-05 4e-05"/>
        </body>
      </body>
    </body>
    <body name="slider" pos="{sx!r} {SLIDER[0]} {SLIDER[1]}">
      <joint name="slide" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
    </body>
  </worldbody>
  <equality>
    <weld name="rod_end" body1="cap" body2="slider"/>
  </equality>
  <actuator>
    <motor name="crank_motor" joint="crank_joint"/>
  </actuator>
</mujoco>
""")
    return path


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    path = shared_spin_mjcf(tmp_path_factory.mktemp("shared_spin"))
    return path, ppm_pin.load(path)


def states(chain, n=N_STATES, seed=SEED):
    rng = np.random.default_rng(seed)
    x = chain.reference_coordinates() + rng.uniform(-0.3, 0.3, (n, chain.nq))
    return x, rng.uniform(-2.0, 2.0, (n, chain.nv)), rng.uniform(-0.5, 0.5, (n, chain.nv))


def test_the_shared_spin_is_a_tree_coordinate_of_the_rewritten_ball(case):
    _, chain = case
    mob = chain.mobility
    assert (mob.tree_dof, mob.closure_equations, mob.rank, mob.mobility) == (8, 6, 6, 2)
    assert mob.actuated_joints == ("crank_joint",) and mob.idle_joints == ("ball_a_x",)
    assert mob.dependent_joints == ("ball_a_z", "ball_a_y", "ball_b", "slide")
    assert [s.name for s in chain.spin_joints] == ["ball_a"]
    assert chain.model.joints[chain.model.getJointId("ball_b")].shortname() == "JointModelSpherical"
    np.testing.assert_allclose(
        np.abs(chain.spin_joints[0].axis), [1.0, 0.0, 0.0], atol=1e-9
    )  # the rod's axis
    # the idle coordinate spins the rod about its axis with the cap (welded) still: the velocity map's column
    S = chain.velocity_map(chain.reference_coordinates())
    m = chain.model
    v = S[:, 1]
    assert abs(v[m.joints[m.getJointId("crank_joint")].idx_v]) == 0.0
    assert abs(v[m.joints[m.getJointId("slide")].idx_v]) < 1e-12
    q, _ = chain.full_state(chain.reference_coordinates(), np.zeros(2))
    data = m.createData()
    pin.forwardKinematics(m, data, q, v)
    rod = pin.getFrameVelocity(m, data, m.getFrameId("rod"), WORLD)
    cap = pin.getFrameVelocity(m, data, m.getFrameId("cap"), WORLD)
    assert np.max(np.abs(cap.vector)) < 1e-12
    axis = pin.updateFramePlacement(m, data, m.getFrameId("rod")).rotation @ chain.spin_joints[0].axis
    np.testing.assert_allclose(np.cross(rod.angular, axis), 0.0, atol=1e-12)  # a spin about its own axis


def test_reduced_dynamics_equal_constraint_dynamics_on_the_two_ball_tree(case):
    path, chain = case
    model, data, cms, cds = original_tree(path)
    assert cms[0].type == pin.ContactType.CONTACT_6D
    idx = {n: model.joints[model.getJointId(n)].idx_v for n in ("crank_joint", "ball_a", "slide")}
    for x, u, F in zip(*states(chain)):
        q_new, v_new = chain.full_state(x, u)
        q, v = to_original(chain, model, q_new, v_new)
        np.testing.assert_allclose(
            chain.kinetic_energy(x, u), pin.computeKineticEnergy(model, data, q, v), rtol=KKT_RTOL
        )
        M, C = chain.dynamics(x, u)
        qdd = np.linalg.solve(M, F - C)
        (spin,) = chain.spin_joints
        angles, _ = ball_angles(chain, q_new, v_new)
        S_C = np.column_stack([spin.ball_velocity(angles, e) for e in np.eye(3)])
        tau = np.zeros(model.nv)
        tau[idx["crank_joint"]] = F[0]
        tau[idx["ball_a"] : idx["ball_a"] + 3] = np.linalg.solve(S_C.T, [0.0, 0.0, F[1]])
        a = pin.constraintDynamics(model, data, q, v, tau, cms, cds, PROXIMAL)
        np.testing.assert_allclose(qdd[0], a[idx["crank_joint"]], rtol=KKT_RTOL, atol=1e-12)
        # the full accelerations of the rewritten tree through its own reduced solve
        ddq = chain.solve_constrained(x, u, F).a_tree
        slide_new = chain.model.joints[chain.model.getJointId("slide")].idx_v
        np.testing.assert_allclose(ddq[slide_new], a[idx["slide"]], rtol=KKT_RTOL, atol=1e-12)
        d_new = chain.model.createData()
        pin.forwardKinematics(chain.model, d_new, q_new, v_new, ddq)
        pin.forwardKinematics(model, data, q, v, a)
        for frame in ("rod", "cap"):
            f_old, f_new = model.getFrameId(frame), chain.model.getFrameId(frame)
            w_old = pin.getFrameAcceleration(model, data, f_old, WORLD).vector
            w_new = pin.getFrameAcceleration(chain.model, d_new, f_new, WORLD).vector
            np.testing.assert_allclose(w_new, w_old, rtol=0, atol=KKT_RTOL * max(np.max(np.abs(w_old)), 1.0))


def test_energy_is_conserved_with_the_rod_spinning(case):
    _, chain = case
    dt, steps = 1e-3, 200
    x = chain.reference_coordinates() + np.array([0.1, 0.0])
    u = np.array([1.0, 5.0])  # the rod spins at 5 rad/s about its axis
    zero = np.zeros(chain.nv)

    def energy(x, u):
        return float(chain.kinetic_energy(x, u) + chain.potential_energy(x))

    e0 = energy(x, u)
    xs, us = chain.rk4_held(x, u, zero, dt, steps)  # classical RK4, no force
    x, u = xs[-1], us[-1]
    assert abs(u[1]) > 1.0  # still spinning
    assert abs(energy(x, u) - e0) <= ENERGY_RTOL * abs(e0)


def _central_differences(chain, fn, x, u, F, h=1e-6):
    cols = []
    for block in range(3):
        for e in np.eye(chain.nv) * h:
            plus = [[x + e, u, F], [x, u + e, F], [x, u, F + e]][block]
            minus = [[x - e, u, F], [x, u - e, F], [x, u, F - e]][block]
            cols.append((fn(*plus) - fn(*minus)) / (2 * h))
    return np.array(cols).T


def test_the_forward_derivatives_match_central_differences(case):
    _, chain = case
    x, u, F = (a[0] for a in states(chain, n=1, seed=SEED + 1))
    numeric = _central_differences(chain, chain.forward_dynamics, x, u, F)
    analytic = np.hstack(chain.forward_dynamics_derivatives(x, u, F))
    assert np.max(np.abs(analytic - numeric)) <= DERIVATIVE_RTOL * np.max(np.abs(numeric))


def test_the_inverse_derivatives_match_central_differences(case):
    """With a dependent quaternion ball too: the closure frames' derivatives are Pinocchio's LOCAL
    ones, rotated (its LOCAL_WORLD_ALIGNED ones are wrong on a JointModelSpherical in 4.1)."""
    _, chain = case
    x, u, F = (a[0] for a in states(chain, n=1, seed=SEED + 1))
    numeric = _central_differences(chain, chain.inverse_dynamics, x, u, F)
    analytic = np.hstack(chain.inverse_dynamics_derivatives(x, u, F))
    assert np.max(np.abs(analytic - numeric)) <= DERIVATIVE_RTOL * np.max(np.abs(numeric))


def test_a_shared_motion_no_ball_carries_as_a_constant_axis_is_refused_saying_why(case, monkeypatch):
    """No involved ball keeps its share's axis at the second pose (forced here): refused, and why."""
    path, _ = case
    monkeypatch.setattr(mobility, "_same_axis", lambda w1, w2: False)
    with pytest.raises(DescriptionError) as caught:
        ppm_pin.load(path)
    text = str(caught.value)
    assert "shared by the ball joints ['ball_a', 'ball_b']" in text
    assert "none of them turns about an axis constant in its own child frame" in text
    assert "give the spin a joint of its own" in text
