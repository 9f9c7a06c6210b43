"""Reader of URDF+ files (and of this project's legacy ``<loop>`` URDFs).

URDF+ (Chignoli, Slotine, Wensing, Kim 2024, "URDF+: An Enhanced URDF for
Robots with Kinematic Loops") keeps URDF's open tree and adds, under
``<robot>``:

* ``<loop name type>`` loop joints (see :mod:`ppm_pin.description.loops` for
  how each type maps onto a closure);
* ``independent="true|false"`` on ``<joint>``: the joints chosen as
  independent coordinates. As in the reference parser (generalized_rbda,
  ``src/Urdf/joint.cpp``: ``joint.independent = true`` unless the attribute is
  given and is not ``"true"``), a movable joint *without* the attribute is
  independent, so a file marking only its dependent joints ``independent="false"``
  makes all the others independent. A file where no joint carries the attribute
  says nothing (``independent_joints`` is ``None``); fixed joints are never
  coordinates;
* ``<coupling name type="rolling">`` with ``<predecessor link>``,
  ``<successor link>`` and ``<ratio value>``: a velocity-level coupling of
  the joints between the two links' nearest common ancestor and each link.
  As in generalized_rbda's explicit rolling constraint, the coupling row is
  ``ratio * qd_predecessor - qd_successor = 0``, i.e.
  ``qd_successor = ratio * qd_predecessor`` (gears, belts, geared rotors).
  It becomes a :class:`~ppm_pin.description.mechanism.JointCoupling` with
  ``joint`` the successor-side joint and ``reference_joint`` the
  predecessor-side joint; a side spanning more than one movable joint is refused.
  A ``<coupling>`` without ``type`` is read the same way: the URDF+ parser of
  generalized_rbda (v2.1) has one coupling class, whose constraint is this
  rolling row whatever the element says (its benchmark files write
  ``<coupling name>`` with only ``<predecessor>``, ``<successor>`` and ``<ratio>``).

Actuated joints come from ``<transmission>`` elements; when there are none,
the model uses the ``independent`` joints (see :func:`ppm_pin.load`).
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from ..errors import DescriptionError
from .loops import _parse_loop_element
from .mechanism import JointCoupling, LoopClosure, MechanismDescription
from .urdf_tree import (
    _build_tree_model,
    _build_visual_model,
    _check_urdf_tree,
    _read_joint_dynamics,
    _read_mimic_couplings,
    _read_transmission_joints,
    _UrdfTree,
)
from .xml_source import _parse_numbers, read_xml

__all__ = ["read_urdf_plus"]

_COUPLING_TYPES = ("rolling",)
"""URDF+ coupling types read."""


def _is_urdf_plus(root: etree._Element) -> bool:
    """True when the document uses any URDF+ element or attribute."""
    if root.find("coupling") is not None:
        return True
    if any(j.get("independent") is not None for j in root.findall("joint")):
        return True
    return any(
        loop.find(t) is not None
        for loop in root.findall("loop")
        for t in ("predecessor", "successor", "sucessor")
    )


def _path_joints(tree: _UrdfTree, link: str) -> list[str]:
    """Joints from the root link down to ``link``, root first."""
    path = []
    while link != tree.root_link:
        joint = tree.parent_joint_of(link)
        # link is one of the tree's links (the caller checks it), and check_urdf_tree made every link
        # but the root some joint's child (one connected tree)
        assert joint is not None
        path.append(joint)
        link = tree.joints[joint][1]
    return path[::-1]


def _read_coupling(element: etree._Element, tree: _UrdfTree) -> JointCoupling:
    name = element.get("name")
    if not name:
        raise DescriptionError(f"a URDF+ <coupling> element has no name (line {element.sourceline})")
    where = f"coupling {name!r}"
    ctype = element.get("type", "rolling")  # untyped: generalized_rbda's one coupling, the rolling row
    if ctype not in _COUPLING_TYPES:
        raise DescriptionError(f"{where}: type {ctype!r} is not supported; supported: {_COUPLING_TYPES}")
    sides = {}
    for tag in ("predecessor", "successor"):
        el = element.find(tag)
        link = None if el is None else el.get("link")
        if link is None:
            raise DescriptionError(f"{where} needs a <{tag} link=...> element")
        if link not in tree.links:
            raise DescriptionError(
                f"{where}: <{tag}> names link {link!r}, which is not in the URDF; links are {list(tree.links)}"
            )
        sides[tag] = link
    ratio_el = element.find("ratio")
    if ratio_el is None:
        raise DescriptionError(f"{where} needs a <ratio value=...> element")
    ratio = float(_parse_numbers(ratio_el, "value", 1, None, where)[0])
    paths = {tag: _path_joints(tree, link) for tag, link in sides.items()}
    common = 0
    while (
        common < min(len(paths["predecessor"]), len(paths["successor"]))
        and paths["predecessor"][common] == paths["successor"][common]
    ):
        common += 1
    chains = {}
    for tag, path in paths.items():
        movable = [j for j in path[common:] if tree.joints[j][0] != "fixed"]
        if len(movable) != 1:
            raise DescriptionError(
                f"{where}: {len(movable)} movable joints {movable} lie between the nearest common ancestor and "
                f"the {tag} link {sides[tag]!r}; a coupling here ties exactly one joint on each side"
            )
        if tree.joints[movable[0]][0] not in ("revolute", "continuous", "prismatic"):
            raise DescriptionError(
                f"{where}: joint {movable[0]!r} is {tree.joints[movable[0]][0]!r}; a coupling ties 1-DoF joints"
            )
        chains[tag] = movable[0]
    return JointCoupling(
        name=name, joint=chains["successor"], reference_joint=chains["predecessor"], ratio=ratio
    )


def _independent_joints(root: etree._Element, tree: _UrdfTree) -> tuple[str, ...] | None:
    """The joints the ``independent`` attributes make independent, or ``None`` when no joint has one.

    A movable joint without the attribute is independent (the reference parser's default).
    """
    joints = root.findall("joint")
    if all(j.get("independent") is None for j in joints):
        return None
    out = []
    for j in joints:
        name, value = j.get("name"), j.get("independent")
        if value is not None and value.lower() not in ("true", "false", "1", "0"):
            raise DescriptionError(f'joint {name!r}: independent={value!r}; allowed: "true" or "false"')
        independent = value is None or value.lower() in ("true", "1")
        if tree.joints[name][0] == "fixed":
            if value is not None and independent:
                raise DescriptionError(f"joint {name!r} is fixed and cannot be an independent coordinate")
            continue
        if independent:
            out.append(name)
    return tuple(out)


def read_urdf_plus(
    source, *, floating_base: bool = False, strict_inertia: bool = False
) -> MechanismDescription:
    """Read a URDF+ (or legacy ``<loop>``) file into a :class:`MechanismDescription`.

    Args:
        source: Path of the file (or its XML text).
        floating_base: Put a free-flyer joint under the root link (legged robots).
        strict_inertia: Refuse inertias that no rigid body has (default: keep them, listed in
            the description's ``warnings``).

    Raises:
        DescriptionError: for any fault of the file, naming the element and what is allowed.
    """
    root = read_xml(source)
    tree = _check_urdf_tree(root, strict_inertia=strict_inertia)
    closures: list[LoopClosure] = []
    for element in root.findall("loop"):
        closure = _parse_loop_element(element, tree.links, len(closures))
        if any(c.name == closure.name for c in closures):
            raise DescriptionError(f"two loops are named {closure.name!r}; loop names must be unique")
        closures.append(closure)
    couplings = _read_mimic_couplings(root, tree)
    for element in root.findall("coupling"):
        coupling = _read_coupling(element, tree)
        if any(c.name == coupling.name for c in couplings):
            raise DescriptionError(
                f"two couplings are named {coupling.name!r}; coupling names must be unique"
            )
        couplings.append(coupling)
    actuated = _read_transmission_joints(root, tree)
    xml_text = etree.tostring(root, encoding="unicode")
    model = _build_tree_model(xml_text, floating_base=floating_base)
    path = (
        None if isinstance(source, etree._Element) or str(source).lstrip().startswith("<") else Path(source)
    )
    visual = _build_visual_model(model, xml_text, None if path is None else path.parent)
    return MechanismDescription(
        model=model,
        closures=tuple(closures),
        couplings=tuple(couplings),
        actuated_joints=tuple(actuated) if actuated else None,
        independent_joints=_independent_joints(root, tree),
        joint_dynamics=_read_joint_dynamics(root),
        visual_model=visual,
        source=path,
        format="urdf+" if _is_urdf_plus(root) else "urdf",
        warnings=tree.warnings,
    )
