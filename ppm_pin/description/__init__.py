"""Robot description: URDF open tree plus loop-closure extension elements.

``generate_urdf(params)`` writes the manipulator of Table I (or any
:class:`~ppm_pin.Parameters`); ``load_closed_chain(path)`` reads any URDF with
``<loop>`` elements back as a Pinocchio model plus closure specifications.
"""

from .loops import LoopClosure, read_actuated_joints, read_loop_closures
from .urdf import PAPER_URDF, URDF_DIR, build_robot, generate_urdf, urdf_string, write_urdf

__all__ = [
    "LoopClosure",
    "read_loop_closures",
    "read_actuated_joints",
    "PAPER_URDF",
    "URDF_DIR",
    "build_robot",
    "generate_urdf",
    "urdf_string",
    "write_urdf",
]
