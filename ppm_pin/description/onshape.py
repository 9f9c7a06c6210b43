"""Reader of onshape-to-robot URDF exports: closures as ``closing_<name>_1`` / ``closing_<name>_2`` frames.

onshape-to-robot turns a mate named ``closing_<name>`` into two frames,
``closing_<name>_1`` and ``closing_<name>_2``, each a dummy link (mass
``1e-9``, zero inertia) on a fixed joint ``<frame>_frame``, attached to the
two mated parts at the mate connector. The URDF carries no closure type;
the exporter's MuJoCo output shows what the mate means: a ball mate becomes
one ``connect`` (a ``point`` closure), a revolute mate two ``connect``
constraints along the connector's Z axis (an ``axis`` closure about Z), a
fastened mate a ``weld``. Here the type is ``point`` unless the caller says
otherwise (``closure_type="axis"`` or ``"weld"``, or a ``{name: type}``
mapping); ``axis`` closures turn about the ``_1`` frame's Z axis.

The export declares no actuation: the actuated joints are given to
:func:`ppm_pin.load` (``actuated=[...]``), unless the file has
``<transmission>`` elements.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

from ..errors import DescriptionError
from .loops import _LOOP_TYPES
from .mechanism import LoopClosure, MechanismDescription
from .urdf_plus import read_urdf_plus
from .xml_source import read_xml

__all__: list[str] = []

_CLOSING_FRAME = re.compile(r"^closing_(?P<name>.+)_(?P<side>[12])$")
"""Pattern of onshape-to-robot's closure frame names."""


def _closing_frames(names) -> dict[str, dict[str, str]]:
    """``{closure name: {"1": frame, "2": frame}}`` from a list of link or frame names."""
    out: dict[str, dict[str, str]] = {}
    for name in names:
        match = _CLOSING_FRAME.match(name)
        if match:
            out.setdefault(match["name"], {})[match["side"]] = name
    return out


def _read_onshape(
    source,
    *,
    closure_type: str | Mapping[str, str] = "point",
    floating_base: bool = False,
    strict_inertia: bool = False,
):
    """Read an onshape-to-robot URDF into a :class:`MechanismDescription`.

    Args:
        source: The URDF path.
        closure_type: ``"point"`` (ball mate, the default), ``"axis"`` (revolute mate, about the
            ``_1`` frame's Z) or ``"weld"`` (fastened mate), for every closure or as ``{name: type}``.
        floating_base: Put a free-flyer joint under the root link.
        strict_inertia: Refuse inertias that no rigid body has (default: kept, with a warning).
    """
    root = read_xml(source)
    base = read_urdf_plus(source, floating_base=floating_base, strict_inertia=strict_inertia)
    if base.closures:
        raise DescriptionError(
            "the file has <loop> elements and closing_* frames; give format='urdf+' or 'onshape'"
        )
    names = [link.get("name") for link in root.findall("link")]
    pairs = _closing_frames(names)
    if not pairs:
        raise DescriptionError(f"no closing_<name>_1 / closing_<name>_2 frames among the links {names}")
    if isinstance(closure_type, Mapping):
        unknown = sorted(set(closure_type) - set(pairs))
        if unknown:
            raise DescriptionError(
                f"closure_type names closures {unknown} that are not in the file; closures: {sorted(pairs)}"
            )
        types = {name: closure_type.get(name, "point") for name in pairs}
    elif isinstance(closure_type, str):
        types = dict.fromkeys(pairs, closure_type)
    else:
        raise DescriptionError(
            f"closure_type must be a closure type or a {{name: type}} mapping, got {closure_type!r}"
        )
    closures = []
    for name, sides in sorted(pairs.items()):
        if set(sides) != {"1", "2"}:
            missing = f"closing_{name}_{'2' if '1' in sides else '1'}"
            raise DescriptionError(
                f"closure {name!r}: frame {missing!r} is missing; each closing_ frame comes in a pair"
            )
        ctype = types[name]
        if ctype not in _LOOP_TYPES:
            raise DescriptionError(f"closure {name!r}: closure_type {ctype!r} is not one of {_LOOP_TYPES}")
        closures.append(
            LoopClosure(
                name=name,
                parent_link=sides["1"],
                parent_xyz=(0.0, 0.0, 0.0),
                child_link=sides["2"],
                child_xyz=(0.0, 0.0, 0.0),
                type=ctype,
                axis=(0.0, 0.0, 1.0) if ctype == "axis" else None,
            )
        )
    return MechanismDescription(
        model=base.model,
        closures=tuple(closures),
        couplings=base.couplings,
        actuated_joints=base.actuated_joints,
        independent_joints=base.independent_joints,
        joint_dynamics=base.joint_dynamics,
        visual_model=base.visual_model,
        source=base.source,
        format="onshape",
        warnings=base.warnings,
    )
