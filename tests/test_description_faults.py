"""Bad robot files and arguments: every fault a DescriptionError at load, naming the element.

Each case mutates one of our own five-bar files (tests/mechanisms) or writes a
small bad file, then checks that :func:`ppm_pin.load` raises
:class:`~ppm_pin.errors.DescriptionError` (never a bare Pinocchio
``ValueError``, ``AttributeError`` or a later misleading ``AssemblyError``)
with a message naming what is wrong.
"""

from pathlib import Path

import numpy as np
import pytest

import ppm_pin
from ppm_pin.description import LoopClosure
from ppm_pin.errors import DescriptionError

HERE = Path(__file__).parent / "mechanisms"
URDF_PLUS = (HERE / "fivebar_urdfplus.urdf").read_text()
YAML_URDF = (HERE / "fivebar_yaml" / "robot.urdf").read_text()
YAML = (HERE / "fivebar_yaml" / "robot.yaml").read_text()
ONSHAPE = (HERE / "fivebar_onshape.urdf").read_text()
MJCF = (HERE / "fivebar.xml").read_text()
Q_REF = [2.0, -1.0, 1.1, 1.0]

LOOP = URDF_PLUS[URDF_PLUS.index("  <loop") : URDF_PLUS.index("</loop>") + len("</loop>")]
TRANSMISSION = (
    '<transmission name="t{i}"><type>transmission_interface/SimpleTransmission</type>'
    '<joint name="{joint}"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>'
    '<actuator name="m{i}"/></transmission>'
)


def sub(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def add(text: str, element: str) -> str:
    return sub(text, "</robot>", element + "\n</robot>")


# (case id, file name, file text (or bytes), load kwargs, message fragment)
CASES = [
    ("empty file", "r.urdf", "", {}, "the file is empty"),
    ("whitespace only", "r.urdf", "   \n\n", {}, "the file is empty"),
    ("truncated XML", "r.urdf", URDF_PLUS[: len(URDF_PLUS) // 2], {}, "not a valid XML"),
    ("not XML at all", "r.urdf", "this is not a robot\n", {}, "not a valid XML"),
    ("binary garbage", "r.urdf", bytes(range(256)), {}, "not a valid XML"),
    ("not a robot root", "r.urdf", "<html><body/></html>", {}, "root element is <html>"),
    ("robot without links", "r.urdf", '<robot name="x"/>', {}, "has no <link>"),
    (
        "joint naming a missing link",
        "r.urdf",
        sub(URDF_PLUS, '<child link="rod_a"/>', '<child link="rod_z"/>'),
        {},
        "names a link that is not in the URDF",
    ),
    (
        "unknown joint type",
        "r.urdf",
        sub(URDF_PLUS, 'type="revolute" independent="true"', 'type="hinge"'),
        {},
        "not a URDF joint type",
    ),
    (
        "duplicate link",
        "r.urdf",
        sub(URDF_PLUS, '<link name="base"/>', '<link name="base"/><link name="base"/>'),
        {},
        "two <link> elements are named 'base'",
    ),
    (
        "two roots",
        "r.urdf",
        sub(URDF_PLUS, '<link name="base"/>', '<link name="base"/><link name="floating_part"/>'),
        {},
        "2 root links",
    ),
    (
        "negative mass",
        "r.urdf",
        sub(URDF_PLUS, '<mass value="0.3"/>', '<mass value="-0.3"/>'),
        {},
        "is negative",
    ),
    (
        "NaN mass",
        "r.urdf",
        sub(URDF_PLUS, '<mass value="0.3"/>', '<mass value="nan"/>'),
        {},
        "must be finite",
    ),
    (
        "all masses zero",
        "r.urdf",
        URDF_PLUS.replace('<mass value="0.3"/>', '<mass value="0"/>').replace(
            '<mass value="0.2"/>', '<mass value="0"/>'
        ),
        {},
        "every link is massless",
    ),
    (
        "indefinite inertia",
        "r.urdf",
        sub(URDF_PLUS, 'iyy="0.0006"', 'iyy="-0.0006"'),
        {},
        "negative principal moment",
    ),
    (
        "triangle inequality",
        "r.urdf",
        sub(
            URDF_PLUS,
            'ixx="1e-05" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"',
            'ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="0.0006"',
        ),
        {"strict_inertia": True},  # kept with a warning otherwise (tests/test_real_file_kinds.py)
        "triangle",
    ),
    (
        "loop naming unknown link",
        "r.urdf",
        sub(URDF_PLUS, '<successor link="rod_b">', '<successor link="rod_q">'),
        {},
        "names link 'rod_q', which is not in the URDF",
    ),
    (
        "prismatic loop refused",
        "r.urdf",
        sub(URDF_PLUS, '<loop name="tip" type="revolute">', '<loop name="tip" type="prismatic">'),
        {},
        "loop type 'prismatic' is not supported",
    ),
    (
        "unknown loop type",
        "r.urdf",
        sub(URDF_PLUS, '<loop name="tip" type="revolute">', '<loop name="tip" type="gear">'),
        {},
        "loop type 'gear' is unknown",
    ),
    (
        "loop without name",
        "r.urdf",
        sub(URDF_PLUS, '<loop name="tip" type="revolute">', '<loop type="revolute">'),
        {},
        "has no name",
    ),
    ("two loops with one name", "r.urdf", add(URDF_PLUS, LOOP), {}, "two loops are named 'tip'"),
    (
        "loop whose parent is its child",
        "r.urdf",
        sub(URDF_PLUS, '<successor link="rod_b">', '<successor link="rod_a">'),
        {},
        "both sides are on link 'rod_a'",
    ),
    (
        "loop origin with two numbers",
        "r.urdf",
        sub(
            URDF_PLUS,
            '<origin xyz="0.15 0 0" rpy="0 0 0"/></predecessor>',
            '<origin xyz="0.15 0" rpy="0 0 0"/></predecessor>',
        ),
        {},
        "must hold 3 numbers",
    ),
    (
        "coupling to a missing link",
        "r.urdf",
        add(
            URDF_PLUS,
            '<coupling name="g" type="rolling"><predecessor link="crank_a"/><successor link="gearbox"/><ratio value="2"/></coupling>',
        ),
        {},
        "coupling 'g': <successor> names link 'gearbox'",
    ),
    (
        "coupling of an unknown type",
        "r.urdf",
        add(
            URDF_PLUS,
            '<coupling name="g" type="belt"><predecessor link="crank_a"/><successor link="crank_b"/><ratio value="2"/></coupling>',
        ),
        {},
        "type 'belt' is not supported",
    ),
    (
        "coupling without ratio",
        "r.urdf",
        add(
            URDF_PLUS,
            '<coupling name="g" type="rolling"><predecessor link="crank_a"/><successor link="crank_b"/></coupling>',
        ),
        {},
        "needs a <ratio value=...>",
    ),
    (
        "mimic of a missing joint",
        "r.urdf",
        sub(
            URDF_PLUS,
            '<limit lower="-3.2" upper="3.2" effort="10" velocity="10"/>\n  </joint>',
            '<limit lower="-3.2" upper="3.2" effort="10" velocity="10"/><mimic joint="ghost"/>\n  </joint>',
        ),
        {},
        "<mimic joint='ghost'>",
    ),
    (
        "bad independent value",
        "r.urdf",
        sub(URDF_PLUS, 'independent="true"', 'independent="yes"'),
        {},
        "independent='yes'",
    ),
    (
        "transmission to missing joint",
        "r.urdf",
        add(URDF_PLUS, TRANSMISSION.format(i=1, joint="elbow")),
        {},
        "names joint 'elbow', which is not in the URDF",
    ),
    (
        "one joint in two transmissions",
        "r.urdf",
        add(add(URDF_PLUS, TRANSMISSION.format(i=1, joint="hip_a")), TRANSMISSION.format(i=2, joint="hip_a")),
        {},
        "is in two transmissions",
    ),
    (
        "no actuated joints",
        "r.urdf",
        URDF_PLUS.replace('independent="true"', 'independent="false"'),
        {},
        "declares no actuated joints",
    ),
    (
        "unknown actuated joint",
        "r.urdf",
        URDF_PLUS,
        {"actuated": ["hip_a", "wrist"]},
        "actuated joint 'wrist' is not in the model",
    ),
    (
        "actuated given as one string",
        "r.urdf",
        URDF_PLUS,
        {"actuated": "hip_a"},
        "must be a list of joint names",
    ),
    ("NaN q_reference", "r.urdf", URDF_PLUS, {"q_reference": [np.nan, 0, 0, 0]}, "NaN or inf at indices [0]"),
    (
        "q_reference of the wrong size",
        "r.urdf",
        URDF_PLUS,
        {"q_reference": [0.0, 0.0]},
        "must have shape (4,)",
    ),
    (
        "complex q_reference",
        "r.urdf",
        URDF_PLUS,
        {"q_reference": np.array(Q_REF) + 1j},
        "must be real numbers",
    ),
    ("unknown format", "r.urdf", URDF_PLUS, {"format": "sdf"}, "format 'sdf' is not one of"),
    (
        "option the reader does not take",
        "r.urdf",
        URDF_PLUS,
        {"closure_type": "weld"},
        "not read by the 'urdf+' reader",
    ),
    (
        "yaml frame not in the model",
        "robot.urdf",
        YAML_URDF,
        {"yaml_text": YAML.replace("tip_b", "tip_c")},
        "names frame 'tip_c'",
    ),
    (
        "yaml closure type unknown",
        "robot.urdf",
        YAML_URDF,
        {"yaml_text": YAML.replace("'3d'", "'4d'")},
        "type[0] '4d'",
    ),
    (
        "yaml unknown key",
        "robot.urdf",
        YAML_URDF,
        {"yaml_text": YAML + "gears: [1]\n"},
        "unknown keys ['gears']",
    ),
    (
        "yaml motor not a joint",
        "robot.urdf",
        YAML_URDF,
        {"yaml_text": YAML.replace("'hip_b'", "'hip_c'")},
        "name_mot 'hip_c' is not a joint",
    ),
    ("yaml not a mapping", "robot.urdf", YAML_URDF, {"yaml_text": "- 1\n- 2\n"}, "is a mapping"),
    (
        "yaml broken syntax",
        "robot.urdf",
        YAML_URDF,
        {"yaml_text": "closed_loop: [[a, b\n"},
        "not a valid YAML",
    ),
    (
        "yaml lengths differ",
        "robot.urdf",
        YAML_URDF,
        {"yaml_text": YAML.replace("type: ['3d']", "type: ['3d', '6d']")},
        "one type per pair",
    ),
    (
        "onshape frame without its pair",
        "r.urdf",
        ONSHAPE.replace("closing_tip_2", "closing_top_2"),
        {"actuated": ["hip_a", "hip_b"]},
        "is missing; each closing_ frame comes in a pair",
    ),
    (
        "onshape unknown closure type",
        "r.urdf",
        ONSHAPE,
        {"actuated": ["hip_a"], "closure_type": "hinge"},
        "closure_type 'hinge' is not one of",
    ),
    (
        "mjcf body and joint share a name",
        "r.xml",
        MJCF.replace('name="knee_a"', 'name="rod_a"'),
        {},
        "share the names ['rod_a']",
    ),
    (
        "mjcf pos written as a Python repr",
        "r.xml",
        MJCF.replace('<body name="rod_a" pos="0.1 0 0">', '<body name="rod_a" pos="np.float64(0.1) 0 0">'),
        {},
        "pos='np.float64(0.1) 0 0' is not a list of finite numbers",
    ),
    (
        "mjcf mass not finite",
        "r.xml",
        MJCF.replace('mass="0.2"', 'mass="nan"', 1),
        {},
        "mass='nan' is not a list of finite numbers",
    ),
    (
        "mjcf connect to a missing site",
        "r.xml",
        MJCF.replace('site2="tip_b"', 'site2="tip_q"'),
        {},
        "names site 'tip_q'",
    ),
    (
        "mjcf tendon equality refused",
        "r.xml",
        MJCF.replace("</equality>", '<tendon tendon1="t"/></equality>'),
        {},
        "<tendon>",
    ),
    (
        "mjcf actuator on a missing joint",
        "r.xml",
        MJCF.replace('joint="hip_b"', 'joint="hip_q"'),
        {},
        "names joint 'hip_q'",
    ),
    (
        "mjcf non-linear joint coupling",
        "r.xml",
        MJCF.replace(
            "</equality>", '<joint joint1="knee_b" joint2="knee_a" polycoef="0 1 0.5 0 0"/></equality>'
        ),
        {},
        "is not linear",
    ),
    (
        "mjcf root is not mujoco",
        "r.xml",
        "<robot name='x'><link name='a'/></robot>".replace("robot", "model"),
        {},
        "root element is <model>",
    ),
]


@pytest.mark.parametrize("case, name, text, kwargs, fragment", CASES, ids=[c[0] for c in CASES])
def test_bad_files_are_typed_errors_naming_the_fault(tmp_path, case, name, text, kwargs, fragment):
    kwargs = dict(kwargs)
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    if "yaml_text" in kwargs:
        (tmp_path / "robot.yaml").write_text(kwargs.pop("yaml_text"), encoding="utf-8")
    kwargs.setdefault("q_reference", Q_REF)
    with pytest.raises(DescriptionError) as info:
        ppm_pin.load(path, **kwargs)
    assert fragment in str(info.value), f"{case}: {info.value}"


def test_at_least_thirty_bad_files():
    assert len(CASES) >= 30


def test_a_directory_is_not_reported_as_missing(tmp_path):
    (tmp_path / "robot.urdf").write_text(URDF_PLUS)
    with pytest.raises(DescriptionError, match="is a directory, not a robot file.*robot.urdf"):
        ppm_pin.load(tmp_path)


def test_a_missing_file_says_so(tmp_path):
    with pytest.raises(DescriptionError, match="does not exist"):
        ppm_pin.load(tmp_path / "nothing.urdf")


def test_closures_that_are_not_loop_closures(tmp_path):
    from ppm_pin.description import MechanismDescription, read_description

    desc = read_description(HERE / "fivebar.xml")
    with pytest.raises(DescriptionError, match=r"closures\[0\] must be a LoopClosure, got int 1"):
        MechanismDescription(model=desc.model, closures=[1])
    twice = LoopClosure("tip", "rod_a", (0.15, 0, 0), "rod_b", (0.15, 0, 0))
    with pytest.raises(DescriptionError, match="two closures are named 'tip'"):
        MechanismDescription(model=desc.model, closures=[twice, twice])
