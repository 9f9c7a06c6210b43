"""A ball joint whose spin is an idle degree of freedom, rewritten as three revolute joints.

A rod with ball joints at both ends (one a tree joint, the other its point closure) spins
freely about its own axis: a real, unactuated degree of freedom inside a 3-DoF joint. The
independent coordinates of :class:`~ppm_pin.models.closed_chain.ClosedChainModel` are scalars,
and the velocity coordinates of Pinocchio's ``JointModelSpherical`` (a quaternion, with the
angular velocity in the child frame as its velocity) are not. :func:`_ball_to_revolutes`
rewrites the ball as the same physical joint made of three revolute joints in series, the
*last* of which is the spin:

- ``R_a`` is a rotation taking the x axis to the spin axis ``a`` (constant in the child
  frame ``C``, found by the mobility analysis);
- joints ``{ball}_z``, ``{ball}_y``, ``{ball}_x`` (``RZ``, ``RY``, ``RX``, angles ``(z, y, x)``
  [rad]) give the child the rotation ``R_zyx = Rz(z) Ry(y) Rx(x)``, so ``x`` turns the child
  about its own x axis; the first two carry no body;
- the first one's placement is the ball's times ``(R_ref R_a, 0)``, ``R_ref`` the ball's
  rotation at the closed reference pose, so the reference is at zero angles;
- the child frame ``C' = C R_a``: the body inertia, every frame on the joint (the one named
  after the ball included) and the placements of the child joints are re-expressed in ``C'``
  (``X' = (R_a^T, 0) X``): the same physical model.

The spin ``{ball}_x`` is then an ordinary 1-DoF joint, which the mobility analysis makes an
idle coordinate.

**Shared by two balls.** A rod with ball joints at both ends that are both tree joints (its far
end's child held by a closure) spins only if the far ball turns back with it: the free motion
lies in the two balls' coordinates together. The ball whose share of it keeps one axis of its
child frame (the ball whose child is the rod) is rewritten here with that axis last; the other
ball stays a quaternion joint and becomes dependent (the test and its limits: ``docs/closures.md``). Why three revolute joints rather than one ``JointModelSphericalZYX`` (the same
angles in one joint): Pinocchio 4.1's derivative algorithms are wrong on a ZYX joint (measured:
``computeRNEADerivatives``' ``dtau/dv`` off by 0.3 and ``dtau/dq`` by 5 against central
differences on a two-body tree), and this model's analytical derivatives rest on them; with
revolute joints they are exact, and the spin needs no special coordinate.

The map between the two (:func:`_zyx_from_ball`, :func:`_ball_from_zyx`, :class:`_SpinJoint`) is

.. math:: R_{ball} = R_{ref} R_a R_{zyx} R_a^T,\\qquad \\omega_C = R_a\\,\\omega_{C'},

with ``omega`` the child's angular velocity relative to the parent, in the child frame.

**Gimbal singularity.** ``R_zyx`` loses a degree of freedom at ``y = +-pi/2`` (the z and x
axes align), i.e. when the rod has tilted 90 degrees inside the ball away from its reference
orientation. There the ``{ball}_z`` column of the closure Jacobian becomes the spin's, the
dependent closure Jacobian loses rank and the model raises
:class:`~ppm_pin.errors.SingularConfigurationError` (its smallest scaled singular value falls
as ``cos y``; below :data:`~ppm_pin.models.closed_chain.SINGULARITY_TOLERANCE` it raises).
Give ``q_reference`` with the rod near the middle of its working range so the tilts it reaches
stay far from 90 degrees.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from ..errors import DescriptionError

__all__: list[str] = []


def _axis_rotation(axis) -> np.ndarray:
    """A rotation ``R_a`` with ``R_a e_x = axis`` (normalised); deterministic for a given axis."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, a)
    y /= np.linalg.norm(y)
    return np.column_stack([a, y, np.cross(a, y)])


def _copy_joint_vectors(src: pin.Model, dst: pin.Model, j: int, jn: int) -> None:
    """Limits, armature, damping, friction, rotor terms of joint ``j`` of ``src`` onto joint ``jn`` of ``dst``."""
    js, jd = src.joints[j], dst.joints[jn]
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
        target = getattr(dst, name)
        target[idx_d : idx_d + n] = getattr(src, name)[idx_s : idx_s + n]
        setattr(dst, name, target)


def _spin_joint_names(joint: str) -> tuple[str, str, str]:
    """Names of the three revolute joints that replace ball joint ``joint`` (z, y, then the spin x)."""
    return (f"{joint}_z", f"{joint}_y", f"{joint}_x")


def _ball_to_revolutes(model: pin.Model, joint: str, axis, rotation) -> pin.Model:
    """``model`` with ball joint ``joint`` as three revolute joints ``RZ RY RX`` whose last spins about ``axis``.

    Args:
        model: A Pinocchio model holding ``joint`` as a ``JointModelSpherical``.
        joint: The ball joint's name.
        axis: The spin axis in the joint's child frame.
        rotation: The ball's rotation at the reference pose (becomes zero angles).

    Returns a new model: the ball's place in the tree holds ``{joint}_z``, ``{joint}_y``,
    ``{joint}_x`` (:func:`_spin_joint_names`; the first two carry no body), the body, its frames
    (the frame named ``joint`` included) and the child joints hang on ``{joint}_x``; every other
    joint, body and frame is unchanged (see the module docstring for the geometry).
    """
    if not model.existJointName(joint):
        raise DescriptionError(f"joint {joint!r} is not in the model; joints are {list(model.names)[1:]}")
    target = model.getJointId(joint)
    if model.joints[target].shortname() != "JointModelSpherical":
        raise DescriptionError(
            f"joint {joint!r} is a {model.joints[target].shortname()}, not a ball joint (JointModelSpherical)"
        )
    names = _spin_joint_names(joint)
    taken = [n for n in names if model.existJointName(n)]
    if taken:
        raise DescriptionError(
            f"ball joint {joint!r} has an idle spin, but the names {taken} of the revolute joints that would "
            "replace it are taken; rename those joints"
        )
    R_a = _axis_rotation(axis)
    to_new = pin.SE3(R_a.T, np.zeros(3))  # X' = (R_a^T, 0) X: from the old child frame C to C' = C R_a
    out = pin.Model()
    out.name = model.name
    out.gravity = model.gravity
    new_id = {0: 0}
    for j in range(1, model.njoints):
        parent = new_id[model.parents[j]]
        placement = model.jointPlacements[j]
        if j == target:
            placement = placement * pin.SE3(np.asarray(rotation, dtype=float) @ R_a, np.zeros(3))
            jz = out.addJoint(parent, pin.JointModelRZ(), placement, names[0])
            jy = out.addJoint(jz, pin.JointModelRY(), pin.SE3.Identity(), names[1])
            jx = out.addJoint(jy, pin.JointModelRX(), pin.SE3.Identity(), names[2])
            new_id[j] = jx
            out.appendBodyToJoint(jx, model.inertias[j].se3Action(to_new), pin.SE3.Identity())
            for k, jn in enumerate((jz, jy, jx)):
                for name in (
                    "armature",
                    "rotorInertia",
                    "rotorGearRatio",
                    "damping",
                    "friction",
                    "velocityLimit",
                    "effortLimit",
                ):
                    values = getattr(out, name)
                    values[out.joints[jn].idx_v] = getattr(model, name)[model.joints[j].idx_v + k]
                    setattr(out, name, values)
            continue
        if model.parents[j] == target:
            placement = to_new * placement
        new_id[j] = out.addJoint(parent, model.joints[j], placement, model.names[j])
        out.appendBodyToJoint(new_id[j], model.inertias[j], pin.SE3.Identity())
        _copy_joint_vectors(model, out, j, new_id[j])
    for f in range(1, model.nframes):
        frame = model.frames[f]
        placement, inertia = frame.placement, frame.inertia
        if frame.parentJoint == target:
            placement, inertia = to_new * placement, inertia.se3Action(to_new)
        out.addFrame(
            pin.Frame(
                frame.name, new_id[frame.parentJoint], frame.parentFrame, placement, frame.type, inertia
            ),
            False,
        )
    return out


def _zyx_from_ball(q_ball: np.ndarray, axis, rotation) -> np.ndarray:
    """ZYX angles ``(z, y, x)`` [rad] of a ball configuration (quaternion ``(x, y, z, w)``)."""
    R_a = _axis_rotation(axis)
    R_ball = pin.Quaternion(np.asarray(q_ball, dtype=float)).normalized().toRotationMatrix()
    R = R_a.T @ np.asarray(rotation, dtype=float).T @ R_ball @ R_a
    roll, pitch, yaw = pin.rpy.matrixToRpy(R)
    return np.array([yaw, pitch, roll])


def _ball_from_zyx(angles: np.ndarray, axis, rotation) -> np.ndarray:
    """The ball quaternion ``(x, y, z, w)`` of ZYX angles ``(z, y, x)`` [rad] (inverse of :func:`_zyx_from_ball`)."""
    R_a = _axis_rotation(axis)
    z, y, x = np.asarray(angles, dtype=float)
    R_ball = np.asarray(rotation, dtype=float) @ R_a @ pin.rpy.rpyToMatrix(x, y, z) @ R_a.T
    return pin.Quaternion(R_ball).coeffs().copy()


@dataclasses.dataclass(frozen=True, eq=False)
class _SpinJoint:
    """A ball joint rewritten by :func:`_ball_to_revolutes` (``ClosedChainModel.spin_joints``).

    Attributes:
        name: The joint's name (the same in the rewritten model).
        axis: Spin axis in the original child frame (unit vector).
        rotation: The ball's rotation at zero angles (the closed reference pose).
    """

    name: str
    axis: np.ndarray
    rotation: np.ndarray

    @property
    def joints(self) -> tuple[str, str, str]:
        """The revolute joints replacing the ball: z, y, then the spin x (:func:`_spin_joint_names`)."""
        return _spin_joint_names(self.name)

    def ball_configuration(self, angles) -> np.ndarray:
        """The original ball's quaternion ``(x, y, z, w)`` at the angles ``(z, y, x)`` [rad] of :attr:`joints`."""
        return _ball_from_zyx(angles, self.axis, self.rotation)

    def ball_velocity(self, angles, rates) -> np.ndarray:
        """The original ball's velocity (child angular velocity in its own frame [rad/s]) at rates of :attr:`joints`.

        ``omega_C = R_a S(angles) rates``, ``S = [Rx^T Ry^T e_z, Rx^T e_y, e_x]`` the angular
        motion subspace of ``RZ RY RX`` in ``C'`` (evaluated by a ZYX joint's kinematics, exact).
        """
        model = pin.Model()
        model.addJoint(0, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "zyx")
        data = model.createData()
        pin.forwardKinematics(model, data, np.asarray(angles, dtype=float), np.asarray(rates, dtype=float))
        return _axis_rotation(self.axis) @ data.v[1].angular
