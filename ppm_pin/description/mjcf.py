"""Reader of MJCF (MuJoCo) files: the tree from Pinocchio, closures and actuation read here.

The open tree is built by Pinocchio's MJCF parser (``pin.buildModelFromMJCF``:
bodies, joints with ``ref``/``qpos0``, geom-inferred inertias, ``armature``
into ``model.armature``, ``<compiler angle>``). What it does not read, or
reads wrongly, is handled here, on the XML itself:

* ``<equality>`` is parsed here, not by ``pin.buildModelAndConstraintsFromMJCF``
  (which, in Pinocchio 4.1, drops a ``<weld body1 body2 relpose>`` without a
  word and loses sites of bodies that have no joint):

  - ``<connect body1 body2 anchor>``: the point ``anchor`` of ``body1`` (its
    frame [m]) and the point of ``body2`` that coincides with it at
    ``qpos0`` stay together (a ``point`` closure). ``<connect site1 site2>``:
    the two site origins coincide.
  - ``<weld body1 body2 relpose>``: ``body2``'s pose in ``body1``'s frame is
    ``relpose`` (pos, quaternion w x y z); with MuJoCo's default relpose (a
    zero quaternion) it is the relative pose at ``qpos0``. ``<weld site1
    site2>``: the two site frames coincide. ``anchor`` and ``torquescale``
    only weight MuJoCo's soft constraint and do not change it.
  - ``<joint joint1 joint2 polycoef="a0 a1 0 0 0">``: ``q1 - ref1 = a0 + a1
    (q2 - ref2)``, a :class:`~ppm_pin.description.mechanism.JointCoupling`
    (higher polynomial terms are refused; ``joint2`` absent locks ``joint1``:
    refused).
  - ``<tendon>``, ``<flex>``, ``<distance>`` equalities are refused by name;
    ``active="false"`` ones are skipped (logged). ``solref``/``solimp`` set
    MuJoCo's compliance and are not read: closures here are rigid.

* Several top-level bodies under ``<worldbody>`` (a fixed-base parallel
  mechanism has one per leg): Pinocchio 4.1 reads only the first, so they
  are put under one jointless body ``mjcf_world`` (welded to the world) first.
* ``<option gravity>`` (ignored by Pinocchio) sets ``model.gravity``.
* Joint ``stiffness``, ``springref``, ``damping``, ``frictionloss`` and
  ``armature`` (with ``<default>`` classes and ``childclass``) become
  :class:`~ppm_pin.description.mechanism.JointDynamics`.
* A body and a joint with the same name (legal in MJCF, a bare
  ``ValueError`` in Pinocchio) is refused by name.
* Joints without a name (a bare ``<freejoint/>`` is common) are named from
  their body (:func:`_unnamed_joint_names`): ``<body>_freejoint`` for a
  ``<freejoint>``, ``<body>_joint`` for a ``<joint>``; a body with several
  unnamed joints numbers them in file order (``<body>_joint0``,
  ``<body>_joint1``, ...); a name already taken by a body, joint or site gets
  ``_2``, ``_3``, ... until it is free. Each name given is logged.
* ``<inertial>`` masses and inertias (``diaginertia``, ``fullinertia``) are
  checked by :func:`~ppm_pin.description.mechanism._check_inertia`: a negative
  mass is refused, an inertia no rigid body has is kept with a warning
  (refused with ``strict_inertia=True``).
* ``<actuator>`` elements with ``joint=`` (motor, position, velocity,
  general, ...) give the actuated joints, in file order; actuators on
  tendons, sites or bodies cannot name an independent joint and are
  logged and left out.
"""

from __future__ import annotations

import logging
import math
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import DescriptionError
from .mechanism import JointCoupling, JointDynamics, LoopClosure, MechanismDescription, _check_inertia
from .xml_source import _matrix_to_rpy, _parse_numbers, read_xml, source_path

__all__: list[str] = []

_log = logging.getLogger(__name__)

_WORLD_BODY = "mjcf_world"
"""Name of the jointless body that gathers several top-level bodies."""
_MJCF_EQUALITY_TYPES = ("connect", "weld", "joint")
"""Equality constraints read."""
_REFUSED_EQUALITIES = {
    "tendon": "a tendon-length equality is not a closure of the tree",
    "flex": "a flex equality is not a closure of the tree",
    "distance": "the distance equality was removed from MuJoCo and has no rigid equivalent here",
}
_DYNAMICS_ATTRIBUTES = ("stiffness", "springref", "damping", "frictionloss", "armature")
_MAX_INCLUDE_DEPTH = 10


def _resolve_includes(root: etree._Element, base_dir: Path, depth: int = 0) -> None:
    for inc in list(root.iter("include")):
        name = inc.get("file")
        if not name:
            raise DescriptionError("an MJCF <include> has no file=... attribute")
        if depth >= _MAX_INCLUDE_DEPTH:
            raise DescriptionError(
                f"MJCF <include file={name!r}> nests deeper than {_MAX_INCLUDE_DEPTH} levels"
            )
        path = base_dir / name
        sub = read_xml(path, "MJCF include")
        _resolve_includes(sub, path.parent, depth + 1)
        parent = inc.getparent()
        index = parent.index(inc)
        parent.remove(inc)
        for offset, child in enumerate(list(sub)):
            parent.insert(index + offset, child)


def _compiler(root: etree._Element) -> tuple[float, str]:
    angle, seq = "degree", "xyz"
    for el in root.iter("compiler"):
        angle = el.get("angle", angle)
        seq = el.get("eulerseq", seq)
    if angle not in ("degree", "radian"):
        raise DescriptionError(f"<compiler angle={angle!r}> must be 'degree' or 'radian'")
    if len(seq) != 3 or any(c not in "xyzXYZ" for c in seq):
        raise DescriptionError(f"<compiler eulerseq={seq!r}> must be three of x, y, z (or X, Y, Z)")
    return (np.pi / 180.0 if angle == "degree" else 1.0), seq


def _axis_rotation(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i = "xyz".index(axis.lower())
    R = np.eye(3)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[j, j], R[j, k], R[k, j], R[k, k] = c, -s, s, c
    return R


def _quat_matrix(q: np.ndarray, where: str) -> np.ndarray:
    norm = np.linalg.norm(q)
    if norm < 1e-12:
        raise DescriptionError(f"{where}: quaternion {q.tolist()} has zero length")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _local_pose(el: etree._Element, unit: float, seq: str, where: str) -> pin.SE3:
    """An element's ``pos`` and orientation (quat, axisangle, euler, xyaxes or zaxis) in its body frame."""
    pos = _parse_numbers(el, "pos", 3, "0 0 0", where)
    given = [a for a in ("quat", "axisangle", "euler", "xyaxes", "zaxis") if el.get(a) is not None]
    if len(given) > 1:
        raise DescriptionError(f"{where}: orientation given twice ({given}); MJCF allows one")
    R = np.eye(3)
    if given == ["quat"]:
        R = _quat_matrix(_parse_numbers(el, "quat", 4, None, where), where)
    elif given == ["axisangle"]:
        v = _parse_numbers(el, "axisangle", 4, None, where)
        axis = v[:3] / max(np.linalg.norm(v[:3]), 1e-300)
        R = pin.AngleAxis(float(v[3] * unit), axis).matrix()
    elif given == ["euler"]:
        angles = _parse_numbers(el, "euler", 3, None, where) * unit
        for axis, angle in zip(seq, angles):
            Ri = _axis_rotation(axis, angle)
            R = R @ Ri if axis.islower() else Ri @ R  # intrinsic (moving) or extrinsic (fixed) axes
    elif given == ["xyaxes"]:
        v = _parse_numbers(el, "xyaxes", 6, None, where)
        x = v[:3] / np.linalg.norm(v[:3])
        y = v[3:] - x * (x @ v[3:])
        y /= np.linalg.norm(y)
        R = np.column_stack([x, y, np.cross(x, y)])
    elif given == ["zaxis"]:
        z = _parse_numbers(el, "zaxis", 3, None, where)
        R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), z / np.linalg.norm(z)).matrix()
    return pin.SE3(R, pos)


def _joint_defaults(root: etree._Element) -> dict[str, dict[str, str]]:
    """Joint attributes of every ``<default>`` class, inherited down the class tree."""
    out: dict[str, dict[str, str]] = {}

    def walk(el: etree._Element, inherited: dict[str, str]) -> None:
        name = el.get("class", "main")
        attrs = dict(inherited)
        joint = el.find("joint")
        if joint is not None:
            attrs.update(joint.attrib)
        out[name] = attrs
        for child in el.findall("default"):
            walk(child, attrs)

    for top in root.findall("default"):
        walk(top, {})
    return out


def _walk_bodies(worldbody: etree._Element):
    """Yield (body element or None for the world, body name, childclass) depth-first."""

    def walk(el, name, childclass):
        yield el, name, childclass
        for body in el.findall("body"):
            yield from walk(body, body.get("name"), body.get("childclass", childclass))

    yield from walk(worldbody, "world", "main")


_NUMERIC_ATTRIBUTES = (
    "pos",
    "quat",
    "axisangle",
    "euler",
    "xyaxes",
    "zaxis",
    "axis",
    "range",
    "ref",
    "springref",
    "stiffness",
    "damping",
    "armature",
    "frictionloss",
    "mass",
    "diaginertia",
    "fullinertia",
    "size",
    "fromto",
    "density",
)
"""Attributes Pinocchio's MJCF parser reads as numbers, checked here first: it reads a malformed
value (e.g. ``pos="np.float64(0.359)"``) as a garbage number instead of refusing it."""


def _check_numbers(root) -> None:
    """Every numeric attribute of the tree's bodies, joints, inertials, geoms, sites and defaults is
    whitespace-separated finite numbers; else a DescriptionError naming element, line and value."""
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        for attr in _NUMERIC_ATTRIBUTES:
            raw = el.get(attr)
            if raw is None:
                continue
            try:
                values = [float(v) for v in raw.split()]
            except ValueError:
                values = None
            if not values or not all(math.isfinite(v) for v in values):
                raise DescriptionError(
                    f"MJCF <{el.tag}> (line {el.sourceline}): {attr}={raw!r} is not a list of finite numbers"
                )


def _unnamed_joint_names(worldbody: etree._Element) -> dict[etree._Element, str]:
    """Names for the ``<joint>`` / ``<freejoint>`` elements that have none (see the module docstring).

    Deterministic: it depends only on the body names, the names already in the file and the
    file order.
    """
    taken = {el.get("name") for el in worldbody.iter("body", "joint", "freejoint", "site") if el.get("name")}
    out: dict[etree._Element, str] = {}
    for body in worldbody.iter("body"):
        unnamed = [j for j in body if isinstance(j.tag, str) and j.tag in ("joint", "freejoint")]
        unnamed = [j for j in unnamed if not j.get("name")]
        if not body.get("name"):
            continue  # refused below: every body needs a name
        for k, joint in enumerate(unnamed):
            base = f"{body.get('name')}_{joint.tag}" + (str(k) if len(unnamed) > 1 else "")
            name, n = base, 1
            while name in taken:
                n += 1
                name = f"{base}_{n}"
            taken.add(name)
            out[joint] = name
    return out


def _inertial_warnings(worldbody: etree._Element, strict: bool) -> list[str]:
    """:func:`_check_inertia` on every body's ``<inertial>`` (geom-inferred inertias are physical)."""
    out = []
    for body in worldbody.iter("body"):
        el = body.find("inertial")
        if el is None:
            continue
        where = f"MJCF body {body.get('name')!r}"
        mass = float(_parse_numbers(el, "mass", 1, None, where)[0])
        if el.get("fullinertia") is not None:
            ixx, iyy, izz, ixy, ixz, iyz = _parse_numbers(el, "fullinertia", 6, None, where)
            I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        elif el.get("diaginertia") is not None:
            I = np.diag(_parse_numbers(el, "diaginertia", 3, None, where))
        else:
            continue  # MuJoCo then infers the inertia from the geoms
        finding = _check_inertia(where, mass, I, strict=strict)
        if finding is not None:
            out.append(finding)
    return out


def _read_mjcf(source, *, strict_inertia: bool = False) -> MechanismDescription:
    """Read an MJCF file into a :class:`MechanismDescription` (see the module docstring).

    ``strict_inertia=True`` refuses ``<inertial>`` inertias that no rigid body has (default:
    kept, listed in the description's ``warnings``)."""
    path = source_path(source)
    root = read_xml(path, "MJCF model")
    if not isinstance(root.tag, str) or root.tag != "mujoco":
        raise DescriptionError(f"{str(path)!r}: the root element is <{root.tag}>, an MJCF model has <mujoco>")
    _resolve_includes(root, path.parent)
    _check_numbers(root)
    unit, seq = _compiler(root)
    worldbody = root.find("worldbody")
    if worldbody is None or worldbody.find("body") is None:
        raise DescriptionError(f"{str(path)!r}: the MJCF model has no <worldbody> with a <body>")

    # Names: bodies, joints, sites; a body and a joint sharing a name break Pinocchio's frames.
    for joint, generated in _unnamed_joint_names(worldbody).items():
        _log.info(
            "MJCF <%s> (line %s) of body %r has no name: named %r",
            joint.tag,
            joint.sourceline,
            joint.getparent().get("name"),
            generated,
        )
        joint.set("name", generated)
    inertia_warnings = _inertial_warnings(worldbody, strict_inertia)
    defaults = _joint_defaults(root)
    bodies, joints, sites = {}, {}, {}
    for el, name, childclass in _walk_bodies(worldbody):
        if el is not worldbody:
            if not name:
                raise DescriptionError(
                    f"an MJCF <body> has no name (line {el.sourceline}); every body needs one here"
                )
            if name in bodies:
                raise DescriptionError(f"two MJCF bodies are named {name!r}")
            bodies[name] = el
        for joint in list(el.findall("joint")) + list(el.findall("freejoint")):
            jname = joint.get("name")
            if not jname:
                raise DescriptionError(
                    f"body {name!r}: a <{joint.tag}> has no name; every joint needs one here"
                )
            if jname in joints:
                raise DescriptionError(f"two MJCF joints are named {jname!r}")
            cls = joint.get("class", childclass)
            if cls not in defaults and cls != "main":
                raise DescriptionError(
                    f"joint {jname!r}: class {cls!r} is not a <default> class; classes: {sorted(defaults)}"
                )
            attrs = dict(defaults.get(cls, {}))
            attrs.update(joint.attrib)
            joints[jname] = (name, attrs, joint.tag)
        for site in el.findall("site"):
            sname = site.get("name")
            if sname:
                sites[sname] = (name, _local_pose(site, unit, seq, f"site {sname!r}"))
    clash = sorted(set(bodies) & set(joints))
    if clash:
        raise DescriptionError(
            f"MJCF bodies and joints share the names {clash}; MJCF allows it but Pinocchio names frames after "
            "both: rename the joints (e.g. '<name>_joint') or the bodies"
        )

    # Several top-level bodies: gather them under one jointless body (welded to the world).
    tops = worldbody.findall("body")
    if len(tops) > 1:
        if _WORLD_BODY in bodies:
            raise DescriptionError(f"a body is already named {_WORLD_BODY!r}; rename it")
        holder = etree.SubElement(worldbody, "body", name=_WORLD_BODY)
        # Weightless and jointless (welded to the world); an explicit inertial, or Pinocchio refuses it
        # under <compiler inertiafromgeom="false">.
        etree.SubElement(holder, "inertial", pos="0 0 0", mass="0", diaginertia="0 0 0")
        for body in tops:
            worldbody.remove(body)
            holder.append(body)
    for el in root.iter("compiler"):
        for attr in ("meshdir", "texturedir", "assetdir"):
            if el.get(attr) is not None:
                el.set(attr, str((path.parent / el.get(attr)).resolve()))
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp) / path.name
        if not any(el.get("meshdir") or el.get("assetdir") for el in root.iter("compiler")):
            compiler = root.find("compiler")
            if compiler is None:
                compiler = etree.SubElement(root, "compiler")
                root.remove(compiler)
                root.insert(0, compiler)
            compiler.set("meshdir", str(path.parent.resolve()))
        tmp_path.write_bytes(etree.tostring(root))
        try:
            model = pin.buildModelFromMJCF(str(tmp_path))
        except (ValueError, RuntimeError) as exc:
            raise DescriptionError(f"{str(path)!r}: Pinocchio could not build the MJCF tree: {exc}") from exc
        try:  # the geoms, for the viewer only: they do not enter the dynamics here
            visual = pin.buildGeomFromMJCF(model, str(tmp_path), pin.GeometryType.VISUAL)
        except (ValueError, RuntimeError) as exc:
            _log.warning("%s: the MJCF geoms were not loaded (the viewer draws a skeleton): %s", path, exc)
            visual = None

    option = root.find("option")
    gravity = _parse_numbers(option, "gravity", 3, "0 0 -9.81", "<option>") if option is not None else None
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]) if gravity is None else gravity, np.zeros(3))

    qpos0 = pin.neutral(model)
    for ref in model.referenceConfigurations:
        if ref.key() == "qpos0":
            qpos0 = np.array(ref.data())
    data = model.createData()
    pin.framesForwardKinematics(model, data, qpos0)

    def body_frame(name: str | None, where: str) -> str:
        if name in (None, "world"):
            return "universe"
        if name not in bodies:
            raise DescriptionError(
                f"{where} names body {name!r}, which is not in the model; bodies are {sorted(bodies)}"
            )
        return name

    def site_pose(name: str, where: str) -> tuple[str, pin.SE3]:
        if name not in sites:
            raise DescriptionError(
                f"{where} names site {name!r}, which is not in the model; sites are {sorted(sites)}"
            )
        body, pose = sites[name]
        return body_frame(body, where), pose

    def world_pose(frame: str) -> pin.SE3:
        return data.oMf[model.getFrameId(frame)]

    closures: list[LoopClosure] = []
    couplings: list[JointCoupling] = []
    equality = root.find("equality")
    for i, el in enumerate([] if equality is None else [e for e in equality if isinstance(e.tag, str)]):
        name = el.get("name") or f"{el.tag}{i}"
        where = f"equality <{el.tag}> {name!r}"
        if el.tag in _REFUSED_EQUALITIES:
            raise DescriptionError(
                f"{where} is not supported: {_REFUSED_EQUALITIES[el.tag]}; read: {_MJCF_EQUALITY_TYPES}"
            )
        if el.tag not in _MJCF_EQUALITY_TYPES:
            raise DescriptionError(f"{where}: unknown equality type; read: {_MJCF_EQUALITY_TYPES}")
        if el.get("active", "true") == "false":
            _log.info('%s is inactive (active="false") and is not read', where)
            continue
        if el.tag in ("connect", "weld"):
            if el.get("site1") is not None or el.get("site2") is not None:
                if el.get("site1") is None or el.get("site2") is None:
                    raise DescriptionError(f"{where} needs both site1 and site2 (or body1/body2)")
                f1, T1 = site_pose(el.get("site1"), where)
                f2, T2 = site_pose(el.get("site2"), where)
            else:
                if el.get("body1") is None:
                    raise DescriptionError(f"{where} needs body1=... (or site1/site2)")
                f1 = body_frame(el.get("body1"), where)
                f2 = body_frame(el.get("body2"), where)
                rel = world_pose(f1).actInv(world_pose(f2))  # body2 in body1 at qpos0
                if el.tag == "connect":
                    anchor = _parse_numbers(el, "anchor", 3, None, where)
                    T1 = pin.SE3(np.eye(3), anchor)
                    T2 = pin.SE3(np.eye(3), rel.actInv(anchor))
                else:
                    relpose = _parse_numbers(el, "relpose", 7, "0 1 0 0 0 0 0", where)
                    if np.linalg.norm(relpose[3:]) < 1e-12:  # MuJoCo's default: the pose at qpos0
                        T1 = rel
                    else:
                        T1 = pin.SE3(_quat_matrix(relpose[3:], where), relpose[:3])
                    T2 = pin.SE3.Identity()
            if f1 == f2:
                raise DescriptionError(f"{where} ties body {f1!r} to itself")
            closures.append(
                LoopClosure(
                    name=name,
                    parent_link=f1,
                    parent_xyz=tuple(T1.translation),
                    child_link=f2,
                    child_xyz=tuple(T2.translation),
                    type="point" if el.tag == "connect" else "weld",
                    parent_rpy=_matrix_to_rpy(T1.rotation),
                    child_rpy=_matrix_to_rpy(T2.rotation),
                )
            )
        else:  # joint coupling
            j1, j2 = el.get("joint1"), el.get("joint2")
            for j in (j1, j2):
                if j is not None and j not in joints:
                    raise DescriptionError(
                        f"{where} names joint {j!r}, which is not in the model; joints are {sorted(joints)}"
                    )
            if j1 is None:
                raise DescriptionError(f"{where} needs joint1=...")
            if j2 is None:
                raise DescriptionError(
                    f"{where} locks joint {j1!r} (no joint2): refused; remove the joint instead"
                )
            coef = _parse_numbers(el, "polycoef", 5, "0 1 0 0 0", where)
            if np.any(coef[2:] != 0):
                raise DescriptionError(
                    f"{where}: polycoef {coef.tolist()} is not linear; only a0 + a1 x is supported"
                )
            ref1 = _ref(joints[j1], unit)
            ref2 = _ref(joints[j2], unit)
            couplings.append(
                JointCoupling(
                    name=name,
                    joint=j1,
                    reference_joint=j2,
                    ratio=float(coef[1]),
                    offset=float(coef[0] + ref1 - coef[1] * ref2),
                )
            )
    seen = set()
    for c in closures:
        if c.name in seen:
            raise DescriptionError(f"two equalities are named {c.name!r}")
        seen.add(c.name)

    actuated = []
    actuator = root.find("actuator")
    for el in [] if actuator is None else [e for e in actuator if isinstance(e.tag, str)]:
        joint = el.get("joint") or el.get("jointinparent")
        label = el.get("name") or el.tag
        if joint is None:
            _log.warning(
                "actuator %r drives no joint (tendon, site or body transmission): not an actuated joint",
                label,
            )
            continue
        if joint not in joints:
            raise DescriptionError(
                f"actuator {label!r} names joint {joint!r}, which is not in the model; joints are {sorted(joints)}"
            )
        if joint in actuated:
            raise DescriptionError(f"joint {joint!r} is driven by two actuators; give actuated= to choose")
        actuated.append(joint)

    dynamics = {}
    for jname, (_, attrs, _tag) in joints.items():
        values = {}
        for key in _DYNAMICS_ATTRIBUTES:
            raw = attrs.get(key)
            if raw is None:
                continue
            try:
                values[key] = float(raw.split()[0])
            except (ValueError, IndexError) as exc:
                raise DescriptionError(f"joint {jname!r}: {key}={raw!r} is not a number") from exc
        if "springref" in values:
            kind = attrs.get("type", "hinge")
            if kind == "hinge":
                values["springref"] *= unit
        dyn = JointDynamics(
            stiffness=values.get("stiffness", 0.0),
            damping=values.get("damping", 0.0),
            springref=values.get("springref", 0.0),
            friction=values.get("frictionloss", 0.0),
            armature=values.get("armature", 0.0),
        )
        if not dyn.is_zero:
            dynamics[jname] = dyn
    return MechanismDescription(
        model=model,
        closures=tuple(closures),
        couplings=tuple(couplings),
        actuated_joints=tuple(actuated) if actuated else None,
        joint_dynamics=dynamics,
        q_reference=qpos0,
        visual_model=visual,
        source=path,
        format="mjcf",
        warnings=tuple(inertia_warnings),
    )


def _ref(joint_entry, unit: float) -> float:
    """A joint's ``ref`` in model units [rad or m] (0 by default)."""
    _, attrs, _tag = joint_entry
    raw = attrs.get("ref", "0")
    try:
        value = float(raw)
    except ValueError as exc:
        raise DescriptionError(f"joint ref={raw!r} is not a number") from exc
    return value * unit if attrs.get("type", "hinge") == "hinge" else value
