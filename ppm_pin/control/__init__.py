"""Control and simulation: trajectories, the PID computed-torque law of eq. (18), the plant."""

from .trajectory import JointTrajectory, paper_move, quintic_move

__all__ = ["JointTrajectory", "paper_move", "quintic_move"]
