"""Control and simulation of any fully actuated mechanism: trajectories, the PID computed-torque law of eq. (18), the plant, metrics.

- :mod:`.trajectory`: quintic rest-to-rest profiles in the independent coordinates.
- :mod:`.gains`: PID gains from (zeta, wn) and the stability of eq. (19).
- :mod:`.linearization`: the plant linearised about a state, and its zero-order hold.
- :mod:`.loop_linearization`: the sampled eq. (18) loop linearised along a move (time-varying
  error dynamics, spectral radius, predicted tracking error).
- :mod:`.sensing`: encoders (resolution, read noise).
- :mod:`.controller`: the discrete eq. (18) controller (a sampling rate, saturation, anti-windup).
- :mod:`.plant`: forward dynamics with friction / disturbance; RK4.
- :mod:`.simulation`: the sampled closed loop, batched over runs.
- :mod:`.metrics`: settling time, end-point accuracy, peak force and power (Tables II, III).
- :mod:`.moves`: a loaded mechanism's move (to a configuration or a frame's target) through the loop.

The paper's experiment (Section V: its move, rig, scenarios, study, Monte-Carlo and Table II
identification) is :mod:`ppm_pin.paper.control`.
"""

from .controller import ComputedTorqueController, ControlStep, OpenLoopForces
from .gains import PIDGains
from .metrics import end_point_accuracy, settling_time
from .plant import Friction, Plant, StepDisturbance
from .sensing import Encoder
from .simulation import SimulationResult, simulate
from .trajectory import JointTrajectory

__all__ = [
    "ComputedTorqueController",
    "ControlStep",
    "Encoder",
    "Friction",
    "JointTrajectory",
    "OpenLoopForces",
    "PIDGains",
    "Plant",
    "SimulationResult",
    "StepDisturbance",
    "end_point_accuracy",
    "settling_time",
    "simulate",
]
