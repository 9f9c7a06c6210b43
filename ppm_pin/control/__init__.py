"""Control and simulation: trajectories, the PID computed-torque law of eq. (18), the plant, metrics.

- :mod:`.trajectory`: quintic rest-to-rest profiles (Section V).
- :mod:`.gains`: PID gains from (zeta, wn) and the stability of eq. (19).
- :mod:`.linearization`: the plant linearised about a state, and its zero-order hold.
- :mod:`.loop_linearization`: the sampled eq. (18) loop linearised along a move (time-varying
  error dynamics, spectral radius, predicted tracking error).
- :mod:`.sensing`: the 0.2 um/count encoders.
- :mod:`.controller`: the discrete eq. (18) controller (2 kHz, saturation, anti-windup).
- :mod:`.plant`: forward dynamics with friction / disturbance; RK4.
- :mod:`.simulation`: the sampled closed loop, batched over runs.
- :mod:`.metrics`: settling time, end-point accuracy, peak force and power (Tables II, III).
- :mod:`.scenarios`: switchable non-idealities and presets.
- :mod:`.study`: the simulated experiment over controller models, effects and gains.
"""

from .controller import ComputedTorqueController, ControlStep, OpenLoopForces
from .gains import PIDGains
from .metrics import ExperimentMetrics, end_point_accuracy, experiment_metrics, settling_time
from .plant import Friction, Plant, StepDisturbance
from .scenarios import PRESETS, NonIdealities
from .sensing import Encoder
from .simulation import SimulationResult, simulate
from .trajectory import JointTrajectory, paper_move, quintic_move

__all__ = [
    "PRESETS",
    "ComputedTorqueController",
    "ControlStep",
    "Encoder",
    "ExperimentMetrics",
    "Friction",
    "JointTrajectory",
    "NonIdealities",
    "OpenLoopForces",
    "PIDGains",
    "Plant",
    "SimulationResult",
    "StepDisturbance",
    "end_point_accuracy",
    "experiment_metrics",
    "paper_move",
    "quintic_move",
    "settling_time",
    "simulate",
]
