"""Frames of a closed chain: positions, Jacobians in the independent coordinates, inverse kinematics.

A frame's world position ``p(q)`` [m] depends on the independent coordinates ``q`` through the
assembly of the closed chain; its velocity is ``p_dot = J_p(q_tree) v_tree = J_p(q_tree) S(q) v``,
with ``J_p`` the translational rows of Pinocchio's frame Jacobian in the ``LOCAL_WORLD_ALIGNED``
frame and ``S`` the chain's velocity map (``v_tree = S v``). :func:`frame_jacobian` returns
``J_p S`` ``(3, nv)``; :func:`solve_frame_position` finds ``q`` that puts a frame at a target
position by damped Gauss-Newton (Levenberg-Marquardt) on that Jacobian, each iterate assembled
(the loops closed) by the compiled core, so the answer is a configuration the mechanism can take
on the branch of the start.

Every function uses its own ``pinocchio.Data``: a chain may be shared between threads.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin

from .._arrays import as_state_array
from ..errors import (
    AssemblyError,
    DescriptionError,
    ParameterError,
    PPMError,
    SingularConfigurationError,
    UnreachablePointError,
)

__all__ = ["FrameSolution", "frame_id", "frame_jacobian", "frame_positions", "solve_frame_position"]

DEFAULT_POSITION_TOL = 1e-9
"""Inverse kinematics stops when the frame is this close to its target [m] (1 nm)."""

MAX_ITERATIONS = 100
"""Damped Gauss-Newton iterations before the target is declared out of reach."""


def frame_id(chain, frame: str) -> int:
    """The Pinocchio id of ``frame`` in ``chain.model``; :class:`DescriptionError` naming the frames."""
    if not isinstance(frame, str) or not chain.model.existFrame(frame):
        names = [f.name for f in chain.model.frames if f.name != "universe"]
        raise DescriptionError(f"frame {frame!r} is not in the model; its frames are {names}")
    return int(chain.model.getFrameId(frame))


def _vector_space(chain, what: str) -> None:
    if chain.nq != chain.nv:
        raise ParameterError(
            f"{what} works in independent coordinates that are a vector space; this chain has a "
            f"free-flyer root ({chain.floating_base!r})"
        )


def frame_positions(chain, q, frame: str) -> np.ndarray:
    """World position [m] of ``frame`` at independent coordinates ``q`` ``(..., nq)``: ``(..., 3)``."""
    fid = frame_id(chain, frame)
    q_tree = chain.assemble(q)
    flat = q_tree.reshape(-1, chain.model.nq)
    data = chain.model.createData()
    out = np.empty((flat.shape[0], 3))
    for i, qi in enumerate(flat):
        pin.framesForwardKinematics(chain.model, data, qi)
        out[i] = data.oMf[fid].translation
    return out.reshape(q_tree.shape[:-1] + (3,))


def _position_and_jacobian(chain, data, fid: int, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q_tree = chain.assemble(q)
    S = chain.velocity_map(q)
    J = pin.computeFrameJacobian(chain.model, data, q_tree, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return data.oMf[fid].translation.copy(), J[:3] @ S


def frame_jacobian(chain, q, frame: str) -> np.ndarray:
    """``d p / d v`` of ``frame`` at one state ``q`` ``(nq,)``: ``(3, nv)`` [m per unit of each coordinate]."""
    _vector_space(chain, "frame_jacobian")
    fid = frame_id(chain, frame)
    q = as_state_array(q, "q", chain.nq)
    if q.shape != (chain.nq,):
        raise ParameterError(f"frame_jacobian takes one state q of shape ({chain.nq},), got {q.shape}")
    data = chain.model.createData()
    return _position_and_jacobian(chain, data, fid, q)[1]


@dataclasses.dataclass(frozen=True)
class FrameSolution:
    """A configuration that puts a frame at a target.

    Attributes:
        q: Independent coordinates ``(nq,)``.
        position: The frame's position there [m].
        error: ``|position - target|`` [m].
        iterations: Gauss-Newton iterations taken.
    """

    q: np.ndarray
    position: np.ndarray
    error: float
    iterations: int


def solve_frame_position(
    chain,
    frame: str,
    target,
    start=None,
    *,
    tol: float = DEFAULT_POSITION_TOL,
    max_iterations: int = MAX_ITERATIONS,
) -> FrameSolution:
    """Independent coordinates that put ``frame`` at ``target`` [m], on the branch of ``start``.

    Levenberg-Marquardt on ``p(q) - target`` with the Jacobian of :func:`frame_jacobian`: steps
    ``dx = argmin |J dx + r|^2 + lambda |dx|^2``, the damping lowered after a step that reduces
    the residual and raised (the step retried) after one that does not or leaves the
    mechanism's reach (the loops do not close, a singular pose, outside an input range). With
    more coordinates than the three of a position, the step is the smallest one: the solution
    nearest ``start``. A mechanism that moves the frame in fewer than three directions (a
    planar one) reaches only targets in its plane.

    Args:
        chain: A closed chain (:func:`ppm_pin.load`) without a free-flyer root.
        frame: A frame of ``chain.model`` (a link, a site, a closure frame).
        target: World position [m], 3 numbers.
        start: Independent coordinates to start from (default: the chain's reference).
        tol: Distance to the target at which to stop [m] (> 0).
        max_iterations: Iterations before giving up.

    Raises:
        DescriptionError: ``frame`` is not in the model.
        UnreachablePointError: no configuration within ``tol`` was found; the message gives the
            closest point reached and its distance.
    """
    _vector_space(chain, "solve_frame_position")
    fid = frame_id(chain, frame)
    target = as_state_array(target, "target", 3)
    if target.shape != (3,):
        raise ParameterError(f"target must be one position [m] of 3 numbers, got shape {target.shape}")
    if isinstance(tol, bool) or not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0.0):
        raise ParameterError(f"tol must be a finite number > 0 m, got {tol!r}")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) or max_iterations < 1:
        raise ParameterError(f"max_iterations must be an integer >= 1, got {max_iterations!r}")
    q = np.array(chain.reference_coordinates() if start is None else as_state_array(start, "start", chain.nq))
    if q.shape != (chain.nq,):
        raise ParameterError(f"start must be one state of shape ({chain.nq},), got shape {q.shape}")
    data = chain.model.createData()
    p, J = _position_and_jacobian(chain, data, fid, q)
    r = p - target
    err = float(np.linalg.norm(r))
    lam = 1e-6 * max(1.0, float(np.max(np.abs(J))) ** 2)
    it = 0
    while err > tol and it < max_iterations:
        it += 1
        A = J.T @ J + lam * np.eye(chain.nv)
        dx = -np.linalg.solve(A, J.T @ r)
        if not np.all(np.isfinite(dx)):
            break
        try:
            p_new, J_new = _position_and_jacobian(chain, data, fid, q + dx)
        except (AssemblyError, SingularConfigurationError, PPMError):
            lam *= 10.0
            if lam > 1e12:
                break
            continue
        r_new = p_new - target
        err_new = float(np.linalg.norm(r_new))
        if err_new < err:
            q, p, J, r, err = q + dx, p_new, J_new, r_new, err_new
            lam = max(lam / 10.0, 1e-15)
        else:
            lam *= 10.0
            if lam > 1e12:  # no descent left: a minimum of the distance, not the target
                break
    if not err <= tol:
        raise UnreachablePointError(
            f"frame {frame!r} cannot reach {target.tolist()} m from this start on this branch: the "
            f"closest point found is {p.tolist()} m, {err:.3g} m away (tolerance {tol:g} m)"
        )
    return FrameSolution(q=q, position=p, error=err, iterations=it)
