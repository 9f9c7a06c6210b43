"""A ball joint whose spin is an idle degree of freedom, rewritten as a ZYX spherical joint.

A rod with ball joints at both ends (one a tree joint, the other its point closure) spins
freely about its own axis: a real, unactuated degree of freedom inside a 3-DoF joint. The
independent coordinates of :class:`~ppm_pin.models.closed_chain.ClosedChainModel` are scalars,
and the velocity coordinates of Pinocchio's ``JointModelSpherical`` (a quaternion, with the
angular velocity in the child frame as its velocity) are not. :func:`ball_to_zyx` rewrites
the joint as the same physical joint with Euler-angle coordinates whose *last* angle is the
spin:

- ``R_a`` is a rotation taking the joint's x axis to the spin axis ``a`` (constant in the
  child frame ``C``, found by the mobility analysis);
- the new joint ``JointModelSphericalZYX`` has configuration ``(z, y, x)`` [rad] and rotation
  ``R_zyx = Rz(z) Ry(y) Rx(x)``, so ``x`` turns the child about its own x axis;
- its placement is the old one times ``(R_ref R_a, 0)``, ``R_ref`` the ball's rotation at the
  closed reference pose, so the reference is at zero angles;
- its child frame ``C' = C R_a``: the body inertia, every frame on the joint and the placements
  of the child joints are re-expressed in ``C'`` (``X' = (R_a^T, 0) X``): the same physical model.

The map between the two (used by :func:`zyx_from_ball` and :func:`ball_from_zyx`) is

.. math:: R_{ball} = R_{ref} R_a R_{zyx} R_a^T,\\qquad \\omega_C = R_a\\,\\omega_{C'},

with ``omega`` the child's angular velocity relative to the parent, in the child frame.

**Gimbal singularity.** ``R_zyx`` loses a degree of freedom at ``y = +-pi/2`` (the z and x
axes align), i.e. when the rod has tilted 90 degrees inside the ball away from its reference
orientation. There the ball's z column of the closure Jacobian becomes the spin's, the
dependent closure Jacobian loses rank and the model raises
:class:`~ppm_pin.errors.SingularConfigurationError` (its smallest scaled singular value falls
as ``cos y``; below :data:`~ppm_pin.models.closed_chain.SINGULARITY_TOLERANCE` it raises).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from ..errors import DescriptionError

__all__ = ["IdleSpin", "SpinJoint", "axis_rotation", "ball_from_zyx", "ball_to_zyx", "zyx_from_ball"]


class IdleSpin(DescriptionError):
    """The mobility analysis found a ball joint whose spin about a constant axis is free.

    Raised by :class:`~ppm_pin.models.closed_chain.ClosedChainModel` built directly on such a
    tree; :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.from_description` (and so
    :func:`ppm_pin.load`) catches it and rewrites the joint with :func:`ball_to_zyx`.

    Attributes:
        joint: Name of the ball joint.
        axis: Spin axis in the joint's child frame (unit vector).
        rotation: The ball's rotation at the closed configuration the analysis used.
        configuration: That closed configuration (full tree ``q``).
    """

    def __init__(self, message: str, joint: str, axis: np.ndarray, rotation: np.ndarray, configuration):
        super().__init__(message)
        self.joint = joint
        self.axis = np.asarray(axis, dtype=float)
        self.rotation = np.asarray(rotation, dtype=float)
        self.configuration = np.asarray(configuration, dtype=float)


def axis_rotation(axis) -> np.ndarray:
    """A rotation ``R_a`` with ``R_a e_x = axis`` (normalised); deterministic for a given axis."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, a)
    y /= np.linalg.norm(y)
    return np.column_stack([a, y, np.cross(a, y)])


def _copy_joint_vectors(src: pin.Model, dst: pin.Model, j: int, same_size: bool) -> None:
    js, jd = src.joints[j], dst.joints[j]
    for name, size, idx_s, idx_d in (
        ("lowerPositionLimit", "nq", js.idx_q, jd.idx_q),
        ("upperPositionLimit", "nq", js.idx_q, jd.idx_q),
        ("velocityLimit", "nv", js.idx_v, jd.idx_v),
        ("effortLimit", "nv", js.idx_v, jd.idx_v),
        ("armature", "nv", js.idx_v, jd.idx_v),
        ("damping", "nv", js.idx_v, jd.idx_v),
        ("friction", "nv", js.idx_v, jd.idx_v),
        ("rotorInertia", "nv", js.idx_v, jd.idx_v),
        ("rotorGearRatio", "nv", js.idx_v, jd.idx_v),
    ):
        n = getattr(jd, size)
        if not same_size and size == "nq":
            continue  # a ball's quaternion bounds mean nothing for Euler angles: left unbounded
        target = getattr(dst, name)
        target[idx_d : idx_d + n] = getattr(src, name)[idx_s : idx_s + n]
        setattr(dst, name, target)


def ball_to_zyx(model: pin.Model, joint: str, axis, rotation) -> pin.Model:
    """``model`` with the ball joint ``joint`` rewritten as a ZYX joint whose last angle spins about ``axis``.

    Args:
        model: A Pinocchio model holding ``joint`` as a ``JointModelSpherical``.
        joint: The ball joint's name.
        axis: The spin axis in the joint's child frame.
        rotation: The ball's rotation at the reference pose (becomes zero angles).

    Returns a new model (joint order, names and frames unchanged; see the module docstring).
    """
    if not model.existJointName(joint):
        raise DescriptionError(f"joint {joint!r} is not in the model; joints are {list(model.names)[1:]}")
    target = model.getJointId(joint)
    if model.joints[target].shortname() != "JointModelSpherical":
        raise DescriptionError(
            f"joint {joint!r} is a {model.joints[target].shortname()}, not a ball joint (JointModelSpherical)"
        )
    R_a = axis_rotation(axis)
    to_new = pin.SE3(R_a.T, np.zeros(3))  # X' = (R_a^T, 0) X: from the old child frame C to C' = C R_a
    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    for j in range(1, model.njoints):
        parent = model.parents[j]
        placement = model.jointPlacements[j]
        joint_model = model.joints[j]
        inertia = model.inertias[j]
        if j == target:
            joint_model = pin.JointModelSphericalZYX()
            placement = placement * pin.SE3(np.asarray(rotation, dtype=float) @ R_a, np.zeros(3))
            inertia = inertia.se3Action(to_new)
        elif parent == target:
            placement = to_new * placement
        new_id = out.addJoint(parent, joint_model, placement, model.names[j])
        assert new_id == j
        out.appendBodyToJoint(j, inertia, pin.SE3.Identity())
        _copy_joint_vectors(model, out, j, j != target)
    for f in range(1, model.nframes):
        frame = model.frames[f]
        placement, inertia = frame.placement, frame.inertia
        if frame.parentJoint == target:
            placement, inertia = to_new * placement, inertia.se3Action(to_new)
        out.addFrame(
            pin.Frame(frame.name, frame.parentJoint, frame.parentFrame, placement, frame.type, inertia), False
        )
    return out


def zyx_from_ball(q_ball: np.ndarray, axis, rotation) -> np.ndarray:
    """ZYX angles ``(z, y, x)`` [rad] of a ball configuration (quaternion ``(x, y, z, w)``)."""
    R_a = axis_rotation(axis)
    R_ball = pin.Quaternion(np.asarray(q_ball, dtype=float)).normalized().toRotationMatrix()
    R = R_a.T @ np.asarray(rotation, dtype=float).T @ R_ball @ R_a
    roll, pitch, yaw = pin.rpy.matrixToRpy(R)
    return np.array([yaw, pitch, roll])


def ball_from_zyx(angles: np.ndarray, axis, rotation) -> np.ndarray:
    """The ball quaternion ``(x, y, z, w)`` of ZYX angles ``(z, y, x)`` [rad] (inverse of :func:`zyx_from_ball`)."""
    R_a = axis_rotation(axis)
    z, y, x = np.asarray(angles, dtype=float)
    R_ball = np.asarray(rotation, dtype=float) @ R_a @ pin.rpy.rpyToMatrix(x, y, z) @ R_a.T
    return pin.Quaternion(R_ball).coeffs().copy()


@dataclasses.dataclass(frozen=True, eq=False)
class SpinJoint:
    """A ball joint rewritten by :func:`ball_to_zyx` (``ClosedChainModel.spin_joints``).

    Attributes:
        name: The joint's name (the same in the rewritten model).
        axis: Spin axis in the original child frame (unit vector).
        rotation: The ball's rotation at zero ZYX angles (the closed reference pose).
    """

    name: str
    axis: np.ndarray
    rotation: np.ndarray

    def ball_configuration(self, angles) -> np.ndarray:
        """The original ball's quaternion ``(x, y, z, w)`` at ZYX angles ``(z, y, x)`` [rad]."""
        return ball_from_zyx(angles, self.axis, self.rotation)

    def ball_velocity(self, angles, rates) -> np.ndarray:
        """The original ball's velocity (child angular velocity in its own frame [rad/s]) at ZYX rates [rad/s].

        ``omega_C = R_a S(angles) rates``, ``S`` the ZYX joint's angular motion subspace (in ``C'``).
        """
        model = pin.Model()
        model.addJoint(0, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "zyx")
        data = model.createData()
        pin.forwardKinematics(model, data, np.asarray(angles, dtype=float), np.asarray(rates, dtype=float))
        return axis_rotation(self.axis) @ data.v[1].angular
