"""Pinocchio's own constraint models of a closed chain's closures: the independent route.

:func:`pinocchio_constraints` turns the closures of a
:class:`~ppm_pin.models.closed_chain.ClosedChainModel` into ``pin.RigidConstraintModel`` objects for
``pin.constraintDynamics`` (Pinocchio's constraint Jacobian, drift and KKT solve, none of which
the compiled core shares), so that tests and benchmarks can check the core's forward dynamics
against Pinocchio's on the same tree and closures. Nothing in the package evaluates through it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["pinocchio_constraints"]

_PROXIMAL_SETTINGS = (1e-12, 1e-10, 20)
"""``pin.ProximalSettings(accuracy, mu, max_iter)`` of every ``constraintDynamics`` call here: ``mu = 0``
gives NaN on the redundant rows of a planar chain described in 3-D; ``mu = 1e-10`` converged in about
3 iterations with closure acceleration residuals near 1e-14."""


def pinocchio_constraints(chain):
    """``(constraint_models, constraint_datas, proximal_settings, description)`` of ``chain``, or None.

    Point closures become ``CONTACT_3D``, welds ``CONTACT_6D`` (LOCAL frame, on the closure
    frames the model added: ``<closure>/parent`` and ``<closure>/child``). An axis closure (a
    revolute joint closing the loop, 5 equations), which Pinocchio cannot express, becomes two
    ``CONTACT_3D`` points on its hinge axis, at the closure placement and one length scale
    ``L`` along the axis ``e`` (the same vector in both placement frames): the same physical
    constraint, with one redundant row (the proximal solver handles it). None when the chain has
    a joint coupling (no Pinocchio constraint expresses it). The datas are initialised
    (``pin.initConstraintDynamics``) on ``chain.data``.
    """
    if chain.couplings:
        return None
    model = chain.model
    cms = pin.StdVec_RigidConstraintModel()
    has_axis = False
    for c in chain.closures:
        f1 = model.frames[model.getFrameId(f"{c.name}/parent")]
        f2 = model.frames[model.getFrameId(f"{c.name}/child")]
        contact = pin.ContactType.CONTACT_6D if c.type == "weld" else pin.ContactType.CONTACT_3D
        offsets = [np.zeros(3)]
        if c.type == "axis":
            has_axis = True
            offsets.append(chain.length_scale * np.asarray(c.axis, dtype=float))
        for offset in offsets:
            shift = pin.SE3(np.eye(3), offset)
            cms.append(
                pin.RigidConstraintModel(
                    contact,
                    model,
                    f1.parentJoint,
                    f1.placement * shift,
                    f2.parentJoint,
                    f2.placement * shift,
                    pin.ReferenceFrame.LOCAL,
                )
            )
    cds = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds.append(cm.createData())
    if len(cms):
        pin.initConstraintDynamics(model, chain.data, cms, cds)
    what = "pin.constraintDynamics" + (
        " with each axis closure as two points on its axis" if has_axis else ""
    )
    return cms, cds, pin.ProximalSettings(*_PROXIMAL_SETTINGS), what
