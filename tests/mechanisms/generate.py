"""Writes the test mechanisms of ``tests/test_mechanism_files.py`` in every format that can express them.

One geometry and one set of inertias per mechanism (the specs below) is written as URDF+,
URDF + ``robot.yaml`` (Gepetto convention), an onshape-to-robot-style URDF and MJCF, so the
readers can be compared with each other on identical physics. The files are committed;
``python tests/mechanisms/generate.py`` rewrites them, and a test checks they are current.

The same specs are also written as SDFormat (:func:`sdformat`), in the 1.6 pose convention (link
poses in the model frame, axes with ``use_parent_model_frame``) and in the 1.7 one (link poses
``relative_to`` their parent link, axes ``expressed_in`` a link): ``<name>_sdf16.sdf`` and
``<name>_sdf17.sdf``; a closure becomes the joint it models (``revolute``, ``ball``, ``fixed``,
``universal``), and
``geared_fourbar`` (SDFormat only) adds a ``gearbox`` joint.

Mechanisms (SI units, gravity -z; planar ones move in the x-z plane, joints about +y):

- ``fourbar``: crank 0.10 (actuated), coupler 0.25, rocker 0.20, ground 0.22; one knee closure
  between the coupler's and the rocker's tips: URDF+ ``revolute`` loop (an axis closure about y),
  onshape ``closing_knee_*`` frames (read as an axis closure), YAML ``3d``, MJCF ``connect``.
- ``fourbar_weld``: the same bars as one serial chain crank-coupler-rocker-stub, the 1 g stub
  welded at the ground pivot: URDF+ ``fixed`` loop, YAML ``6d``, MJCF ``weld`` (onshape: a
  fastened mate, read with ``closure_type="weld"``).
- ``delta``: a hanging 2-DoF planar delta (5R): shoulders at x = -+0.08 (both actuated), arms
  0.15, forearms 0.30; a 0.4 kg platform fixed to the left forearm's tip, the right forearm's tip
  closed onto it (axis closure in URDF+ and onshape, point elsewhere).
- ``ballrod``: a spatial crank-rod-slider: crank 0.08 about z (actuated), a ball joint at the
  crank tip made of three hinges x, y, z with 0.1 g bodies between them (MJCF's several joints
  in one body become one Pinocchio composite joint, in which no idle DoF can be chosen, so each
  hinge gets its own body in every format), rod 0.30, its far end ball-jointed (point closure) to
  a 0.5 kg slider on a rail along x at (0, 0.05, 0.10). The rod's spin about its axis is idle.
- ``leg``: a floating-base leg: 3 kg trunk (free joint in MJCF, ``floating_base=True`` for the
  URDFs), hip (actuated) - thigh 0.30 - knee - shank 0.30, a knee crank 0.06 on the trunk
  (actuated) and a rod 0.30 from the crank's tip to a point 0.06 down the shank: a knee linkage.
- ``leg_rig``: the same leg on a test rig (trunk fixed to the world), a ``foot`` frame at the
  shank's tip: a fully actuated four-bar leg (hip, knee crank).
- ``geared_fourbar`` (SDFormat only): the four-bar on a 2 kg ``frame`` link welded to the world,
  its crank driven through a gearbox (ratio 0.25, reference body ``frame``) by a rotor hinged on
  the frame at (-0.05, 0, 0): ``theta_crank = -0.25 theta_rotor``.
- ``rusr``, ``rurur``, ``rurur_swapped`` (SDFormat only, :func:`_spatial_fourbars`): a spatial RUSR
  four-bar (crank about z, a ``universal`` joint on the coupler, a ball at the rocker), and the same
  mechanism with the ball split into a revolute joint and a second ``universal`` joint through a
  massless knuckle; in ``rurur`` the second universal joint closes the loop, in ``rurur_swapped`` the
  first. One DoF, the crank; one dynamics for the three files.
- ``tripod``: a spatial 3-RPS parallel robot: legs from base points on a 0.10 m circle (a hinge
  tangent to it), an actuated slide along each leg, ball joints at a 0.06 m circle of a 0.5 kg
  platform 0.25 m up (leg 1's ball three hinges in the tree, legs 2 and 3 point closures); a
  ``tool`` frame at the platform's centre. Three DoF: height and two tilts.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


@dataclasses.dataclass(frozen=True)
class Body:
    name: str
    parent: str  # "base" for the fixed base (the world)
    joint: str | None  # joint name (None: fixed to its parent)
    kind: str  # "revolute", "prismatic", "fixed", "floating", "universal" (SDFormat only)
    origin: tuple = (0.0, 0.0, 0.0)  # joint origin in the parent frame [m]
    axis: tuple = (0.0, 1.0, 0.0)
    mass: float = 0.0
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0)  # principal moments at the COM [kg m^2]
    box: tuple | None = None  # visual box (full sizes) centred at box_at [m]
    box_at: tuple = (0.0, 0.0, 0.0)
    angle: float = 0.0  # rotation of the joint frame about the (coordinate) axis at the origin [rad]
    axis2: tuple | None = None  # a universal joint's second axis; both axes in the body's frame

    @property
    def rpy(self) -> tuple:
        return tuple(self.angle * a for a in self.axis) if self.kind == "revolute" else (0.0, 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Closure:
    name: str
    body_a: str
    xyz_a: tuple
    body_b: str
    xyz_b: tuple
    kind: str  # "axis" (URDF+ revolute; point in formats without axis closures), "point", "weld",
    # "universal" (SDFormat only: axis fixed in body_a, in its frame, then axis2 fixed in body_b, in its frame)
    axis: tuple = (0.0, 1.0, 0.0)
    axis2: tuple | None = None


@dataclasses.dataclass(frozen=True)
class Gear:
    """An SDFormat ``gearbox`` joint: ``theta_child = -ratio theta_parent`` about the bodies' y axes,
    both angles measured from ``reference``."""

    name: str
    parent: str
    child: str
    reference: str
    ratio: float


@dataclasses.dataclass(frozen=True)
class Mechanism:
    name: str
    bodies: tuple
    closures: tuple
    actuated: tuple
    floating: bool = False
    formats: tuple = ("urdf+", "urdf+yaml", "onshape", "mjcf")
    gears: tuple = ()


def bar(name, parent, joint, length, mass, origin=(0.0, 0.0, 0.0), axis=(0.0, 1.0, 0.0), angle=0.0) -> Body:
    """A bar along its x axis from the joint, 1 cm thick (nonzero spin inertia)."""
    i_long = mass * 1e-4
    i_trans = mass * length**2 / 12 + i_long
    return Body(
        name,
        parent,
        joint,
        "revolute",
        origin,
        axis,
        mass,
        (length / 2, 0.0, 0.0),
        (i_long, i_trans, i_trans),
        (length, 0.012, 0.012),
        (length / 2, 0.0, 0.0),
        angle,
    )


def tiny(name, parent, joint, axis, origin=(0.0, 0.0, 0.0), angle=0.0) -> Body:
    """A 0.1 g body between the hinges of a ball joint (MuJoCo refuses massless moving bodies)."""
    return Body(
        name, parent, joint, "revolute", origin, axis, 1e-4, (0.0, 0.0, 0.0), (1e-9, 1e-9, 1e-9), angle=angle
    )


FOURBAR = Mechanism(
    "fourbar",
    (
        bar("crank", "base", "crank_joint", 0.10, 0.2, angle=-1.3172593894416864),
        bar("coupler", "crank", "coupler_joint", 0.25, 0.5, (0.10, 0.0, 0.0), angle=0.904566250093997),
        bar("rocker", "base", "rocker_joint", 0.20, 0.4, (0.22, 0.0, 0.0), angle=-1.3994900222494744),
    ),
    (Closure("knee", "coupler", (0.25, 0.0, 0.0), "rocker", (0.20, 0.0, 0.0), "axis"),),
    ("crank_joint",),
)
FOURBAR_WELD = Mechanism(
    "fourbar_weld",
    (
        bar("crank", "base", "crank_joint", 0.10, 0.2, angle=-1.406944072622865),
        bar("coupler", "crank", "coupler_joint", 0.25, 0.5, (0.10, 0.0, 0.0), angle=0.9967459165858428),
        bar("rocker", "coupler", "knee_joint", 0.20, 0.4, (0.25, 0.0, 0.0), angle=2.1092077749647644),
        Body(
            "stub",
            "rocker",
            "ground_joint",
            "revolute",
            (0.20, 0.0, 0.0),
            (0.0, 1.0, 0.0),
            1e-3,
            (0.0, 0.0, 0.0),
            (1e-7, 1e-7, 1e-7),
            angle=-1.6990096189278716,
        ),
        Body("ground_pivot", "base", None, "fixed", (0.22, 0.0, 0.0)),
    ),
    (Closure("ground", "stub", (0.0, 0.0, 0.0), "ground_pivot", (0.0, 0.0, 0.0), "weld"),),
    ("crank_joint",),
)
DELTA = Mechanism(
    "delta",
    (
        bar("arm_l", "base", "shoulder_l", 0.15, 0.3, (-0.08, 0.0, 0.0), angle=1.882159632379832),
        bar("forearm_l", "arm_l", "elbow_l", 0.30, 0.2, (0.15, 0.0, 0.0), angle=-0.7650538604153421),
        Body(
            "platform",
            "forearm_l",
            None,
            "fixed",
            (0.30, 0.0, 0.0),
            mass=0.4,
            inertia=(2e-4, 2e-4, 2e-4),
            box=(0.04, 0.03, 0.01),
        ),
        bar("arm_r", "base", "shoulder_r", 0.15, 0.3, (0.08, 0.0, 0.0), angle=1.2142294044859978),
        bar("forearm_r", "arm_r", "elbow_r", 0.30, 0.2, (0.15, 0.0, 0.0), angle=0.7930507051526178),
    ),
    (Closure("apex", "forearm_r", (0.30, 0.0, 0.0), "platform", (0.0, 0.0, 0.0), "axis"),),
    ("shoulder_l", "shoulder_r"),
)
BALLROD = Mechanism(
    "ballrod",
    (
        bar("crank", "base", "crank_joint", 0.08, 0.3, axis=(0.0, 0.0, 1.0), angle=0.20712604828434825),
        tiny("ball_a", "crank", "ball_x", (1.0, 0.0, 0.0), (0.08, 0.0, 0.0), angle=0.022085638301104077),
        tiny("ball_b", "ball_a", "ball_y", (0.0, 1.0, 0.0), angle=-0.34272095247124984),
        bar("rod", "ball_b", "ball_z", 0.30, 0.6, axis=(0.0, 0.0, 1.0), angle=-0.07577233241333176),
        Body(
            "slider",
            "base",
            "slide",
            "prismatic",
            (0.35913616102222273, 0.05, 0.10),
            (1.0, 0.0, 0.0),
            0.5,
            (0.0, 0.0, 0.0),
            (1e-3, 1e-3, 1e-3),
            (0.04, 0.03, 0.03),
        ),
    ),
    (Closure("rod_end", "rod", (0.30, 0.0, 0.0), "slider", (0.0, 0.0, 0.0), "point"),),
    ("crank_joint",),
)
LEG = Mechanism(
    "leg",
    (
        Body(
            "trunk",
            "base",
            "trunk_free",
            "floating",
            mass=3.0,
            com=(0.0, 0.0, 0.05),
            inertia=(0.02, 0.03, 0.02),
            box=(0.12, 0.08, 0.1),
            box_at=(0.0, 0.0, 0.05),
        ),
        bar("thigh", "trunk", "hip", 0.30, 0.8, angle=1.168203776304351),
        bar("shank", "thigh", "knee", 0.30, 0.5, (0.30, 0.0, 0.0), angle=-0.7657042785787835),
        bar("knee_crank", "trunk", "crank_joint", 0.06, 0.2, angle=0.40249949772556626),
        bar("rod", "knee_crank", "rod_joint", 0.30, 0.2, (0.06, 0.0, 0.0), angle=0.7657042785787849),
    ),
    (Closure("knee_link", "rod", (0.30, 0.0, 0.0), "shank", (0.06, 0.0, 0.0), "axis"),),
    ("hip", "crank_joint"),
    floating=True,
)
LEG_RIG = Mechanism(
    "leg_rig",
    (
        *(dataclasses.replace(b, parent="base") if b.parent == "trunk" else b for b in LEG.bodies[1:]),
        Body("foot", "shank", None, "fixed", (0.30, 0.0, 0.0), mass=1e-4, inertia=(1e-9, 1e-9, 1e-9)),
    ),
    LEG.closures,
    ("hip", "crank_joint"),
)


def _tripod() -> Mechanism:
    """A 3-RPS tripod: a revolute base joint (axis tangent to the base circle), an actuated slide
    along the leg, and a spherical joint at the platform, on each of three legs."""
    rb, rp, h = 0.10, 0.06, 0.25
    bodies: list[Body] = []
    closures: list[Closure] = []
    tops = []
    for i, deg in enumerate((90.0, 210.0, 330.0), start=1):
        th = math.radians(deg)
        b = (rb * math.cos(th), rb * math.sin(th), 0.0)
        top = (rp * math.cos(th), rp * math.sin(th), h)
        d = tuple(t - bb for t, bb in zip(top, b))
        length = math.sqrt(sum(x * x for x in d))
        d = tuple(x / length for x in d)
        tangent = (-math.sin(th), math.cos(th), 0.0)
        tip = tuple(length * x for x in d)
        tops.append((top, tip))
        bodies.append(
            Body(
                f"housing_{i}",
                "base",
                f"tilt_{i}",
                "revolute",
                b,
                tangent,
                0.3,
                tuple(0.06 * x for x in d),
                (3e-4, 3e-4, 2e-4),
                (0.03, 0.03, 0.03),
            )
        )
        bodies.append(
            Body(
                f"rod_{i}",
                f"housing_{i}",
                f"slide_{i}",
                "prismatic",
                (0.0, 0.0, 0.0),
                d,
                0.2,
                tuple(0.7 * length * x for x in d),
                (2e-4, 2e-4, 1e-4),
                (0.015, 0.015, 0.015),
                tip,
            )
        )
    (top1, tip1), _, _ = tops
    bodies += [
        tiny("ball_1a", "rod_1", "ball_1x", (1.0, 0.0, 0.0), tip1),
        tiny("ball_1b", "ball_1a", "ball_1y", (0.0, 1.0, 0.0)),
        Body(
            "platform",
            "ball_1b",
            "ball_1z",
            "revolute",
            (0.0, 0.0, 0.0),
            (0.0, 0.0, 1.0),
            0.5,
            (-top1[0], -top1[1], 0.0),
            (1.2e-3, 1.2e-3, 2.2e-3),
            (0.14, 0.14, 0.01),
            (-top1[0], -top1[1], 0.0),
        ),
        Body(
            "tool",
            "platform",
            None,
            "fixed",
            (-top1[0], -top1[1], 0.0),
            mass=1e-4,
            inertia=(1e-9, 1e-9, 1e-9),
        ),
    ]
    for i in (2, 3):
        top, tip = tops[i - 1]
        on_platform = tuple(t - t1 for t, t1 in zip(top, top1))
        closures.append(Closure(f"ball_{i}", f"rod_{i}", tip, "platform", on_platform, "point"))
    return Mechanism("tripod", tuple(bodies), tuple(closures), ("slide_1", "slide_2", "slide_3"))


TRIPOD = _tripod()
MECHANISMS = (FOURBAR, FOURBAR_WELD, DELTA, BALLROD, LEG, LEG_RIG, TRIPOD)
GEARED_FOURBAR = Mechanism(
    "geared_fourbar",
    (
        Body("frame", "base", None, "fixed", mass=2.0, inertia=(0.01, 0.01, 0.01)),
        *(dataclasses.replace(b, parent="frame") if b.parent == "base" else b for b in FOURBAR.bodies),
        Body(
            "rotor",
            "frame",
            "rotor_joint",
            "revolute",
            (-0.05, 0.0, 0.0),
            mass=0.05,
            inertia=(2e-5, 4e-5, 2e-5),
        ),
    ),
    FOURBAR.closures,
    ("rotor_joint",),
    formats=("sdformat",),
    gears=(Gear("crank_gear", "rotor", "crank", "frame", 0.25),),
)


def _unit(v) -> tuple:
    n = math.sqrt(sum(x * x for x in v))
    return tuple(x / n for x in v)


def _cross(a, b) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _sub(a, b) -> tuple:
    return tuple(x - y for x, y in zip(a, b))


def _spatial_fourbars() -> tuple[Mechanism, Mechanism, Mechanism]:
    """RUSR and its R-U-R-U-R split (SDFormat only; every link frame parallel to the world's at the
    file's configuration, so axes and offsets are world vectors).

    Crank about z at O, its tip A; rocker about x at D, its tip B; coupler AB. The universal joint
    ``cross`` at A turns about z (fixed in the crank), then about u2 = z x AB / |z x AB| (fixed in the
    coupler): AB is not in the plane of the two axes, so the coupler's spin about AB is locked.
    ``rusr``: a ball at B (point closure). The split replaces the ball by a massless knuckle: a revolute
    ``roll`` about AB on the coupler, then the universal ``socket`` (u3 = AB x x / |AB x x| fixed in the
    knuckle, then x fixed in the rocker), three axes through B not in one plane: a ball joint, so the
    three files are one mechanism with the same dynamics. ``rurur``: ``cross`` in the tree, ``socket``
    (listed last) closes the loop; ``rurur_swapped``: ``socket`` (written rocker -> knuckle: axis x, then
    u3) in the tree, ``cross`` closes the loop. Mobility: 6 (n - 1 - j) + sum f = 6 (4 - 1 - 4) + 7 = 1
    (RUSR) and 6 (5 - 1 - 5) + 7 = 1 (RURUR), the crank angle.
    """
    O, A, D, B = (0.0, 0.0, 0.0), (0.10, 0.0, 0.0), (0.05, 0.22, 0.0), (0.05, 0.22, 0.18)
    AB = _sub(B, A)
    z, x = (0.0, 0.0, 1.0), (1.0, 0.0, 0.0)
    u2, w = _unit(_cross(z, AB)), _unit(AB)
    u3 = _unit(_cross(AB, x))
    mid = tuple(0.5 * c for c in AB)
    crank = Body(
        "crank", "base", "crank_joint", "revolute", O, z, 0.2, (0.05, 0.0, 0.0), (2e-5, 1.8e-4, 1.8e-4)
    )
    rocker = Body(
        "rocker", "base", "rocker_joint", "revolute", D, x, 0.4, (0.0, 0.0, 0.09), (1.1e-3, 1.1e-3, 4e-5)
    )
    coupler_at_a = Body(
        "coupler", "crank", "cross", "universal", _sub(A, O), z, 0.5, mid, (3e-3, 3e-3, 1e-4), axis2=u2
    )
    knuckle = Body("knuckle", "coupler", "roll", "revolute", AB, w)
    rusr = Mechanism(
        "rusr",
        (crank, coupler_at_a, rocker),
        (Closure("ball", "coupler", AB, "rocker", _sub(B, D), "point"),),
        ("crank_joint",),
        formats=("sdformat",),
    )
    rurur = Mechanism(
        "rurur",
        (crank, coupler_at_a, knuckle, rocker),
        (Closure("socket", "knuckle", (0.0, 0.0, 0.0), "rocker", _sub(B, D), "universal", u3, x),),
        ("crank_joint",),
        formats=("sdformat",),
    )
    swapped = Mechanism(
        "rurur_swapped",
        (
            crank,
            rocker,
            Body("knuckle", "rocker", "socket", "universal", _sub(B, D), x, axis2=u3),
            Body("coupler", "knuckle", "roll", "revolute", (0.0, 0.0, 0.0), w, 0.5,
                 tuple(-c for c in mid), (3e-3, 3e-3, 1e-4)),
        ),
        (Closure("cross", "crank", _sub(A, O), "coupler", _sub(A, B), "universal", z, u2),),
        ("crank_joint",),
        formats=("sdformat",),
    )  # fmt: skip
    return rusr, rurur, swapped


RUSR, RURUR, RURUR_SWAPPED = _spatial_fourbars()
SDF_MECHANISMS = (
    FOURBAR,
    FOURBAR_WELD,
    DELTA,
    BALLROD,
    LEG,
    TRIPOD,
    GEARED_FOURBAR,
    RUSR,
    RURUR,
    RURUR_SWAPPED,
)
"""The mechanisms also written as SDFormat (leg_rig is the leg with a fixed trunk: nothing new)."""


def _v(t) -> str:
    return " ".join(repr(float(x)) for x in t)


# ---------------------------------------------------------------- URDF
def _urdf_link(b: Body) -> str:
    out = f'  <link name="{b.name}">\n'
    if b.mass:
        ixx, iyy, izz = b.inertia
        out += (
            f'    <inertial><origin xyz="{_v(b.com)}" rpy="0 0 0"/><mass value="{b.mass!r}"/>\n'
            f'      <inertia ixx="{ixx!r}" ixy="0" ixz="0" iyy="{iyy!r}" iyz="0" izz="{izz!r}"/></inertial>\n'
        )
    if b.box:
        out += (
            f'    <visual><origin xyz="{_v(b.box_at)}" rpy="0 0 0"/>'
            f'<geometry><box size="{_v(b.box)}"/></geometry></visual>\n'
        )
    return out + "  </link>\n"


def _urdf_joint(b: Body, independent: bool | None) -> str:
    kind = "fixed" if b.joint is None else b.kind
    name = b.joint or f"{b.name}_fixed"
    mark = "" if independent is None or kind == "fixed" else f' independent="{str(independent).lower()}"'
    out = (
        f'  <joint name="{name}" type="{kind}"{mark}>\n'
        f'    <origin xyz="{_v(b.origin)}" rpy="{_v(b.rpy)}"/><parent link="{b.parent}"/><child link="{b.name}"/>\n'
    )
    if kind != "fixed":
        out += f'    <axis xyz="{_v(b.axis)}"/><limit lower="-10" upper="10" effort="100" velocity="100"/>\n'
    return out + "  </joint>\n"


def _frame_link(name: str, parent: str, xyz, rpy=(0.0, 0.0, 0.0)) -> str:
    """A massless link on a fixed joint: a frame (the YAML's and onshape's closure frames)."""
    return (
        f'  <link name="{name}"/>\n'
        f'  <joint name="{name}_frame" type="fixed"><origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'
        f'<parent link="{parent}"/><child link="{name}"/></joint>\n'
    )


def urdf_tree(m: Mechanism, *, independent: bool, extra: str = "", comment: str = "") -> str:
    out = f'<?xml version="1.0"?>\n{comment}<robot name="{m.name}">\n'
    bodies = [b for b in m.bodies if b.kind != "floating"]
    root = "base"
    if m.floating:
        (trunk,) = [b for b in m.bodies if b.kind == "floating"]
        out += _urdf_link(trunk)
        root = trunk.name
    else:
        out += '  <link name="base"/>\n'
    for b in bodies:
        out += _urdf_link(b)
        b2 = dataclasses.replace(b, parent=root if b.parent in ("base", "trunk") and m.floating else b.parent)
        out += _urdf_joint(b2, (b.joint in m.actuated) if independent else None)
    return out + extra + "</robot>\n"


def urdf_plus(m: Mechanism) -> str:
    loops = ""
    for c in m.closures:
        kind = {"axis": "revolute", "point": "spherical", "weld": "fixed"}[c.kind]
        loops += (
            f'  <loop name="{c.name}" type="{kind}">\n'
            f'    <predecessor link="{c.body_a}"><origin xyz="{_v(c.xyz_a)}" rpy="0 0 0"/></predecessor>\n'
            f'    <successor link="{c.body_b}"><origin xyz="{_v(c.xyz_b)}" rpy="0 0 0"/></successor>\n'
        )
        if c.kind == "axis":
            loops += f'    <axis xyz="{_v(c.axis)}"/>\n'
        loops += "  </loop>\n"
    return urdf_tree(m, independent=True, extra=loops)


def urdf_yaml(m: Mechanism) -> tuple[str, str]:
    frames, pairs, types = "", [], []
    for c in m.closures:
        a, b = f"{c.name}_a", f"{c.name}_b"
        frames += _frame_link(a, c.body_a, c.xyz_a) + _frame_link(b, c.body_b, c.xyz_b)
        pairs.append(f"['{a}', '{b}']")
        types.append("'6d'" if c.kind == "weld" else "'3d'")
    motors = ", ".join(f"'{j}'" for j in m.actuated)
    yaml = f"closed_loop: [{', '.join(pairs)}]\ntype: [{', '.join(types)}]\nname_mot: [{motors}]\n"
    return urdf_tree(m, independent=False, extra=frames), yaml


def onshape(m: Mechanism) -> str:
    frames = ""
    for c in m.closures:
        # A revolute mate's connector has its Z along the hinge (here y: a rotation of -90 deg about x).
        rpy = (-math.pi / 2, 0.0, 0.0) if c.kind == "axis" else (0.0, 0.0, 0.0)
        frames += _frame_link(f"closing_{c.name}_1", c.body_a, c.xyz_a, rpy)
        frames += _frame_link(f"closing_{c.name}_2", c.body_b, c.xyz_b, rpy)
    note = "<!-- onshape-to-robot style export (hand-written test file) -->\n"
    return urdf_tree(m, independent=False, extra=frames, comment=note)


# ---------------------------------------------------------------- MJCF
def mjcf(m: Mechanism) -> str:
    children: dict[str, list[Body]] = {}
    for b in m.bodies:
        children.setdefault(b.parent, []).append(b)
    sites: dict[str, list[tuple[str, tuple]]] = {}
    for c in m.closures:
        sites.setdefault(c.body_a, []).append((f"{c.name}_a", c.xyz_a))
        sites.setdefault(c.body_b, []).append((f"{c.name}_b", c.xyz_b))

    def body(b: Body, depth: int) -> str:
        pad = "  " * depth
        euler = f' euler="{_v(b.rpy)}"' if any(b.rpy) else ""
        out = f'{pad}<body name="{b.name}" pos="{_v(b.origin)}"{euler}>\n'
        if b.kind == "floating":
            out += f'{pad}  <freejoint name="{b.joint}"/>\n'
        elif b.joint is not None:
            kind = "slide" if b.kind == "prismatic" else "hinge"
            out += f'{pad}  <joint name="{b.joint}" type="{kind}" axis="{_v(b.axis)}"/>\n'
        if b.mass:
            out += f'{pad}  <inertial pos="{_v(b.com)}" mass="{b.mass!r}" diaginertia="{_v(b.inertia)}"/>\n'
        if b.box:
            half = tuple(0.5 * s for s in b.box)
            out += f'{pad}  <geom type="box" size="{_v(half)}" pos="{_v(b.box_at)}"/>\n'
        for name, xyz in sites.get(b.name, []):
            out += f'{pad}  <site name="{name}" pos="{_v(xyz)}"/>\n'
        for child in children.get(b.name, []):
            out += body(child, depth + 1)
        return out + f"{pad}</body>\n"

    out = (
        f'<mujoco model="{m.name}">\n  <compiler angle="radian" inertiafromgeom="false"/>\n'
        '  <option gravity="0 0 -9.81" timestep="0.001"><flag contact="disable"/></option>\n'
        '  <default><geom contype="0" conaffinity="0" mass="0"/></default>\n  <worldbody>\n'
    )
    for name, xyz in sites.get("base", []):
        out += f'    <site name="{name}" pos="{_v(xyz)}"/>\n'
    for b in children.get("base", []):
        if b.kind == "fixed" and b.joint is None and not b.mass:  # a frame on the world
            for name, xyz in sites.get(b.name, []):
                pos = tuple(o + x for o, x in zip(b.origin, xyz))
                out += f'    <site name="{name}" pos="{_v(pos)}"/>\n'
            continue
        out += body(b, 2)
    out += "  </worldbody>\n  <equality>\n"
    for c in m.closures:
        tag = "weld" if c.kind == "weld" else "connect"
        out += f'    <{tag} name="{c.name}" site1="{c.name}_a" site2="{c.name}_b"/>\n'
    out += "  </equality>\n  <actuator>\n"
    for j in m.actuated:
        out += f'    <motor name="{j}_motor" joint="{j}"/>\n'
    return out + "  </actuator>\n</mujoco>\n"


# ---------------------------------------------------------------- SDFormat
def _rotation(axis, angle: float) -> list[list[float]]:
    """Rodrigues' rotation about the unit ``axis`` by ``angle`` [rad]."""
    x, y, z = axis
    c, s, t = math.cos(angle), math.sin(angle), 1.0 - math.cos(angle)
    return [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]


def _mat(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _apply(R, v):
    return tuple(sum(R[i][k] * v[k] for k in range(3)) for i in range(3))


def _rpy(R) -> tuple:
    """Roll, pitch, yaw of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` [rad] (no gimbal lock in these files)."""
    pitch = math.asin(max(-1.0, min(1.0, -R[2][0])))
    return (math.atan2(R[2][1], R[2][2]), pitch, math.atan2(R[1][0], R[0][0]))


def _world_poses(m: Mechanism) -> dict[str, tuple]:
    """Each body's frame (rotation, origin) in the world at the zero configuration."""
    poses: dict[str, tuple] = {"base": ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], (0.0, 0.0, 0.0))}
    for b in m.bodies:
        R_p, p_p = poses[b.parent]
        R_j = _rotation(b.axis, b.angle) if b.kind == "revolute" else _rotation((0.0, 0.0, 1.0), 0.0)
        origin = tuple(p + o for p, o in zip(p_p, _apply(R_p, b.origin)))
        poses[b.name] = (_mat(R_p, R_j), origin)
    return poses


def _sdf_pose(R, p, relative_to: str | None = None) -> str:
    attr = f' relative_to="{relative_to}"' if relative_to else ""
    return f"<pose{attr}>{_v(p)} {_v(_rpy(R))}</pose>"


def _relative(poses, frame: str, body: str) -> tuple:
    """Body's pose in ``frame`` (rotation, origin)."""
    R_f, p_f = poses[frame]
    R_b, p_b = poses[body]
    Rt = [list(r) for r in zip(*R_f)]
    return _mat(Rt, R_b), _apply(Rt, tuple(b - f for b, f in zip(p_b, p_f)))


MODEL_FRAME = "__model__"
UNIVERSAL_LIMITS = (
    "<limit><lower>-1.5</lower><upper>1.25</upper></limit>",
    "<limit><lower>-2</lower><upper>2.5</upper></limit>",
)
"""A tree universal joint's ``<limit>`` per axis (different, to see each reach its own joint)."""


def sdformat(m: Mechanism, version: str) -> str:
    """``m`` as SDFormat ``version`` ("1.6": poses in the model frame, axes in it; "1.7": poses
    relative to the parent link, axes expressed in the joint's child link or the closure's first link)."""
    new = version != "1.6"
    poses = _world_poses(m)
    identity = poses["base"][0]
    out = f'<?xml version="1.0"?>\n<sdf version="{version}">\n  <model name="{m.name}">\n'
    for b in m.bodies:
        out += f'    <link name="{b.name}">\n'
        if new and b.parent != "base" and b.kind != "floating":
            R, p = _relative(poses, b.parent, b.name)
            out += f"      {_sdf_pose(R, p, b.parent)}\n"
        else:
            out += f"      {_sdf_pose(*poses[b.name])}\n"
        ixx, iyy, izz = b.inertia
        out += (
            f"      <inertial><pose>{_v(b.com)} 0 0 0</pose><mass>{b.mass!r}</mass>\n"
            f"        <inertia><ixx>{ixx!r}</ixx><iyy>{iyy!r}</iyy><izz>{izz!r}</izz>"
            "<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>\n"
        )
        if b.box:
            out += (
                f'      <visual name="{b.name}_box"><pose>{_v(b.box_at)} 0 0 0</pose>'
                f"<geometry><box><size>{_v(b.box)}</size></box></geometry></visual>\n"
            )
        out += "    </link>\n"

    def axis(xyz_world, frame: str, tag: str = "axis", joint_frame: str | None = None) -> str:
        """``<tag>`` opened, its ``<xyz>``: 1.7 expressed in ``frame``; 1.6 in the model frame, or in the
        joint frame when ``joint_frame`` (the joint's child: its pose has no rotation) is given."""
        if new:
            local = _apply([list(r) for r in zip(*poses[frame][0])], xyz_world)
            return f'<{tag}><xyz expressed_in="{MODEL_FRAME if frame == "base" else frame}">{_v(local)}</xyz>'
        if joint_frame is not None:
            return (
                f"<{tag}><xyz>{_v(_apply([list(r) for r in zip(*poses[joint_frame][0])], xyz_world))}</xyz>"
            )
        return f"<{tag}><xyz>{_v(xyz_world)}</xyz><use_parent_model_frame>1</use_parent_model_frame>"

    def universal(b_axis, b_axis2, parent: str, child: str, limits: tuple[str, str]) -> str:
        """A universal joint's two axes: ``<axis>`` fixed in ``parent`` (1.7: expressed in it; 1.6: in the
        model frame), ``<axis2>`` fixed in ``child`` (1.7: expressed in it; 1.6: in the joint frame),
        both given in ``child``'s frame."""
        R = poses[child][0]
        return (
            f"{axis(_apply(R, b_axis), parent)}{limits[0]}</axis>"
            f"{axis(_apply(R, b_axis2), child, 'axis2', child)}{limits[1]}</axis2>"
        )

    for b in m.bodies:
        if b.kind == "floating":
            continue
        parent = "world" if b.parent == "base" else b.parent
        kind = "fixed" if b.joint is None else b.kind
        name = b.joint or f"{b.name}_fixed"
        out += f'    <joint name="{name}" type="{kind}"><parent>{parent}</parent><child>{b.name}</child>'
        if kind == "universal":
            out += universal(b.axis, b.axis2, b.parent, b.name, UNIVERSAL_LIMITS)
        elif kind != "fixed":
            out += axis(_apply(poses[b.name][0], b.axis), b.name)
            out += "<limit><lower>-10</lower><upper>10</upper></limit></axis>"
        out += "</joint>\n"
    for c in m.closures:
        kind = {"axis": "revolute", "point": "ball", "weld": "fixed", "universal": "universal"}[c.kind]
        out += (
            f'    <joint name="{c.name}" type="{kind}"><parent>{c.body_a}</parent><child>{c.body_b}</child>'
            f"<pose>{_v(c.xyz_b)} 0 0 0</pose>"
        )
        if kind == "revolute":
            out += axis(_apply(poses[c.body_a][0], c.axis), c.body_a) + "</axis>"
        if kind == "universal":  # c.axis in body_a's frame, c.axis2 in body_b's
            R_b = [list(r) for r in zip(*poses[c.body_b][0])]
            a_in_b = _apply(R_b, _apply(poses[c.body_a][0], c.axis))
            out += universal(a_in_b, c.axis2, c.body_a, c.body_b, ("", ""))
        out += "</joint>\n"
    for g in m.gears:
        out += (
            f'    <joint name="{g.name}" type="gearbox"><parent>{g.parent}</parent><child>{g.child}</child>'
            f"<gearbox_reference_body>{g.reference}</gearbox_reference_body>"
            f"<gearbox_ratio>{g.ratio!r}</gearbox_ratio>"
            f"{axis(_apply(identity, (0.0, 1.0, 0.0)), g.parent)}</axis>"
            f"{axis(_apply(identity, (0.0, 1.0, 0.0)), g.child).replace('<axis>', '<axis2>')}</axis2></joint>\n"
        )
    return out + "  </model>\n</sdf>\n"


def files() -> dict[Path, str]:
    """Every generated file and its text."""
    out = {}
    for m in MECHANISMS:
        out[HERE / f"{m.name}_urdfplus.urdf"] = urdf_plus(m)
        tree, yaml = urdf_yaml(m)
        out[HERE / f"{m.name}_yaml" / "robot.urdf"] = tree
        out[HERE / f"{m.name}_yaml" / "robot.yaml"] = yaml
        out[HERE / f"{m.name}_onshape.urdf"] = onshape(m)
        out[HERE / f"{m.name}.xml"] = mjcf(m)
    for m in SDF_MECHANISMS:
        out[HERE / f"{m.name}_sdf16.sdf"] = sdformat(m, "1.6")
        out[HERE / f"{m.name}_sdf17.sdf"] = sdformat(m, "1.7")
    return out


def main() -> int:
    for path, text in files().items():
        path.parent.mkdir(exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(path.relative_to(HERE))
    return 0


if __name__ == "__main__":
    sys.exit(main())
