"""Reader of SDFormat (``.sdf``) model files, 1.6 up to the current 1.x, on lxml.

An SDFormat ``<model>`` is a graph: links joined by joints in any pattern
(Gazebo closes loops itself). This reader turns it into the common
description (:mod:`ppm_pin.description.mechanism`): an open tree built here as
a Pinocchio model, plus the closures and couplings that the joints off that
tree become.

**Poses.** Every link, joint and ``<frame>`` has a pose; the reader computes
each one's pose in the model frame at the file's configuration (all joint
positions zero), then the Pinocchio placements from those.

* SDFormat 1.6 (and before the 1.7 frame semantics): a ``<link>`` pose is
  relative to the **model frame** (not to the parent link, as in URDF); a
  ``<joint>`` pose is relative to its **child link**; an ``<axis><xyz>`` is in
  the **joint frame**, or in the model frame with
  ``<use_parent_model_frame>1``. A non-empty ``<pose frame="...">`` is refused
  (its meaning was left undefined before 1.7), and so is ``<frame>``.
* SDFormat 1.7 and later: the same defaults, plus ``<pose relative_to="F">``
  naming any link, joint, ``<frame>`` or ``__model__``; ``<frame name
  attached_to>`` (attached to the model frame by default, its pose relative to
  what it is attached to); ``<xyz expressed_in="F">`` (the joint frame by
  default); joint ``<parent>``/``<child>`` may name a frame (its link is
  used); ``<pose degrees="true">`` and ``rotation_format="quat_xyzw"`` (1.9).
  ``<use_parent_model_frame>`` is refused there (removed in 1.7).

Euler angles are roll, pitch, yaw about fixed x, y, z (``R = Rz Ry Rx``, as URDF).

**Tree and closures.** The joints other than ``gearbox`` are the graph's
edges (``world`` is a node when a joint names it). The tree is a spanning
tree chosen in this order of preference, file order within a class (so a
file that lists its loop-closing joints last, as Cassie's do, gets those as
closures): joints a closure cannot express (``prismatic``, ``continuous``);
``revolute``, ``universal`` and ``revolute2`` joints with a spring, damper or friction (the model
applies those on tree coordinates only); other ``revolute``, ``fixed``, ``universal`` and
``revolute2`` joints; ``ball`` joints. Every joint
left off the tree becomes a closure of its kind between its parent link and
its child link, both placements at the joint frame: ``ball`` -> ``point``,
``revolute`` -> ``axis`` (its axis, in the joint frame), ``fixed`` ->
``weld``, ``universal`` -> its two axes (below). Tree joints keep the file's sign of ``q`` even when
the tree runs from the file's child to its parent (the axis is then reversed). A model with
no joint to ``world`` floats: a free-flyer root ``root_joint`` under its
canonical link (``canonical_link``, else the first link), placed at the link's
world pose in :attr:`~ppm_pin.description.mechanism.MechanismDescription.q_reference`
(``floating_base=False`` welds it to the world there instead).

**Universal joints** (``universal``, and ``revolute2``, which the specification calls "two
revolute joints connected in series" and Gazebo's DART engine builds as the same DART
``UniversalJoint``): the child turns about ``<axis>`` (fixed in the parent) and then about
``<axis2>`` (fixed in the child), ``R = R(axis, q_1) R(axis2, q_2)`` in the joint frame, as DART's
``UniversalJoint`` composes them; each axis in its own frame (1.6: the joint frame, or the model
frame with its own ``<use_parent_model_frame>``; 1.7+: its ``<xyz expressed_in>``). Parallel
axes are refused; perpendicular ones are not required. On the tree it is built by
:func:`~ppm_pin.description.universal_joint._add_universal_joint` (the construction of the YAML
reader's ``UJOINT_ab``): revolute joints ``<name>_axis`` and ``<name>_axis2``
(:func:`_universal_joint_names`) through a massless cross, each with its axis's ``<limit>``, ``<dynamics>`` and ``<initial_position>`` (run from the
child, the same two joints in the other order, axes reversed). Left off the tree (4 equations: the
point, and the angle between the two axes), the first axis stays in the tree as the joint
``<name>_axis`` from the parent link to a massless cross (its ``<limit>`` and ``<dynamics>`` kept),
and an ``axis`` closure named after the joint ties the cross (its joint frame) to the child link
about ``<axis2>``: one coordinate and 5 equations, the same 4 constraints; ``<axis2>``'s
``<dynamics>`` and either ``<initial_position>`` are refused there (no coordinate), and its
``<limit>`` is not kept (as a revolute closure's).

**Gearboxes.** ``<joint type="gearbox">`` with ``<gearbox_ratio>`` ``r`` and
``<gearbox_reference_body>`` ``B``: by the specification ``theta_2 = -r
theta_1``, ``theta_1`` the angle from ``B`` to the parent link about
``<axis>``, ``theta_2`` from ``B`` to the child link about ``<axis2>``. Each
angle must be carried by exactly one revolute tree joint between ``B`` and that
link, with its axis along the gearbox axis; the gearbox becomes a
:class:`~ppm_pin.description.mechanism.JointCoupling` ``q_child_side = -r s_1 s_2
q_parent_side`` (``s_i = +-1`` the sign of the joint axis along the gearbox axis
as seen from ``B``), named after the gearbox joint.

**Inertias and joint forces.** ``<inertial>`` ``<pose>`` (the centre of mass
and the orientation of ``<inertia>``, in the link frame), ``<mass>`` and
``<inertia>``; a link without ``<inertial>`` has the specification's default
(1 kg, unit moments) and a warning is logged. ``<dynamics>`` ``damping``,
``friction``, ``spring_stiffness``, ``spring_reference`` of a tree joint become
:class:`~ppm_pin.description.mechanism.JointDynamics`; on a joint that closes a
loop they are refused (a closure has no coordinate to apply them to), except on
``ball`` joints, whose ``<axis>`` SDFormat does not define (it is ignored, with a
log line). ``<limit lower upper effort velocity>`` go into the Pinocchio model.

**Actuation.** SDFormat declares none: the description has no actuated or
independent joints, and the model's independent coordinates come from
``actuated=`` (see :func:`ppm_pin.load`).

**Refused** by element name, with its line: nested ``<model>``, ``<include>``,
``<world>``, ``<static>true``, ``<link><kinematic>true`` or ``<gravity>false``,
joint type ``screw``, and any element this reader does not know. **Ignored** (no effect on
the dynamics): ``<visual>``, ``<collision>``, ``<sensor>``, ``<plugin>``, ``<self_collide>``,
joint ``<physics>`` and the other elements listed in :data:`IGNORED_ELEMENTS`.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import DescriptionError
from .mechanism import JointCoupling, JointDynamics, LoopClosure, MechanismDescription, _check_inertia
from .universal_joint import _add_universal_joint
from .xml_source import _matrix_to_rpy, _rpy_to_matrix, read_xml, source_path

__all__ = ["IGNORED_ELEMENTS"]

_log = logging.getLogger(__name__)

_SDF_JOINT_TYPES = (
    "revolute",
    "continuous",
    "prismatic",
    "fixed",
    "ball",
    "universal",
    "revolute2",
    "gearbox",
)
"""Joint types read (``screw`` is refused)."""
_TWO_AXIS_TYPES = ("universal", "revolute2")
"""Joint types of two revolute axes in series, ``<axis>`` then ``<axis2>`` (module docstring)."""
_SDF_CLOSURE_TYPES = {
    "ball": "point",
    "revolute": "axis",
    "fixed": "weld",
    "universal": "axis",
    "revolute2": "axis",
}
"""The closure each joint type becomes when it is left off the tree (a two-axis joint: an ``axis``
closure about ``<axis2>``, after a tree joint about ``<axis>`` on the parent link)."""
_ROOT_JOINT = "root_joint"
"""Name of the free-flyer root of a model that no joint ties to the world."""
_MODEL_FRAME = "__model__"
"""The model frame's name in SDFormat 1.7+ (``relative_to``, ``expressed_in``, ``attached_to``)."""
WORLD = "world"

IGNORED_ELEMENTS = {
    "model": ("self_collide", "allow_auto_disable", "enable_wind", "plugin", "gripper"),
    "link": (
        "visual",
        "collision",
        "sensor",
        "self_collide",
        "enable_wind",
        "must_be_base_link",
        "velocity_decay",
        "projector",
        "audio_sink",
        "audio_source",
        "battery",
        "light",
        "particle_emitter",
    ),
    "joint": ("physics", "sensor"),
}
"""Elements read past without effect on the dynamics (rendering, contact, simulator settings)."""

_READ = {
    "sdf": ("model",),
    "model": ("link", "joint", "frame", "pose", "static"),
    "link": ("pose", "inertial", "gravity", "kinematic"),
    "inertial": ("pose", "mass", "inertia"),
    "joint": ("parent", "child", "pose", "axis", "axis2", "gearbox_ratio", "gearbox_reference_body"),
    "axis": ("xyz", "use_parent_model_frame", "dynamics", "limit", "initial_position"),
    "axis2": ("xyz", "use_parent_model_frame", "dynamics", "limit", "initial_position"),
    "dynamics": ("damping", "friction", "spring_reference", "spring_stiffness"),
    "limit": ("lower", "upper", "effort", "velocity", "stiffness", "dissipation"),
    "frame": ("pose",),
}
_REFUSED = {
    "include": "<include> pulls in another file; merge it into one model first",
    "world": "a <world> is a scene; give the file of the one <model> to read",
    "model": "nested models are not read; flatten them into one <model>",
    "frame": "<frame> before SDFormat 1.7 has no defined meaning; use version 1.7 or later",
}
_ONE_DOF = ("revolute", "continuous", "prismatic")
_TREE_PREFERENCE = {
    "prismatic": 0,
    "continuous": 0,
    "revolute": 2,
    "fixed": 2,
    "universal": 2,
    "revolute2": 2,
    "ball": 4,
}
_AXIS_ALIGNMENT_TOL = 1e-9
"""|1 - |a . g|| below which a tree joint's axis counts as along a gearbox axis (unit vectors)."""


def _where(el) -> str:
    return f"<{el.tag}> (line {el.sourceline})"


def _text_numbers(el, n: int, what: str) -> np.ndarray:
    raw = (el.text or "").split()
    try:
        values = np.array([float(v) for v in raw], dtype=float)
    except ValueError as exc:
        raise DescriptionError(f"{what}: {_where(el)} {el.text!r} is not {n} numbers") from exc
    if values.shape != (n,):
        raise DescriptionError(f"{what}: {_where(el)} {el.text!r} must hold {n} numbers")
    if not np.all(np.isfinite(values)):
        raise DescriptionError(f"{what}: {_where(el)} {el.text!r} must be finite (no NaN or inf)")
    return values


def _child_number(el, tag: str, default: float | None, what: str) -> float:
    child = el.find(tag)
    if child is None:
        if default is None:
            raise DescriptionError(f"{what}: {_where(el)} needs a <{tag}>")
        return default
    return float(_text_numbers(child, 1, what)[0])


def _child_bool(el, tag: str, default: bool, what: str) -> bool:
    child = el.find(tag)
    if child is None:
        return default
    text = (child.text or "").strip().lower()
    if text not in ("1", "0", "true", "false"):
        raise DescriptionError(f"{what}: {_where(child)} is {child.text!r}; allowed: true, false, 1, 0")
    return text in ("1", "true")


def _check_children(el, what: str) -> None:
    """Every child element of ``el`` is read, ignored (listed) or refused by name with its line."""
    read = _READ.get(el.tag, ())
    ignored = IGNORED_ELEMENTS.get(el.tag, ())
    for child in el:
        if not isinstance(child.tag, str):
            continue
        if child.tag in read:
            continue
        if child.tag in ignored:
            _log.debug("%s: %s is ignored (no effect on the dynamics)", what, _where(child))
            continue
        reason = _REFUSED.get(child.tag)
        if reason is not None:
            raise DescriptionError(f"{what}: {_where(child)} is not supported: {reason}")
        raise DescriptionError(
            f"{what}: {_where(child)} is not supported by the SDFormat reader; inside <{el.tag}> it reads "
            f"{list(read)} and ignores {list(ignored)}"
        )


def _version(root) -> tuple[int, int]:
    raw = root.get("version")
    try:
        major, minor = (int(p) for p in (raw or "").split("."))
    except ValueError as exc:
        raise DescriptionError(f'<sdf version={raw!r}> (line {root.sourceline}) must be "1.N"') from exc
    if major != 1 or minor < 6:
        raise DescriptionError(
            f'<sdf version="{raw}"> is not read; this reader reads SDFormat 1.6 and later 1.x versions'
        )
    return major, minor


@dataclasses.dataclass(frozen=True)
class _Pose:
    """A ``<pose>``: the transform and the frame it is relative to (``None``: the default)."""

    transform: pin.SE3
    relative_to: str | None


def _read_pose(el, minor: int, what: str) -> _Pose:
    pose = el.find("pose")
    if pose is None:
        return _Pose(pin.SE3.Identity(), None)
    if minor < 7:
        if pose.get("frame"):
            raise DescriptionError(
                f'{what}: {_where(pose)} frame="{pose.get("frame")}" is not read: before SDFormat 1.7 its '
                "meaning is undefined (poses are relative to the model frame; 1.7 adds relative_to)"
            )
        relative_to = None
    else:
        if pose.get("frame") is not None:
            raise DescriptionError(
                f"{what}: {_where(pose)} has a frame attribute, removed in SDFormat 1.7; use relative_to"
            )
        relative_to = pose.get("relative_to") or None
    fmt = pose.get("rotation_format", "euler_rpy")
    if fmt not in ("euler_rpy", "quat_xyzw"):
        raise DescriptionError(
            f"{what}: {_where(pose)} rotation_format={fmt!r}; allowed: 'euler_rpy', 'quat_xyzw'"
        )
    values = _text_numbers(pose, 6 if fmt == "euler_rpy" else 7, what)
    degrees = (pose.get("degrees") or "false").strip().lower() in ("1", "true")
    if fmt == "euler_rpy":
        rpy = values[3:] * (math.pi / 180.0 if degrees else 1.0)
        R = _rpy_to_matrix(rpy)
    else:
        x, y, z, w = values[3:]
        norm = math.sqrt(x * x + y * y + z * z + w * w)
        if norm < 1e-12:
            raise DescriptionError(f"{what}: {_where(pose)} quaternion has zero length")
        R = pin.Quaternion(w / norm, x / norm, y / norm, z / norm).matrix()
    return _Pose(pin.SE3(R, values[:3]), relative_to)


@dataclasses.dataclass
class _Joint:
    name: str
    type: str
    parent: str  # a link or "world"
    child: str
    element: etree._Element
    pose: _Pose
    index: int


class _Frames:
    """Poses in the model frame of every named frame (links, joints, ``<frame>``), resolved on demand."""

    def __init__(self, links, joints, frames, minor: int):
        self.minor = minor
        self.links = links  # name -> (element, _Pose)
        self.joints = joints  # name -> _Joint
        self.frames = frames  # name -> (element, attached_to, _Pose)
        self._cache: dict[str, pin.SE3] = {_MODEL_FRAME: pin.SE3.Identity()}

    def names(self) -> list[str]:
        return [_MODEL_FRAME, *self.links, *self.joints, *self.frames]

    def _check(self, name: str, what: str) -> None:
        if (
            name not in self._cache
            and name not in self.links
            and name not in self.joints
            and name not in self.frames
        ):
            raise DescriptionError(
                f"{what} names frame {name!r}, which is not in the model; frames are {self.names()}"
            )

    def pose(self, name: str, what: str, _stack: tuple = ()) -> pin.SE3:
        """The pose of frame ``name`` in the model frame [m, rad]."""
        self._check(name, what)
        if name in self._cache:
            return self._cache[name]
        if name in _stack:
            raise DescriptionError(
                f"{what}: the poses of {list(_stack)} are relative to each other in a cycle"
            )
        stack = (*_stack, name)
        if name in self.links:
            _, pose = self.links[name]
            base = _MODEL_FRAME if pose.relative_to is None else pose.relative_to
        elif name in self.joints:
            joint = self.joints[name]
            pose = joint.pose
            base = joint.child if pose.relative_to is None else pose.relative_to
        else:
            _, attached, pose = self.frames[name]
            base = attached if pose.relative_to is None else pose.relative_to
        if base == WORLD:
            raise DescriptionError(f"{what}: a pose relative to 'world' is not read inside a model")
        out = self.pose(base, f"the pose of {name!r}", stack) * pose.transform
        self._cache[name] = out
        return out

    def link_of(self, name: str, what: str, _stack: tuple = ()) -> str:
        """The link a frame is attached to (a joint's is its child link)."""
        self._check(name, what)
        if name in self.links:
            return name
        if name == _MODEL_FRAME:
            raise DescriptionError(f"{what}: the model frame {_MODEL_FRAME!r} is attached to no link here")
        if name in _stack:
            raise DescriptionError(f"{what}: frames {list(_stack)} are attached to each other in a cycle")
        if name in self.joints:
            return self.link_of(self.joints[name].child, what, (*_stack, name))
        return self.link_of(self.frames[name][1], what, (*_stack, name))


def _axis(joint: _Joint, tag: str, frames: _Frames, what: str) -> tuple[np.ndarray, etree._Element | None]:
    """The unit axis ``<axis>``/``<axis2>`` of ``joint`` in the model frame, and the element."""
    el = joint.element.find(tag)
    if el is None:
        if joint.type in _ONE_DOF or joint.type == "gearbox" or joint.type in _TWO_AXIS_TYPES:
            raise DescriptionError(f"{what} needs an <{tag}><xyz>...</xyz></{tag}>")
        return np.array([0.0, 0.0, 1.0]), None
    _check_children(el, what)
    xyz_el = el.find("xyz")
    xyz = np.array([0.0, 0.0, 1.0]) if xyz_el is None else _text_numbers(xyz_el, 3, what)
    norm = float(np.linalg.norm(xyz))
    if norm < 1e-12:
        raise DescriptionError(f"{what}: {_where(xyz_el)} has zero length")
    xyz = xyz / norm
    joint_frame = frames.pose(joint.name, what).rotation
    if frames.minor < 7:
        in_model = _child_bool(el, "use_parent_model_frame", False, what)
        return (xyz if in_model else joint_frame @ xyz), el
    if el.find("use_parent_model_frame") is not None:
        raise DescriptionError(
            f"{what}: {_where(el.find('use_parent_model_frame'))} was removed in SDFormat 1.7; "
            'use <xyz expressed_in="__model__">'
        )
    expressed_in = None if xyz_el is None else xyz_el.get("expressed_in")
    if not expressed_in:
        return joint_frame @ xyz, el
    return frames.pose(expressed_in, what).rotation @ xyz, el


def _joint_dynamics(axis_el, what: str) -> JointDynamics:
    dyn = None if axis_el is None else axis_el.find("dynamics")
    if dyn is None:
        return JointDynamics()
    _check_children(dyn, what)
    values = {
        key: _child_number(dyn, tag, 0.0, what)
        for key, tag in (
            ("damping", "damping"),
            ("friction", "friction"),
            ("stiffness", "spring_stiffness"),
            ("springref", "spring_reference"),
        )
    }
    for key in ("damping", "friction", "stiffness"):
        if values[key] < 0:
            raise DescriptionError(f"{what}: <dynamics> {key} {values[key]!r} must be >= 0")
    return JointDynamics(**values)


def _universal_joint_names(name: str) -> tuple[str, str]:
    """Names of the two revolute joints a ``universal`` or ``revolute2`` joint ``name`` becomes:
    ``<name>_axis`` (about ``<axis>``) and ``<name>_axis2`` (about ``<axis2>``)."""
    return f"{name}_axis", f"{name}_axis2"


def _limit_arrays(jm, jtype: str, axis_el, what: str) -> tuple:
    """``addJoint``'s ``(max_effort, max_velocity, lower, upper)`` of a 1-DoF joint from its ``<limit>``."""
    lower, upper, effort, velocity = _limits(axis_el, what)
    if jtype == "continuous":
        lower, upper = -math.inf, math.inf
    nq = jm.nq
    return (
        np.full(1, effort),
        np.full(1, velocity),
        np.full(nq, -1.01 if nq == 2 else lower),
        np.full(nq, 1.01 if nq == 2 else upper),
    )


def _limits(axis_el, what: str) -> tuple[float, float, float, float]:
    """(lower, upper, effort, velocity) of a 1-DoF joint's ``<limit>`` (SDFormat defaults: no limit)."""
    lim = None if axis_el is None else axis_el.find("limit")
    if lim is None:
        return -math.inf, math.inf, math.inf, math.inf
    _check_children(lim, what)
    lower = _child_number(lim, "lower", -1e16, what)
    upper = _child_number(lim, "upper", 1e16, what)
    if lower > upper:
        raise DescriptionError(f"{what}: <limit> lower {lower!r} > upper {upper!r}")
    effort = _child_number(lim, "effort", -1.0, what)
    velocity = _child_number(lim, "velocity", -1.0, what)
    return lower, upper, (effort if effort >= 0 else math.inf), (velocity if velocity >= 0 else math.inf)


def _inertia(
    link_el, name: str, minor: int, strict: bool, warnings: list[str]
) -> tuple[pin.Inertia, pin.SE3 | None, str | None]:
    """The link's spatial inertia parameters: (inertia at the inertial frame, its pose, relative_to)."""
    what = f"link {name!r}"
    inertial = link_el.find("inertial")
    if inertial is None:
        _log.warning(
            "%s has no <inertial>: SDFormat's default is used (mass 1 kg, unit moments of inertia)", what
        )
        return pin.Inertia(1.0, np.zeros(3), np.eye(3)), pin.SE3.Identity(), None
    _check_children(inertial, what)
    if (inertial.get("auto") or "false").strip().lower() in ("1", "true"):
        raise DescriptionError(
            f'{what}: {_where(inertial)} auto="true" (inertia from collisions) is not read'
        )
    mass = _child_number(inertial, "mass", 1.0, what)
    el = inertial.find("inertia")
    entries = {k: 0.0 for k in ("ixy", "ixz", "iyz")} | {k: 1.0 for k in ("ixx", "iyy", "izz")}
    if el is not None:
        for child in el:
            if not isinstance(child.tag, str):
                continue
            if child.tag not in entries:
                raise DescriptionError(f"{what}: {_where(child)} is not an <inertia> entry {sorted(entries)}")
            entries[child.tag] = float(_text_numbers(child, 1, what)[0])
    I = np.array(
        [
            [entries["ixx"], entries["ixy"], entries["ixz"]],
            [entries["ixy"], entries["iyy"], entries["iyz"]],
            [entries["ixz"], entries["iyz"], entries["izz"]],
        ]
    )
    finding = _check_inertia(what, mass, I, strict=strict)
    if finding is not None:
        _log.warning("%s", finding)
        warnings.append(finding)
    pose = _read_pose(inertial, minor, what)
    return pin.Inertia(mass, np.zeros(3), I), pose.transform, pose.relative_to


def _spanning_tree(
    nodes: list[str], joints: list[_Joint], damped: set[str]
) -> tuple[list[_Joint], list[_Joint]]:
    """Tree joints and loop joints: Kruskal over the joints in the order of preference (module docstring);
    ``damped``: the joints with a spring, damper or friction on an axis."""

    def preference(j: _Joint) -> tuple[int, int]:
        rank = _TREE_PREFERENCE[j.type]
        if (j.type == "revolute" or j.type in _TWO_AXIS_TYPES) and j.name in damped:
            rank = 1
        return rank, j.index

    parent = {n: n for n in nodes}

    def find(n: str) -> str:
        while parent[n] != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    tree, loops = [], []
    for j in sorted(joints, key=preference):
        a, b = find(j.parent), find(j.child)
        if a == b:
            loops.append(j)
        else:
            parent[a] = b
            tree.append(j)
    return tree, sorted(loops, key=lambda j: j.index)


def _read_sdformat(
    source, *, floating_base: bool | None = None, strict_inertia: bool = False
) -> MechanismDescription:
    """Read an SDFormat model file into a :class:`MechanismDescription` (see the module docstring).

    Args:
        source: Path of the ``.sdf`` file (or its XML text).
        floating_base: ``None`` (default): as the file says (a free-flyer root when no joint ties
            the model to the world); ``False``: weld a floating model to the world at its pose;
            ``True``: refuse a model the file ties to the world unless it floats.
        strict_inertia: Refuse an inertia that no rigid body has (else kept, with a warning naming
            the link and the amount; :func:`~ppm_pin.description.mechanism._check_inertia`).

    Raises:
        DescriptionError: for any fault of the file and any element not read, naming it and its line.
    """
    path = None
    if not (isinstance(source, (str, bytes)) and str(source).lstrip().startswith("<")):
        path = source_path(source)
    root = read_xml(path if path is not None else source, "SDFormat model")
    if not isinstance(root.tag, str) or root.tag != "sdf":
        raise DescriptionError(f"the root element is <{root.tag}>; an SDFormat file has <sdf>")
    _, minor = _version(root)
    _check_children(root, "<sdf>")
    models = root.findall("model")
    if len(models) != 1:
        raise DescriptionError(f"an SDFormat file here holds exactly one <model>, this one has {len(models)}")
    model_el = models[0]
    model_name = model_el.get("name") or "model"
    what_model = f"model {model_name!r}"
    _check_children(model_el, what_model)
    if model_el.get("placement_frame"):
        raise DescriptionError(f"{what_model}: placement_frame is not read")
    if _child_bool(model_el, "static", False, what_model):
        raise DescriptionError(f"{what_model}: <static>true</static>: a static model has no dynamics")
    model_pose = _read_pose(model_el, minor, what_model)
    if model_pose.relative_to is not None:
        raise DescriptionError(f"{what_model}: a top-level model pose is relative to the world only")

    links: dict[str, tuple] = {}
    for el in model_el.findall("link"):
        name = el.get("name")
        if not name:
            raise DescriptionError(f"a {_where(el)} has no name")
        if name in links or name in (WORLD, _MODEL_FRAME):
            raise DescriptionError(f"link name {name!r} (line {el.sourceline}) is used twice or reserved")
        what = f"link {name!r}"
        _check_children(el, what)
        if _child_bool(el, "kinematic", False, what):
            raise DescriptionError(f"{what}: <kinematic>true</kinematic> (moved, not simulated) is not read")
        if not _child_bool(el, "gravity", True, what):
            raise DescriptionError(
                f"{what}: <gravity>false</gravity> (a link gravity does not act on) is not read"
            )
        links[name] = (el, _read_pose(el, minor, what))
    if not links:
        raise DescriptionError(f"{what_model} has no <link>")

    frames_el: dict[str, tuple] = {}
    for el in model_el.findall("frame"):
        if minor < 7:
            raise DescriptionError(f"{what_model}: {_where(el)} is not supported: {_REFUSED['frame']}")
        name = el.get("name")
        if not name or name in links or name in frames_el or name in (WORLD, _MODEL_FRAME):
            raise DescriptionError(f"{_where(el)}: frame name {name!r} is missing, used twice or reserved")
        _check_children(el, f"frame {name!r}")
        frames_el[name] = (
            el,
            el.get("attached_to") or _MODEL_FRAME,
            _read_pose(el, minor, f"frame {name!r}"),
        )

    joints: dict[str, _Joint] = {}
    for index, el in enumerate(model_el.findall("joint")):
        name = el.get("name")
        if not name:
            raise DescriptionError(f"a {_where(el)} has no name")
        if name in joints or name in links or name in frames_el:
            raise DescriptionError(f"joint name {name!r} (line {el.sourceline}) is used twice in the model")
        what = f"joint {name!r}"
        jtype = el.get("type")
        if jtype not in _SDF_JOINT_TYPES:
            raise DescriptionError(
                f"{what}: {_where(el)} type {jtype!r} is not supported; read: {_SDF_JOINT_TYPES}"
            )
        _check_children(el, what)
        ends = []
        for tag in ("parent", "child"):
            end = el.find(tag)
            if end is None or not (end.text or "").strip():
                raise DescriptionError(f"{what}: {_where(el)} needs a <{tag}>")
            ends.append(end.text.strip())
        joints[name] = _Joint(name, jtype, ends[0], ends[1], el, _read_pose(el, minor, what), index)
    frames = _Frames(links, joints, frames_el, minor)
    for joint in joints.values():  # joint ends: links, or (1.7+) frames attached to links
        what = f"joint {joint.name!r}"
        for side in ("parent", "child"):
            end = getattr(joint, side)
            if end == WORLD and side == "parent":
                continue
            if end not in links:
                if minor < 7 or end not in frames_el:
                    raise DescriptionError(
                        f"{what}: <{side}> {end!r} is not a link of the model; links are {list(links)}"
                    )
                setattr(joint, side, frames.link_of(end, what))
        if joint.parent == joint.child:
            raise DescriptionError(f"{what}: parent and child are the same link {joint.child!r}")

    # Poses in the model frame of links and joint frames at the file's configuration.
    X = {name: frames.pose(name, f"link {name!r}") for name in links}
    XJ = {name: frames.pose(name, f"joint {name!r}") for name in joints}
    X_world_model = model_pose.transform

    dynamics: dict[str, JointDynamics] = {}
    axes: dict[str, np.ndarray] = {}
    axis_elements: dict[str, etree._Element | None] = {}
    # Two-axis joints (universal, revolute2): the second axis, its element and its dynamics.
    axes2: dict[str, np.ndarray] = {}
    axis2_elements: dict[str, etree._Element | None] = {}
    dynamics2: dict[str, JointDynamics] = {}
    taken = {*links, *joints, *frames_el, WORLD, _MODEL_FRAME, _ROOT_JOINT}
    for joint in joints.values():
        what = f"joint {joint.name!r}"
        if joint.type == "gearbox":
            continue
        axis, el = _axis(joint, "axis", frames, what)
        axes[joint.name], axis_elements[joint.name] = axis, el
        if joint.type in _TWO_AXIS_TYPES:
            axis2, el2 = _axis(joint, "axis2", frames, what)
            if abs(abs(float(axis @ axis2)) - 1.0) <= _AXIS_ALIGNMENT_TOL:
                raise DescriptionError(
                    f"{what}: the {joint.type} joint's <axis> {axis.round(12).tolist()} and <axis2> "
                    f"{axis2.round(12).tolist()} (model frame) are parallel; its two axes must not be "
                    "(one axis twice is a revolute joint)"
                )
            for name in _universal_joint_names(joint.name):
                if name in taken:
                    raise DescriptionError(
                        f"{what}: a {joint.type} joint becomes the revolute joints "
                        f"{list(_universal_joint_names(joint.name))}, and {name!r} is already a name in the model"
                    )
            axes2[joint.name], axis2_elements[joint.name] = axis2, el2
            dynamics[joint.name] = _joint_dynamics(el, what)
            dynamics2[joint.name] = _joint_dynamics(el2, what)
            continue
        if joint.element.find("axis2") is not None:
            raise DescriptionError(
                f"{what}: <axis2> belongs to gearbox, universal and revolute2 joints; a {joint.type!r} "
                "joint has one axis"
            )
        if joint.type == "ball" or joint.type == "fixed":
            if el is not None:
                _log.info(
                    "%s: the <axis> of a %s joint has no meaning in SDFormat and is ignored", what, joint.type
                )
            dynamics[joint.name] = JointDynamics()
        else:
            dynamics[joint.name] = _joint_dynamics(el, what)

    # The floating root, or the world, and the spanning tree.
    edges = [j for j in joints.values() if j.type != "gearbox"]
    grounded = any(j.parent == WORLD for j in edges)
    canonical = model_el.get("canonical_link") or next(iter(links))
    if canonical not in links:
        raise DescriptionError(
            f"{what_model}: canonical_link {canonical!r} is not a link; links are {list(links)}"
        )
    if floating_base and grounded:
        raise DescriptionError(
            f"{what_model} is tied to the world by a joint; floating_base=True cannot apply"
        )
    floating = not grounded and floating_base is not False
    nodes = [WORLD, *links]
    damped = {n for n, d in dynamics.items() if not d.is_zero} | {
        n for n, d in dynamics2.items() if not d.is_zero
    }
    tree, loops = _spanning_tree(nodes, edges, damped)
    adjacency: dict[str, list[tuple[_Joint, str, bool]]] = {n: [] for n in nodes}
    for j in tree:
        adjacency[j.parent].append((j, j.child, False))
        adjacency[j.child].append((j, j.parent, True))  # reversed: the tree runs child -> parent
    # A two-axis joint closing a loop keeps its first axis in the tree: a revolute joint from its parent
    # link to a massless cross (a leaf of the tree, added depth first with the parent's other children).
    crosses = {_universal_joint_names(j.name)[0]: j for j in loops if j.type in _TWO_AXIS_TYPES}
    for cross, j in crosses.items():
        adjacency[j.parent].append((j, cross, False))
    start = WORLD if grounded else canonical
    order: list[tuple[_Joint, str, str, bool]] = []  # (joint, from link, to link, reversed), depth-first
    seen = {start}

    def visit(node: str) -> None:
        for j, other, reversed_ in sorted(adjacency[node], key=lambda e: e[0].index):
            if other not in seen:
                seen.add(other)
                order.append((j, node, other, reversed_))
                if other not in crosses:
                    visit(other)

    visit(start)
    missing = [n for n in links if n not in seen]
    if missing:
        raise DescriptionError(
            f"{what_model}: links {missing} are not connected to {start!r} by joints; one model is one mechanism"
        )

    # The Pinocchio tree.
    tree_dynamics: dict[str, JointDynamics] = {}  # by Pinocchio joint name
    model = pin.Model()
    model.name = model_name
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    body_joint: dict[str, int] = {WORLD: 0}  # link -> Pinocchio joint carrying it
    joint_world = {0: pin.SE3.Identity()}  # Pinocchio joint id -> its frame in the model frame at q = 0
    link_frame: dict[str, int] = {}
    universe = model.getFrameId("universe")
    frame_of_joint = {0: universe}
    q_file: list[tuple[int, np.ndarray]] = []
    findings: list[str] = []  # inertias kept although no rigid body has them (check_inertia)
    if grounded:
        joint_world[0] = X_world_model.inverse()  # the universe frame, in the model frame
    elif floating:
        jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), _ROOT_JOINT)
        frame = model.addJointFrame(jid, universe)
        frame_of_joint[jid] = frame
        joint_world[jid] = X[canonical]
        body_joint[canonical] = jid
        placement = X_world_model * X[canonical]
        q_file.append((jid, pin.SE3ToXYZQUAT(placement)))
        model.appendBodyToJoint(
            jid,
            _link_inertia(links, canonical, X, frames, minor, strict_inertia, findings),
            pin.SE3.Identity(),
        )
        link_frame[canonical] = model.addBodyFrame(canonical, jid, pin.SE3.Identity(), frame)
    else:  # floating_base=False: the canonical link welded where the file puts it
        joint_world[0] = X_world_model.inverse()
        body_joint[canonical] = 0
        at = joint_world[0].actInv(X[canonical])
        model.appendBodyToJoint(
            0, _link_inertia(links, canonical, X, frames, minor, strict_inertia, findings), at
        )
        link_frame[canonical] = model.addBodyFrame(canonical, 0, at, universe)
    for j, frm, to, reversed_ in order:
        what = f"joint {j.name!r}"
        parent_id = body_joint[frm]
        placement = joint_world[parent_id].actInv(XJ[j.name])
        axis_local = XJ[j.name].rotation.T @ axes[j.name]
        if reversed_:
            axis_local = -axis_local
        previous = link_frame.get(frm, frame_of_joint[parent_id])
        if j.type == "fixed":
            body_joint[to] = parent_id
            fixed = model.addFrame(
                pin.Frame(j.name, parent_id, previous, placement, pin.FrameType.FIXED_JOINT)
            )
            at = joint_world[parent_id].actInv(X[to])
            model.appendBodyToJoint(
                parent_id, _link_inertia(links, to, X, frames, minor, strict_inertia, findings), at
            )
            link_frame[to] = model.addBodyFrame(to, parent_id, at, fixed)
            continue
        if to in crosses:  # the first axis of a two-axis joint that closes a loop: the cross, no body
            jm = _one_dof_model("revolute", axis_local)
            jid = model.addJoint(
                parent_id, jm, placement, to, *_limit_arrays(jm, "revolute", axis_elements[j.name], what)
            )
            frame_of_joint[jid] = model.addJointFrame(jid, previous)
            joint_world[jid] = XJ[j.name]
            tree_dynamics[to] = dynamics[j.name]
            continue
        if j.type in _TWO_AXIS_TYPES:
            # Child orientation R(axis, q1) R(axis2, q2) in the joint frame; run backwards (child to
            # parent) it is R(-axis2, q2) R(-axis, q1): the same joints in the other order.
            sides = [
                (name, XJ[j.name].rotation.T @ a, el, dyn)
                for name, a, el, dyn in zip(
                    _universal_joint_names(j.name),
                    (axes[j.name], axes2[j.name]),
                    (axis_elements[j.name], axis2_elements[j.name]),
                    (dynamics[j.name], dynamics2[j.name]),
                )
            ]
            if reversed_:
                sides = [(name, -a, el, dyn) for name, a, el, dyn in reversed(sides)]
            jms = tuple(_one_dof_model("revolute", a) for _, a, _, _ in sides)
            ids = _add_universal_joint(
                model,
                parent_id,
                placement,
                jms,
                (sides[0][0], sides[1][0]),
                (
                    _limit_arrays(jms[0], "revolute", sides[0][2], what),
                    _limit_arrays(jms[1], "revolute", sides[1][2], what),
                ),
                previous,
            )
            for jid, (name, _, el, dyn) in zip(ids, sides):
                frame_of_joint[jid] = model.getFrameId(name, pin.FrameType.JOINT)
                joint_world[jid] = XJ[j.name]
                tree_dynamics[name] = dyn
                initial = None if el is None else el.find("initial_position")
                if initial is not None:
                    q_file.append((jid, _text_numbers(initial, 1, what)))
            jid = ids[1]
        else:
            if j.type == "ball":
                jm = pin.JointModelSpherical()
                limits: tuple = ()
            else:
                jm = _one_dof_model(j.type, axis_local)
                limits = _limit_arrays(jm, j.type, axis_elements[j.name], what)
            jid = model.addJoint(parent_id, jm, placement, j.name, *limits)
            frame_of_joint[jid] = model.addJointFrame(jid, previous)
            joint_world[jid] = XJ[j.name]
            tree_dynamics[j.name] = dynamics[j.name]
            axis_element = axis_elements.get(j.name)
            initial = None if axis_element is None else axis_element.find("initial_position")
            if initial is not None and j.type in ("revolute", "prismatic"):
                q_file.append((jid, _text_numbers(initial, 1, what)))
        body_joint[to] = jid
        at = XJ[j.name].actInv(X[to])
        model.appendBodyToJoint(jid, _link_inertia(links, to, X, frames, minor, strict_inertia, findings), at)
        link_frame[to] = model.addBodyFrame(to, jid, at, frame_of_joint[jid])
    for name in frames_el:
        what = f"frame {name!r}"
        link = frames.link_of(name, what)
        jid = body_joint[link]
        model.addFrame(
            pin.Frame(
                name,
                jid,
                link_frame[link],
                joint_world[jid].actInv(frames.pose(name, what)),
                pin.FrameType.OP_FRAME,
            )
        )

    q_reference = pin.neutral(model)
    for jid, values in q_file:
        jmodel = model.joints[jid]
        q_reference[jmodel.idx_q : jmodel.idx_q + jmodel.nq] = values

    def frame_on(link: str) -> str:
        return "universe" if link == WORLD else link

    def local(link: str, pose: pin.SE3) -> pin.SE3:
        base = X_world_model.inverse() if link == WORLD else X[link]
        return base.actInv(pose)

    closures = []
    for j in loops:
        what = f"joint {j.name!r}"
        two_axes = j.type in _TWO_AXIS_TYPES
        # A two-axis joint's first axis is a tree joint (the cross): its dynamics apply there.
        closing = [("<axis2>", dynamics2[j.name])] if two_axes else [("", dynamics[j.name])]
        for tag, dyn in closing:
            for key, value in dataclasses.asdict(dyn).items():
                if value and key != "springref":
                    raise DescriptionError(
                        f"{what} closes a loop (it is left off the tree) and has {tag}<dynamics> {key} {value!r}: "
                        "a closure has no coordinate to apply it to; remove it or make the joint part of the tree"
                    )
        for el in (axis_elements.get(j.name), axis2_elements.get(j.name)):
            if el is not None and el.find("initial_position") is not None:
                raise DescriptionError(
                    f"{what} closes a loop: its <initial_position> has no coordinate to set"
                )
        if j.type not in _SDF_CLOSURE_TYPES:  # pragma: no cover - the tree prefers these joints
            raise DescriptionError(f"{what}: a {j.type!r} joint cannot close a loop here")
        T2 = local(j.child, XJ[j.name])
        if two_axes:  # from the cross (its joint frame is the joint frame) about the second axis
            parent_frame, T1 = _universal_joint_names(j.name)[0], pin.SE3.Identity()
            hinge: tuple | None = tuple(XJ[j.name].rotation.T @ axes2[j.name])
        else:
            parent_frame, T1 = frame_on(j.parent), local(j.parent, XJ[j.name])
            hinge = tuple(T1.rotation.T @ axes[j.name]) if j.type == "revolute" else None
        closures.append(
            LoopClosure(
                name=j.name,
                parent_link=parent_frame,
                parent_xyz=tuple(T1.translation),
                child_link=frame_on(j.child),
                child_xyz=tuple(T2.translation),
                type=_SDF_CLOSURE_TYPES[j.type],
                parent_rpy=_matrix_to_rpy(T1.rotation),
                child_rpy=_matrix_to_rpy(T2.rotation),
                axis=hinge,
            )
        )

    tree_joint = {to: (j, frm, reversed_) for j, frm, to, reversed_ in order if to not in crosses}
    couplings = [
        _gearbox(j, frames, tree_joint, axes, links, start) for j in joints.values() if j.type == "gearbox"
    ]
    return MechanismDescription(
        model=model,
        closures=tuple(closures),
        couplings=tuple(couplings),
        joint_dynamics={n: d for n, d in tree_dynamics.items() if not d.is_zero},
        q_reference=q_reference,
        source=path,
        format="sdformat",
        warnings=tuple(findings),
    )


def _one_dof_model(jtype: str, axis: np.ndarray):
    """A Pinocchio 1-DoF joint about (along) the unit ``axis`` of its frame (RX/RY/RZ when aligned)."""
    for i, letter in enumerate("XYZ"):
        if abs(axis[i] - 1.0) < 1e-12:
            if jtype == "prismatic":
                return getattr(pin, f"JointModelP{letter}")()
            if jtype == "continuous":
                return getattr(pin, f"JointModelRUB{letter}")()
            return getattr(pin, f"JointModelR{letter}")()
    if jtype == "prismatic":
        return pin.JointModelPrismaticUnaligned(axis)
    if jtype == "continuous":
        return pin.JointModelRevoluteUnboundedUnaligned(axis)
    return pin.JointModelRevoluteUnaligned(axis)


def _link_inertia(
    links, name: str, X, frames: _Frames, minor: int, strict: bool, warnings: list[str]
) -> pin.Inertia:
    """The spatial inertia of link ``name`` in the link's own frame."""
    el, _ = links[name]
    inertia, pose, relative_to = _inertia(el, name, minor, strict, warnings)
    if relative_to is not None:  # 1.7+: relative to another frame
        pose = X[name].actInv(frames.pose(relative_to, f"link {name!r} <inertial>") * pose)
    return inertia.se3Action(pose)


def _gearbox(joint: _Joint, frames: _Frames, tree_joint, axes, links, start: str) -> JointCoupling:
    """The coupling of a gearbox joint (module docstring)."""
    what = f"gearbox joint {joint.name!r}"
    ratio = _child_number(joint.element, "gearbox_ratio", 1.0, what)
    ref_el = joint.element.find("gearbox_reference_body")
    if ref_el is None or not (ref_el.text or "").strip():
        raise DescriptionError(f"{what} needs a <gearbox_reference_body>")
    reference = ref_el.text.strip()
    if reference not in links and reference != WORLD:
        raise DescriptionError(
            f"{what}: <gearbox_reference_body> {reference!r} is not a link; links are {list(links)}"
        )

    def chain(link: str) -> list[str]:
        out = [link]
        while link in tree_joint:
            link = tree_joint[link][1]
            out.append(link)
        return out  # link, ..., root

    def carried(side: str, tag: str) -> tuple[str, float]:
        link = getattr(joint, side)
        axis_gear, _ = _axis(joint, tag, frames, what)
        up, down = chain(reference), chain(link)
        common = next((n for n in up if n in down), None)
        if common is None:
            raise DescriptionError(
                f"{what}: the reference body {reference!r} is not connected to {link!r} by the tree"
            )
        steps = [(tree_joint[n], -1.0) for n in up[: up.index(common)]]  # reference up to the common link
        steps += [(tree_joint[n], 1.0) for n in down[: down.index(common)]]  # common link down to `link`
        movable = [(entry, sign) for entry, sign in steps if entry[0].type != "fixed"]
        if len(movable) != 1:
            raise DescriptionError(
                f"{what}: {len(movable)} movable tree joints {[e[0].name for e, _ in movable]} lie between the "
                f"reference body {reference!r} and the {side} link {link!r}; a gearbox angle is one revolute joint"
            )
        (tj, _frm, reversed_), sign = movable[0]
        if tj.type not in ("revolute", "continuous"):
            raise DescriptionError(
                f"{what}: joint {tj.name!r} between {reference!r} and {link!r} is {tj.type!r}, not revolute"
            )
        # The joint turns its tree child about +axis (file axis, reversed when the tree runs backwards).
        a = axes[tj.name] * (-1.0 if reversed_ else 1.0) * sign
        alignment = float(a @ axis_gear)
        if abs(abs(alignment) - 1.0) > _AXIS_ALIGNMENT_TOL:
            raise DescriptionError(
                f"{what}: the <{tag}> {axis_gear.round(12).tolist()} is not along joint {tj.name!r}'s axis "
                f"{a.round(12).tolist()} (model frame); a gearbox angle must be that joint's"
            )
        return tj.name, math.copysign(1.0, alignment)

    j1, s1 = carried("parent", "axis")
    j2, s2 = carried("child", "axis2")
    if j1 == j2:
        raise DescriptionError(f"{what}: both gearbox angles are joint {j1!r}")
    return JointCoupling(name=joint.name, joint=j2, reference_joint=j1, ratio=-ratio * s1 * s2)
