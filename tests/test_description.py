"""The URDF: generated from Parameters, committed, loaded identically by yourdfpy and Pinocchio."""

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from ppm_pin import Parameters
from ppm_pin.description import read_actuated_joints, read_loop_closures
from ppm_pin.errors import DescriptionError
from ppm_pin.models import ClosedChainModel
from ppm_pin.paper.urdf import PAPER_URDF, _urdf_string

ATOL = 1e-15


def test_committed_urdf_is_what_the_generator_writes():
    assert PAPER_URDF.read_text(encoding="utf-8") == _urdf_string(Parameters.paper()), (
        "ppm_pin/paper/data/ppm.urdf is stale: regenerate it with `ppm-pin urdf`"
    )


def test_generator_follows_parameters():
    p = Parameters.paper().replace(m2=0.2, l=0.08, r2=0.05)
    xml = _urdf_string(p)
    model = pin.buildModelFromXML(xml)
    link2 = model.inertias[model.getJointId("hinge2")]
    assert link2.mass == 0.2
    np.testing.assert_allclose(link2.lever, [0.05, 0, 0], atol=ATOL)
    assert read_loop_closures(xml)[0].parent_xyz == (0.08, 0.0, 0.0)


def test_yourdfpy_and_pinocchio_agree_on_joints_masses_and_inertias():
    urdf = yourdfpy.URDF.load(str(PAPER_URDF), build_scene_graph=False, load_meshes=False)
    assert urdf.validate()
    model = pin.buildModelFromUrdf(str(PAPER_URDF))
    moving = {j.name: j for j in urdf.robot.joints if j.type != "fixed"}
    assert set(moving) == set(model.names[1:])
    kinds = {"prismatic": ("JointModelPX", "JointModelPY"), "revolute": ("JointModelRZ",)}
    for name, joint in moving.items():
        jid = model.getJointId(name)
        assert model.joints[jid].shortname() in kinds[joint.type]
        assert model.names[model.parents[jid]] in ("universe",) + tuple(
            j.name for j in moving.values() if j.child == joint.parent
        )
        np.testing.assert_allclose(model.lowerPositionLimit[model.joints[jid].idx_q], joint.limit.lower)
        np.testing.assert_allclose(model.upperPositionLimit[model.joints[jid].idx_q], joint.limit.upper)
        link = urdf.link_map[joint.child]
        inertia = model.inertias[jid]
        if link.inertial is None:
            continue
        # The platform carries the fixed end-effector link (no inertia) and nothing else.
        assert inertia.mass == pytest.approx(link.inertial.mass, abs=ATOL)
        np.testing.assert_allclose(inertia.lever, link.inertial.origin[:3, 3], atol=ATOL)
        np.testing.assert_allclose(inertia.inertia, link.inertial.inertia, atol=ATOL)
    total_urdf = sum(link.inertial.mass for link in urdf.robot.links if link.inertial is not None)
    assert sum(i.mass for i in model.inertias) == pytest.approx(total_urdf, abs=ATOL)
    assert total_urdf == pytest.approx(Parameters.paper().moving_mass, abs=ATOL)


def test_loops_and_transmissions_are_declared_in_the_file():
    loops = read_loop_closures(PAPER_URDF)
    assert [(c.parent_link, c.child_link) for c in loops] == [("link2", "platform"), ("link4", "platform")]
    assert all(c.parent_xyz == (0.07, 0.0, 0.0) and c.child_xyz == (0.0, 0.0, 0.0) for c in loops)
    assert read_actuated_joints(PAPER_URDF) == ["slider1", "slider3"]


def test_the_urdf_has_visual_geometry_for_the_viewer():
    urdf = yourdfpy.URDF.load(str(PAPER_URDF), build_scene_graph=False, load_meshes=False)
    with_visuals = {link.name for link in urdf.robot.links if link.visuals}
    assert {"base", "slider_1", "slider_3", "link2", "link4", "platform", "end_effector"} <= with_visuals


def _replace_loop_link(xml: str, old: str, new: str) -> str:
    return xml.replace(f'<successor link="{old}">', f'<successor link="{new}">', 1)


def test_a_loop_naming_a_missing_link_is_a_clear_error():
    xml = _replace_loop_link(_urdf_string(), "platform", "no_such_link")
    with pytest.raises(DescriptionError, match="names link 'no_such_link', which is not in the URDF"):
        read_loop_closures(xml)


def test_a_loop_naming_a_missing_frame_in_the_model_is_a_clear_error():
    from ppm_pin.description import LoopClosure

    model = pin.buildModelFromUrdf(str(PAPER_URDF))
    bad = LoopClosure("tip", "link2", (0.07, 0, 0), "missing_frame", (0, 0, 0))
    with pytest.raises(DescriptionError, match="child link 'missing_frame' is not a frame of the model"):
        ClosedChainModel(model, [bad], ["slider1", "slider3"])


@pytest.mark.parametrize(
    "mutate, fragment",
    [
        (lambda s: s.replace('xyz="0.07 0 0"', 'xyz="0.07 0"', 1), "must hold 3 numbers"),
        (lambda s: s.replace('<predecessor link="link2">', "<predecessor>", 1), "needs a link="),
        (lambda s: s.replace('type="revolute">', 'type="gear">', 1), "loop type .gear. is unknown"),
        (lambda s: s.replace('<joint name="slider1">', '<joint name="slider9">', 1), "names joint 'slider9'"),
    ],
)
def test_malformed_extension_elements(mutate, fragment):
    xml = mutate(_urdf_string())
    with pytest.raises(DescriptionError, match=fragment.replace("[", r"\[").replace("(", r"\(")):
        read_loop_closures(xml)
        read_actuated_joints(xml)


@pytest.mark.parametrize(
    "loop",
    [
        '<loop name="tip" type="revolute"><predecessor link="a"/><successor link="b"/><axis xyz="0 0 0"/></loop>',
        '<loop name="tip" type="axis"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></loop>',
    ],
    ids=["urdf+", "legacy"],
)
def test_a_zero_loop_axis_is_named_in_plain_numbers(loop):
    from lxml import etree

    from ppm_pin.description.loops import _parse_loop_element

    # the file's numbers reach the message as floats, not as numpy scalars (np.float64(0.0), ...)
    with pytest.raises(DescriptionError, match=r"loop 'tip': axis \(0\.0, 0\.0, 0\.0\) has zero length"):
        _parse_loop_element(etree.fromstring(loop))


def test_unknown_actuated_joint_lists_the_joints():
    model = pin.buildModelFromUrdf(str(PAPER_URDF))
    with pytest.raises(DescriptionError, match="actuated joint 'motor' is not in the model; joints are"):
        ClosedChainModel(model, read_loop_closures(PAPER_URDF), ["motor"])


def test_missing_urdf_file():
    with pytest.raises(DescriptionError, match="does not exist"):
        ClosedChainModel.from_urdf("/nonexistent/robot.urdf")
