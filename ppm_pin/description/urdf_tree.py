"""The URDF open tree, checked before Pinocchio sees it.

Every URDF-based reader (URDF+, URDF + YAML closures, onshape-to-robot
exports, our legacy ``<loop>`` files) builds its tree here. The checks turn
what Pinocchio would report as a bare ``ValueError`` (or accept silently)
into a :class:`~ppm_pin.errors.DescriptionError` naming the element:

* the root element is ``<robot>`` and holds at least one ``<link>``;
* link and joint names are unique; every joint names an existing parent and
  child link and a URDF joint type; the links form one tree (one root, no
  link with two parents, no cycle);
* every ``<inertial>`` has a finite, non-negative mass and a finite inertia;
  an inertia that no rigid body has (a negative principal moment, or ``I1 + I2 <
  I3``: rounding in a CAD export, a zero moment) is kept with a warning naming the
  link and the amount (:func:`~ppm_pin.description.mechanism._check_inertia`;
  ``strict_inertia=True`` refuses it); the links moved by joints are not all
  massless (the mass matrix would be singular).

Also read here, because they belong to URDF joints: ``<dynamics damping
friction>`` (into :class:`~ppm_pin.description.mechanism.JointDynamics`),
``<mimic joint multiplier offset>`` (into a
:class:`~ppm_pin.description.mechanism.JointCoupling`, ``q = multiplier
q_ref + offset``: Pinocchio's default URDF parse drops mimic silently) and
``<transmission>`` (the actuated joints).
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import DescriptionError
from .mechanism import JointCoupling, JointDynamics, _check_inertia
from .xml_source import _parse_numbers

__all__: list[str] = []

_log = logging.getLogger(__name__)

_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
"""Joint types of the URDF specification."""


@dataclasses.dataclass(frozen=True)
class _UrdfTree:
    """Names and connectivity of a checked URDF tree.

    Attributes:
        name: The robot's name.
        links: Link names in file order.
        joints: ``{joint name: (type, parent link, child link)}`` in file order.
        root_link: The one link that is no joint's child.
        warnings: Inertias kept although no rigid body has them (one text per link).
    """

    name: str
    links: tuple[str, ...]
    joints: dict[str, tuple[str, str, str]]
    root_link: str
    warnings: tuple[str, ...] = ()

    def parent_joint_of(self, link: str) -> str | None:
        """Name of the joint whose child is ``link`` (``None`` for the root)."""
        for name, (_, _, child) in self.joints.items():
            if child == link:
                return name
        return None


def _check_inertial(link: etree._Element, name: str, warnings: list[str], strict: bool) -> float:
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0
    where = f"link {name!r}"
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise DescriptionError(f"{where}: <inertial> needs a <mass value=...> element")
    mass = float(_parse_numbers(mass_el, "value", 1, None, where)[0])
    if mass < 0:
        raise DescriptionError(f"{where}: <mass value={mass!r}> is negative; a mass is >= 0 [kg]")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise DescriptionError(f"{where}: <inertial> needs an <inertia ixx=... iyy=... izz=...> element")
    entries = {}
    for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
        entries[key] = float(_parse_numbers(inertia_el, key, 1, "0", where)[0])
    I = np.array(
        [
            [entries["ixx"], entries["ixy"], entries["ixz"]],
            [entries["ixy"], entries["iyy"], entries["iyz"]],
            [entries["ixz"], entries["iyz"], entries["izz"]],
        ]
    )
    finding = _check_inertia(where, mass, I, strict=strict)
    if finding is not None:
        warnings.append(finding)
    return mass


def _check_urdf_tree(root: etree._Element, *, strict_inertia: bool = False) -> _UrdfTree:
    """Check the structure, names and inertias of a URDF document (see the module docstring).

    Inertias that no rigid body has are listed in :attr:`UrdfTree.warnings` (refused with
    ``strict_inertia=True``)."""
    if not isinstance(root.tag, str) or root.tag != "robot":
        raise DescriptionError(
            f"not a URDF robot description: the root element is <{root.tag}>, a URDF has <robot>"
        )
    links: list[str] = []
    masses: dict[str, float] = {}
    inertia_warnings: list[str] = []
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise DescriptionError(f"a <link> element has no name (line {link.sourceline})")
        if name in links:
            raise DescriptionError(f"two <link> elements are named {name!r}; link names must be unique")
        links.append(name)
        masses[name] = _check_inertial(link, name, inertia_warnings, strict_inertia)
    if not links:
        raise DescriptionError("the URDF <robot> has no <link>; a robot needs at least one link")
    joints: dict[str, tuple[str, str, str]] = {}
    children: dict[str, str] = {}
    for joint in root.findall("joint"):
        name = joint.get("name")
        if not name:
            raise DescriptionError(f"a <joint> element has no name (line {joint.sourceline})")
        if name in joints:
            raise DescriptionError(f"two <joint> elements are named {name!r}; joint names must be unique")
        jtype = joint.get("type")
        if jtype not in _URDF_JOINT_TYPES:
            raise DescriptionError(
                f"joint {name!r}: type {jtype!r} is not a URDF joint type {_URDF_JOINT_TYPES}"
            )
        ends = {}
        for tag in ("parent", "child"):
            el = joint.find(tag)
            link = None if el is None else el.get("link")
            if link is None:
                raise DescriptionError(f"joint {name!r} needs a <{tag} link=...> element")
            if link not in masses:
                raise DescriptionError(
                    f"joint {name!r}: <{tag} link={link!r}> names a link that is not in the URDF; links are {links}"
                )
            ends[tag] = link
        if ends["parent"] == ends["child"]:
            raise DescriptionError(f"joint {name!r}: parent and child are the same link {ends['child']!r}")
        if ends["child"] in children:
            raise DescriptionError(
                f"link {ends['child']!r} is the child of two joints ({children[ends['child']]!r} and {name!r}); "
                "a URDF is a tree: close loops with loop elements instead"
            )
        children[ends["child"]] = name
        joints[name] = (jtype, ends["parent"], ends["child"])
        for tag in ("origin",):
            el = joint.find(tag)
            if el is not None:
                _parse_numbers(el, "xyz", 3, "0 0 0", f"joint {name!r}")
                _parse_numbers(el, "rpy", 3, "0 0 0", f"joint {name!r}")
        axis = joint.find("axis")
        if axis is not None and jtype in ("revolute", "continuous", "prismatic"):
            values = _parse_numbers(axis, "xyz", 3, "1 0 0", f"joint {name!r}")
            if np.linalg.norm(values) < 1e-12:
                raise DescriptionError(f"joint {name!r}: <axis xyz={axis.get('xyz')!r}> has zero length")
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        if not roots:
            raise DescriptionError("the URDF joints form a cycle: every link is some joint's child")
        raise DescriptionError(
            f"the URDF has {len(roots)} root links {roots}; a URDF tree has exactly one (connect the others "
            "with joints)"
        )
    # Every link must be reachable from the root (no cycle detached from it).
    reached, frontier = {roots[0]}, [roots[0]]
    while frontier:
        parent = frontier.pop()
        for _, p, child in joints.values():
            if p == parent and child not in reached:
                reached.add(child)
                frontier.append(child)
    if len(reached) != len(links):
        raise DescriptionError(
            f"links {sorted(set(links) - reached)} are not connected to the root link {roots[0]!r} (a cycle)"
        )
    moving = [child for jtype, _, child in joints.values() if jtype != "fixed"]
    if moving and sum(masses[link] for link in links if link != roots[0]) <= 0.0:
        raise DescriptionError(
            f"every link is massless (links {links}); the mass matrix would be singular: give the moving links "
            "their <inertial><mass value=...>"
        )
    return _UrdfTree(root.get("name", ""), tuple(links), joints, roots[0], tuple(inertia_warnings))


def _build_tree_model(xml_text: str, *, floating_base: bool = False) -> pin.Model:
    """Pinocchio's model of a URDF already checked by :func:`_check_urdf_tree`.

    ``floating_base=True`` puts a free-flyer joint (``root_joint``) under the
    root link. Any error Pinocchio still raises becomes a :class:`DescriptionError`.
    """
    try:
        if floating_base:
            model = pin.buildModelFromXML(xml_text, pin.JointModelFreeFlyer())
        else:
            model = pin.buildModelFromXML(xml_text)
    except (ValueError, RuntimeError) as exc:
        raise DescriptionError(f"Pinocchio could not build the URDF tree: {exc}") from exc
    return model


def _build_visual_model(model: pin.Model, xml_text: str, base_dir=None):
    """The URDF's ``<visual>`` geometry on ``model`` (``pin.buildGeomFromUrdfString``), or ``None``.

    Mesh paths resolve against ``base_dir`` (the file's folder). Visual geometry does not
    enter the dynamics: when it cannot be loaded (a missing mesh, a ``package://`` path
    outside ``base_dir``) the reason is logged and the viewer draws the tree's skeleton.
    """
    dirs = [] if base_dir is None else [str(base_dir)]
    try:
        return pin.buildGeomFromUrdfString(model, xml_text, pin.GeometryType.VISUAL, None, dirs)
    except (ValueError, RuntimeError) as exc:
        _log.warning("the URDF's visual geometry was not loaded (the viewer draws a skeleton): %s", exc)
        return None


def _read_joint_dynamics(root: etree._Element) -> dict[str, JointDynamics]:
    """``<dynamics damping friction>`` of every joint that has a nonzero one."""
    out = {}
    for joint in root.findall("joint"):
        el = joint.find("dynamics")
        if el is None:
            continue
        name = joint.get("name")
        where = f"joint {name!r}"
        damping = float(_parse_numbers(el, "damping", 1, "0", where)[0])
        friction = float(_parse_numbers(el, "friction", 1, "0", where)[0])
        for key, value in (("damping", damping), ("friction", friction)):
            if value < 0:
                raise DescriptionError(f"{where}: <dynamics {key}={value!r}> must be >= 0")
        dyn = JointDynamics(damping=damping, friction=friction)
        if not dyn.is_zero:
            out[name] = dyn
    return out


def _read_mimic_couplings(root: etree._Element, tree: _UrdfTree) -> list[JointCoupling]:
    """``<mimic joint multiplier offset>``: ``q_joint = multiplier q_mimicked + offset``."""
    out = []
    for joint in root.findall("joint"):
        el = joint.find("mimic")
        if el is None:
            continue
        name = joint.get("name")
        where = f"joint {name!r}"
        ref = el.get("joint")
        if ref not in tree.joints:
            raise DescriptionError(
                f"{where}: <mimic joint={ref!r}> names a joint that is not in the URDF; joints are "
                f"{list(tree.joints)}"
            )
        ratio = float(_parse_numbers(el, "multiplier", 1, "1", where)[0])
        offset = float(_parse_numbers(el, "offset", 1, "0", where)[0])
        out.append(
            JointCoupling(name=f"{name}_mimic", joint=name, reference_joint=ref, ratio=ratio, offset=offset)
        )
    return out


def _read_transmission_joints(root: etree._Element, tree: _UrdfTree) -> list[str]:
    """The joints driven through ``<transmission>`` elements, in file order.

    A joint in two transmissions, or a transmission naming a joint that is
    not in the URDF (or a fixed one), is a :class:`DescriptionError`.
    """
    names: list[str] = []
    owner: dict[str, str] = {}
    for transmission in root.findall("transmission"):
        tname = transmission.get("name")
        for joint in transmission.findall("joint"):
            name = joint.get("name")
            if name not in tree.joints:
                raise DescriptionError(
                    f"transmission {tname!r} names joint {name!r}, which is not in the URDF; "
                    f"joints are {list(tree.joints)}"
                )
            if tree.joints[name][0] == "fixed":
                raise DescriptionError(f"transmission {tname!r} drives joint {name!r}, which is fixed")
            if name in owner:
                raise DescriptionError(
                    f"joint {name!r} is in two transmissions ({owner[name]!r} and {tname!r}); "
                    "a joint has at most one"
                )
            owner[name] = tname
            names.append(name)
    return names
