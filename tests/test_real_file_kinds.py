"""The last kinds of real robot files that used to refuse (issue 23, items 1-5), on files written here.

Each test writes a file with exactly one property, taken from the test mechanisms of
``tests/mechanisms/generate.py`` (or from the committed files) with one change:

1. inertias from CAD exports that break the triangle inequality (rounding, a zero moment):
   loaded with a warning naming the link and the amount; refused with ``strict_inertia``;
2. URDF+ files that mark only their dependent joints ``independent="false"`` (the reference
   parser reads the others as independent), and files with no actuation at all (passive);
3. MJCF joints without names (named from their body);
4. every ``joint_type`` of Gepetto's YAML loader (kinematics against a hand computation);
5. URDF+ ``<coupling>`` without ``type`` (generalized_rbda's one coupling: the rolling row).

Independent routes: ``pin.constraintDynamics`` on the loaded tree with Pinocchio rigid
constraints built here from the closures (KKT), the file's named twin, and hand formulas
(rotation matrices of a universal joint; the reflected inertia ``ratio^2 I`` of a geared rotor).
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.description import read_description
from ppm_pin.description.mechanism import InertiaWarning
from ppm_pin.description.mjcf import _unnamed_joint_names
from ppm_pin.description.urdf_yaml import _UJOINT_TYPES, _YAML_JOINT_TYPES
from ppm_pin.errors import AssemblyError, DescriptionError, SingularConfigurationError

from .mechanisms import generate

HERE = Path(__file__).parent / "mechanisms"
SEED = 20240623
N_STATES = 4
KKT_RTOL = 1e-9  # null-space reduction vs Pinocchio's proximal KKT (mu = 1e-10)
SAME_RTOL = 1e-12  # the same physics read from two spellings of one file
KINEMATICS_ATOL = 1e-12


def rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def rigid_constraints(model):
    """Pinocchio RigidConstraintModels of the model's point and weld closures (in their frames)."""
    out = pin.StdVec_RigidConstraintModel()
    tree = model.model
    for c in model.closures:
        assert c.type in ("point", "weld"), c
        sides = []
        for frame, xyz, rpy in (
            (c.parent_link, c.parent_xyz, c.parent_rpy),
            (c.child_link, c.child_xyz, c.child_rpy),
        ):
            f = tree.frames[tree.getFrameId(frame)]
            sides.append(
                (f.parentJoint, f.placement * pin.SE3(pin.rpy.rpyToMatrix(np.array(rpy)), np.array(xyz)))
            )
        kind = pin.ContactType.CONTACT_6D if c.type == "weld" else pin.ContactType.CONTACT_3D
        (j1, p1), (j2, p2) = sides
        out.append(pin.RigidConstraintModel(kind, tree, j1, p1, j2, p2, pin.ReferenceFrame.LOCAL))
    return out


def assert_equals_constraint_dynamics(model, seed: int = SEED, forces: bool = True) -> None:
    """Forward dynamics at seeded closed states with velocities equal pin.constraintDynamics'."""
    tree = pin.Model(model.model)
    data = tree.createData()
    cms = rigid_constraints(model)
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    pin.initConstraintDynamics(tree, data, cms, cds)
    prox = pin.ProximalSettings(1e-13, 1e-10, 50)
    rng = np.random.default_rng(seed)
    idx = list(model.independent_velocity_indices)
    x0 = model.reference_coordinates()
    for _ in range(N_STATES):
        x = x0 + rng.uniform(-0.05, 0.05, x0.shape)
        u = rng.uniform(-1.0, 1.0, model.nv)
        F = rng.uniform(-0.5, 0.5, model.nu) if forces else np.zeros(model.nu)
        q, v = model.full_state(x, u)
        tau = np.zeros(tree.nv)
        tau[list(model.actuated_velocity_indices)] = F
        ddq = pin.constraintDynamics(tree, data, q, v, tau, cms, cds, prox)
        qdd = model.forward_dynamics(x, u, F)
        assert np.all(np.isfinite(qdd))
        assert rel(qdd, ddq[idx]) < KKT_RTOL


def yaml_files(tmp_path: Path, mechanism, extra_yaml: str = "") -> Path:
    tree, yaml = generate.urdf_yaml(mechanism)
    folder = tmp_path / f"{mechanism.name}_yaml"
    folder.mkdir()
    (folder / "robot.urdf").write_text(tree, encoding="utf-8")
    (folder / "robot.yaml").write_text(yaml + extra_yaml, encoding="utf-8")
    return folder / "robot.urdf"


# ------------------------------------------------------------------ 1. CAD inertias
CAD_INERTIAS = {
    # principal moments of the coupler [kg m^2], and the amount I3 - (I1 + I2) named in the warning
    "zero moments": ((0.0, 0.0, 4.5e-5), 4.5e-5),
    "rounding": ((1.0e-5, 2.0e-5, 3.00001e-5), 1e-10),
}


def _with_coupler_inertia(moments):
    bodies = tuple(
        dataclasses.replace(b, inertia=moments) if b.name == "coupler" else b for b in generate.FOURBAR.bodies
    )
    return dataclasses.replace(generate.FOURBAR, bodies=bodies)


@pytest.mark.parametrize("fmt", ["urdf+yaml", "mjcf"])
@pytest.mark.parametrize("kind", sorted(CAD_INERTIAS))
def test_cad_inertias_load_with_a_warning_and_the_dynamics_of_constraint_dynamics(tmp_path, kind, fmt):
    moments, amount = CAD_INERTIAS[kind]
    mech = _with_coupler_inertia(moments)
    if fmt == "mjcf":
        path = tmp_path / "fourbar.xml"
        path.write_text(generate.mjcf(mech), encoding="utf-8")
        link = "MJCF body 'coupler'"
    else:
        path = yaml_files(tmp_path, mech)
        link = "link 'coupler'"
    with pytest.warns(InertiaWarning) as record:
        model = ppm_pin.load(path)
    assert len(record) == 1 and len(model.warnings) == 1
    text = model.warnings[0]
    assert str(record[0].message) == text and text.startswith(link)
    assert f"exceeds I1 + I2 by {amount:.6g} kg m^2" in text
    assert_equals_constraint_dynamics(model)
    with pytest.raises(DescriptionError, match=re.escape(link) + ".*strict inertia checking"):
        ppm_pin.load(path, strict_inertia=True)


def test_a_physical_inertia_gives_no_warning_and_a_thin_rod_passes(tmp_path):
    mech = _with_coupler_inertia((0.0, 2.6e-3, 2.6e-3))  # a thin rod: a zero moment, triangle kept
    with warnings.catch_warnings():
        warnings.simplefilter("error", InertiaWarning)
        model = ppm_pin.load(yaml_files(tmp_path, mech))
    assert model.warnings == ()


@pytest.mark.parametrize(
    "moments, fragment",
    [((-1e-4, 2.6e-3, 2.6e-3), "negative principal moment"), ((1e-4, 2.6e-3, float("nan")), "NaN")],
)
def test_inertias_that_make_the_dynamics_impossible_are_refused(tmp_path, moments, fragment):
    with pytest.raises(DescriptionError, match=fragment):
        ppm_pin.load(yaml_files(tmp_path, _with_coupler_inertia(moments)))


def test_a_mass_matrix_that_is_not_positive_definite_is_a_typed_error_at_evaluation(tmp_path):
    # Every mass on the crank's axis: the file loads, its reduced mass matrix is zero.
    bodies = tuple(
        dataclasses.replace(b, com=(0.0, 0.0, 0.0), inertia=(0.0, 0.0, 0.0))
        if b.name == "crank"
        else dataclasses.replace(b, mass=0.0)
        for b in generate.FOURBAR.bodies
    )
    model = ppm_pin.load(yaml_files(tmp_path, dataclasses.replace(generate.FOURBAR, bodies=bodies)))
    x = model.reference_coordinates()
    with pytest.raises(SingularConfigurationError, match="reduced mass matrix is not positive definite"):
        model.forward_dynamics(x, np.array([0.1]), np.array([0.1]))


# ------------------------------------------------------------------ 2. URDF+ actuation
def _point_urdf_plus(mechanism) -> str:
    """The mechanism's URDF+ file with ball (``spherical``) loops: point closures, checked by KKT."""
    return generate.urdf_plus(mechanism).replace(
        'type="revolute">\n    <predecessor', 'type="spherical">\n    <predecessor'
    )


def test_urdf_plus_marking_only_dependent_joints_makes_the_others_independent(tmp_path):
    text = _point_urdf_plus(generate.DELTA)
    full = tmp_path / "delta_full.urdf"
    full.write_text(text, encoding="utf-8")
    partial = tmp_path / "delta_partial.urdf"
    partial.write_text(text.replace(' independent="true"', ""), encoding="utf-8")
    assert 'independent="true"' not in partial.read_text() and 'independent="false"' in partial.read_text()
    desc = read_description(partial)
    assert desc.independent_joints == generate.DELTA.actuated
    model, reference = ppm_pin.load(partial), ppm_pin.load(full)
    assert model.actuated_joints == reference.actuated_joints == generate.DELTA.actuated
    x = model.reference_coordinates()
    assert rel(model.mass_matrix(x), reference.mass_matrix(x)) < SAME_RTOL
    assert_equals_constraint_dynamics(model)


def _passive_file(tmp_path: Path, fmt: str) -> Path:
    m = generate.DELTA
    if fmt == "urdf+":
        path = tmp_path / "delta.urdf"
        text = _point_urdf_plus(m)
        path.write_text(re.sub(r' independent="(true|false)"', "", text), encoding="utf-8")
        return path
    if fmt == "urdf+yaml":
        return yaml_files(tmp_path, dataclasses.replace(m, actuated=()))
    if fmt == "mjcf":
        path = tmp_path / "delta.xml"
        path.write_text(generate.mjcf(dataclasses.replace(m, actuated=())), encoding="utf-8")
        return path
    path = tmp_path / "delta_onshape.urdf"
    shutil.copy(HERE / "delta_onshape.urdf", path)  # the export has no actuation
    return path


@pytest.mark.parametrize("fmt", ["urdf+", "urdf+yaml", "mjcf", "onshape"])
def test_a_file_without_actuation_loads_passive_and_falls_under_gravity(tmp_path, fmt):
    path = _passive_file(tmp_path, fmt)
    assert read_description(path).actuated_joints is None
    model = ppm_pin.load(path)
    assert model.actuated_joints == () and model.nu == 0
    assert model.mobility.mobility == 2 and len(model.idle_joints) == 2
    assert set(model.idle_joints) <= {"shoulder_l", "elbow_l", "shoulder_r", "elbow_r"}
    assert ppm_pin.load(path).idle_joints == model.idle_joints  # deterministic choice
    # The chosen coordinates determine the others: the dependent closure columns are full rank.
    x = model.reference_coordinates()
    q = model.assemble(x)
    K = model.closure_jacobian(q)
    dependent = [i for i in range(model.model.nv) if i not in set(model.independent_velocity_indices)]
    assert np.linalg.matrix_rank(K[:, dependent], tol=1e-9 * np.linalg.norm(K, 2)) == len(dependent)
    assert_equals_constraint_dynamics(model, forces=False)  # gravity alone, at random velocities
    a = model.forward_dynamics(x, np.zeros(model.nv), np.zeros(0))
    assert np.all(np.isfinite(a)) and np.linalg.norm(a) > 1.0  # it falls
    chosen = ppm_pin.load(path, actuated=list(generate.DELTA.actuated))
    assert chosen.actuated_joints == generate.DELTA.actuated and chosen.idle_joints == ()


def test_info_reports_a_passive_mechanism_and_the_inertia_warnings(tmp_path, capsys):
    from ppm_pin.cli import main

    path = _passive_file(tmp_path, "mjcf")
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "passive mechanism" in out and "column-pivoted QR" in out and "actuated: -" in out
    mech = _with_coupler_inertia(CAD_INERTIAS["zero moments"][0])
    assert main(["info", str(yaml_files(tmp_path, mech))]) == 0
    captured = capsys.readouterr()
    assert "warning: link 'coupler'" in captured.out and "4.5e-05" in captured.out
    assert captured.err.count("link 'coupler'") == 1  # the warning, logged once


def test_a_urdf_plus_file_marking_every_joint_dependent_is_refused(tmp_path):
    path = tmp_path / "delta.urdf"
    path.write_text(_point_urdf_plus(generate.DELTA).replace('independent="true"', 'independent="false"'))
    with pytest.raises(DescriptionError, match="declares no actuated joints"):
        ppm_pin.load(path)


# ------------------------------------------------------------------ 3. MJCF joints without names
def test_mjcf_joints_without_names_are_named_from_their_body(tmp_path):
    named = (HERE / "leg.xml").read_text(encoding="utf-8")
    assert '<freejoint name="trunk_free"/>' in named and 'name="knee"' in named
    text = named.replace('<freejoint name="trunk_free"/>', "<freejoint/>").replace(
        '<joint name="knee" ', "<joint "
    )
    # a name that the rule would give is taken: the knee's joint (in body 'shank') gets '_2'
    text = text.replace('<joint name="hip" ', '<joint name="shank_joint" ')
    text = text.replace('joint="hip"', 'joint="shank_joint"')
    path = tmp_path / "leg.xml"
    path.write_text(text, encoding="utf-8")
    model = ppm_pin.load(path)
    names = list(model.model.names)
    assert "trunk_freejoint" in names and "shank_joint_2" in names and "knee" not in names
    reference = ppm_pin.load(HERE / "leg.xml")
    x = reference.reference_coordinates()
    assert rel(model.mass_matrix(x), reference.mass_matrix(x)) < SAME_RTOL
    assert (
        rel(
            model.forward_dynamics(x, np.full(model.nv, 0.2), np.full(model.nu, 0.3)),
            reference.forward_dynamics(x, np.full(model.nv, 0.2), np.full(model.nu, 0.3)),
        )
        < SAME_RTOL
    )


def test_several_unnamed_joints_of_one_body_are_numbered_in_file_order():
    from lxml import etree

    world = etree.fromstring(
        '<worldbody><body name="arm"><joint type="hinge"/><joint type="hinge"/>'
        '<body name="hand"><joint type="slide"/></body></body></worldbody>'
    )
    assert sorted(_unnamed_joint_names(world).values()) == ["arm_joint0", "arm_joint1", "hand_joint"]


# ------------------------------------------------------------------ 4. Gepetto YAML joint types
def _rotation(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


UNIVERSAL = {**{k: (k[-2], k[-1]) for k in _UJOINT_TYPES}, "CARDAN": ("X", "Y")}
# What the four-bar becomes with its coupler joint replaced (mobility, or the typed refusal).
FOURBAR_WITH = {
    "SPHERICAL": 2,  # + the coupler's spin about its own axis (idle)
    "FIXED": None,  # a locked coupler joint: a rigid triangle, no motion left
    "CARDAN": 1,
    "UJOINT_XY": 1,
    "UJOINT_XZ": 1,
    "UJOINT_YX": 2,  # the in-plane hinge, then the spin about the bar (idle)
    "UJOINT_YZ": 1,
    "UJOINT_ZX": None,  # no in-plane hinge left: the crank cannot move
    "UJOINT_ZY": 1,
}


def test_every_joint_type_of_the_gepetto_loader_is_tested():
    assert set(FOURBAR_WITH) == set(_YAML_JOINT_TYPES)


@pytest.mark.parametrize("kind", sorted(UNIVERSAL))
def test_universal_joint_kinematics_match_a_hand_computation(tmp_path, kind):
    path = yaml_files(tmp_path, generate.FOURBAR, f"joint_name: [coupler_joint]\njoint_type: [{kind}]\n")
    original = pin.buildModelFromUrdf(str(path))
    model = read_description(path).model
    a, b = UNIVERSAL[kind]
    assert [model.names[i] for i in range(1, model.njoints)] == [
        "crank_joint",
        f"coupler_joint_{a}",
        f"coupler_joint_{b}",
        "rocker_joint",
    ]
    placement = original.jointPlacements[original.getJointId("coupler_joint")]
    rng = np.random.default_rng(SEED)
    data = model.createData()
    for _ in range(3):
        q = rng.uniform(-np.pi, np.pi, model.nq)
        pin.framesForwardKinematics(model, data, q)
        crank = data.oMf[model.getFrameId("crank")]
        R = placement.rotation @ _rotation(a, q[1]) @ _rotation(b, q[2])
        expected = crank * pin.SE3(R, placement.translation)
        got = data.oMf[model.getFrameId("coupler")]
        np.testing.assert_allclose(got.homogeneous, expected.homogeneous, atol=KINEMATICS_ATOL)
        tip = data.oMf[model.getFrameId("knee_a")].translation  # a frame on the replaced joint's link
        np.testing.assert_allclose(tip, expected.act(np.array([0.25, 0.0, 0.0])), atol=KINEMATICS_ATOL)


@pytest.mark.parametrize("kind", sorted(FOURBAR_WITH))
def test_each_gepetto_joint_type_loads_with_the_dynamics_of_constraint_dynamics(tmp_path, kind):
    path = yaml_files(tmp_path, generate.FOURBAR, f"joint_name: [coupler_joint]\njoint_type: [{kind}]\n")
    mobility = FOURBAR_WITH[kind]
    if mobility is None:
        with pytest.raises((AssemblyError, DescriptionError)):
            ppm_pin.load(path)
        return
    model = ppm_pin.load(path)
    assert model.mobility.mobility == mobility
    assert_equals_constraint_dynamics(model)


def test_an_unknown_joint_type_is_refused_listing_the_types(tmp_path):
    path = yaml_files(tmp_path, generate.FOURBAR, "joint_name: [coupler_joint]\njoint_type: [UJOINT_XX]\n")
    with pytest.raises(DescriptionError, match="UJOINT_XX.*UJOINT_ZY"):
        ppm_pin.load(path)


# ------------------------------------------------------------------ 5. untyped URDF+ couplings
ROTOR_IYY = 2.0e-4  # rotor inertia about its (y) axis [kg m^2]
GEAR_RATIO = -3.0


def _geared_fourbar(typed: bool) -> str:
    rotor = (
        '  <link name="rotor"><inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/>\n'
        f'    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="{ROTOR_IYY!r}" iyz="0" izz="1e-4"/></inertial></link>\n'
        '  <joint name="rotor_joint" type="continuous" independent="false"><origin xyz="0 0 -0.05" rpy="0 0 0"/>\n'
        '    <parent link="base"/><child link="rotor"/><axis xyz="0 1 0"/></joint>\n'
        f'  <coupling name="gear"{" type=" + chr(34) + "rolling" + chr(34) if typed else ""}>\n'
        '    <predecessor link="crank"/><successor link="rotor"/>\n'
        f'    <ratio value="{GEAR_RATIO!r}"/>\n  </coupling>\n'
    )
    return _point_urdf_plus(generate.FOURBAR).replace("</robot>", rotor + "</robot>")


def test_an_untyped_coupling_is_the_rolling_coupling_of_the_reference_parser(tmp_path):
    paths = {}
    for typed in (True, False):
        paths[typed] = tmp_path / f"geared_{typed}.urdf"
        paths[typed].write_text(_geared_fourbar(typed), encoding="utf-8")
    assert "type=" not in re.search(r"<coupling[^>]*>", paths[False].read_text()).group(0)
    (coupling,) = read_description(paths[False]).couplings
    assert (coupling.joint, coupling.reference_joint, coupling.ratio) == (
        "rotor_joint",
        "crank_joint",
        GEAR_RATIO,
    )
    untyped, typed = ppm_pin.load(paths[False]), ppm_pin.load(paths[True])
    plain_path = tmp_path / "plain.urdf"
    plain_path.write_text(_point_urdf_plus(generate.FOURBAR), encoding="utf-8")
    plain = ppm_pin.load(plain_path)
    x = plain.reference_coordinates()
    assert rel(untyped.mass_matrix(x), typed.mass_matrix(x)) < SAME_RTOL
    # The geared rotor adds its reflected inertia ratio^2 I to the crank's mass matrix.
    np.testing.assert_allclose(
        untyped.mass_matrix(x) - plain.mass_matrix(x), [[GEAR_RATIO**2 * ROTOR_IYY]], rtol=1e-9
    )


# ------------------------------------------------------------------ the design card's urdf/ folder
ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DATA = ROOT / "ppm_pin" / "description" / "data"
EXAMPLES = {  # urdf/examples/<file>: the file it copies (kept identical), one per format
    "fourbar_urdfplus.urdf": HERE / "fourbar_urdfplus.urdf",  # URDF+ (revolute loop)
    "fivebar.xml": HERE / "fivebar.xml",  # MJCF (connect equality)
    "fivebar_yaml/robot.urdf": HERE / "fivebar_yaml" / "robot.urdf",  # URDF + Gepetto YAML
    "fivebar_yaml/robot.yaml": HERE / "fivebar_yaml" / "robot.yaml",
    "delta_onshape.urdf": HERE / "delta_onshape.urdf",  # onshape-to-robot export (passive)
    "five_bar.urdf": PACKAGE_DATA / "five_bar.urdf",  # the shipped example (URDF+, spherical loops)
}


def test_urdf_ppm_is_the_package_data_robot_file():
    paper_data = ROOT / "ppm_pin" / "paper" / "data"
    assert (ROOT / "urdf" / "ppm.urdf").read_bytes() == (paper_data / "ppm.urdf").read_bytes()


def test_urdf_examples_are_the_test_mechanisms_as_committed():
    listed = {
        p.relative_to(ROOT / "urdf" / "examples").as_posix()
        for p in (ROOT / "urdf" / "examples").rglob("*.*")
    }
    assert listed == set(EXAMPLES)
    for name, source in EXAMPLES.items():
        assert (ROOT / "urdf" / "examples" / name).read_bytes() == source.read_bytes(), name


@pytest.mark.parametrize("name", sorted(n for n in EXAMPLES if not n.endswith(".yaml")))
def test_every_urdf_example_loads_with_ppm_pin_info(name, capsys):
    from ppm_pin.cli import main

    path = ROOT / "urdf" / "examples" / name
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"{path}: " in out and "mobility" in out
