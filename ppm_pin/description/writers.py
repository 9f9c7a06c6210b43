"""Writers of robot files: a :class:`~ppm_pin.description.mechanism.MechanismDescription` as URDF+ or MJCF.

The readers turn five formats into one description (an open Pinocchio tree plus closures,
couplings, actuation and joint dynamics); the writers here turn a description back into a file
that this package's readers read into the same mechanism: the same joints (names, order, types,
placements, axes), the same bodies (each joint's merged inertia), the same closures, couplings,
actuated joints, springs and dampers. ``ppm_pin.save(model, path)`` writes a loaded model.

**The tree.** Every joint ``j`` of the Pinocchio model becomes one link (URDF) or body (MJCF)
whose frame is the joint frame: the joint's origin is ``model.jointPlacements[j]`` and the link
carries ``model.inertias[j]`` (mass, centre of mass, rotational inertia at it, in the joint
frame: the merged inertia of the file's links on that joint). The link is named after the
file's link on that joint (the ``BODY`` frame at the joint frame), else ``<joint>_link``. The
other links of the file (fixed to a moving one) are written massless, fixed at their frame's
placement, so their names stay (their mass is in the moving link's already).

**Closures** are written at the composed placements ``frame placement * (xyz, rpy)`` on the
link of the joint that carries each side, so a closure on a fixed link or on any frame is
written exactly.

================  ==========================================  ==========================================
description       URDF+                                       MJCF
================  ==========================================  ==========================================
revolute joint    ``revolute`` (``<limit>``)                  ``hinge`` (``range`` when limited)
continuous joint  ``continuous``                              ``hinge`` without range (MJCF has no
                                                              ``(cos, sin)`` joint: read back as a
                                                              revolute joint; the angle is the same)
prismatic joint   ``prismatic``                               ``slide``
free-flyer root   ``floating`` joint under a massless link    ``<freejoint>``
ball joint        refused (URDF has no ball joint)            ``ball``
other Pinocchio   refused by joint type                       refused by joint type
joint types
``point``         ``<loop type="spherical">``                 ``<connect site1 site2>``
``axis``          ``<loop type="revolute">`` + ``<axis>``     two ``<connect>``: at the closure point and
                                                              one :data:`_AXIS_LEVER` along the axis
``weld``          ``<loop type="fixed">``                     ``<weld site1 site2>``
coupling          ``<coupling type="rolling">`` (``<mimic>``  ``<equality><joint polycoef="o r 0 0 0">``
                  when it has an offset or the two joints
                  are not on two branches)
actuated joints   ``<transmission>`` and ``independent=``     ``<actuator><motor joint>``
damping           ``<dynamics damping>``                      joint ``damping``
springs,          refused (URDF has none)                     joint ``stiffness``, ``springref``,
armature                                                      ``armature``
gravity           refused unless ``(0, 0, -9.81)``            ``<option gravity>``
================  ==========================================  ==========================================

Why the MJCF ``axis`` closure is two ``connect`` constraints: MuJoCo has no hinge equality; two
points on the hinge line held together leave exactly the rotation about that line (five
independent equations in six rows, the redundant one along the axis), which both MuJoCo and
this package's reader take as they are (the reader reads two ``point`` closures, ``<name>`` and
``<name>_axis``: the same constraint manifold, so the same dynamics).

Visual geometry is not written (it does not enter the dynamics; a viewer draws the skeleton).
MuJoCo's constraints are soft: ``solref``/``solimp`` set how soft (default: MuJoCo's own); see
:mod:`ppm_pin.paper.models.mujoco_model` for the stiffest settings.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from .._files import write_text_file
from ..errors import DescriptionError
from .mechanism import JointCoupling, LoopClosure, MechanismDescription

__all__ = ["WRITE_FORMATS", "write_format", "mjcf_string", "write_description"]

_log = logging.getLogger(__name__)

WRITE_FORMATS = ("urdf+", "mjcf")
"""Formats the writers write."""

_SUFFIX_FORMATS = {".urdf": "urdf+", ".xml": "mjcf", ".mjcf": "mjcf"}
"""The format a file suffix chooses when ``format`` is not given."""

_AXIS_LEVER = 0.1
"""Distance [m] along the hinge axis of the second ``connect`` of an ``axis`` closure in MJCF."""

BOUND_MASS = 1e-14
"""MuJoCo's ``<compiler boundmass>`` [kg] when a moving body is massless (MuJoCo refuses it otherwise)."""
BOUND_INERTIA = 1e-14
"""MuJoCo's ``<compiler boundinertia>`` [kg m^2] when a moving body has no rotational inertia."""

DEFAULT_GRAVITY = (0.0, 0.0, -9.81)
"""Gravity [m/s^2] a URDF implies (Pinocchio's and this package's default)."""

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_CONTINUOUS = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
_FLOAT_MAX = np.finfo(float).max


def _num(x) -> str:
    """A float in the shortest text that reads back to the same double."""
    return repr(float(x))


def _vec(values) -> str:
    return " ".join(_num(v) for v in values)


def write_format(path, format: str | None = None) -> str:
    """The format to write ``path`` in: ``format`` if given, else from the suffix (:data:`_SUFFIX_FORMATS`).

    Raises:
        DescriptionError: an unknown ``format``, or no ``format`` and a suffix that names none.
    """
    if format is not None:
        if format not in WRITE_FORMATS:
            raise DescriptionError(f"format {format!r} cannot be written; the writers write {WRITE_FORMATS}")
        return format
    suffix = Path(path).suffix.lower()
    if suffix not in _SUFFIX_FORMATS:
        raise DescriptionError(
            f"{str(path)!r}: the suffix {suffix!r} names no format to write; use one of "
            f"{sorted(_SUFFIX_FORMATS)} ({_SUFFIX_FORMATS}) or give format= one of {WRITE_FORMATS}"
        )
    return _SUFFIX_FORMATS[suffix]


# ----------------------------------------------------------------------------------------- the tree
@dataclasses.dataclass(frozen=True)
class _Joint:
    """One joint of the tree as both writers see it."""

    name: str
    kind: str  # "revolute", "continuous", "prismatic", "ball", "free"
    parent: int  # parent joint id
    placement: pin.SE3  # in the parent joint frame
    axis: tuple[float, float, float] | None
    lower: float
    upper: float
    effort: float
    velocity: float
    idx_q: int
    idx_v: int


@dataclasses.dataclass(frozen=True)
class _Fixed:
    """A massless link fixed to a joint's link (a link of the file merged into that body)."""

    name: str
    joint_name: str
    parent: int  # joint id carrying it
    placement: pin.SE3  # in that joint frame


@dataclasses.dataclass(frozen=True)
class _Side:
    joint: int
    placement: pin.SE3  # the closure placement in that joint frame


class _Tree:
    """The joints, links and closure placements of a description, checked for what a writer needs."""

    def __init__(self, desc: MechanismDescription, format: str) -> None:
        if not isinstance(desc, MechanismDescription):
            raise DescriptionError(f"expected a MechanismDescription, got {type(desc).__name__}")
        model = desc.model
        if not isinstance(model, pin.Model):
            raise DescriptionError(
                f"the description's model must be a pinocchio.Model, got {type(model).__name__}"
            )
        self.desc = desc
        self.model = model
        self.format = format
        self.joints: list[_Joint] = []
        for j in range(1, model.njoints):
            self.joints.append(self._joint(j, format))
        self.link = self._link_names()
        self.fixed = self._fixed_links()

    def _joint(self, j: int, format: str) -> _Joint:
        model = self.model
        jm = model.joints[j]
        short = jm.shortname()
        name = model.names[j]
        axis: tuple[float, float, float] | None = None
        if short in _REVOLUTE or short in _CONTINUOUS or short in _PRISMATIC:
            kind = "revolute" if short in _REVOLUTE else "continuous" if short in _CONTINUOUS else "prismatic"
            letter = short[-1]
            if short.endswith("Unaligned"):
                axis = tuple(float(a) for a in jm.extract().axis)  # type: ignore[assignment]
            else:
                axis = _AXES[letter]
        elif short == "JointModelSpherical":
            kind = "ball"
        elif short == "JointModelFreeFlyer":
            if model.parents[j] != 0:
                raise DescriptionError(
                    f"joint {name!r} is a free-flyer below the root; only the root may float"
                )
            kind = "free"
        else:
            kind = short
        supported = {
            "urdf+": ("revolute", "continuous", "prismatic", "free"),
            "mjcf": ("revolute", "continuous", "prismatic", "ball", "free"),
        }[format]
        if kind not in supported:
            hint = {
                "ball": 'URDF (and URDF+) has no ball joint; write MJCF (a <joint type="ball">)',
            }.get(kind, f"the writers write the joint types {sorted(set(supported) | {'ball'})}")
            raise DescriptionError(
                f"joint {name!r} is a Pinocchio {short}, which {format.upper()} cannot express here: {hint}"
            )
        iq, iv = jm.idx_q, jm.idx_v
        lower = upper = effort = velocity = math.inf
        if kind in ("revolute", "prismatic"):
            lower, upper = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
        if kind in ("revolute", "prismatic", "continuous"):
            effort, velocity = float(model.effortLimit[iv]), float(model.velocityLimit[iv])
        return _Joint(
            name, kind, int(model.parents[j]), pin.SE3(model.jointPlacements[j]), axis, lower, upper,
            effort, velocity, iq, iv,
        )  # fmt: skip

    def _link_names(self) -> dict[int, str]:
        """The link name of each joint id (0: the root link): the file's link at the joint frame."""
        model = self.model
        taken = set(model.names) | {f.name for f in model.frames}
        out: dict[int, str] = {}
        for j in range(model.njoints):
            for f in model.frames:
                if (
                    f.type == pin.FrameType.BODY
                    and f.parentJoint == j
                    and f.name not in out.values()
                    and f.name not in model.names
                    and f.placement.isIdentity(1e-15)
                ):
                    out[j] = f.name
                    break
            else:
                base = "world" if j == 0 else f"{model.names[j]}_link"
                name, k = base, 2
                while name in taken or name in out.values():
                    name, k = f"{base}_{k}", k + 1
                out[j] = name
        return out

    def _fixed_links(self) -> list[_Fixed]:
        model = self.model
        used = set(self.link.values())
        names = set(model.names) | set(self.link.values())
        out = []
        for f in model.frames:
            if f.type != pin.FrameType.BODY or f.name in used or f.name in names:
                continue
            parent_frame = model.frames[f.parentFrame] if f.parentFrame < model.nframes else None
            joint_name = (
                parent_frame.name
                if parent_frame is not None
                and parent_frame.type == pin.FrameType.FIXED_JOINT
                and parent_frame.name not in names
                else f"{f.name}_fixed"
            )
            while joint_name in names:
                joint_name += "_"
            names |= {f.name, joint_name}
            used.add(f.name)
            out.append(_Fixed(f.name, joint_name, int(f.parentJoint), pin.SE3(f.placement)))
        return out

    def side(self, closure: LoopClosure, which: str) -> _Side:
        link, xyz, rpy = (
            (closure.parent_link, closure.parent_xyz, closure.parent_rpy)
            if which == "parent"
            else (closure.child_link, closure.child_xyz, closure.child_rpy)
        )
        model = self.model
        body = [f for f in model.frames if f.name == link and f.type == pin.FrameType.BODY]
        if not body:
            if not model.existFrame(link):
                raise DescriptionError(
                    f"loop {closure.name!r}: {which} link {link!r} is not a frame of the model"
                )
            body = [model.frames[model.getFrameId(link)]]
        frame = body[0]
        local = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, dtype=float))
        return _Side(int(frame.parentJoint), frame.placement * local)

    def joint_id(self, name: str) -> int:
        return int(self.model.getJointId(name))

    def children(self, j: int) -> list[int]:
        return [k for k in range(1, self.model.njoints) if self.model.parents[k] == j]


def _check_gravity(model, format: str) -> None:
    g = np.asarray(model.gravity.linear, dtype=float)
    if format == "urdf+" and np.max(np.abs(g - np.array(DEFAULT_GRAVITY))) > 0:
        raise DescriptionError(
            f"gravity {g.tolist()} m/s^2 is not URDF's implied {list(DEFAULT_GRAVITY)}: URDF cannot say it; "
            "write MJCF (<option gravity>)"
        )


def _armature(tree: _Tree, j: _Joint) -> float:
    nv = {"free": 6, "ball": 3}.get(j.kind, 1)
    values = np.asarray(tree.model.armature[j.idx_v : j.idx_v + nv], dtype=float)
    dyn = tree.desc.joint_dynamics.get(j.name)
    if dyn is not None and dyn.armature:
        values = np.full(nv, dyn.armature)
    if np.any(values != values[0]):
        raise DescriptionError(
            f"joint {j.name!r}: armature {values.tolist()} differs between its degrees of freedom; "
            "MJCF gives one armature per joint"
        )
    return float(values[0])


# ----------------------------------------------------------------------------------------- URDF+
def _origin(parent: etree._Element, placement: pin.SE3, tag: str = "origin") -> etree._Element:
    rpy = pin.rpy.matrixToRpy(placement.rotation)
    return etree.SubElement(parent, tag, xyz=_vec(placement.translation), rpy=_vec(rpy))


def _limit_value(x: float) -> str:
    return _num(max(-_FLOAT_MAX, min(_FLOAT_MAX, x)))


def _urdf_coupling(robot, tree: _Tree, c: JointCoupling) -> None:
    """``<coupling type="rolling">`` when the two joints lie on two branches and there is no offset,
    else ``<mimic>`` on the driven joint (``q = ratio q_ref + offset``)."""
    model = tree.model
    a, b = tree.joint_id(c.reference_joint), tree.joint_id(c.joint)

    def ancestors(j: int) -> set[int]:
        out = set()
        while j:
            out.add(j)
            j = int(model.parents[j])
        return out

    if c.offset == 0.0 and a not in ancestors(b) and b not in ancestors(a):
        el = etree.SubElement(robot, "coupling", name=c.name, type="rolling")
        etree.SubElement(el, "predecessor", link=tree.link[a])
        etree.SubElement(el, "successor", link=tree.link[b])
        etree.SubElement(el, "ratio", value=_num(c.ratio))
        return
    joint = robot.find(f"joint[@name='{c.joint}']")
    if joint.find("mimic") is not None:
        raise DescriptionError(f"joint {c.joint!r} follows two couplings; a URDF joint mimics at most one")
    etree.SubElement(joint, "mimic", joint=c.reference_joint, multiplier=_num(c.ratio), offset=_num(c.offset))


def _urdf_plus_string(desc: MechanismDescription) -> str:
    """The URDF+ text of ``desc`` (see the module docstring for what is written and what is refused).

    Raises:
        DescriptionError: a ball or another joint type URDF cannot express, springs or armature,
            a gravity other than ``(0, 0, -9.81)``, naming the joint and the format that can.
    """
    tree = _Tree(desc, "urdf+")
    model = tree.model
    _check_gravity(model, "urdf+")
    for name, dynamics in desc.joint_dynamics.items():
        if dynamics.stiffness or dynamics.armature:
            raise DescriptionError(
                f"joint {name!r}: a spring (stiffness {dynamics.stiffness!r}) or armature ({dynamics.armature!r}) cannot be "
                "written in URDF (its <dynamics> has damping and friction only); write MJCF"
            )
    for j in tree.joints:
        if _armature(tree, j):
            raise DescriptionError(
                f"joint {j.name!r}: armature {_armature(tree, j)!r} cannot be written in URDF; write MJCF"
            )
    robot = etree.Element("robot", name=str(model.name or "robot"))
    robot.append(etree.Comment(" Written by ppm_pin.save (URDF+: <loop>, <coupling>, independent=) "))
    independent = set(desc.independent_joints or ()) | set(desc.actuated_joints or ())
    write_independent = bool(desc.actuated_joints)  # a passive file stays without actuation information
    for jid, name in sorted(tree.link.items()):
        link = etree.SubElement(robot, "link", name=name)
        inertia = model.inertias[jid]
        if jid and (inertia.mass > 0 or np.any(inertia.inertia != 0)):
            inertial = etree.SubElement(link, "inertial")
            etree.SubElement(inertial, "origin", xyz=_vec(inertia.lever), rpy="0 0 0")
            etree.SubElement(inertial, "mass", value=_num(inertia.mass))
            I = np.asarray(inertia.inertia)
            etree.SubElement(
                inertial, "inertia",
                ixx=_num(I[0, 0]), ixy=_num(I[0, 1]), ixz=_num(I[0, 2]),
                iyy=_num(I[1, 1]), iyz=_num(I[1, 2]), izz=_num(I[2, 2]),
            )  # fmt: skip
    for fixed in tree.fixed:
        etree.SubElement(robot, "link", name=fixed.name)
    for jid, j in enumerate(tree.joints, start=1):
        kind = {"free": "floating"}.get(j.kind, j.kind)
        el = etree.SubElement(robot, "joint", name=j.name, type=kind)
        if write_independent and j.kind != "free":
            el.set("independent", "true" if j.name in independent else "false")
        _origin(el, j.placement)
        etree.SubElement(el, "parent", link=tree.link[j.parent])
        etree.SubElement(el, "child", link=tree.link[jid])
        if j.axis is not None:
            etree.SubElement(el, "axis", xyz=_vec(j.axis))
        if j.kind in ("revolute", "prismatic", "continuous"):
            limit = etree.SubElement(
                el, "limit", effort=_limit_value(j.effort), velocity=_limit_value(j.velocity)
            )
            if j.kind != "continuous":
                limit.set("lower", _limit_value(j.lower))
                limit.set("upper", _limit_value(j.upper))
        dyn = desc.joint_dynamics.get(j.name)
        if dyn is not None and (dyn.damping or dyn.friction):
            etree.SubElement(el, "dynamics", damping=_num(dyn.damping), friction=_num(dyn.friction))
    for fixed in tree.fixed:
        el = etree.SubElement(robot, "joint", name=fixed.joint_name, type="fixed")
        _origin(el, fixed.placement)
        etree.SubElement(el, "parent", link=tree.link[fixed.parent])
        etree.SubElement(el, "child", link=fixed.name)
    loop_types = {"point": "spherical", "axis": "revolute", "weld": "fixed"}
    for c in desc.closures:
        el = etree.SubElement(robot, "loop", name=c.name, type=loop_types[c.type])
        for tag, which in (("predecessor", "parent"), ("successor", "child")):
            side = tree.side(c, which)
            _origin(etree.SubElement(el, tag, link=tree.link[side.joint]), side.placement)
        if c.type == "axis":
            etree.SubElement(el, "axis", xyz=_vec(c.axis))
    for c in desc.couplings:
        _urdf_coupling(robot, tree, c)
    for name in desc.actuated_joints or ():
        tr = etree.SubElement(robot, "transmission", name=f"{name}_transmission")
        etree.SubElement(tr, "type").text = "transmission_interface/SimpleTransmission"
        joint = etree.SubElement(tr, "joint", name=name)
        etree.SubElement(joint, "hardwareInterface").text = "hardware_interface/EffortJointInterface"
        actuator = etree.SubElement(tr, "actuator", name=f"{name}_motor")
        etree.SubElement(actuator, "mechanicalReduction").text = "1"
    return etree.tostring(robot, pretty_print=True, xml_declaration=True, encoding="utf-8").decode()


# ----------------------------------------------------------------------------------------- MJCF
def _quat(R) -> tuple[float, float, float, float]:
    """MuJoCo's quaternion (w, x, y, z) of a rotation matrix."""
    q = pin.Quaternion(np.asarray(R, dtype=float)).normalized()
    return (q.w, q.x, q.y, q.z)


def _pose(el: etree._Element, placement: pin.SE3) -> None:
    el.set("pos", _vec(placement.translation))
    el.set("quat", _vec(_quat(placement.rotation)))


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 2
    while out in taken:
        out, k = f"{name}_{k}", k + 1
    taken.add(out)
    return out


def mjcf_string(
    desc: MechanismDescription,
    *,
    solref: tuple[float, ...] | None = None,
    solimp: tuple[float, ...] | None = None,
    timestep: float | None = None,
) -> str:
    """The MJCF text of ``desc`` (see the module docstring for what is written and what is refused).

    Args:
        desc: The mechanism.
        solref: ``solref`` of every equality constraint (time constant [s], damping ratio), or
            ``None`` for MuJoCo's default.
        solimp: ``solimp`` of every equality constraint (5 numbers), or ``None`` for MuJoCo's default.
        timestep: ``<option timestep>`` [s], or ``None`` for MuJoCo's default (2 ms).

    Raises:
        DescriptionError: a Pinocchio joint type MJCF cannot express here (planar, composite,
            helical, ...), or an armature that differs between one joint's degrees of freedom.
    """
    tree = _Tree(desc, "mjcf")
    model = tree.model
    taken = set(model.names)
    taken.add("world")  # the name of MJCF's <worldbody>
    body_name = {
        jid: name if name not in taken else _unique(f"{name}_body", taken) for jid, name in tree.link.items()
    }
    taken |= set(body_name.values())
    for fixed in tree.fixed:
        taken.add(fixed.name)
    root = etree.Element("mujoco", model=str(model.name or "robot"))
    root.append(etree.Comment(" Written by ppm_pin.save: the tree as nested bodies, closures as <equality> "))
    compiler = etree.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    option = etree.SubElement(root, "option", gravity=_vec(model.gravity.linear))
    if timestep is not None:
        option.set("timestep", _num(timestep))
    etree.SubElement(option, "flag", contact="disable")
    worldbody = etree.SubElement(root, "worldbody")
    bodies: dict[int, etree._Element] = {}
    eq_attrs = {}
    if solref is not None:
        eq_attrs["solref"] = _vec(solref)
    if solimp is not None:
        eq_attrs["solimp"] = _vec(solimp)

    unbalanced: list[str] = []
    massless: list[str] = []

    def inertial(body: etree._Element, jid: int) -> None:
        inertia = model.inertias[jid]
        I = np.asarray(inertia.inertia)
        el = etree.SubElement(body, "inertial", pos=_vec(inertia.lever), mass=_num(inertia.mass))
        moments, axes = np.linalg.eigh(I)
        if moments[0] > 0:  # MuJoCo takes a full inertia only when it is positive definite
            el.set("fullinertia", _vec((I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])))
        elif not np.any(I - np.diag(np.diag(I))):  # a zero moment on a diagonal inertia: as it is
            el.set("diaginertia", _vec(np.diag(I)))
        else:  # a zero moment (a point mass, a rod): principal moments in their frame
            if np.linalg.det(axes) < 0:
                axes[:, 0] = -axes[:, 0]
            el.set("quat", _vec(_quat(axes)))
            el.set("diaginertia", _vec(np.maximum(moments, 0.0)))
        if moments[0] + moments[1] < moments[2] * (1 - 1e-12):
            unbalanced.append(body.get("name"))
        if inertia.mass <= 0 or moments[-1] <= 0:
            massless.append(body.get("name"))

    floating = bool(tree.joints) and tree.joints[0].kind == "free"
    if floating:  # the free-flyer's body is top-level (MuJoCo's rule); the world holds what is fixed
        bodies[0] = worldbody
    else:  # the root link: one jointless body welded to the world, carrying the tree
        bodies[0] = etree.SubElement(worldbody, "body", name=body_name[0], pos="0 0 0")
        etree.SubElement(bodies[0], "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")

    def add(jid: int) -> None:
        j = tree.joints[jid - 1]
        parent = bodies[j.parent]
        body = etree.SubElement(parent, "body", name=body_name[jid])
        _pose(body, j.placement)
        if j.kind == "free":
            etree.SubElement(body, "freejoint", name=j.name)
        else:
            el = etree.SubElement(body, "joint", name=j.name)
            el.set(
                "type",
                {"revolute": "hinge", "continuous": "hinge", "prismatic": "slide", "ball": "ball"}[j.kind],
            )
            if j.axis is not None:
                el.set("axis", _vec(j.axis))
            if j.kind in ("revolute", "prismatic") and math.isfinite(j.lower) and math.isfinite(j.upper):
                if abs(j.lower) < _FLOAT_MAX and abs(j.upper) < _FLOAT_MAX and j.lower < j.upper:
                    el.set("range", _vec((j.lower, j.upper)))
            dyn = desc.joint_dynamics.get(j.name)
            if dyn is not None:
                for attr, value in (
                    ("stiffness", dyn.stiffness),
                    ("springref", dyn.springref),
                    ("damping", dyn.damping),
                    ("frictionloss", dyn.friction),
                ):
                    if value:
                        el.set(attr, _num(value))
            armature = _armature(tree, j)
            if armature:
                el.set("armature", _num(armature))
        inertial(body, jid)
        bodies[jid] = body
        for k in tree.children(jid):
            add(k)

    for k in tree.children(0):
        add(k)
    for fixed in tree.fixed:
        body = etree.SubElement(bodies[fixed.parent], "body", name=fixed.name)
        _pose(body, fixed.placement)
        etree.SubElement(body, "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")
    if unbalanced:
        # MuJoCo refuses inertias that break the triangle inequality (CAD rounding, which the readers keep
        # with a warning); balanceinertia lets MuJoCo load them, changing its copy only. Pinocchio and this
        # package's reader ignore the flag and read the inertias as written.
        compiler.set("balanceinertia", "true")
        compiler.addprevious(
            etree.Comment(
                f" balanceinertia: MuJoCo adjusts the inertias of {unbalanced} (I1 + I2 < I3 as read) "
            )
        )
    if massless:
        # MuJoCo refuses moving bodies without mass or inertia (a carriage between two slides, the links
        # between the axes of a ball written as three hinges); boundmass/boundinertia give its copy a
        # negligible one (Pinocchio applies the floor too: 1e-14 kg changes the dynamics at rounding level).
        compiler.set("boundmass", _num(BOUND_MASS))
        compiler.set("boundinertia", _num(BOUND_INERTIA))
        compiler.addprevious(
            etree.Comment(
                f" boundmass, boundinertia: MuJoCo gives the massless moving bodies {massless} a floor "
            )
        )
    equality = etree.SubElement(root, "equality") if desc.closures or desc.couplings else None
    for c in desc.closures:
        sides = [tree.side(c, "parent"), tree.side(c, "child")]
        sites = []
        for side, which in zip(sides, ("parent", "child")):
            site = etree.SubElement(bodies[side.joint], "site", name=_unique(f"{c.name}_{which}", taken))
            _pose(site, side.placement)
            sites.append(site.get("name"))
        if c.type == "weld":
            etree.SubElement(
                equality, "weld", name=_unique(c.name, taken), site1=sites[0], site2=sites[1], **eq_attrs
            )
            continue
        etree.SubElement(
            equality, "connect", name=_unique(c.name, taken), site1=sites[0], site2=sites[1], **eq_attrs
        )
        if c.type == "axis":
            # The same point of the hinge line on both sides: the axis has the same coordinates in both
            # placement frames on the closed set (the closure's definition), so one offset serves both.
            lever = pin.SE3(np.eye(3), _AXIS_LEVER * np.array(c.axis))
            axis_sites = []
            for side, which in zip(sides, ("parent", "child")):
                site = etree.SubElement(
                    bodies[side.joint], "site", name=_unique(f"{c.name}_{which}_axis", taken)
                )
                _pose(site, side.placement * lever)
                axis_sites.append(site.get("name"))
            etree.SubElement(
                equality, "connect", name=_unique(f"{c.name}_axis", taken), site1=axis_sites[0], site2=axis_sites[1],
                **eq_attrs,
            )  # fmt: skip
    for cp in desc.couplings:
        etree.SubElement(
            equality, "joint", name=_unique(cp.name, taken), joint1=cp.joint, joint2=cp.reference_joint,
            polycoef=_vec((cp.offset, cp.ratio, 0, 0, 0)), **eq_attrs,
        )  # fmt: skip
    if desc.actuated_joints:
        actuator = etree.SubElement(root, "actuator")
        for name in desc.actuated_joints:
            etree.SubElement(actuator, "motor", name=_unique(f"{name}_motor", taken), joint=name, gear="1")
    return etree.tostring(root, pretty_print=True, encoding="unicode")


def write_description(
    desc: MechanismDescription, path, *, format: str | None = None, overwrite: bool = False, **options
) -> Path:
    """Write ``desc`` to ``path`` as URDF+ or MJCF (``format``, else from the suffix); return the path.

    Args:
        desc: The mechanism.
        path: The file to write.
        format: ``"urdf+"`` or ``"mjcf"`` (default: from the suffix, :data:`_SUFFIX_FORMATS`).
        overwrite: Replace an existing file (default: refuse it).
        **options: MJCF only: ``solref``, ``solimp``, ``timestep`` (see :func:`mjcf_string`).

    Raises:
        DescriptionError: an unknown format or suffix, an option the format does not take, and
            what the format cannot express (naming it).
        OutputExistsError: ``path`` exists and ``overwrite`` is False.
        OutputPathError: a path that cannot be written.
    """
    fmt = write_format(path, format)
    if fmt == "urdf+":
        if options:
            raise DescriptionError(f"options {sorted(options)} are MJCF options; URDF+ takes none")
        text = _urdf_plus_string(desc)
    else:
        unknown = sorted(set(options) - {"solref", "solimp", "timestep"})
        if unknown:
            raise DescriptionError(
                f"options {unknown} are not MJCF writer options; it takes solref, solimp, timestep"
            )
        text = mjcf_string(desc, **options)
    return write_text_file(
        path, text, overwrite=overwrite, example="robot.urdf" if fmt == "urdf+" else "robot.xml"
    )
