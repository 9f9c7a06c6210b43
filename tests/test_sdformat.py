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
* Every Cassie variant loads as shipped, closed at its reference configuration.
* Each refused element gives a DescriptionError naming it and its line.
"""

from __future__ import annotations

import types

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.description.example_robots import robots_dir
from ppm_pin.description.reader import detect_format, read_description
from ppm_pin.description.sdformat import read_sdformat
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
    return robots_dir() / "cassie_description" / "robots" / name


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
    a, b = read_sdformat(sdf_path(name, "16")), read_sdformat(sdf_path(name, "17"))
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
    sdf = read_sdformat(sdf_path(name))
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
    desc = read_sdformat(sdf_path("geared_fourbar"))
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
    desc = read_sdformat(text)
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


# ----------------------------------------------------------------------------- independent check
def constrained_accelerations(chain, q, v, tau):
    """Pinocchio's constrained accelerations of the chain's closures and couplings: the KKT system of
    Pinocchio's mass matrix and bias forces, the constraint Jacobian and drift of Pinocchio's constraint
    models (``getConstraintsJacobian``; the drift read from ``constraintDynamics``, whose accelerations
    satisfy ``J a = -gamma``), and the coupling rows ``e_j - r e_ref`` (no drift), solved exactly (least
    squares: planar loops have redundant rows). The proximal solution of ``constraintDynamics`` itself
    (mu = 1e-10) is returned when the model has no coupling and agrees with that solve to FORWARD_RTOL;
    on Cassie's nearly singular loops it drifts from it by 1e-7 relative (1e-6 with 200 iterations)."""
    model = chain.model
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
    return a, (None if chain.couplings else a0)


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
        x = chain.integrate(x0, rng.uniform(-step, step, chain.nu), 1.0)
        u, F = rng.uniform(-1.0, 1.0, chain.nu), rng.uniform(-1.0, 1.0, chain.nu)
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
            '<joint name="u" type="universal"><parent>world</parent><child>a</child></joint>',
            ["universal", "line 3"],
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
        read_sdformat(_MINIMAL.format(version=version, extra="\n  " + extra))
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
        read_sdformat(text)
