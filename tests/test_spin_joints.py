"""A rod on a ball joint whose spin is idle, loaded as shipped (MJCF ``type="ball"``, YAML ``SPHERICAL``).

The crank-rod-slider of tests/mechanisms/ballrod.* with its three revolute joints at the crank end
replaced by one ball joint (the rod's end is point-closed to the slider, the other "ball").
Independent routes: ``pin.constraintDynamics`` on the *original* ball-joint tree (quaternion
coordinates, Pinocchio rigid constraints built from the file's closure) at the same physical
state as the rewritten ZYX model: kinetic energy, the rod's world angular acceleration and the
rod end's world acceleration, the slider's and the crank's accelerations (the ball is rewritten
as three revolute joints ``ball_z``, ``ball_y``, ``ball_x``, the last the spin). Energy is
conserved in open-loop simulation (RK4) with the rod spinning; the analytical derivatives of
the rewritten model match central differences.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import ppm_pin
from ppm_pin.description import read_description
from ppm_pin.errors import DescriptionError, IdleSpinError, SingularConfigurationError
from ppm_pin.models import ClosedChainModel
from ppm_pin.models.pinocchio_constraints import _PROXIMAL_SETTINGS, pinocchio_constraints
from ppm_pin.models.spin_joints import _ball_from_zyx, _zyx_from_ball

from .mechanisms import generate

HERE = Path(__file__).parent / "mechanisms"
SEED = 20240611
KKT_RTOL = 1e-9  # null-space reduction of the ZYX tree vs Pinocchio's KKT on the quaternion tree
ENERGY_RTOL = 1e-7  # RK4 at 1 ms over 0.2 s: the drift is O(dt^4)
N_STATES = 6
WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def ball_mjcf(tmp_path: Path) -> Path:
    """ballrod.xml with the three revolute joints at the crank end as one MJCF ball joint."""
    root = etree.fromstring((HERE / "ballrod.xml").read_bytes())
    ball_a = root.find(".//body[@name='ball_a']")
    rod = ball_a.find(".//body[@name='rod']")
    rod.set("pos", ball_a.get("pos"))
    rod.attrib.pop("euler", None)
    rod.find("joint").attrib.update({"name": "ball", "type": "ball"})
    rod.find("joint").attrib.pop("axis")
    ball_a.getparent().replace(ball_a, rod)
    path = tmp_path / "ballrod_ball.xml"
    path.write_bytes(etree.tostring(root))
    return path


def ball_yaml(tmp_path: Path) -> Path:
    """The same as a Gepetto-style URDF + robot.yaml, the rod joint declared SPHERICAL."""
    m = {mech.name: mech for mech in generate.MECHANISMS}["ballrod"]
    bodies = [b for b in m.bodies if b.name not in ("ball_a", "ball_b")]
    bodies = [
        generate.dataclasses.replace(b, parent="crank", joint="ball", origin=(0.08, 0, 0), angle=0.0)
        if b.name == "rod"
        else b
        for b in bodies
    ]
    urdf, yaml = generate.urdf_yaml(generate.dataclasses.replace(m, bodies=tuple(bodies)))
    (tmp_path / "robot.urdf").write_text(urdf)
    (tmp_path / "robot.yaml").write_text(yaml + "joint_name: ['ball']\njoint_type: ['SPHERICAL']\n")
    return tmp_path / "robot.urdf"


@pytest.fixture(scope="module", params=["mjcf", "urdf+yaml"])
def case(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(request.param.replace("+", "_"))
    path = ball_mjcf(folder) if request.param == "mjcf" else ball_yaml(folder)
    return path, ppm_pin.load(path)


PROXIMAL = pin.ProximalSettings(*_PROXIMAL_SETTINGS)
"""Pinocchio's proximal KKT settings (mu = 1e-10: the redundant rows of a planar loop)."""


def rigid_constraints(model: pin.Model, closures) -> pin.StdVec_RigidConstraintModel:
    """Pinocchio rigid constraints of point and weld closures, built here from the closures' links and
    placements (``CONTACT_3D`` / ``CONTACT_6D`` between the two placements, LOCAL frame)."""
    cms = pin.StdVec_RigidConstraintModel()
    for c in closures:
        assert c.type in ("point", "weld"), c.type
        ends = []
        for link, xyz, rpy in (
            (c.parent_link, c.parent_xyz, c.parent_rpy),
            (c.child_link, c.child_xyz, c.child_rpy),
        ):
            frame = model.frames[model.getFrameId(link)]
            local = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, dtype=float))
            ends += [frame.parentJoint, frame.placement * local]
        contact = pin.ContactType.CONTACT_3D if c.type == "point" else pin.ContactType.CONTACT_6D
        cms.append(pin.RigidConstraintModel(contact, model, *ends, pin.ReferenceFrame.LOCAL))
    return cms


def original_tree(path: Path):
    """The file's own tree (a quaternion ball joint) and Pinocchio rigid constraints of its closure."""
    desc = read_description(path)
    model = pin.Model(desc.model)
    cms = rigid_constraints(model, desc.closures)
    assert len(cms) == 1
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    return model, data, cms, cds


def to_original(chain, model, q_new, v_new):
    """The physical state of the rewritten tree in the original tree's coordinates."""
    (spin,) = chain.spin_joints
    q, v = np.zeros(model.nq), np.zeros(model.nv)
    for j in range(1, model.njoints):
        a = model.joints[j]
        if model.names[j] == spin.name:
            angles, rates = ball_angles(chain, q_new, v_new)
            q[a.idx_q : a.idx_q + 4] = spin.ball_configuration(angles)
            v[a.idx_v : a.idx_v + 3] = spin.ball_velocity(angles, rates)
        else:
            b = chain.model.joints[chain.model.getJointId(model.names[j])]
            q[a.idx_q : a.idx_q + a.nq] = q_new[b.idx_q : b.idx_q + b.nq]
            v[a.idx_v : a.idx_v + a.nv] = v_new[b.idx_v : b.idx_v + b.nv]
    return q, v


def ball_angles(chain, q_new, v_new):
    """Angles (z, y, x) [rad] and rates [rad/s] of the three revolute joints replacing the ball."""
    ids = [chain.model.getJointId(n) for n in chain.spin_joints[0].joints]
    iq = [chain.model.joints[i].idx_q for i in ids]
    iv = [chain.model.joints[i].idx_v for i in ids]
    return q_new[iq], v_new[iv]


def states(chain, n=N_STATES, seed=SEED):
    rng = np.random.default_rng(seed)
    x0 = chain.reference_coordinates()
    x = x0 + rng.uniform(-0.3, 0.3, (n, chain.nq))
    return x, rng.uniform(-2.0, 2.0, (n, chain.nv)), rng.uniform(-0.5, 0.5, (n, chain.nv))


def test_the_ball_spin_is_an_idle_coordinate(case):
    _, chain = case
    mob = chain.mobility
    assert (mob.tree_dof, mob.rank, mob.mobility) == (5, 3, 2)
    assert mob.actuated_joints == ("crank_joint",) and mob.idle_joints == ("ball_x",)
    assert mob.dependent_joints == ("ball_z", "ball_y", "slide")
    assert [s.name for s in chain.spin_joints] == ["ball"]
    kinds = [
        chain.model.joints[chain.model.getJointId(n)].shortname() for n in ("ball_z", "ball_y", "ball_x")
    ]
    assert kinds == ["JointModelRZ", "JointModelRY", "JointModelRX"]
    assert not chain.model.existJointName("ball") and chain.model.existFrame("ball")
    # the spin axis is the rod's own axis (x of the rod body: its end is at (0.3, 0, 0))
    np.testing.assert_allclose(np.abs(chain.spin_joints[0].axis), [1.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(chain.reference_coordinates()[1], 0.0, atol=1e-12)  # reference at zero angles


def test_the_zyx_map_round_trips():
    rng = np.random.default_rng(SEED)
    for _ in range(5):
        axis = rng.normal(size=3)
        rotation = pin.rpy.rpyToMatrix(*rng.uniform(-1, 1, 3))
        angles = rng.uniform(-1.2, 1.2, 3)
        quat = _ball_from_zyx(angles, axis, rotation)
        np.testing.assert_allclose(_zyx_from_ball(quat, axis, rotation), angles, atol=1e-12)


def test_reduced_dynamics_equal_constraint_dynamics_on_the_original_ball_tree(case):
    path, chain = case
    model, data, cms, cds = original_tree(path)
    rod_end = model.getFrameId("rod_end_a") if model.existFrame("rod_end_a") else None
    rod = model.getFrameId("rod")
    slide = model.joints[model.getJointId("slide")].idx_v
    crank = model.joints[model.getJointId("crank_joint")].idx_v
    for x, u, F in zip(*states(chain)):
        q_new, v_new = chain.full_state(x, u)
        q, v = to_original(chain, model, q_new, v_new)
        assert np.max(np.abs(pin.difference(model, q, q))) == 0.0
        # the same physical state: closed, the same kinetic energy
        np.testing.assert_allclose(
            chain.kinetic_energy(x, u), pin.computeKineticEnergy(model, data, q, v), rtol=KKT_RTOL
        )
        # forward dynamics: reduced (M, C) of the ZYX tree vs KKT on the quaternion tree
        M, C = chain.dynamics(x, u)
        qdd = np.linalg.solve(M, F - C)
        tau = np.zeros(model.nv)
        tau[crank] = F[0]
        # F[1] on the spin angle, zero on the other two ZYX angles: the ball torque tau_C with
        # S_C^T tau_C = (0, 0, F[1]), S_C the ZYX joint's angular motion subspace in the child frame C
        (spin,) = chain.spin_joints
        angles, _ = ball_angles(chain, q_new, v_new)
        S_C = np.column_stack([spin.ball_velocity(angles, e) for e in np.eye(3)])
        ball = model.joints[model.getJointId("ball")].idx_v
        tau[ball : ball + 3] = np.linalg.solve(S_C.T, [0.0, 0.0, F[1]])
        a = pin.constraintDynamics(model, data, q, v, tau, cms, cds, PROXIMAL)
        np.testing.assert_allclose(qdd[0], a[crank], rtol=KKT_RTOL, atol=1e-12)
        # the rewritten tree's full acceleration, from its own constraintDynamics (point closure)
        tau_new = np.zeros(chain.model.nv)
        tau_new[chain.independent_velocity_indices] = F
        d_new = chain.model.createData()
        cms_new, cds_new, prox, _ = pinocchio_constraints(chain)
        pin.initConstraintDynamics(chain.model, d_new, cms_new, cds_new)
        a_new = pin.constraintDynamics(chain.model, d_new, q_new, v_new, tau_new, cms_new, cds_new, prox)
        np.testing.assert_allclose(a_new[chain.independent_velocity_indices], qdd, rtol=KKT_RTOL, atol=1e-12)
        np.testing.assert_allclose(
            a_new[chain.model.joints[chain.model.getJointId("slide")].idx_v],
            a[slide],
            rtol=KKT_RTOL,
            atol=1e-12,
        )
        pin.forwardKinematics(chain.model, d_new, q_new, v_new, a_new)
        pin.forwardKinematics(model, data, q, v, a)
        frames = [rod] + ([rod_end] if rod_end is not None else [])
        for f in frames:
            f_new = chain.model.getFrameId(model.frames[f].name)
            w_new = pin.getFrameAcceleration(chain.model, d_new, f_new, WORLD)
            w_old = pin.getFrameAcceleration(model, data, f, WORLD)
            scale = max(np.max(np.abs(w_old.vector)), 1.0)
            np.testing.assert_allclose(w_new.vector, w_old.vector, rtol=0, atol=KKT_RTOL * scale)
            p_new = pin.updateFramePlacement(chain.model, d_new, f_new).translation
            np.testing.assert_allclose(
                p_new, pin.updateFramePlacement(model, data, f).translation, atol=1e-12
            )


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


def test_a_ball_tree_built_directly_says_how_to_load_it(tmp_path):
    desc = read_description(ball_mjcf(tmp_path))
    chain = ClosedChainModel(desc.model, desc.closures, ["crank_joint"], q_reference=desc.q_reference)
    with pytest.raises(
        IdleSpinError, match=r"ball joint 'ball' free to spin .*ppm_pin.load\) rewrites it as three"
    ):
        _ = chain.mobility


def test_near_the_gimbal_singularity_the_model_raises(tmp_path):
    """The middle angle ``ball_y`` at 90 degrees (the rod tilted 90 degrees inside the ball): K_D loses rank.

    The crank-rod-slider cannot reach that tilt while closed, so the Jacobian is checked at the
    tilted (unclosed) full state, where the singularity lives in the coordinates alone.
    """
    chain = ppm_pin.load(ball_mjcf(tmp_path))
    q, v = chain.full_state(chain.reference_coordinates(), np.zeros(chain.nv))
    middle = chain.model.joints[chain.model.getJointId("ball_y")]
    for tilt, singular in ((0.5, False), (np.pi / 2 - 1e-5, True)):
        qt = q.copy()
        qt[middle.idx_q] = tilt
        if singular:
            with pytest.raises(SingularConfigurationError, match="singular configuration"):
                chain.dynamics_from_full_state(qt, v)
        else:
            chain.dynamics_from_full_state(qt, v)


def test_a_free_motion_that_is_not_one_spin_is_still_refused(tmp_path):
    """A second ball joint carrying a body off the loop: three free coordinates, not one ball's spin."""
    root = etree.fromstring(ball_mjcf(tmp_path).read_bytes())
    rod = root.find(".//body[@name='rod']")
    inner = etree.SubElement(rod, "body", name="rod_tip", pos="0.15 0 0")
    etree.SubElement(inner, "joint", name="ball_2", type="ball")
    etree.SubElement(inner, "inertial", pos="0 0 0", mass="0.01", diaginertia="1e-6 1e-6 1e-6")
    path = tmp_path / "two_balls.xml"
    path.write_bytes(etree.tostring(root))
    with pytest.raises(
        DescriptionError, match=r"\['ball', 'ball_2'\] free .* not the spin of one ball joint"
    ):
        ppm_pin.load(path)


def test_the_derivatives_of_the_rewritten_model_match_central_differences(case):
    _, chain = case
    x, u, F = (a[0] for a in states(chain, n=1, seed=SEED + 1))
    dx, du, dF = chain.forward_dynamics_derivatives(x, u, F)
    h = 1e-6
    cols = []
    for block in range(3):
        for e in np.eye(chain.nv) * h:
            args = [[x + e, u, F], [x, u + e, F], [x, u, F + e]][block]
            back = [[x - e, u, F], [x, u - e, F], [x, u, F - e]][block]
            cols.append((chain.forward_dynamics(*args) - chain.forward_dynamics(*back)) / (2 * h))
    numeric = np.array(cols).T
    analytic = np.hstack([dx, du, dF])
    assert np.max(np.abs(analytic - numeric)) <= 1e-6 * np.max(np.abs(numeric))
