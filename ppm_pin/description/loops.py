"""Loop closures, and the two ``<loop>`` syntaxes of URDF files.

A closed chain is an ordinary URDF open tree plus elements that standard
parsers (urdfdom, yourdfpy, Pinocchio) ignore. Two syntaxes are read:

**URDF+** (Chignoli et al. 2024, "URDF+: An Enhanced URDF for Robots with
Kinematic Loops"; the syntax of the urdfdom fork used by generalized_rbda and
of the ACDC4Robot exporter)::

    <loop name="tip2_platform" type="revolute">
      <predecessor link="link2"><origin xyz="0.07 0 0" rpy="0 0 0"/></predecessor>
      <successor link="platform"><origin xyz="0 0 0" rpy="0 0 0"/></successor>
      <axis xyz="0 0 1"/>
    </loop>

A URDF+ loop is a *loop joint* between the predecessor and the successor
link, of a URDF joint type, at the loop frame given by each side's
``<origin>`` (the transform from that link to the loop frame); ``<axis>`` is
the joint axis in the loop frame (default ``1 0 0``, as urdfdom). Mapped
exactly onto :data:`_LOOP_TYPES`:

===================  ==========  =============================================
URDF+ ``type``       closure     equations
===================  ==========  =============================================
``revolute``         ``axis``    5: origins coincide, ``axis`` shared
``continuous``       ``axis``    5 (a revolute joint without limits)
``fixed``            ``weld``    6: the loop frames coincide
``spherical``        ``point``   3: origins coincide (not in the URDF+ paper's
                                 list; accepted because URDF joints cannot
                                 express a ball, documented as an extension)
``prismatic``        refused     a sliding loop joint is not a closure here
``planar``           refused     idem
===================  ==========  =============================================

ACDC4Robot writes ``<predecessor name=...>`` and ``<sucessor ...>``; both
spellings are read (and logged).

**Legacy** ``<loop>`` of earlier versions of this project::

    <loop name="tip2_platform" type="point">
      <parent link="link2" xyz="0.07 0 0"/>
      <child link="platform" xyz="0 0 0"/>
    </loop>

with ``type`` one of :data:`_LOOP_TYPES` (``point`` by default), optional
``rpy`` on both sides and an ``<axis xyz>`` for ``axis`` loops.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

import numpy as np
from lxml import etree

from ..errors import DescriptionError
from .mechanism import _CLOSURE_TYPES, LoopClosure
from .urdf_tree import _check_urdf_tree, _read_transmission_joints
from .xml_source import _parse_numbers, read_xml

__all__ = ["MAX_LOOP_OFFSET", "read_loop_closures", "read_actuated_joints"]

_log = logging.getLogger(__name__)

_LOOP_TYPES = _CLOSURE_TYPES
"""Loop types a :class:`~ppm_pin.description.mechanism.LoopClosure` may have (its ``_CLOSURE_TYPES``)."""

_URDF_PLUS_LOOP_TYPES = {"revolute": "axis", "continuous": "axis", "fixed": "weld", "spherical": "point"}
"""URDF+ loop-joint types read, and the closure type each becomes."""

_URDF_PLUS_REFUSED_LOOP_TYPES = {
    "prismatic": "a prismatic loop joint leaves a sliding freedom along its axis (4 equations on a line), "
    "which is none of the closures point, axis, weld",
    "planar": "a planar loop joint leaves three freedoms in a plane (3 equations), which is none of the "
    "closures point, axis, weld",
}
"""URDF+ loop-joint types refused, with the reason."""


MAX_LOOP_OFFSET = 1e3
"""Largest magnitude [m] of a loop side's ``xyz`` offset that is read.

Assembly stops at an absolute closure residual of ``ASSEMBLY_TOLERANCE`` (1e-13 m), which
double precision cannot reach once positions are a few hundred metres (round-off ``2e-16 L``);
far beyond, the closure arithmetic overflows (``1e300``). No mechanism this toolkit models is
larger than a kilometre, so a larger offset is a fault of the file."""


def _where(loop: etree._Element, name: str) -> str:
    """``loop 'name' (line N)``: the loop in messages."""
    line = loop.sourceline
    return f"loop {name!r}" + (f" (line {line})" if line else "")


def _side(loop: etree._Element, tags: tuple[str, ...], where: str) -> etree._Element:
    for tag in tags:
        el = loop.find(tag)
        if el is not None:
            if tag != tags[0]:
                _log.info("%s: reading <%s> as <%s> (ACDC4Robot spelling)", where, tag, tags[0])
            return el
    raise DescriptionError(f"{where} needs a <{tags[0]} link=...> element")


def _side_link(el: etree._Element, where: str, links) -> str:
    link = el.get("link")
    if link is None and el.get("name") is not None:
        link = el.get("name")
        _log.info("%s: reading <%s name=...> as link=... (ACDC4Robot spelling)", where, el.tag)
    if link is None:
        raise DescriptionError(f'{where}: <{el.tag}> needs a link="..." attribute')
    if links is not None and link not in links:
        raise DescriptionError(
            f"{where}: <{el.tag}> names link {link!r}, which is not in the URDF; links are {list(links)}"
        )
    return link


def _offset(element: etree._Element, where: str) -> np.ndarray:
    """The ``xyz`` offset [m] of a loop side, finite and at most :data:`MAX_LOOP_OFFSET` in magnitude."""
    xyz = _parse_numbers(element, "xyz", 3, "0 0 0", where)
    if np.max(np.abs(xyz)) > MAX_LOOP_OFFSET:
        raise DescriptionError(
            f"{where}: <{element.tag} xyz={element.get('xyz')!r}> is {np.max(np.abs(xyz)):.3g} m from its link; "
            f"loop offsets must be at most {MAX_LOOP_OFFSET:g} m in magnitude (assembly cannot certify a "
            "closure at that scale in double precision)"
        )
    return xyz


def _triple(values: Iterable[float]) -> tuple[float, float, float]:
    """Three numbers (of :func:`_parse_numbers` with ``n = 3``) as a tuple of floats."""
    x, y, z = (float(v) for v in values)
    return x, y, z


def _parse_loop_element(loop: etree._Element, links=None, index: int = 0) -> LoopClosure:
    """One ``<loop>`` element (URDF+ or legacy syntax) as a :class:`LoopClosure`.

    ``links`` (if given) are the names a side may refer to; a name outside
    them is a :class:`DescriptionError` listing them.
    """
    is_plus = any(loop.find(t) is not None for t in ("predecessor", "successor", "sucessor"))
    name = loop.get("name")
    if not name:
        if is_plus:
            raise DescriptionError(f"a URDF+ <loop> element has no name (line {loop.sourceline})")
        name = f"loop{index}"
    where = _where(loop, name)
    ltype = loop.get("type")
    if not is_plus and ltype is not None and ltype not in _LOOP_TYPES:
        if ltype in _URDF_PLUS_LOOP_TYPES or ltype in _URDF_PLUS_REFUSED_LOOP_TYPES:
            children = [c.tag for c in loop if isinstance(c.tag, str)]
            raise DescriptionError(
                f"{where}: type {ltype!r} is a URDF+ loop type, and a URDF+ loop needs a <predecessor link=...> "
                f"and a <successor link=...> element, each with an <origin xyz rpy> (its children: {children}); "
                f"the older <parent>/<child> syntax takes the types {_LOOP_TYPES}"
            )
    if is_plus:
        if ltype is None:
            raise DescriptionError(
                f"{where} has no type; URDF+ loop types read: {sorted(_URDF_PLUS_LOOP_TYPES)}"
            )
        if ltype in _URDF_PLUS_REFUSED_LOOP_TYPES:
            raise DescriptionError(
                f"{where}: URDF+ loop type {ltype!r} is not supported: {_URDF_PLUS_REFUSED_LOOP_TYPES[ltype]}; "
                f"supported: {sorted(_URDF_PLUS_LOOP_TYPES)}"
            )
        if ltype not in _URDF_PLUS_LOOP_TYPES:
            raise DescriptionError(
                f"{where}: URDF+ loop type {ltype!r} is unknown; supported: {sorted(_URDF_PLUS_LOOP_TYPES)}"
            )
        closure_type = _URDF_PLUS_LOOP_TYPES[ltype]
        sides = []
        for tags in (("predecessor",), ("successor", "sucessor")):
            el = _side(loop, tags, where)
            origin = el.find("origin")
            if origin is None:
                xyz, rpy = np.zeros(3), np.zeros(3)
            else:
                xyz = _offset(origin, where)
                rpy = _parse_numbers(origin, "rpy", 3, "0 0 0", where)
            sides.append((_side_link(el, where, links), xyz, rpy))
        axis = None
        if closure_type == "axis":
            axis_el = loop.find("axis")
            axis = (1.0, 0.0, 0.0) if axis_el is None else _parse_numbers(axis_el, "xyz", 3, "1 0 0", where)
    else:
        closure_type = loop.get("type", "point")
        if closure_type not in _LOOP_TYPES:
            raise DescriptionError(f"{where}: type {closure_type!r} is not supported, allowed: {_LOOP_TYPES}")
        sides = []
        for tag in ("parent", "child"):
            el = loop.find(tag)
            if el is None or el.get("link") is None:
                raise DescriptionError(
                    f"{where} needs a <{tag} link=...> element (or, in URDF+, <predecessor>/<successor>)"
                )
            xyz = _offset(el, where)
            rpy = _parse_numbers(el, "rpy", 3, "0 0 0", where)
            sides.append((_side_link(el, where, links), xyz, rpy))
        axis = None
        if closure_type == "axis":
            axis_el = loop.find("axis")
            if axis_el is None:
                raise DescriptionError(f"{where}: an 'axis' loop needs an <axis xyz=...> element")
            axis = _parse_numbers(axis_el, "xyz", 3, None, where)
    (p_link, p_xyz, p_rpy), (c_link, c_xyz, c_rpy) = sides
    if p_link == c_link:
        raise DescriptionError(
            f"{where}: both sides are on link {p_link!r}; a loop joins two different links"
        )
    return LoopClosure(
        name=name,
        parent_link=p_link,
        parent_xyz=_triple(p_xyz),
        child_link=c_link,
        child_xyz=_triple(c_xyz),
        type=closure_type,
        parent_rpy=_triple(p_rpy),
        child_rpy=_triple(c_rpy),
        axis=None if axis is None else _triple(axis),
    )


def read_loop_closures(source) -> list[LoopClosure]:
    """Read every ``<loop>`` element of a URDF (path, XML string or element), either syntax.

    Raises :class:`DescriptionError` when a loop names a link that the file
    does not define (the message lists the links that exist), when two loops
    share a name, or for a loop type that cannot be mapped.
    """
    root = read_xml(source)
    links = [link.get("name") for link in root.findall("link")]
    closures: list[LoopClosure] = []
    for element in root.findall("loop"):
        closure = _parse_loop_element(element, links, len(closures))
        if any(c.name == closure.name for c in closures):
            raise DescriptionError(f"two loops are named {closure.name!r}; loop names must be unique")
        closures.append(closure)
    return closures


def read_actuated_joints(source) -> list[str]:
    """Names of the joints driven through ``<transmission>`` elements, in file order.

    The file's tree is checked first (:func:`~ppm_pin.description.urdf_tree._check_urdf_tree`);
    a transmission naming a joint that is not in the URDF, or a joint in two
    transmissions, is a :class:`DescriptionError`.
    """
    root = read_xml(source)
    return _read_transmission_joints(root, _check_urdf_tree(root))
