"""Each reader on our own five-bar, written once per format: same description, same dynamics."""

from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.description import read_description
from ppm_pin.description.mechanism import JointDynamics
from ppm_pin.errors import DescriptionError
from ppm_pin.models import ClosedChainModel

HERE = Path(__file__).parent / "mechanisms"
FIVEBAR = {
    "urdf+": HERE / "fivebar_urdfplus.urdf",
    "urdf+yaml": HERE / "fivebar_yaml" / "robot.urdf",
    "onshape": HERE / "fivebar_onshape.urdf",
    "mjcf": HERE / "fivebar.xml",
}
L1, L2, D = 0.1, 0.15, 0.1  # the files' geometry [m]
RTOL = 1e-10  # same tree and inertias: differences are round-off of the assembly (1e-13 m)
SEED = 20240611


def closed_configuration(t1: float, t2: float) -> np.ndarray:
    """Full q = [hip_a, knee_a, hip_b, knee_b] closing the five-bar, apex above the base (circle intersection)."""
    ea = L1 * np.array([np.cos(t1), np.sin(t1)])
    eb = np.array([D, 0.0]) + L1 * np.array([np.cos(t2), np.sin(t2)])
    mid, d = 0.5 * (ea + eb), np.linalg.norm(eb - ea)
    h = np.sqrt(L2**2 - (0.5 * d) ** 2)
    n = np.array([-(eb - ea)[1], (eb - ea)[0]]) / d
    p = mid + h * n if (mid + h * n)[1] > (mid - h * n)[1] else mid - h * n
    ka = np.arctan2(*(p - ea)[::-1]) - t1
    kb = np.arctan2(*(p - eb)[::-1]) - t2
    return np.array([t1, ka, t2, kb])


Q_REF = closed_configuration(2.0, 1.1)


def model_for(fmt: str) -> ClosedChainModel:
    desc = read_description(FIVEBAR[fmt])
    closures = desc.closures
    if (
        fmt == "urdf+"
    ):  # revolute loop joint about Z: in a planar chain its point part is the whole constraint
        assert [c.type for c in closures] == ["axis"]
        closures = [c.as_point() for c in closures]
    actuated = desc.actuated_joints or desc.independent_joints or ("hip_a", "hip_b")
    return ClosedChainModel(desc.model, closures, actuated, q_reference=Q_REF)


@pytest.mark.parametrize("fmt", list(FIVEBAR))
def test_each_reader_finds_the_closure_and_the_actuation(fmt):
    desc = read_description(FIVEBAR[fmt])
    assert desc.format == fmt
    assert list(desc.model.names[1:]) == ["hip_a", "knee_a", "hip_b", "knee_b"]
    assert len(desc.closures) == 1
    (c,) = desc.closures
    expected_type = {"urdf+": "axis", "urdf+yaml": "point", "onshape": "point", "mjcf": "point"}[fmt]
    assert c.type == expected_type
    if fmt == "urdf+":
        assert c.axis == (0.0, 0.0, 1.0)
        assert desc.independent_joints == ("hip_a", "hip_b")
    declared = {"urdf+": None, "urdf+yaml": ("hip_a", "hip_b"), "onshape": None, "mjcf": ("hip_a", "hip_b")}
    assert desc.actuated_joints == declared[fmt]


def test_the_dynamics_agree_across_formats():
    rng = np.random.default_rng(SEED)
    models = {fmt: model_for(fmt) for fmt in FIVEBAR}
    ref = models.pop("mjcf")
    for _ in range(5):
        qa = np.array([2.0, 1.1]) + rng.uniform(-0.15, 0.15, 2)
        qd = rng.uniform(-2.0, 2.0, 2)
        tau = rng.uniform(-0.5, 0.5, 2)
        M, C, a = ref.mass_matrix(qa), ref.bias(qa, qd), ref.forward_dynamics(qa, qd, tau)
        assert np.linalg.norm(C) > 1e-3  # the velocity terms are exercised
        for fmt, model in models.items():
            np.testing.assert_allclose(model.mass_matrix(qa), M, rtol=RTOL, atol=1e-14, err_msg=fmt)
            np.testing.assert_allclose(model.bias(qa, qd), C, rtol=RTOL, atol=1e-14, err_msg=fmt)
            np.testing.assert_allclose(
                model.forward_dynamics(qa, qd, tau), a, rtol=1e-8, atol=1e-10, err_msg=fmt
            )


def test_load_builds_the_model_from_the_file_alone():
    for fmt in ("urdf+yaml", "mjcf"):
        model = ppm_pin.load(FIVEBAR[fmt], q_reference=Q_REF)
        assert model.actuated_joints == ("hip_a", "hip_b")
    model = ppm_pin.load(FIVEBAR["onshape"], actuated=["hip_a", "hip_b"], q_reference=Q_REF)
    np.testing.assert_allclose(
        model.mass_matrix([2.0, 1.1]), model_for("mjcf").mass_matrix([2.0, 1.1]), rtol=RTOL
    )


def test_onshape_without_actuated_loads_passive_and_actuated_chooses():
    passive = ppm_pin.load(FIVEBAR["onshape"], q_reference=Q_REF)
    assert passive.actuated_joints == () and len(passive.idle_joints) == 2
    chosen = ppm_pin.load(FIVEBAR["onshape"], actuated=["hip_a", "hip_b"], q_reference=Q_REF)
    assert chosen.actuated_joints == ("hip_a", "hip_b") and chosen.idle_joints == ()


def test_the_paper_robot_is_urdf_plus_with_independent_sliders():
    from ppm_pin.paper.urdf import PAPER_URDF

    desc = read_description(PAPER_URDF)
    assert desc.format == "urdf+"
    assert [c.type for c in desc.closures] == ["axis", "axis"]
    assert all(c.axis == (0.0, 0.0, 1.0) for c in desc.closures)
    assert desc.independent_joints == desc.actuated_joints == ("slider1", "slider3")
    ref = ppm_pin.ReferenceModel()
    qa = [0.0795, 0.1395]
    alt = ClosedChainModel(
        desc.model, [c.as_point() for c in desc.closures], desc.actuated_joints, ref.q_reference
    )
    np.testing.assert_allclose(alt.mass_matrix(qa), ref.mass_matrix(qa), rtol=1e-13)


def test_legacy_loop_syntax_is_still_read():
    xml = (
        (HERE / "fivebar_yaml" / "robot.urdf")
        .read_text()
        .replace(
            "</robot>",
            '<loop name="tip" type="point"><parent link="rod_a" xyz="0.15 0 0"/>'
            '<child link="rod_b" xyz="0.15 0 0"/></loop>\n</robot>',
        )
    )
    from ppm_pin.description.urdf_plus import read_urdf_plus

    desc = read_urdf_plus(xml)
    assert desc.format == "urdf"
    assert [(c.type, c.parent_xyz) for c in desc.closures] == [("point", (0.15, 0.0, 0.0))]


def test_mjcf_joint_dynamics_and_couplings_are_read(tmp_path):
    text = FIVEBAR["mjcf"].read_text()
    text = text.replace(
        '<joint name="knee_a" type="hinge" axis="0 0 1"/>',
        '<joint name="knee_a" type="hinge" axis="0 0 1" stiffness="2" springref="0.5" damping="0.1"'
        ' frictionloss="0.05" armature="0.01"/>',
    ).replace("</equality>", '<joint joint1="knee_b" joint2="knee_a" polycoef="0.1 -2 0 0 0"/></equality>')
    path = tmp_path / "fivebar.xml"
    path.write_text(text)
    desc = read_description(path)
    assert desc.joint_dynamics == {
        "knee_a": JointDynamics(stiffness=2.0, damping=0.1, springref=0.5, friction=0.05, armature=0.01)
    }
    (c,) = desc.couplings
    assert (c.joint, c.reference_joint, c.ratio, c.offset) == ("knee_b", "knee_a", -2.0, 0.1)
    assert desc.model.armature[desc.model.joints[desc.model.getJointId("knee_a")].idx_v] == 0.01
    # Coulomb friction is refused by name (the springs, damper, armature and coupling are honoured).
    with pytest.raises(DescriptionError, match="knee_a.*Coulomb friction 0.05"):
        ppm_pin.load(path, q_reference=Q_REF)


def test_urdf_plus_rolling_coupling_maps_successor_to_predecessor(tmp_path):
    text = (
        FIVEBAR["urdf+"]
        .read_text()
        .replace(
            "</robot>",
            '<coupling name="gear" type="rolling"><predecessor link="crank_a"/><successor link="crank_b"/>'
            '<ratio value="-0.5"/></coupling>\n</robot>',
        )
    )
    path = tmp_path / "geared.urdf"
    path.write_text(text)
    (c,) = read_description(path).couplings
    assert (c.name, c.joint, c.reference_joint, c.ratio) == ("gear", "hip_b", "hip_a", -0.5)


# ------------------------------------------------------------------- a start pose Newton cannot leave

SEARCH_ATOL = 1e-9  # [rad] the same probes and the same damped Newton in every format: round-off apart


def _load_fivebar(fmt: str, **kwargs) -> ClosedChainModel:
    extra = {"actuated": ["hip_a", "hip_b"]} if fmt == "onshape" else {}
    return ppm_pin.load(FIVEBAR[fmt], **extra, **kwargs)


def _both_branches(t1: float, t2: float) -> list[np.ndarray]:
    """Full q of the five-bar closed at hips (t1, t2), apex on either side of the crank ends."""
    ea = L1 * np.array([np.cos(t1), np.sin(t1)])
    eb = np.array([D, 0.0]) + L1 * np.array([np.cos(t2), np.sin(t2)])
    mid, d = 0.5 * (ea + eb), np.linalg.norm(eb - ea)
    n = np.array([-(eb - ea)[1], (eb - ea)[0]]) / d
    out = []
    for p in (mid + np.sqrt(L2**2 - (0.5 * d) ** 2) * n, mid - np.sqrt(L2**2 - (0.5 * d) ** 2) * n):
        ka = np.arctan2(*(p - ea)[::-1]) - t1
        kb = np.arctan2(*(p - eb)[::-1]) - t2
        out.append(np.array([t1, ka, t2, kb]))
    return out


def _wrapped(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def test_the_straight_zero_pose_has_a_zero_residual_gradient():
    """Why minimising the residual cannot leave the files' zero pose: every joint moves the gap sideways."""
    model = read_description(FIVEBAR["mjcf"]).model
    chain = ClosedChainModel(model, read_description(FIVEBAR["mjcf"]).closures, ["hip_a", "hip_b"])
    q0, h = np.zeros(4), 1e-6

    def squared(q):
        return float(np.sum(np.asarray(chain.closure_residual(q)) ** 2))

    assert squared(q0) == pytest.approx(D**2, rel=1e-12)  # tips 0.1 m apart along x
    gradient = [(squared(q0 + h * e) - squared(q0 - h * e)) / (2 * h) for e in np.eye(4)]
    assert np.max(np.abs(gradient)) < 1e-9  # central differences: zero to their round-off


@pytest.mark.parametrize("fmt", list(FIVEBAR))
def test_the_zero_pose_search_finds_a_closed_nonsingular_pose(fmt):
    chain = _load_fivebar(fmt)  # no q_reference: the file's zero pose, straight and unclosed
    q = chain.mobility.configuration
    assert np.max(chain.closure_error(q)) < 1e-12
    assert "from probe" in chain.reference_report and "nonsingular" in chain.reference_report
    # the pose is one of the two circle-intersection closures at its hips (independent geometry)
    t1, t2 = q[0], q[2]
    assert min(np.max(np.abs(_wrapped(q - b))) for b in _both_branches(t1, t2)) < 1e-9
    # nonsingular: the dynamics are defined there and in a neighbourhood
    x = chain.reference_coordinates()
    M = chain.mass_matrix(x + np.array([0.05, -0.05]))
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_the_zero_pose_search_picks_the_same_pose_in_every_format():
    poses = {fmt: _load_fivebar(fmt).mobility.configuration for fmt in FIVEBAR}
    first = poses.pop("mjcf")
    for fmt, q in poses.items():
        np.testing.assert_allclose(_wrapped(q - first), 0.0, atol=SEARCH_ATOL, err_msg=fmt)
    np.testing.assert_array_equal(_load_fivebar("mjcf").mobility.configuration, first)  # deterministic


@pytest.mark.parametrize("fmt", ["mjcf", "urdf+"])
def test_a_closed_singular_start_pose_moves_to_the_nearest_nonsingular_one(fmt):
    """Rods collinear (crank ends 0.3 m apart, the apex at full stretch): closed, but K_D is singular."""
    start = np.array([np.pi, -np.pi, 0.0, np.pi])
    chain = _load_fivebar(fmt, q_reference=start)
    assert np.max(chain.closure_error(start)) < 1e-12  # the start is closed ...
    q = chain.mobility.configuration
    assert 0.0 < np.linalg.norm(_wrapped(q - start)) < 0.2  # ... and the chosen pose is near it
    assert np.max(chain.closure_error(q)) < 1e-12
    assert "from probe" in chain.reference_report
    chain.mass_matrix(chain.reference_coordinates())  # nonsingular: no SingularConfigurationError
