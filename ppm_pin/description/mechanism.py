"""The common data model behind every robot-description reader.

Each reader of :mod:`ppm_pin.description` (URDF with ``<loop>`` elements,
URDF+, URDF + YAML closure list, onshape-to-robot exports, MJCF) turns a file
into one :class:`MechanismDescription`: an open kinematic tree (a Pinocchio
model, fixed base or free-flyer root) plus what closes it. The models
(:class:`ppm_pin.ClosedChainModel`) are built from that description only, so
no model knows which file format it came from.

Closure semantics (all placements are relative to the named frame, a link
or any other frame of the tree):

``point`` (3 equations)
    the origin of the parent placement and the origin of the child placement
    coincide (a spherical joint at the closure).
``axis`` (5 equations)
    the two origins coincide and the unit ``axis`` (expressed in the parent
    placement frame) is the same line for both sides: the child placement
    frame may only rotate about ``axis`` relative to the parent placement
    frame (a revolute joint at the closure, as in a knee four-bar).
``weld`` (6 equations)
    the two placement frames coincide (position and orientation).

A :class:`JointCoupling` ties two 1-DoF joints: ``v_joint = ratio *
v_reference`` (velocity level; gears, belts, geared rotors), with
``q_joint = ratio * q_reference + offset`` at configuration level.

Inertias as CAD tools export them (:func:`_check_inertia`): a finite, non-negative
mass is required (a negative or NaN mass makes the dynamics meaningless); rotational
inertias whose principal moments ``I1 <= I2 <= I3`` break ``I1 >= 0`` by rounding or the
triangle inequality ``I1 + I2 >= I3`` (rounding, or a zero moment such as
``diag(0, 0, 4.5e-5)``) describe no rigid body but leave the dynamics computable, as
Pinocchio and MuJoCo load them: they are kept, with a warning naming the link and the
amount (strict checking refuses them). A clearly negative moment (an indefinite inertia,
negative kinetic energy) is refused. A zero moment that keeps the triangle inequality (a point mass, a thin
rod ``diag(0, I, I)``) is the limit of a real body and passes silently.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DescriptionError

if TYPE_CHECKING:  # the annotations' names only: reading a description needs no Pinocchio import here
    import pinocchio as pin

__all__ = [
    "InertiaWarning",
    "LoopClosure",
    "check_closures",
    "JointCoupling",
    "JointDynamics",
    "MechanismDescription",
    "check_joint_names",
    "check_configuration",
]

_CLOSURE_TYPES = ("point", "axis", "weld")
"""Closure types a :class:`LoopClosure` may have."""

_CLOSURE_EQUATIONS = {"point": 3, "axis": 5, "weld": 6}
"""Number of scalar equations each closure type imposes (before rank reduction)."""


_INERTIA_RTOL = 1e-9
"""Relative tolerance (of the largest principal moment) of the inertia checks: below it a
negative moment or a triangle-inequality excess is rounding and passes silently."""


_NEGATIVE_MOMENT_RTOL = 1e-6
"""A negative principal moment beyond this fraction of the largest is refused: not rounding, and
the body's kinetic energy could be negative."""


class InertiaWarning(UserWarning):
    """A body inertia that no rigid body has (kept: the dynamics stay computable)."""


def _check_inertia(where: str, mass, inertia, *, strict: bool = False) -> str | None:
    """Check one body's mass [kg] and rotational inertia (3x3, at its centre of mass [kg m^2]).

    Returns ``None`` for a physical inertia, else the text of a warning naming ``where`` and
    the amount (a negative principal moment at rounding level, or how far ``I3`` exceeds
    ``I1 + I2``).

    Raises:
        DescriptionError: a negative or non-finite mass, a non-finite or asymmetric inertia, a
            negative principal moment beyond :data:`_NEGATIVE_MOMENT_RTOL` of the largest (an
            indefinite inertia: negative kinetic energy); with ``strict=True`` also any inertia
            that gives a warning.
    """
    mass = float(mass)
    if not math.isfinite(mass) or mass < 0:
        raise DescriptionError(f"{where}: mass {mass!r} must be a finite number >= 0 [kg]")
    I = np.asarray(inertia, dtype=float)
    if I.shape != (3, 3) or not np.all(np.isfinite(I)):
        raise DescriptionError(f"{where}: the inertia must be 3x3 finite numbers [kg m^2], got {I.tolist()}")
    scale = max(float(np.abs(I).max()), 1e-300)
    if np.abs(I - I.T).max() > _INERTIA_RTOL * scale:
        raise DescriptionError(f"{where}: the inertia {I.tolist()} [kg m^2] is not symmetric")
    principal = np.linalg.eigvalsh(0.5 * (I + I.T))
    scale = max(float(np.abs(principal).max()), 1e-300)
    a, b, c = (float(x) for x in principal)
    if a < -_NEGATIVE_MOMENT_RTOL * scale:
        raise DescriptionError(
            f"{where}: the inertia {I.tolist()} [kg m^2] has the negative principal moment {a:.6g} kg m^2 "
            f"(principal moments {principal.tolist()}): its kinetic energy can be negative, which no body "
            f"has and rounding does not explain (beyond {_NEGATIVE_MOMENT_RTOL:g} of the largest); "
            "principal moments are >= 0"
        )
    problems = []
    if a < -_INERTIA_RTOL * scale:
        problems.append(f"principal moment {a:.6g} kg m^2 is negative (rounding)")
    excess = c - (a + b)
    if excess > _INERTIA_RTOL * scale:
        problems.append(
            f"I3 exceeds I1 + I2 by {excess:.6g} kg m^2 ({excess / c:.3g} of I3): the triangle "
            "inequality I1 + I2 >= I3 fails"
        )
    if not problems:
        return None
    text = (
        f"{where}: the inertia's principal moments {[float(f'{x:.6g}') for x in principal]} [kg m^2] "
        f"describe no rigid body ({'; '.join(problems)})"
    )
    if strict:
        raise DescriptionError(f"{text}; refused (strict inertia checking)")
    return f"{text}; kept as given, the dynamics stay computable"


def _finite_vector(value, n: int, what: str) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DescriptionError(f"{what} must be {n} numbers, got {value!r}") from exc
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise DescriptionError(f"{what} must be {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in arr)


@dataclasses.dataclass(frozen=True)
class LoopClosure:
    """Two frames on two links of the tree that a closure ties together.

    Attributes:
        name: Name of the closure.
        parent_link: Link (or frame) holding the first placement.
        parent_xyz: Origin of the first placement in ``parent_link``'s frame [m].
        child_link: Link (or frame) holding the second placement.
        child_xyz: Origin of the second placement in ``child_link``'s frame [m].
        type: Closure type, one of :data:`_CLOSURE_TYPES`: ``point`` (3 equations), ``axis``
            (5: point plus a common hinge axis) or ``weld`` (6: the frames coincide).
        parent_rpy: Orientation of the first placement (roll, pitch, yaw) [rad].
        child_rpy: Orientation of the second placement [rad].
        axis: For ``axis`` closures, the hinge axis in the first placement's frame
            (normalised on construction); ``None`` otherwise.
    """

    name: str
    parent_link: str
    parent_xyz: tuple[float, float, float]
    child_link: str
    child_xyz: tuple[float, float, float]
    type: str = "point"
    parent_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    child_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.type not in _CLOSURE_TYPES:
            raise DescriptionError(
                f"loop {self.name!r}: type {self.type!r} is not supported, allowed: {_CLOSURE_TYPES}"
            )
        for field in ("parent_xyz", "child_xyz", "parent_rpy", "child_rpy"):
            value = _finite_vector(getattr(self, field), 3, f"loop {self.name!r}: {field}")
            object.__setattr__(self, field, value)
        if self.type == "axis":
            if self.axis is None:
                raise DescriptionError(f"loop {self.name!r}: an 'axis' closure needs its axis (3 numbers)")
            axis = np.array(_finite_vector(self.axis, 3, f"loop {self.name!r}: axis"))
            norm = float(np.linalg.norm(axis))
            if norm < 1e-12:
                raise DescriptionError(f"loop {self.name!r}: axis {self.axis!r} has zero length")
            object.__setattr__(self, "axis", tuple(float(x) for x in axis / norm))
        elif self.axis is not None:
            raise DescriptionError(
                f"loop {self.name!r}: only 'axis' closures take an axis, this one is {self.type!r}"
            )

    @property
    def n_equations(self) -> int:
        """Scalar equations this closure imposes (3, 5 or 6), before rank reduction."""
        return _CLOSURE_EQUATIONS[self.type]

    def as_point(self) -> "LoopClosure":
        """The same two placements as a ``point`` closure (origins coincide, orientations free)."""
        return dataclasses.replace(self, type="point", axis=None)


def check_closures(closures) -> tuple[LoopClosure, ...]:
    """``closures`` as a tuple of :class:`LoopClosure` with distinct names, or a :class:`DescriptionError`.

    Catches what would otherwise fail later with a bare ``AttributeError``
    (``closures=[1]``) or a misleading assembly error (two loops with one name).
    """
    if isinstance(closures, (str, bytes, LoopClosure)) or not hasattr(closures, "__iter__"):
        raise DescriptionError(f"closures must be a list of LoopClosure objects, got {closures!r}")
    out = tuple(closures)
    names = set()
    for i, c in enumerate(out):
        if not isinstance(c, LoopClosure):
            raise DescriptionError(
                f"closures[{i}] must be a LoopClosure, got {type(c).__name__} {c!r}; build one with "
                "LoopClosure(name, parent_link, parent_xyz, child_link, child_xyz, type=...)"
            )
        if c.name in names:
            raise DescriptionError(f"two closures are named {c.name!r}; closure names must be unique")
        if c.parent_link == c.child_link:
            raise DescriptionError(f"closure {c.name!r}: both sides are on {c.parent_link!r}")
        names.add(c.name)
    return out


@dataclasses.dataclass(frozen=True)
class JointCoupling:
    """A linear coupling of two 1-DoF joints: ``v_joint = ratio * v_reference``.

    Attributes:
        name: Name of the coupling (from the file).
        joint: The driven joint.
        reference_joint: The joint it follows.
        ratio: Velocity ratio [-] (or [m/rad], [rad/m] between a prismatic and a revolute joint).
        offset: Configuration offset of ``q_joint = ratio * q_reference + offset`` [rad or m].
    """

    name: str
    joint: str
    reference_joint: str
    ratio: float
    offset: float = 0.0

    def __post_init__(self) -> None:
        if self.joint == self.reference_joint:
            raise DescriptionError(f"coupling {self.name!r}: joint {self.joint!r} is coupled to itself")
        for field in ("ratio", "offset"):
            value = getattr(self, field)
            if not isinstance(value, (int, float)) or not np.isfinite(value):
                raise DescriptionError(
                    f"coupling {self.name!r}: {field} must be a finite number, got {value!r}"
                )
        if self.ratio == 0.0:
            raise DescriptionError(f"coupling {self.name!r}: ratio must be nonzero, got 0")


@dataclasses.dataclass(frozen=True)
class JointDynamics:
    """Passive joint forces a file declares for one joint.

    The generalised force on the joint is
    ``tau = -stiffness (q - springref) - damping v`` [N or N m]; ``friction``
    (Coulomb) and ``armature`` (rotor inertia added to the mass matrix
    diagonal [kg or kg m^2]) are recorded so a model can honour or refuse them
    by name; none is ever silently dropped.
    """

    stiffness: float = 0.0
    damping: float = 0.0
    springref: float = 0.0
    friction: float = 0.0
    armature: float = 0.0

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not isinstance(value, (int, float)) or not np.isfinite(value):
                raise DescriptionError(f"joint dynamics {field.name} must be a finite number, got {value!r}")
            if field.name != "springref" and value < 0:
                raise DescriptionError(f"joint dynamics {field.name} must be >= 0, got {value!r}")

    @property
    def is_zero(self) -> bool:
        """True when the joint has no spring, damper, friction or armature."""
        return not (self.stiffness or self.damping or self.friction or self.armature)


@dataclasses.dataclass(frozen=True, eq=False)
class MechanismDescription:
    """An open tree plus closures, couplings and actuation, as one reader produced it.

    Attributes:
        model: The open-tree Pinocchio model (fixed base, or a free-flyer root).
        closures: Loop closures (:class:`LoopClosure`).
        couplings: Joint couplings.
        actuated_joints: The joints the file declares actuated, or ``None`` when the format
            does not say (then the user must give them).
        independent_joints: The joints the file marks as independent coordinates (URDF+
            ``independent="true"``), or ``None``.
        joint_dynamics: Springs, dampers, friction and armature by joint name.
        q_reference: A full configuration near the intended assembly branch, or ``None``.
        visual_model: Visual geometry for the viewer, or ``None``.
        source: The file it was read from, or ``None``.
        format: The reader's name (``"urdf"``, ``"urdf+"``, ``"urdf+yaml"``, ``"onshape"``, ``"mjcf"``).
        warnings: What the reader kept although the file is not quite right (e.g. an inertia
            that no rigid body has, :func:`_check_inertia`), one text per finding.
    """

    model: pin.Model
    closures: tuple = ()
    couplings: tuple[JointCoupling, ...] = ()
    actuated_joints: tuple[str, ...] | None = None
    independent_joints: tuple[str, ...] | None = None
    joint_dynamics: Mapping[str, JointDynamics] = dataclasses.field(default_factory=dict)
    q_reference: np.ndarray | None = None
    visual_model: pin.GeometryModel | None = None
    source: Path | None = None
    format: str = "urdf"
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))
        object.__setattr__(self, "closures", check_closures(self.closures))
        couplings = tuple(self.couplings)
        for c in couplings:
            if not isinstance(c, JointCoupling):
                raise DescriptionError(
                    f"couplings must be JointCoupling objects, got {type(c).__name__} {c!r}"
                )
        object.__setattr__(self, "couplings", couplings)
        for field in ("actuated_joints", "independent_joints"):
            names = getattr(self, field)
            if names is not None:
                names = check_joint_names(names, field)
                object.__setattr__(self, field, names)
        if self.q_reference is not None:
            object.__setattr__(self, "q_reference", check_configuration(self.model, self.q_reference))
        for name, dyn in dict(self.joint_dynamics).items():
            if not isinstance(dyn, JointDynamics):
                raise DescriptionError(f"joint_dynamics[{name!r}] must be a JointDynamics, got {dyn!r}")


def check_joint_names(names, what: str = "actuated joints") -> tuple[str, ...]:
    """``names`` as a tuple of distinct joint-name strings, or a :class:`DescriptionError`."""
    if isinstance(names, str) or not isinstance(names, (list, tuple)):
        raise DescriptionError(f"{what} must be a list of joint names, got {names!r}")
    for name in names:
        if not isinstance(name, str):
            raise DescriptionError(f"{what} must be joint names (str), got {type(name).__name__} {name!r}")
    if len(set(names)) != len(names):
        raise DescriptionError(f"{what} {list(names)} name a joint twice")
    return tuple(names)


def check_configuration(model, q, what: str = "q_reference") -> np.ndarray:
    """A full tree configuration of ``model`` as a float array, or a :class:`DescriptionError`.

    Refuses a wrong shape, complex, non-numeric and non-finite entries.
    """
    try:
        arr = np.asarray(q)
    except (TypeError, ValueError) as exc:
        raise DescriptionError(f"{what} must be {model.nq} numbers, got {q!r}") from exc
    if arr.dtype.kind not in "biuf":
        raise DescriptionError(f"{what} must be real numbers, got dtype {arr.dtype} ({q!r})")
    arr = arr.astype(float)
    if arr.shape != (model.nq,):
        raise DescriptionError(f"{what} must have shape ({model.nq},) (the tree's nq), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr)).tolist()
        raise DescriptionError(f"{what} holds NaN or inf at indices {bad}: {arr.tolist()}")
    return arr
