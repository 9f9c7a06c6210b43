"""The paper's move (Section V): an end-effector move mapped to the actuators through eq. (2).

The move of G from ``start_xy`` to ``goal_xy`` is mapped to the actuators with the inverse
kinematics of eq. (2); each actuator then follows the engine's quintic rest-to-rest profile
(:class:`~ppm_pin.control.trajectory.JointTrajectory`).
"""

from __future__ import annotations

from ..._arrays import as_state_array, real_scalar
from ...control.trajectory import JointTrajectory
from ...errors import ActuatorRangeError, PPMError, TrajectoryError, UnreachablePointError
from ..experiment import PAPER_EXPERIMENT
from ..kinematics import check_actuator_range, inverse_kinematics
from ..parameters import Parameters, as_parameters

__all__ = ["quintic_move", "paper_move"]


def quintic_move(start_xy, goal_xy, duration: float, params: Parameters | None = None) -> JointTrajectory:
    """The joint-space quintic profile of an end-effector move (eq. (2) at both ends).

    Raises :class:`TrajectoryError` when an endpoint is unreachable or outside
    the actuator ranges (the straight joint-space path between two points in
    the box stays in the box, so the endpoints decide), or when ``duration``
    is outside [:data:`~ppm_pin.control.trajectory.MIN_DURATION`, :data:`~ppm_pin.control.trajectory.MAX_DURATION`] s.
    """
    p = as_parameters(params)
    duration = real_scalar(duration, "duration", "s")
    try:
        start = as_state_array(start_xy, "start_xy")
        goal = as_state_array(goal_xy, "goal_xy")
        q0 = inverse_kinematics(start, p, check_range=False)
        q1 = inverse_kinematics(goal, p, check_range=False)
        check_actuator_range(q0, p, name=f"start {tuple(start.tolist())} m -> q0")
        check_actuator_range(q1, p, name=f"goal {tuple(goal.tolist())} m -> q1")
    except (ActuatorRangeError, UnreachablePointError) as exc:
        raise TrajectoryError(f"the move cannot be executed: {exc}") from exc
    except PPMError:
        raise
    return JointTrajectory(q0, q1, duration)


def paper_move(params: Parameters | None = None) -> JointTrajectory:
    """Section V: G from (109.5, 73.246) mm to (117, 74.372) mm in 70 ms."""
    e = PAPER_EXPERIMENT
    return quintic_move(e.start_xy, e.goal_xy, e.duration, params)
