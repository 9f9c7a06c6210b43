"""The paper's experiment (Section V) and reported results (Tables II and III), as data.

Values are in SI units; the paper's are in mm, um and ms.
"""

from __future__ import annotations

import dataclasses

__all__ = ["PAPER_EXPERIMENT", "TABLE_II", "TABLE_III"]


@dataclasses.dataclass(frozen=True)
class _Experiment:
    """A point-to-point move of the end-effector G, as in Section V.

    Attributes:
        start_xy: Start of G [m], (109.5, 73.246) mm in the paper.
        goal_xy: Destination of G [m], (117, 74.372) mm in the paper.
        duration: Trajectory time of the 5th-order profiles [s] (70 ms).
        control_rate: Sampling frequency of the DSP controller [Hz] (2 kHz).
        encoder_resolution: Linear encoder resolution [m/count] (0.2 um).
        accuracy_band: Required end-point accuracy, half-width [m] (+-10 um).
    """

    start_xy: tuple[float, float] = (109.5e-3, 73.246e-3)
    goal_xy: tuple[float, float] = (117.0e-3, 74.372e-3)
    duration: float = 70e-3
    control_rate: float = 2000.0
    encoder_resolution: float = 0.2e-6
    accuracy_band: float = 10e-6


PAPER_EXPERIMENT = _Experiment()

TABLE_II = {
    "XY motion stage": {
        "settling_time_x_ms": 40.5,
        "settling_time_y_ms": 45.6,
        "accuracy_x_um": 6.0,
        "accuracy_y_um": 8.0,
    },
    "Planar manipulator": {
        "settling_time_x_ms": 34.4,
        "settling_time_y_ms": 36.8,
        "accuracy_x_um": 1.82,
        "accuracy_y_um": 2.73,
    },
}
"""Table II: settling time [ms] and end-point accuracy [um], as printed."""

TABLE_III = {
    "XY motion stage": {
        "moving_mass_x_kg": 8.2,
        "moving_mass_y_kg": 3.0,
        "peak_current_A": 12.0,
        "actuator_power_W": 100.0,
    },
    "Planar manipulator": {
        "moving_mass_x_kg": 0.97,
        "moving_mass_y_kg": 0.97,
        "peak_current_A": 3.0,
        "actuator_power_W": 20.0,
    },
}
"""Table III: moving mass [kg], required motor peak current [A] and actuator power [W], as printed."""
