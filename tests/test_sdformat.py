"""The SDFormat reader (:mod:`ppm_pin.description.sdformat`) on files of our own and on example-robot-data's
Cassie.

* Our mechanisms (tests/mechanisms/generate.py writes them in SDFormat 1.6 and 1.7 from the specs the
  other formats are written from) give the same tree and the same closures as their URDF+ files, and
  the two pose conventions give the same frames.
* The 1.6 / 1.7 pose semantics on a small file, against placements computed by hand.
* The independent check: the forward dynamics of the loaded model equal Pinocchio's own constrained
  dynamics, built from the file's closures (``pin.constraintDynamics`` on the constraint models of
  :func:`ppm_pin.models.pinocchio_constraints.pinocchio_constraints`) with the gearbox rows appended
  to Pinocchio's KKT system when the file has gearboxes, on random closed states with velocities.
* Universal joints (``rusr``, ``rurur``, ``rurur_swapped`` of generate.py: one mechanism with its
  universal joints in the tree and closing the loop): the axis order and frames against rotations
  computed by hand, limits per axis, the closure a universal joint becomes, its four constraints kept
  at closed states, the mobility against Grübler's count, and the same dynamics from all three files.
* Every Cassie variant loads as shipped, closed at its reference configuration.
* Each refused element gives a DescriptionError naming it and its line.
"""

from __future__ import annotations

import types

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.description.example_robots import _robots_dir
from ppm_pin.description.reader import detect_format, read_description
from ppm_pin.description.sdformat import _read_sdformat
from ppm_pin.errors import DescriptionError
from ppm_pin.models.pinocchio_constraints import pinocchio_constraints

from .mechanisms import generate
from .oracle import Oracle

HERE = generate.HERE
SEED = 20250611
N_STATES = 3
PLACEMENT_ATOL = 1e-12
"""Frames and closure placements of two readings of one mechanism [m, -] (measured <= 2e-15)."""
FORWARD_RTOL = 1e-9
"""Forward dynamics vs Pinocchio's KKT solve, relative to the largest acceleration (proximal
constraintDynamics, mu = 1e-10)."""
STEP = 0.05
"""Largest step of each independent coordinate from the reference in the random states [rad, m]."""
CASSIE_STEP = 2e-3
"""The same on Cassie: its loops are planar but for rounding-level tilts of the hinge axes in the files
(e.g. 8e-4 rad on the knee-shin joint of cassie.sdf), which leaves the closure Jacobian nearly singular
(smallest scaled singular value 1.2e-3 at the reference, the singularity threshold 1e-3; larger steps
cross it)."""
MASSLESS_STANDIN = pin.Inertia(1.0, np.zeros(3), np.eye(3))
"""The inertia [kg, kg m^2] a massless joint gets for reading the drift (any nonsingular one does)."""
CLOSED_ATOL = 1e-10
"""Closure residual [m, rad] of the reference configuration the model keeps."""

SDF_NAMES = [m.name for m in generate.SDF_MECHANISMS]
CASSIE_FILES = (
    "cassie.sdf",
    "cassie_v2.sdf",
    "cassie_wo_gearbox_spring.sdf",
    "cassie_reduced.sdf",
    "cassie_simple.sdf",
)
_MOTORS = ("roll-op", "yaw-op", "pitch-op", "knee-op", "foot-op")
CASSIE_ACTUATED = {
    # The five motors of each leg. In cassie_reduced and cassie_simple the plantar rod's hinge is
    # tilted 5.7 deg from the other foot hinges, so the plantar loop (R-R-R plus a ball) is rigid and
    # the foot is not a degree of freedom: four motors per leg, the rest chosen by the mobility analysis.
    "cassie.sdf": _MOTORS,
    "cassie_v2.sdf": _MOTORS,
    "cassie_wo_gearbox_spring.sdf": _MOTORS,
    "cassie_reduced.sdf": _MOTORS[:4],
    "cassie_simple.sdf": _MOTORS[:4],
}


def sdf_path(name: str, version: str = "16"):
    return HERE / f"{name}_sdf{version}.sdf"


def cassie_path(name: str):
    return _robots_dir() / "cassie_description" / "robots" / name


def actuated_of(name: str) -> list[str]:
    if name in CASSIE_ACTUATED:
        return [f"{side}-{joint}" for side in ("left", "right") for joint in CASSIE_ACTUATED[name]]
    return list({m.name: m for m in generate.SDF_MECHANISMS}[name].actuated)


def frame_placements(desc) -> dict[str, pin.SE3]:
    model = desc.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, desc.q_reference)
    return {model.frames[i].name: data.oMf[i] for i in range(model.nframes)}


# ----------------------------------------------------------------------------------- our own files
@pytest.mark.parametrize("name", SDF_NAMES)
def test_both_pose_conventions_give_the_same_frames(name):
    """1.6 (poses in the model frame, axes with use_parent_model_frame) and 1.7 (poses relative_to the
    parent link, axes expressed_in a link) of one mechanism: the same joints, frames and closures."""
    a, b = _read_sdformat(sdf_path(name, "16")), _read_sdformat(sdf_path(name, "17"))
    assert list(a.model.names) == list(b.model.names)
    assert [type(j).__name__ for j in a.model.joints] == [type(j).__name__ for j in b.model.joints]
    fa, fb = frame_placements(a), frame_placements(b)
    assert fa.keys() == fb.keys()
    for key in fa:
        np.testing.assert_allclose(fa[key].homogeneous, fb[key].homogeneous, atol=PLACEMENT_ATOL, err_msg=key)
    assert a.closures == b.closures or all(
        ca.name == cb.name and ca.type == cb.type for ca, cb in zip(a.closures, b.closures)
    )
    assert a.couplings == b.couplings


@pytest.mark.parametrize("name", [n for n in SDF_NAMES if (HERE / f"{n}_urdfplus.urdf").exists()])
def test_closures_equal_the_urdf_plus_files(name):
    """The joints off the spanning tree are the URDF+ file's loops: same kind, links and placements."""
    mech = {m.name: m for m in generate.SDF_MECHANISMS}[name]
    sdf = _read_sdformat(sdf_path(name))
    urdf = read_description(HERE / f"{name}_urdfplus.urdf", floating_base=mech.floating)
    assert sdf.model.nv == urdf.model.nv
    assert [c.name for c in sdf.closures] == [c.name for c in urdf.closures]
    for c_sdf, c_urdf in zip(sdf.closures, urdf.closures):
        assert (c_sdf.type, c_sdf.parent_link, c_sdf.child_link) == (
            c_urdf.type,
            c_urdf.parent_link,
            c_urdf.child_link,
        )
        for field in ("parent_xyz", "child_xyz"):
            np.testing.assert_allclose(
                getattr(c_sdf, field), getattr(c_urdf, field), atol=1e-12, err_msg=field
            )
        if c_sdf.type == "axis":
            R = pin.rpy.rpyToMatrix(np.array(c_sdf.parent_rpy))
            np.testing.assert_allclose(R @ np.array(c_sdf.axis), c_urdf.axis, atol=1e-12)


def test_a_gearbox_becomes_a_coupling():
    """``theta_crank = -0.25 theta_rotor`` (the spec's theta_2 = -ratio theta_1, both from the frame link)."""
    desc = _read_sdformat(sdf_path("geared_fourbar"))
    (coupling,) = desc.couplings
    assert (coupling.name, coupling.joint, coupling.reference_joint) == (
        "crank_gear",
        "crank_joint",
        "rotor_joint",
    )
    assert coupling.ratio == pytest.approx(-0.25, abs=1e-15)


# ------------------------------------------------------------------------------- pose semantics
_POSE_FILE = """<sdf version="{version}"><model name="m">
  <link name="a"><pose>0 0 1 0 0 1.5707963267948966</pose></link>
  <link name="b"><pose{rel}>0.5 0 0 0 0 0</pose></link>
  <joint name="j" type="revolute"><parent>a</parent><child>b</child><pose>0 0.2 0 0 0 0</pose>
    <axis><xyz{expressed}>1 0 0</xyz>{model_frame}</axis></joint>
  <joint name="ground" type="fixed"><parent>world</parent><child>a</child></joint>
</model></sdf>"""


@pytest.mark.parametrize(
    "version, rel, expressed, model_frame, b_origin, axis",
    [
        # 1.6: b's pose in the model frame; the joint frame is b's frame moved 0.2 along b's y.
        ("1.6", "", "", "", (0.5, 0.0, 0.0), (1.0, 0.0, 0.0)),
        (
            "1.6",
            "",
            "",
            "<use_parent_model_frame>1</use_parent_model_frame>",
            (0.5, 0.0, 0.0),
            (1.0, 0.0, 0.0),
        ),
        # 1.7: b's pose relative to a (a turned 90 deg about z at height 1): b at (0, 0.5, 1), turned too;
        # the axis in the joint frame (turned) is the model's y; expressed in __model__ it stays x.
        ("1.7", ' relative_to="a"', "", "", (0.0, 0.5, 1.0), (0.0, 1.0, 0.0)),
        ("1.7", ' relative_to="a"', ' expressed_in="__model__"', "", (0.0, 0.5, 1.0), (1.0, 0.0, 0.0)),
        ("1.7", "", ' expressed_in="a"', "", (0.5, 0.0, 0.0), (0.0, 1.0, 0.0)),
    ],
)
def test_poses_follow_the_version_semantics(version, rel, expressed, model_frame, b_origin, axis):
    text = _POSE_FILE.format(version=version, rel=rel, expressed=expressed, model_frame=model_frame)
    desc = _read_sdformat(text)
    frames = frame_placements(desc)
    np.testing.assert_allclose(frames["b"].translation, b_origin, atol=1e-15)
    turned = rel != ""
    R_b = pin.rpy.rpyToMatrix(0.0, 0.0, np.pi / 2) if turned else np.eye(3)
    np.testing.assert_allclose(frames["b"].rotation, R_b, atol=1e-15)
    joint_origin = np.array(b_origin) + R_b @ np.array([0.0, 0.2, 0.0])  # joint pose relative to the child
    np.testing.assert_allclose(frames["j"].translation, joint_origin, atol=1e-15)
    model = desc.model
    data = model.createData()
    jid = model.getJointId("j")
    pin.computeJointJacobians(model, data, desc.q_reference)
    jacobian = np.asarray(pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)).reshape(
        6, model.nv
    )
    column = jacobian[:, model.joints[jid].idx_v]
    np.testing.assert_allclose(column[3:], axis, atol=1e-15)


# ------------------------------------------------------------------------------ universal joints
_UNIVERSAL_FILE = """<sdf version="{version}"><model name="m">
  <link name="a"><pose>0.1 0 1 0 0 0.4</pose></link>
  <link name="b"><pose{rel}>0.5 0 0 0.3 0 0</pose></link>
  <joint name="u" type="{type}"><parent>a</parent><child>b</child><pose>0 0.2 0 0 0 0</pose>
    <axis><xyz{e1}>1 0 0</xyz>{m1}</axis><axis2><xyz{e2}>0.3 0.6 0.8</xyz></axis2></joint>
  <joint name="ground" type="fixed"><parent>world</parent><child>{grounded}</child></joint>
</model></sdf>"""
_MODEL_FRAME_AXIS = "<use_parent_model_frame>1</use_parent_model_frame>"
UNIVERSAL_Q = {"u_axis": 0.7, "u_axis2": -1.1}
"""The two joints' angles [rad] of the hand-computed rotation."""
KINEMATICS_ATOL = 1e-14
"""Poses of a two-link file against rotations composed by hand [m, -] (measured 3.3e-16)."""
AXIS_ATOL = 1e-15
"""Axes and closure placements read from generate.py's files against its specs [m, -]."""


def _rotation(axis, angle: float) -> np.ndarray:
    return pin.exp3(angle * np.asarray(axis, dtype=float) / np.linalg.norm(axis))


@pytest.mark.parametrize(
    "version, jtype, rel, e1, m1, e2, frame1, frame2, grounded",
    [
        # 1.6: both axes in the joint frame (b's orientation), or the first in the model frame.
        ("1.6", "universal", "", "", "", "", "joint", "joint", "a"),
        ("1.6", "universal", "", "", _MODEL_FRAME_AXIS, "", "model", "joint", "a"),
        # 1.7: b relative to a; axes in the joint frame, in a, in the model frame, in b.
        ("1.7", "universal", ' relative_to="a"', ' expressed_in="a"', "", "", "a", "joint", "a"),
        ("1.7", "revolute2", ' relative_to="a"', ' expressed_in="__model__"', "", ' expressed_in="b"', "model", "b", "a"),
        # The child welded to the world: the tree runs b -> a, the joints in the other order.
        ("1.7", "universal", ' relative_to="a"', ' expressed_in="a"', "", "", "a", "joint", "b"),
    ],
)  # fmt: skip
def test_universal_joint_turns_about_axis_then_axis2(
    version, jtype, rel, e1, m1, e2, frame1, frame2, grounded
):
    """``R_b(q) = R(axis, q1) R(axis2, q2) R_b(0)`` (axes as world vectors at the file's configuration,
    each from the frame its version and elements say), the joint point fixed: composed by hand, and
    not the other order."""
    text = _UNIVERSAL_FILE.format(
        version=version, type=jtype, rel=rel, e1=e1, m1=m1, e2=e2, grounded=grounded
    )
    desc = _read_sdformat(text)
    model = desc.model
    assert [model.names[j] for j in range(1, model.njoints)] == (
        ["u_axis", "u_axis2"] if grounded == "a" else ["u_axis2", "u_axis"]
    )
    R_a = pin.rpy.rpyToMatrix(0.0, 0.0, 0.4)
    R_b = R_a @ pin.rpy.rpyToMatrix(0.3, 0.0, 0.0) if rel else pin.rpy.rpyToMatrix(0.3, 0.0, 0.0)
    p_a = np.array([0.1, 0.0, 1.0])
    p_b = p_a + R_a @ np.array([0.5, 0.0, 0.0]) if rel else np.array([0.5, 0.0, 0.0])
    p_joint = p_b + R_b @ np.array([0.0, 0.2, 0.0])
    frame_rotation = {"joint": R_b, "model": np.eye(3), "a": R_a, "b": R_b}
    a1 = frame_rotation[frame1] @ np.array([1.0, 0.0, 0.0])
    a2 = frame_rotation[frame2] @ np.array([0.3, 0.6, 0.8])
    turn = _rotation(a1, UNIVERSAL_Q["u_axis"]) @ _rotation(a2, UNIVERSAL_Q["u_axis2"])
    other_order = _rotation(a2, UNIVERSAL_Q["u_axis2"]) @ _rotation(a1, UNIVERSAL_Q["u_axis"])
    assert np.abs(turn - other_order).max() > 0.1  # the test tells the two orders apart
    q = desc.q_reference.copy()
    for name, value in UNIVERSAL_Q.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    X_a, X_b = (data.oMf[model.getFrameId(n)].copy() for n in ("a", "b"))
    if grounded == "a":  # a stays; b turns about the joint point
        expected_R, expected_p = turn @ R_b, p_joint + turn @ (p_b - p_joint)
        moving = X_b
    else:  # b stays; a turns the other way, so that b relative to a is the same
        expected_R, expected_p = turn.T @ R_a, p_joint + turn.T @ (p_a - p_joint)
        moving = X_a
    np.testing.assert_allclose(moving.rotation, expected_R, rtol=0.0, atol=KINEMATICS_ATOL)
    np.testing.assert_allclose(moving.translation, expected_p, rtol=0.0, atol=KINEMATICS_ATOL)
    np.testing.assert_allclose(
        (X_a.inverse() * X_b).rotation, R_a.T @ turn @ R_b, rtol=0.0, atol=KINEMATICS_ATOL
    )


def _universal_joints(mechanism: generate.Mechanism) -> list[tuple]:
    """``(joint, parent body, point in it, axis in it, child body, point in it, axis2 in it)`` of each
    universal joint of a generate.py mechanism, tree or closure (its frames are parallel at zero)."""
    out = []
    for b in mechanism.bodies:
        if b.kind == "universal":
            out.append((b.joint, b.parent, b.origin, b.axis, b.name, (0.0, 0.0, 0.0), b.axis2))
    for c in mechanism.closures:
        if c.kind == "universal":
            out.append((c.name, c.body_a, c.xyz_a, c.axis, c.body_b, c.xyz_b, c.axis2))
    return out


UNIVERSAL_NAMES = ("rusr", "rurur", "rurur_swapped")
UNIVERSAL_MECHANISMS = {m.name: m for m in generate.SDF_MECHANISMS if m.name in UNIVERSAL_NAMES}
CLOSED_STATE_ATOL = 1e-10
"""A universal joint's point gap [m] and axis-angle cosine change [-] at assembled states (the
assembly's tolerance)."""
SAME_MECHANISM_RTOL = 1e-9
"""Forward dynamics of the three files of one mechanism, relative to the largest acceleration."""


def test_universal_limits_reach_each_axis_and_the_cross_is_massless():
    """A tree universal joint: ``<axis>``'s limit on ``cross_axis``, ``<axis2>``'s on ``cross_axis2``
    (generate.UNIVERSAL_LIMITS); the first joint carries no body, the second the coupler."""
    model = _read_sdformat(sdf_path("rusr", "17")).model
    first, second = model.getJointId("cross_axis"), model.getJointId("cross_axis2")
    assert model.parents[second] == first
    limits = [
        (model.lowerPositionLimit[model.joints[j].idx_q], model.upperPositionLimit[model.joints[j].idx_q])
        for j in (first, second)
    ]
    assert limits == [(-1.5, 1.25), (-2.0, 2.5)]
    assert model.inertias[first].mass == 0.0
    assert model.inertias[second].mass == pytest.approx(0.5, abs=1e-15)


@pytest.mark.parametrize("version", ["16", "17"])
@pytest.mark.parametrize(
    "name, joint, parent, joint_axis, child, closure_axis",
    [
        # rurur: socket (knuckle -> rocker) closes the loop: its first axis u3 a tree joint on the knuckle.
        ("rurur", "socket", "roll", "u3", "rocker", (1.0, 0.0, 0.0)),
        # rurur_swapped: cross (crank -> coupler) closes it: z on the crank, the closure about u2.
        ("rurur_swapped", "cross", "crank_joint", (0.0, 0.0, 1.0), "coupler", "u2"),
    ],
)
def test_a_universal_joint_closing_a_loop_is_a_tree_axis_and_an_axis_closure(
    version, name, joint, parent, joint_axis, child, closure_axis
):
    """The first axis a massless revolute joint ``<joint>_axis`` on the parent link (at the joint frame);
    an ``axis`` closure named after the joint from that joint's frame to the child, about ``<axis2>``."""
    mech = UNIVERSAL_MECHANISMS[name]
    (spec,) = [u for u in _universal_joints(mech) if u[0] == joint]
    axes = {"u3": spec[3], "u2": spec[6]}
    joint_axis, closure_axis = (
        axes.get(a, a) if isinstance(a, str) else a for a in (joint_axis, closure_axis)
    )
    desc = _read_sdformat(sdf_path(name, version))
    model = desc.model
    (closure,) = desc.closures
    assert (closure.name, closure.type, closure.parent_link, closure.child_link) == (
        joint,
        "axis",
        f"{joint}_axis",
        child,
    )
    np.testing.assert_allclose(closure.axis, closure_axis, rtol=0.0, atol=AXIS_ATOL)
    np.testing.assert_allclose(closure.parent_xyz, (0.0, 0.0, 0.0), rtol=0.0, atol=AXIS_ATOL)
    np.testing.assert_allclose(closure.child_xyz, spec[5], rtol=0.0, atol=AXIS_ATOL)
    jid = model.getJointId(f"{joint}_axis")
    assert model.parents[jid] == model.getJointId(parent)
    assert not model.existJointName(f"{joint}_axis2")
    assert model.inertias[jid].mass == 0.0 and not np.any(model.inertias[jid].inertia)
    data = model.createData()
    pin.computeJointJacobians(model, data, desc.q_reference)
    column = np.asarray(pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED))[
        :, model.joints[jid].idx_v
    ]
    np.testing.assert_allclose(
        column[3:], joint_axis, rtol=0.0, atol=AXIS_ATOL
    )  # frames parallel to the world's


@pytest.fixture(scope="module")
def universal_chains():
    return {name: load_case(name) for name in UNIVERSAL_NAMES}


@pytest.mark.parametrize("name", UNIVERSAL_NAMES)
def test_universal_joints_hold_their_four_constraints(universal_chains, name):
    """At assembled states near the reference, each universal joint's two points coincide and the
    angle between its axis (fixed in the parent) and axis2 (fixed in the child) keeps its value at the
    file's configuration (the two constraints beyond a ball's: 4 in all), on the tree or closing."""
    chain = universal_chains[name]
    model, data = chain.model, chain.model.createData()
    rng = np.random.default_rng(SEED)
    x0 = chain.reference_coordinates()
    joints = _universal_joints(UNIVERSAL_MECHANISMS[name])
    assert joints
    cosines = {u[0]: float(np.dot(u[3], u[6])) for u in joints}
    for _ in range(N_STATES):
        q = chain.assemble(chain.integrate(x0, rng.uniform(-STEP, STEP, chain.nv), 1.0))
        pin.framesForwardKinematics(model, data, q)
        for joint, parent, p_point, p_axis, child, c_point, c_axis in joints:
            X_p, X_c = (data.oMf[model.getFrameId(n, pin.FrameType.BODY)] for n in (parent, child))
            np.testing.assert_allclose(
                X_p.act(np.array(p_point)), X_c.act(np.array(c_point)), rtol=0.0, atol=CLOSED_STATE_ATOL
            )
            cosine = float((X_p.rotation @ p_axis) @ (X_c.rotation @ c_axis))
            assert abs(cosine - cosines[joint]) < CLOSED_STATE_ATOL, (joint, cosine)
        assert np.abs(q - chain.q_reference).max() > 1e-3  # the states move the joints


@pytest.mark.parametrize(
    "name, tree_dof, equations",
    [
        ("rusr", 4, 3),  # crank, cross (2), rocker; the ball: 3 equations
        ("rurur", 6, 5),  # crank, cross (2), roll, rocker, socket_axis; socket's axis closure: 5
        ("rurur_swapped", 6, 5),  # crank, rocker, socket (2), roll, cross_axis; cross's axis closure: 5
    ],
)
def test_universal_mobility_is_grueblers_count(name, tree_dof, equations):
    """Grübler for one loop, 6 (n - 1 - j) + sum f: RUSR 6 (4 - 1 - 4) + 7 = 1, R-U-R-U-R
    6 (5 - 1 - 5) + 7 = 1; the closure Jacobian's rank gives the same, with no redundant row, also
    when the file loads passive (no actuated joints: the one coordinate chosen by the analysis)."""
    actuated, passive = load_case(name), ppm_pin.load(sdf_path(name))
    for chain in (actuated, passive):
        mob = chain.mobility
        counts = (mob.tree_dof, mob.closure_equations, mob.rank, mob.mobility)
        assert counts == (tree_dof, equations, equations, 1)
    assert actuated.mobility.idle_joints == () and len(passive.mobility.idle_joints) == 1


def test_universal_on_the_tree_or_closing_gives_the_same_dynamics(universal_chains):
    """rusr, rurur and rurur_swapped are one mechanism (the ball of rusr is rurur's massless knuckle):
    the same forward dynamics in the crank angle at seeded states with velocities and forces."""
    rng = np.random.default_rng(SEED)
    chains = [universal_chains[n] for n in UNIVERSAL_NAMES]
    assert all(c.coordinates == ("crank_joint",) for c in chains)
    x0 = chains[0].reference_coordinates()
    for _ in range(N_STATES):
        x = chains[0].integrate(x0, rng.uniform(-STEP, STEP, 1), 1.0)
        u, F = rng.uniform(-1.0, 1.0, 1), rng.uniform(-1.0, 1.0, 1)
        accelerations = [c.forward_dynamics(x, u, F) for c in chains]
        ref = float(np.abs(accelerations[0]).max())
        for a in accelerations[1:]:
            np.testing.assert_allclose(a, accelerations[0], rtol=0.0, atol=SAME_MECHANISM_RTOL * ref)


# ----------------------------------------------------------------------------- independent check
def with_massless_bodies_weighted(model: pin.Model) -> pin.Model:
    """A copy of ``model`` whose joints carrying no mass (a universal joint's cross) carry MASSLESS_STANDIN.

    ``constraintDynamics`` factorises the tree's mass matrix, which such a joint makes singular (its
    accelerations come out NaN); the drift ``gamma`` it gives (``J a = -gamma``) is kinematics, the same
    for any inertia, so it is read on this copy."""
    out = model.copy()
    for jid in range(1, model.njoints):
        if model.inertias[jid].mass == 0.0:
            out.inertias[jid] = MASSLESS_STANDIN
    return out


def constrained_accelerations(chain, q, v, tau):
    """Pinocchio's constrained accelerations of the chain's closures and couplings: the KKT system of
    Pinocchio's mass matrix and bias forces, the constraint Jacobian and drift of Pinocchio's constraint
    models (``getConstraintsJacobian``; the drift read from ``constraintDynamics``, whose accelerations
    satisfy ``J a = -gamma``, on :func:`with_massless_bodies_weighted`'s copy), and the coupling rows
    ``e_j - r e_ref`` (no drift), solved exactly (least squares: planar loops have redundant rows). The
    proximal solution of ``constraintDynamics`` itself (mu = 1e-10) is returned when the model has no
    coupling and no massless joint, and agrees with that solve to FORWARD_RTOL; on Cassie's nearly
    singular loops it drifts from it by 1e-7 relative (1e-6 with 200 iterations)."""
    model = with_massless_bodies_weighted(chain.model)
    massless = any(a.mass == 0.0 for a in chain.model.inertias[1:])
    view = types.SimpleNamespace(
        couplings=(),
        model=model,
        closures=chain.closures,
        length_scale=chain.length_scale,
        data=model.createData(),
    )
    cms, cds, prox, _ = pinocchio_constraints(view)
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    a0 = pin.constraintDynamics(model, data, q, v, tau, cms, cds, prox)
    J = pin.getConstraintsJacobian(model, data, cms, cds)
    gamma = -J @ a0
    model = chain.model  # the file's inertias from here on
    data = model.createData()
    rows = []
    for c in chain.couplings:
        row = np.zeros(model.nv)
        row[model.joints[model.getJointId(c.joint)].idx_v] = 1.0
        row[model.joints[model.getJointId(c.reference_joint)].idx_v] -= c.ratio
        rows.append(row)
    A = np.vstack([J, *rows])
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.nonLinearEffects(model, data, q, v)
    n, m = model.nv, A.shape[0]
    kkt = np.block([[M, A.T], [A, np.zeros((m, m))]])
    rhs = np.concatenate([tau - h, -gamma, np.zeros(len(rows))])
    a = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n]
    return a, (None if chain.couplings or massless else a0)


def load_case(name: str):
    path = cassie_path(name) if name in CASSIE_ACTUATED else sdf_path(name)
    return ppm_pin.load(path, actuated=actuated_of(name))


@pytest.fixture(scope="module", params=[*SDF_NAMES, *CASSIE_FILES])
def case(request):
    return request.param, load_case(request.param)


def test_forward_dynamics_equal_pinocchio_constrained_dynamics(case):
    """On seeded closed states near the reference, with velocities and forces: ``forward_dynamics``
    equals Pinocchio's constrained accelerations (module docstring) on the independent coordinates."""
    name, chain = case
    oracle = Oracle(chain)
    rng = np.random.default_rng(SEED)
    x0 = chain.reference_coordinates()
    step = CASSIE_STEP if name in CASSIE_FILES else STEP
    for _ in range(N_STATES):
        x = chain.integrate(x0, rng.uniform(-step, step, chain.nv), 1.0)
        u, F = rng.uniform(-1.0, 1.0, chain.nv), rng.uniform(-1.0, 1.0, chain.nv)
        st = oracle.state(x, u)
        tau = np.zeros(chain.model.nv)
        tau[oracle.independent] = F
        a, proximal = constrained_accelerations(chain, st.q, st.v, tau + st.tau_p)
        ud = chain.forward_dynamics(x, u, F)
        ref = max(float(np.abs(a).max()), 1e-300)
        np.testing.assert_allclose(ud, a[oracle.independent], rtol=0.0, atol=FORWARD_RTOL * ref)
        if proximal is not None and name not in CASSIE_FILES:
            np.testing.assert_allclose(ud, proximal[oracle.independent], rtol=0.0, atol=FORWARD_RTOL * ref)


# ----------------------------------------------------------------------------------------- Cassie
@pytest.mark.parametrize(
    "name, nq, nv, closures, couplings, floating",
    [
        ("cassie.sdf", 41, 40, 6, 10, True),
        ("cassie_v2.sdf", 29, 28, 4, 0, True),
        ("cassie_wo_gearbox_spring.sdf", 23, 23, 4, 0, False),
        ("cassie_reduced.sdf", 23, 23, 4, 0, False),
        ("cassie_simple.sdf", 23, 23, 4, 0, False),
    ],
)
def test_cassie_loads_as_shipped(name, nq, nv, closures, couplings, floating):
    """Every example-robot-data Cassie: its tree, closures (ball -> point; cassie.sdf's knee-spring
    revolute -> axis), gearboxes, a free-flyer root when nothing ties it to the world; read as SDFormat
    by content, and closed at the model's reference configuration."""
    path = cassie_path(name)
    assert detect_format(path) == "sdformat"
    desc = read_description(path)
    assert (desc.model.nq, desc.model.nv, len(desc.closures), len(desc.couplings)) == (
        nq,
        nv,
        closures,
        couplings,
    )
    assert (desc.model.names[1] == "root_joint") == floating
    assert {c.type for c in desc.closures} == ({"point", "axis"} if name == "cassie.sdf" else {"point"})
    model = load_case(name)
    assert np.abs(model.closure_residual(model.assemble(model.reference_coordinates()))).max() < CLOSED_ATOL


# --------------------------------------------------------------------------------------- refusals
_MINIMAL = """<sdf version="{version}"><model name="m">
  <link name="a"/>{extra}
</model></sdf>"""


@pytest.mark.parametrize(
    "version, extra, words",
    [
        ("1.6", "<include><uri>model://x</uri></include>", ["<include>", "line 3"]),
        ("1.6", '<model name="inner"><link name="c"/></model>', ["<model>", "nested", "line 3"]),
        (
            "1.6",
            '<joint name="u" type="universal"><parent>world</parent><child>a</child><axis><xyz>1 0 0</xyz>'
            "</axis></joint>",
            ["'u'", "<axis2>"],
        ),
        (
            "1.7",
            '<joint name="u" type="universal"><parent>world</parent><child>a</child><axis><xyz>1 0 0</xyz>'
            '</axis><axis2><xyz expressed_in="__model__">-2 0 0</xyz></axis2></joint>',
            ["'u'", "parallel"],
        ),
        (
            "1.6",
            '<link name="u_axis2"/><joint name="u" type="universal"><parent>world</parent><child>a</child>'
            "<axis><xyz>1 0 0</xyz></axis><axis2><xyz>0 1 0</xyz></axis2></joint>",
            ["'u'", "'u_axis2'", "already"],
        ),
        (
            "1.6",
            '<joint name="j" type="revolute"><parent>world</parent><child>a</child><axis><xyz>1 0 0</xyz>'
            "</axis><axis2><xyz>0 1 0</xyz></axis2></joint>",
            ["'j'", "<axis2>", "universal"],
        ),
        ("1.6", '<joint name="s" type="screw"><parent>world</parent><child>a</child></joint>', ["screw"]),
        ("1.6", '<frame name="f"/>', ["<frame>", "1.7", "line 3"]),
        ("1.6", "<static>true</static>", ["static"]),
        ("1.6", "<actor name='x'/>", ["<actor>", "line 3"]),
        (
            "1.7",
            '<joint name="j" type="revolute"><parent>world</parent><child>a</child><axis><xyz>1 0 0</xyz>'
            "<use_parent_model_frame>1</use_parent_model_frame></axis></joint>",
            ["use_parent_model_frame", "1.7"],
        ),
        (
            "1.6",
            '<joint name="j" type="revolute"><parent>world</parent><child>b</child><axis><xyz>1 0 0</xyz></axis></joint>',
            ["'b'", "not a link"],
        ),
        ("1.5", "", ["1.5", "1.6"]),
    ],
)
def test_refused_elements_name_themselves(version, extra, words):
    with pytest.raises(DescriptionError) as info:
        _read_sdformat(_MINIMAL.format(version=version, extra="\n  " + extra))
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_a_loop_joint_with_a_damper_is_refused():
    """A damper on a joint left off the tree has no coordinate to act on: refused, naming the joint."""
    damper = "<dynamics><damping>0.1</damping></dynamics></axis>"
    text = (HERE / "fourbar_sdf16.sdf").read_text().replace("</limit></axis>", f"</limit>{damper}")
    knee = text.index('<joint name="knee"')
    text = text[:knee] + text[knee:].replace(
        "</axis>", damper, 1
    )  # every joint damped: the knee stays off the tree
    assert text.count("<damping>0.1</damping>") == 4
    with pytest.raises(DescriptionError, match="'knee' closes a loop.*damping"):
        _read_sdformat(text)


@pytest.mark.parametrize("damp_axis2", [False, True])
def test_a_universal_joint_closing_a_loop_keeps_its_first_axis_dynamics(damp_axis2):
    """Every axis of rurur damped (so file order decides, and socket closes the loop): socket's
    ``<axis>`` damper acts on its tree joint ``socket_axis``; an ``<axis2>`` damper is refused, naming
    the joint (no coordinate turns about axis2 there)."""
    damper = "<dynamics><damping>0.1</damping></dynamics>"
    text = (HERE / "rurur_sdf16.sdf").read_text()
    socket = text.index('<joint name="socket"')
    head, tail = text[:socket], text[socket:]
    head = head.replace("</axis>", f"{damper}</axis>").replace("</axis2>", f"{damper}</axis2>")
    tail = tail.replace("</axis>", f"{damper}</axis>")
    if damp_axis2:
        tail = tail.replace("</axis2>", f"{damper}</axis2>")
        with pytest.raises(DescriptionError, match=r"'socket' closes a loop.*<axis2><dynamics> damping"):
            _read_sdformat(head + tail)
        return
    desc = _read_sdformat(head + tail)
    assert [c.name for c in desc.closures] == ["socket"]
    assert desc.joint_dynamics["socket_axis"].damping == 0.1
    assert set(desc.joint_dynamics) == {
        "crank_joint",
        "cross_axis",
        "cross_axis2",
        "roll",
        "rocker_joint",
        "socket_axis",
    }
