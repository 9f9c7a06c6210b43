"""Reader of a URDF plus a YAML closure list (the convention of Gepetto's example-parallel-robots).

A robot folder holds ``robot.urdf`` (the open tree) and ``robot.yaml``::

    closed_loop: [[tip_a, tip_b], [foot_1, foot_2]]   # pairs of frame names
    type: ['3d', '6d']                                 # one per pair
    name_mot: [hip_a, hip_b]                           # the actuated joints
    joint_name: [rod_ball, knee]                       # optional: joints to change
    joint_type: [SPHERICAL, UJOINT_XY]                 # one of YAML_JOINT_TYPES per joint_name

Semantics, as in that collection's loader (``completeRobotLoader``):

* ``closed_loop`` pairs name frames of the Pinocchio model (links, or the
  frames of fixed-joint links); ``3d``/``3D`` ties the two frame origins (a
  ``point`` closure, Pinocchio ``CONTACT_3D``), ``6d``/``6D`` the two frames
  (a ``weld``, ``CONTACT_6D``);
* ``name_mot`` lists the actuated joints;
* ``joint_name``/``joint_type`` replace a URDF joint ``J`` (its placement and
  body kept; the URDF joint's own axis is not used) by

  - ``SPHERICAL``: a ball joint (URDF cannot express one);
  - ``FIXED``: nothing (the joint is locked at the neutral configuration);
  - ``UJOINT_<a><b>`` with ``a != b`` among ``X``, ``Y``, ``Z`` (``UJOINT_XY``,
    ``UJOINT_XZ``, ``UJOINT_YX``, ``UJOINT_YZ``, ``UJOINT_ZX``, ``UJOINT_ZY``): a
    universal joint, a revolute joint ``J_<a>`` about the joint frame's ``a`` axis
    at J's placement, then a revolute joint ``J_<b>`` about the ``b`` axis of the
    frame it turns (identity placement), carrying J's body: the child's
    orientation is ``R_a(q_a) R_b(q_b)``. The loader reads the two letters as
    ``joint_type[-2]`` and ``joint_type[-1]`` and builds exactly this; it lists
    no equal-letter pair, refused here (one axis twice is a revolute joint with
    a redundant coordinate);
  - ``CARDAN`` (the loader's earlier name): ``UJOINT_XY``, joints ``J_X`` and
    ``J_Y``.

  The frames on ``J`` (its child link and fixed children) move to the universal
  joint's second joint, and ``J``'s joint frame is replaced by the two joints' own.

Any other key, an unknown ``type`` or ``joint_type``, or lists of different
lengths are refused by name (the collection's loader would fall back to 6D
silently).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from ..errors import DescriptionError
from .mechanism import LoopClosure, MechanismDescription
from .universal_joint import _add_universal_joint
from .urdf_plus import read_urdf_plus
from .urdf_tree import _build_visual_model
from .xml_source import source_path

__all__: list[str] = []

_YAML_KEYS = ("closed_loop", "type", "name_mot", "joint_name", "joint_type")
"""Keys of the YAML closure list."""
_YAML_CLOSURE_TYPES = {"3d": "point", "6d": "weld"}
"""Closure ``type`` entries (case-insensitive) and the closure each becomes."""
_UJOINT_TYPES = ("UJOINT_XY", "UJOINT_XZ", "UJOINT_YX", "UJOINT_YZ", "UJOINT_ZX", "UJOINT_ZY")
"""Universal-joint ``joint_type`` entries: the two axes of the joint frame, in the order they turn."""
_YAML_JOINT_TYPES = ("SPHERICAL", "FIXED", "CARDAN", *_UJOINT_TYPES)
"""``joint_type`` entries: every name Gepetto's ``completeRobotLoader`` builds a joint for."""
_REVOLUTE = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}


def _find_closure_yaml(urdf_path: Path) -> Path | None:
    """``robot.yaml`` (or ``<stem>.yaml``) beside the URDF, if there is one."""
    for candidate in (urdf_path.with_suffix(".yaml"), urdf_path.parent / "robot.yaml"):
        if candidate.is_file():
            return candidate
    return None


def _string_list(content: dict, key: str, where: str) -> list[str]:
    value = content.get(key, [])
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise DescriptionError(f"{where}: {key!r} must be a list of names, got {value!r}")
    return value


def _universal_axes(kind: str) -> tuple[str, str] | None:
    """The two axis letters of a universal ``joint_type`` (``CARDAN`` is ``X``, ``Y``), else ``None``."""
    if kind == "CARDAN":
        return ("X", "Y")
    if kind in _UJOINT_TYPES:
        return (kind[-2], kind[-1])
    return None


def _replace_joints(model: pin.Model, changes: dict[str, str]) -> pin.Model:
    """The tree with the named joints made spherical, universal or locked (as ``completeRobotLoader``)."""
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    locked = []
    new_id = {0: 0}  # old joint id -> new joint id (the one carrying its body)
    replaced_frames = set()
    for jid in range(1, model.njoints):
        name = model.names[jid]
        joint = model.joints[jid]
        kind = changes.get(name)
        parent = new_id[model.parents[jid]]
        placement = model.jointPlacements[jid]
        axes = _universal_axes(kind) if kind else None
        if axes is not None:  # the pair through a massless cross, as every reader builds it
            _, new_id[jid] = _add_universal_joint(
                new,
                parent,
                placement,
                (_REVOLUTE[axes[0]](), _REVOLUTE[axes[1]]()),
                (f"{name}_{axes[0]}", f"{name}_{axes[1]}"),
            )
            replaced_frames.add(name)
        else:
            jm = pin.JointModelSpherical() if kind == "SPHERICAL" else joint
            new_id[jid] = new.addJoint(parent, jm, placement, name)
        new.appendBodyToJoint(new_id[jid], model.inertias[jid], pin.SE3.Identity())
        if kind == "FIXED":
            locked.append(new_id[jid])
    for frame in list(model.frames)[1:]:  # frame 0 is 'universe', which the new model has already
        if frame.type == pin.FrameType.JOINT and frame.name in replaced_frames:
            continue  # the universal joint's two joint frames stand for it
        new.addFrame(
            pin.Frame(frame.name, new_id[frame.parentJoint], frame.placement, frame.type, frame.inertia),
            False,
        )
    if locked:
        new = pin.buildReducedModel(new, locked, pin.neutral(new))
    return new


def _read_urdf_yaml(
    source, yaml_path=None, *, floating_base: bool = False, strict_inertia: bool = False
) -> MechanismDescription:
    """Read ``robot.urdf`` + ``robot.yaml`` into a :class:`MechanismDescription`.

    Args:
        source: The URDF path.
        yaml_path: The YAML closure list (default: ``<stem>.yaml`` or ``robot.yaml`` beside the URDF).
        floating_base: Put a free-flyer joint under the root link.
        strict_inertia: Refuse inertias that no rigid body has (default: kept, with a warning).
    """
    urdf_path = source_path(source)
    yaml_path = _find_closure_yaml(urdf_path) if yaml_path is None else source_path(yaml_path)
    if yaml_path is None:
        raise DescriptionError(
            f"{str(urdf_path)!r}: no robot.yaml or {urdf_path.stem}.yaml beside it; give yaml=PATH"
        )
    where = str(yaml_path)
    try:
        content = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise DescriptionError(f"{where}: not a valid YAML closure list: {exc}") from exc
    if not isinstance(content, dict):
        raise DescriptionError(
            f"{where}: a YAML closure list is a mapping with keys {_YAML_KEYS}, got {content!r}"
        )
    unknown = sorted(set(content) - set(_YAML_KEYS))
    if unknown:
        raise DescriptionError(f"{where}: unknown keys {unknown}; the keys read are {_YAML_KEYS}")
    base = read_urdf_plus(urdf_path, floating_base=floating_base, strict_inertia=strict_inertia)
    if base.closures:
        raise DescriptionError(
            f"{str(urdf_path)!r} has its own <loop> elements and {where} lists closures too; "
            "give format='urdf+' or format='urdf+yaml' to choose one"
        )
    model = base.model
    joint_names = _string_list(content, "joint_name", where)
    joint_types = _string_list(content, "joint_type", where)
    if len(joint_names) != len(joint_types):
        raise DescriptionError(
            f"{where}: joint_name has {len(joint_names)} entries and joint_type {len(joint_types)}; one type per joint"
        )
    changes = {}
    for name, kind in zip(joint_names, joint_types):
        if not model.existJointName(name):
            raise DescriptionError(
                f"{where}: joint_name {name!r} is not a joint; joints are {list(model.names[1:])}"
            )
        if kind not in _YAML_JOINT_TYPES:
            raise DescriptionError(
                f"{where}: joint_type {kind!r} of {name!r} is not one of {_YAML_JOINT_TYPES}"
            )
        changes[name] = kind
    visual = base.visual_model
    if changes:
        model = _replace_joints(model, changes)
        visual = _build_visual_model(model, urdf_path.read_text(encoding="utf-8"), urdf_path.parent)
    pairs = content.get("closed_loop", []) or []
    types = content.get("type", []) or []
    if not isinstance(pairs, list) or not isinstance(types, list):
        raise DescriptionError(f"{where}: closed_loop and type must be lists, got {pairs!r} and {types!r}")
    if len(pairs) != len(types):
        raise DescriptionError(
            f"{where}: closed_loop has {len(pairs)} pairs and type {len(types)} entries; one type per pair"
        )
    frames = [f.name for f in model.frames]
    closures = []
    for i, (pair, ctype) in enumerate(zip(pairs, types)):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(n, str) for n in pair)):
            raise DescriptionError(f"{where}: closed_loop[{i}] must be a pair of frame names, got {pair!r}")
        key = str(ctype).lower()
        if key not in _YAML_CLOSURE_TYPES:
            raise DescriptionError(
                f"{where}: type[{i}] {ctype!r} of closure {pair} is not one of {sorted(_YAML_CLOSURE_TYPES)}"
            )
        for frame in pair:
            if frame not in frames:
                raise DescriptionError(
                    f"{where}: closed_loop[{i}] names frame {frame!r}, which is not in the model; frames are {frames}"
                )
        if pair[0] == pair[1]:
            raise DescriptionError(f"{where}: closed_loop[{i}] ties frame {pair[0]!r} to itself")
        closures.append(
            LoopClosure(
                name=f"{pair[0]}C{pair[1]}",
                parent_link=pair[0],
                parent_xyz=(0.0, 0.0, 0.0),
                child_link=pair[1],
                child_xyz=(0.0, 0.0, 0.0),
                type=_YAML_CLOSURE_TYPES[key],
            )
        )
    motors = _string_list(content, "name_mot", where)
    for name in motors:
        if not model.existJointName(name):
            raise DescriptionError(
                f"{where}: name_mot {name!r} is not a joint; joints are {list(model.names[1:])}"
            )
    if len(set(motors)) != len(motors):
        raise DescriptionError(f"{where}: name_mot lists a joint twice: {motors}")
    dynamics = {k: v for k, v in base.joint_dynamics.items() if model.existJointName(k)}
    return MechanismDescription(
        model=model,
        closures=tuple(closures),
        couplings=base.couplings,
        actuated_joints=tuple(motors) if motors else base.actuated_joints,
        independent_joints=base.independent_joints,
        joint_dynamics=dynamics,
        visual_model=visual,
        q_reference=None if not changes else np.asarray(pin.neutral(model)),
        source=urdf_path,
        format="urdf+yaml",
        warnings=base.warnings,
    )
