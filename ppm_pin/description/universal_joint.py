"""The universal joint as the readers build it: two revolute joints in series through a massless cross.

A universal (Hooke, Cardan) joint turns its child about a first axis fixed in the parent and a
second axis fixed in the child, both through one point. In a Pinocchio tree it is

* a revolute joint ``first`` at the joint's placement in the parent joint's frame, carrying no
  body (the cross, massless),
* then a revolute joint ``second`` at the identity placement, in the frame ``first`` turns,
  carrying the child's body,

so that the child's orientation relative to the joint's placement is ``R_1(q_1) R_2(q_2)``, the
second axis turning with the first joint (Gepetto's ``UJOINT_ab`` and SDFormat's ``universal``,
whose Gazebo engine DART builds ``R(axis, q_1) R(axis2, q_2)`` the same way). The two axes must
not be parallel; they need not be perpendicular.

This module adds that pair to a model; the readers choose the axes and the names.
"""

from __future__ import annotations

import pinocchio as pin

__all__: list[str] = []


def _add_universal_joint(
    model: pin.Model,
    parent: int,
    placement: pin.SE3,
    joints: tuple,
    names: tuple[str, str],
    limits: tuple[tuple, tuple] = ((), ()),
    previous_frame: int | None = None,
) -> tuple[int, int]:
    """Add a universal joint under joint ``parent`` of ``model``: returns the two joint ids.

    Args:
        model: The Pinocchio model, built depth first (the pair is added where its subtree starts).
        parent: Id of the joint carrying the parent body.
        placement: The universal joint's frame in ``parent``'s joint frame [m, -].
        joints: The two 1-DoF revolute joint models (first axis, second axis), in the joint frame.
        names: Names of the two joints.
        limits: Per joint, the ``addJoint`` limit arrays ``(max_effort, max_velocity, lower,
            upper)``, or ``()`` for none.
        previous_frame: The frame the first joint's frame hangs from (default: ``parent``'s).

    The first joint carries no body (the cross); the caller appends the child's body to the
    second. Each joint gets its joint frame.
    """
    first, second = joints
    first_id = model.addJoint(parent, first, placement, names[0], *limits[0])
    if previous_frame is None:
        frame = model.addJointFrame(first_id)
    else:
        frame = model.addJointFrame(first_id, previous_frame)
    second_id = model.addJoint(first_id, second, pin.SE3.Identity(), names[1], *limits[1])
    model.addJointFrame(second_id, frame)
    return first_id, second_id
