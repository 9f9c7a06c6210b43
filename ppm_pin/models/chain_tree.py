"""What a :class:`~ppm_pin.models.closed_chain.ClosedChainModel` computes on its open tree with
Pinocchio itself, outside the compiled core: frame positions, the kinetic and potential
energies, and the step of the independent coordinates.

Each function takes the tree (``pin.Model`` and a ``pin.Data`` of it) and full configurations or
states (assembled by the caller where the loops must close) and loops over the states; the closed-chain model's methods of the same job call them.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .._arrays import as_state_array, require_finite_result
from ..errors import DescriptionError

__all__ = ["frame_positions", "integrated", "kinetic_energies", "potential_energies"]


def frame_positions(model: pin.Model, data: pin.Data, q, frame) -> np.ndarray:
    """World position [m] of ``frame`` at full configuration(s) ``q`` ``(..., nq)``: ``(..., 3)``.

    Raises:
        DescriptionError: ``frame`` is not a frame of ``model`` (the frames named), checked first.
        InputShapeError, NonFiniteInputError: a bad ``q`` (as every state argument).
    """
    if not isinstance(frame, str) or not model.existFrame(frame):
        raise DescriptionError(
            f"frame {frame!r} is not in the model; frames are {[f.name for f in model.frames]}"
        )
    fid = model.getFrameId(frame)
    q = as_state_array(q, "q", model.nq)
    lead = q.shape[:-1]
    flat = q.reshape(-1, model.nq)
    out = np.empty((flat.shape[0], 3))
    for i, qi in enumerate(flat):
        pin.framesForwardKinematics(model, data, qi)
        out[i] = data.oMf[fid].translation
    return out.reshape(lead + (3,))


def kinetic_energies(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, what: str, q_a, nx: int):
    """Kinetic energy [J] of the tree at consistent states ``(q, v)`` (Pinocchio counts the armature).

    ``what`` names the result, and ``q_a`` (independent configurations of size ``nx``, as the caller
    gave them) the states, in the error of a non-finite result."""
    flat_q, flat_v = q.reshape(-1, model.nq), v.reshape(-1, model.nv)
    out = np.array([pin.computeKineticEnergy(model, data, a, b) for a, b in zip(flat_q, flat_v)])
    states = {"q": np.asarray(q_a, dtype=float).reshape(-1, nx)} if out.size else {}
    return require_finite_result(out, what, states).reshape(q.shape[:-1])


def potential_energies(
    model: pin.Model, data: pin.Data, q: np.ndarray, spring_specs, what: str
) -> np.ndarray:
    """Gravity plus joint-spring potential energy [J] at closed full configuration(s) ``q``.

    ``spring_specs``: ``(joint id, stiffness, damping, spring reference)`` per sprung joint."""
    flat = q.reshape(-1, model.nq)
    out = np.empty(flat.shape[0])
    for i, qi in enumerate(flat):
        V = pin.computePotentialEnergy(model, data, qi)
        for jid, k, _, ref in spring_specs:
            joint = model.joints[jid]
            s = math.atan2(qi[joint.idx_q + 1], qi[joint.idx_q]) if joint.nq == 2 else qi[joint.idx_q]
            V += 0.5 * k * (s - ref) ** 2
        out[i] = V
    states = {"q": flat} if out.size else {}
    return require_finite_result(out, what, states).reshape(q.shape[:-1])


def integrated(q: np.ndarray, v: np.ndarray, dt: float, floating: bool) -> np.ndarray:
    """``q`` (checked, a copy of the caller's) advanced by ``v`` for ``dt`` [s].

    With a free-flyer root (``floating``) its 7 coordinates move on SE(3) by its 6 velocities; the
    scalars after them move linearly."""
    if not floating:
        return q + dt * v
    nq, nv = q.shape[-1], v.shape[-1]
    out = np.empty(np.broadcast_shapes(q.shape[:-1], v.shape[:-1]) + (nq,))
    qf = np.broadcast_to(q, out.shape).reshape(-1, nq)
    vf = np.broadcast_to(v, out.shape[:-1] + (nv,)).reshape(-1, nv)
    free = pin.liegroups.SE3()
    flat = out.reshape(-1, nq)
    for i, (qi, vi) in enumerate(zip(qf, vf)):
        flat[i, :7] = free.integrate(qi[:7], dt * vi[:6])
        flat[i, 7:] = qi[7:] + dt * vi[6:]
    return out
