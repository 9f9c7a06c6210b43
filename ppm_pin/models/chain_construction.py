"""Building a :class:`~ppm_pin.models.closed_chain.ClosedChainModel`: its arguments checked, its tree
prepared for the compiled core, and the model made from a URDF file or text or from a reader's
:class:`~ppm_pin.description.mechanism.MechanismDescription`.

- :func:`chain_setup`: the checks of the constructor's arguments (in the order the constructor
  has always made them, so the first fault is the one named) and what the core takes from them
  (closure frames added to a copy of the tree, coupling and spring specs, armature);
- :func:`checked_inertias`: the argument of
  :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.with_inertias`, each inertia physical;
- :func:`from_urdf`, :func:`from_urdf_string`, :func:`from_description`: the class methods of
  the same names (the class to build is their first argument, so a subclass builds itself);
- :func:`closed_reference_report`: what
  :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.with_closed_reference` reports.

Pure set-up: nothing here evaluates the dynamics (that is the compiled core's,
:mod:`ppm_pin.models.chain_core`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import os
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..description.mechanism import JointCoupling, JointDynamics, LoopClosure
from ..errors import ArgumentTypeError, DescriptionError, IdleSpinError

__all__ = [
    "ChainSetup",
    "chain_setup",
    "checked_inertias",
    "closed_reference_report",
    "from_description",
    "from_urdf",
    "from_urdf_string",
]

# The messages are the class's: they keep its logger (``-v`` and callers filter on it).
_log = logging.getLogger("ppm_pin.models.closed_chain")

_CLOSURE_CODES = {"point": 0, "weld": 1, "axis": 2}


@dataclasses.dataclass
class ChainSetup:
    """The checked arguments of a closed chain and what the compiled core takes from them.

    Attributes:
        model: A copy of the tree with two frames per closure and the joints' armature.
        closures: The checked closures.
        couplings: The checked couplings.
        actuated_joints: The checked actuated joint names.
        floating: 1 for a free-flyer root, else 0.
        floating_base: The root joint's name for a free-flyer root, else None.
        act_v: Velocity indices of the actuated joints.
        pas_v: Velocity indices of every other coordinate.
        closure_specs: ``(type code, parent frame id, child frame id, axis)`` per closure.
        coupling_specs: ``(joint id, reference joint id, ratio, offset)`` per coupling.
        spring_specs: ``(joint id, stiffness, damping, spring reference)`` per sprung or damped joint.
        joint_dynamics: The joint dynamics by joint name (a copy).
        n_rows: Closure and coupling rows.
    """

    model: pin.Model
    closures: tuple
    couplings: tuple
    actuated_joints: tuple
    floating: int
    floating_base: str | None
    act_v: np.ndarray
    pas_v: np.ndarray
    closure_specs: list
    coupling_specs: list
    spring_specs: list
    joint_dynamics: dict
    n_rows: int


def chain_setup(
    model: pin.Model,
    closures: Sequence[LoopClosure],
    actuated_joints: Sequence[str],
    couplings: Sequence[JointCoupling],
    joint_dynamics: Mapping[str, JointDynamics] | None,
) -> ChainSetup:
    """The arguments of :class:`~ppm_pin.models.closed_chain.ClosedChainModel` checked and prepared.

    Raises:
        DescriptionError: naming the faulty argument (the model, a closure, a coupling, a joint
            dynamics entry, an actuated joint) and what is allowed.
    """
    from ..description.mechanism import check_closures, check_joint_names

    if not isinstance(model, pin.Model):
        raise DescriptionError(f"model must be a pinocchio.Model, got {type(model).__name__}")
    model = pin.Model(model)
    closures = check_closures(closures)
    if isinstance(couplings, (str, bytes, JointCoupling)) or not isinstance(couplings, Iterable):
        raise DescriptionError(f"couplings must be a list of JointCoupling objects, got {couplings!r:.80}")
    couplings = tuple(couplings)
    for cp in couplings:
        if not isinstance(cp, JointCoupling):
            raise DescriptionError(
                f"couplings must be JointCoupling objects, got {cp!r} ({type(cp).__name__})"
            )
    if joint_dynamics is not None and not isinstance(joint_dynamics, Mapping):
        raise DescriptionError(
            f"joint_dynamics must map joint names to JointDynamics, got {type(joint_dynamics).__name__}"
        )
    for jd_name, jd in (joint_dynamics or {}).items():
        if not isinstance(jd, JointDynamics):
            raise DescriptionError(f"joint_dynamics[{jd_name!r}] must be a JointDynamics, got {jd!r:.80}")
    actuated_joints = check_joint_names(actuated_joints, "actuated_joints")
    floating, floating_base = _root(model)
    act_v, pas_v = _actuation(model, actuated_joints, floating_base)
    closure_specs = _add_closure_frames(model, closures)
    coupling_specs = []
    for cp in couplings:
        what = f"coupling {cp.name!r}"
        joint, ref = _one_dof(model, cp.joint, what), _one_dof(model, cp.reference_joint, what)
        coupling_specs.append((joint, ref, float(cp.ratio), float(cp.offset)))
    dynamics = dict(joint_dynamics or {})
    spring_specs = _joint_dynamics_specs(model, dynamics)
    n_rows = sum(c.n_equations for c in closures) + len(couplings)
    if not n_rows and len(pas_v) > 6 * floating:
        passive = [n for n in model.names[1 + floating :] if n not in actuated_joints]
        raise DescriptionError(
            f"without loop closures every joint must be actuated; passive joints {passive} would be undetermined"
        )
    return ChainSetup(
        model=model,
        closures=closures,
        couplings=couplings,
        actuated_joints=actuated_joints,
        floating=floating,
        floating_base=floating_base,
        act_v=act_v,
        pas_v=pas_v,
        closure_specs=closure_specs,
        coupling_specs=coupling_specs,
        spring_specs=spring_specs,
        joint_dynamics=dynamics,
        n_rows=n_rows,
    )


def _root(model: pin.Model) -> tuple[int, str | None]:
    floating = int(model.njoints > 1 and "FreeFlyer" in model.joints[1].shortname())
    for j in range(1 + floating, model.njoints):
        if "FreeFlyer" in model.joints[j].shortname():
            raise DescriptionError(
                f"joint {model.names[j]!r} is a free-flyer below the root; only the root may float"
            )
        if "Mimic" in model.joints[j].shortname():
            raise DescriptionError(
                f"joint {model.names[j]!r} is a Pinocchio mimic joint; give it as a JointCoupling instead"
            )
    return floating, (model.names[1] if floating else None)


def _actuation(model: pin.Model, actuated_joints, floating_base) -> tuple[np.ndarray, np.ndarray]:
    names = list(model.names)
    act_v: list[int] = []  # none: a passive mechanism, every independent coordinate idle
    for name in actuated_joints:
        if not isinstance(name, str) or name not in names:
            raise DescriptionError(f"actuated joint {name!r} is not in the model; joints are {names[1:]}")
        if name == floating_base:
            raise DescriptionError(f"actuated joint {name!r} is the free-flyer root; it cannot be actuated")
        joint = model.joints[model.getJointId(name)]
        if joint.nv != 1 or joint.nq not in (1, 2):
            raise DescriptionError(
                f"actuated joint {name!r} ({joint.shortname()}) must have one degree of freedom"
            )
        act_v.append(joint.idx_v)
    if len(set(actuated_joints)) != len(actuated_joints):
        raise DescriptionError(f"actuated joints {list(actuated_joints)} name a joint twice")
    pas_v = [i for i in range(model.nv) if i not in set(act_v)]
    return np.array(act_v, dtype=int), np.array(pas_v, dtype=int)


def _joint_dynamics_specs(model: pin.Model, dynamics: Mapping[str, JointDynamics]) -> list:
    """The spring specs of ``dynamics``; sets the armature in ``model``."""
    spring_specs: list[tuple[int, float, float, float]] = []
    for name, jd in dynamics.items():
        if name not in list(model.names):
            raise DescriptionError(
                f"joint dynamics given for joint {name!r}, which is not in the model; joints are "
                f"{list(model.names)[1:]}"
            )
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if jd.friction:
            raise DescriptionError(
                f"joint {name!r}: Coulomb friction {jd.friction!r} is not supported (a set-valued force "
                "that the smooth reduced dynamics cannot carry); set it to 0 or model it in the controller"
            )
        if (jd.stiffness or jd.damping) and (joint.nv != 1 or joint.nq not in (1, 2)):
            raise DescriptionError(
                f"joint {name!r} ({joint.shortname()}): springs and dampers are supported on 1-DoF joints only"
            )
        if jd.armature:
            model.armature[joint.idx_v : joint.idx_v + joint.nv] = jd.armature
        if jd.stiffness or jd.damping:
            spring_specs.append((jid, float(jd.stiffness), float(jd.damping), float(jd.springref)))
    return spring_specs


def _one_dof(model: pin.Model, name: str, what: str) -> int:
    if name not in list(model.names):
        raise DescriptionError(
            f"{what} names joint {name!r}, which is not in the model; joints are {list(model.names)[1:]}"
        )
    jid = model.getJointId(name)
    joint = model.joints[jid]
    if joint.nv != 1 or joint.nq not in (1, 2):
        raise DescriptionError(
            f"{what}: joint {name!r} ({joint.shortname()}) must have one degree of freedom"
        )
    return jid


def _add_closure_frames(model: pin.Model, closures: Sequence[LoopClosure]) -> list[tuple]:
    """Add two frames per closure to ``model`` (``<closure>/parent``, ``<closure>/child``); their specs.

    Returns ``(type code, parent frame id, child frame id, axis)`` per closure, as the compiled
    core takes them.
    """
    frame_names = [f.name for f in model.frames]
    specs = []
    for c in closures:
        ids = []
        for side, link, xyz, rpy in (
            ("parent", c.parent_link, c.parent_xyz, c.parent_rpy),
            ("child", c.child_link, c.child_xyz, c.child_rpy),
        ):
            if not model.existFrame(link):
                raise DescriptionError(
                    f"loop {c.name!r}: {side} link {link!r} is not a frame of the model; frames are {frame_names}"
                )
            body = model.frames[model.getFrameId(link)]
            local = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, dtype=float))
            frame = pin.Frame(
                f"{c.name}/{side}", body.parentJoint, body.placement * local, pin.FrameType.OP_FRAME
            )
            ids.append(int(model.addFrame(frame)))
        axis = tuple(float(a) for a in c.axis) if c.type == "axis" and c.axis is not None else (0.0, 0.0, 0.0)
        specs.append((_CLOSURE_CODES[c.type], ids[0], ids[1], axis))
    return specs


# ------------------------------------------------------------------ inertias
def _check_inertia(body: str, inertia) -> None:
    """Raise :class:`DescriptionError` unless ``inertia`` is a physically consistent ``pin.Inertia``."""
    if not isinstance(inertia, pin.Inertia):
        raise DescriptionError(f"body {body!r}: expected a pinocchio.Inertia, got {type(inertia).__name__}")
    m = float(inertia.mass)
    c = np.asarray(inertia.lever, dtype=float)
    I = np.asarray(inertia.inertia, dtype=float)
    if not (math.isfinite(m) and m >= 0.0 and np.all(np.isfinite(c)) and np.all(np.isfinite(I))):
        raise DescriptionError(
            f"body {body!r}: mass {m!r} kg, centre {c.tolist()} m, inertia must be finite, mass >= 0"
        )
    scale = max(float(np.max(np.abs(I))), 1e-300)
    if np.max(np.abs(I - I.T)) > 1e-12 * scale:
        raise DescriptionError(f"body {body!r}: the rotational inertia is not symmetric: {I.tolist()}")
    ev = np.linalg.eigvalsh(I)
    tol = 1e-12 * scale
    if ev[0] < -tol or ev[0] + ev[1] < ev[2] - tol:
        raise DescriptionError(
            f"body {body!r}: principal moments {ev.tolist()} kg m^2 are not physical (need >= 0 and the "
            "triangle inequalities I1 + I2 >= I3)"
        )


def checked_inertias(inertias, bodies: Sequence[str]) -> list[pin.Inertia]:
    """``inertias`` as a list, one physically consistent ``pinocchio.Inertia`` per body of ``bodies``.

    Raises:
        ArgumentTypeError: not a sequence of ``pinocchio.Inertia``.
        DescriptionError: the wrong count, or an inertia no rigid body has (naming the body).
    """
    if isinstance(inertias, (str, bytes)) or not isinstance(inertias, Iterable):
        raise ArgumentTypeError(
            f"with_inertias needs a sequence of pinocchio.Inertia, one per body of {list(bodies)}, got {inertias!r}"
        )
    inertias = list(inertias)
    bad = next((x for x in inertias if not isinstance(x, pin.Inertia)), None)
    if bad is not None:
        raise ArgumentTypeError(
            f"with_inertias needs pinocchio.Inertia objects, got {bad!r} ({type(bad).__name__})"
        )
    if len(inertias) != len(bodies):
        raise DescriptionError(
            f"with_inertias needs one inertia per body ({len(bodies)}: {list(bodies)}), got {len(inertias)}"
        )
    for name_j, inertia in zip(bodies, inertias):
        _check_inertia(name_j, inertia)
    return inertias


# ------------------------------------------------------------------ from files and descriptions
def from_urdf_string(cls, xml, actuated_joints, closures, q_reference):
    """:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.from_urdf_string` of class ``cls``."""
    from ..description.xml_source import read_xml

    if not isinstance(xml, (str, bytes)):
        raise ArgumentTypeError(
            f"from_urdf_string takes the URDF text (str or bytes), got {type(xml).__name__} {xml!r:.80}; "
            "for a file use ClosedChainModel.from_urdf(path)"
        )
    if isinstance(xml, str) and not xml.strip():
        raise DescriptionError("URDF text: it is empty; a URDF is an XML document <robot>...</robot>")
    if isinstance(xml, str) and not xml.lstrip().startswith("<"):
        raise DescriptionError(
            f"URDF text: {xml.lstrip()[:40]!r}... is not an XML document (a URDF starts with '<'); "
            "for a file use ClosedChainModel.from_urdf(path)"
        )
    root = read_xml(xml, "URDF")
    return _from_urdf_root(cls, root, "URDF text", actuated_joints, closures, q_reference)


def from_urdf(cls, path, actuated_joints, closures, q_reference):
    """:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.from_urdf` of class ``cls``."""
    from ..description.xml_source import read_xml, source_path

    if not isinstance(path, (str, os.PathLike)) or isinstance(path, bytes):
        raise ArgumentTypeError(
            f"from_urdf takes the path of a URDF file (str or os.PathLike), got {type(path).__name__} "
            f"{path!r:.80}; for URDF text use ClosedChainModel.from_urdf_string(xml)"
        )
    file = source_path(os.fspath(path))
    root = read_xml(file, "URDF")  # its errors name the file
    return _from_urdf_root(cls, root, str(file), actuated_joints, closures, q_reference)


def _from_urdf_root(cls, root, where: str, actuated_joints, closures, q_reference):
    """The model of a parsed URDF document (``where``: the file, or ``"URDF text"``, for messages)."""
    from ..description.mechanism import check_closures, check_joint_names
    from ..description.reader import naming_file
    from ..description.urdf_plus import read_urdf_plus

    if closures is not None:
        closures = check_closures(closures)
    if actuated_joints is not None:
        actuated_joints = check_joint_names(actuated_joints, "actuated_joints")
    try:
        desc = read_urdf_plus(root)
    except DescriptionError as exc:
        named = naming_file(exc, where)
        if named is exc:
            raise
        raise named from exc
    if actuated_joints is None:
        actuated_joints = desc.actuated_joints or ()
    passive = sorted(k for k, v in desc.joint_dynamics.items() if not v.is_zero)
    if passive:
        _log.warning(
            "%s: the <dynamics> of joints %s (springs, dampers, friction) are not applied by "
            "ClosedChainModel.from_urdf; ppm_pin.load applies them",
            where,
            passive,
        )
    return cls(
        desc.model,
        desc.closures if closures is None else closures,
        actuated_joints,
        q_reference=q_reference,
        couplings=desc.couplings,
    )


def from_description(cls, desc, actuated, q_reference):
    """:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.from_description` of class ``cls``."""
    if actuated is None:
        if desc.actuated_joints is None and desc.independent_joints == ():
            raise DescriptionError(
                f"{desc.source or 'the description'} marks no joint independent; give the actuated "
                f"joints with actuated=[...] (joints: {list(desc.model.names)[1:]})"
            )
        actuated = desc.actuated_joints if desc.actuated_joints is not None else desc.independent_joints
        actuated = actuated or ()  # nothing declared: a passive mechanism (every coordinate idle)
    from .spin_joints import _SpinJoint

    q0 = q_reference if q_reference is not None else desc.q_reference
    model = desc.model
    rewritten: list[_SpinJoint] = []
    dynamics = dict(desc.joint_dynamics)
    while True:
        chain = cls(
            model,
            desc.closures,
            actuated,
            q_reference=q0,
            couplings=desc.couplings,
            joint_dynamics=dynamics,
        )
        try:
            chain = chain.with_closed_reference()
        except IdleSpinError as spin:
            if spin.joint in [r.name for r in rewritten]:  # pragma: no cover - it has no ball left
                raise
            model, q0 = _rewrite_spin(chain.model, model, spin)
            rewritten.append(_SpinJoint(spin.joint, spin.axis, spin.rotation))
            dynamics = {
                **{k: v for k, v in dynamics.items() if k != spin.joint},
                **({n: dynamics[spin.joint] for n in rewritten[-1].joints} if spin.joint in dynamics else {}),
            }
            _log.info(
                "ball joint %r: idle spin about %s, rewritten as three revolute joints",
                spin.joint,
                spin.axis,
            )
            continue
        chain.spin_joints = tuple(rewritten)
        return chain


def _rewrite_spin(chain_model: pin.Model, model: pin.Model, spin) -> tuple[pin.Model, np.ndarray]:
    """``model`` with ball ``spin.joint`` as three revolute joints, and the closed configuration of ``spin`` in it."""
    from .spin_joints import _ball_to_revolutes, _spin_joint_names, _zyx_from_ball

    new = _ball_to_revolutes(model, spin.joint, spin.axis, spin.rotation)
    q_old = spin.configuration
    q_new = np.zeros(new.nq)
    z_name = _spin_joint_names(spin.joint)[0]
    for j in range(1, chain_model.njoints):
        a = chain_model.joints[j]
        if chain_model.names[j] == spin.joint:
            b = new.joints[new.getJointId(z_name)]  # z, y, x follow each other in q
            q_new[b.idx_q : b.idx_q + 3] = _zyx_from_ball(
                q_old[a.idx_q : a.idx_q + 4], spin.axis, spin.rotation
            )
        else:
            b = new.joints[new.getJointId(chain_model.names[j])]
            q_new[b.idx_q : b.idx_q + b.nq] = q_old[a.idx_q : a.idx_q + a.nq]
    return new, q_new


def closed_reference_report(model: pin.Model, cm, data, start, q, dep_v, search: str) -> str:
    """What :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.with_closed_reference` reports.

    ``cm``, ``data``: the compiled evaluator of the mobility analysis; ``start``, ``q``: the start
    pose and the closed reference; ``dep_v``: the dependent velocity indices; ``search``: how the
    reference was found.
    """
    moved = float(np.linalg.norm(pin.difference(model, start, q)))
    _, K = data.closure_terms(np.ascontiguousarray(q))
    Kd = K[:, dep_v]
    sign = float(np.sign(np.prod(np.diag(np.linalg.qr(Kd)[1])))) if Kd.size else 1.0
    Kt = (K * np.array(cm.row_weights)[:, None]) * np.array(cm.column_weights)
    sv = np.linalg.svd(Kt[:, dep_v], compute_uv=False) if Kd.size else np.zeros(0)
    sigma = float(sv[-1]) if len(sv) else math.inf
    return (
        f"{search}; "
        f"closed reference configuration {moved:.3g} (velocity-space norm) from the start pose; "
        f"branch: sign of det of the dependent closure Jacobian's triangular factor {sign:+.0f}, "
        f"smallest scaled singular value {sigma:.3g}"
    )
