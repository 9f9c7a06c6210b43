"""The paper's Table II / III metrics of a simulated run of its robot (Section V).

* **Settling time** (Table II, Figs. 13-14): time from the end of the motion profile (70 ms)
  until the end-effector error of G (eq. (1)) enters the +-10 um band and stays in it;
* **End-point accuracy** (Table II): the largest ``|error|`` of G over a final window;
* **Moving mass, peak force, peak mechanical power, peak current** (Table III); the apparent
  (Cartesian) mass at G.

The measures themselves are the engine's (:mod:`ppm_pin.control.metrics`); here they are taken
on G through the kinematics of the paper's robot.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...control.metrics import (
    DEFAULT_ACCURACY_WINDOW,
    end_point_accuracy,
    peak_force,
    peak_power,
    settling_time,
)
from ...errors import ParameterError
from ..experiment import PAPER_EXPERIMENT
from ..kinematics import forward_kinematics, jacobian
from ..parameters import Parameters

__all__ = ["ExperimentMetrics", "apparent_mass", "end_effector_path", "experiment_metrics"]


def end_effector_path(q, params: Parameters | None = None) -> np.ndarray:
    """G = (x, y) [m] of actuator positions ``q`` (..., 2) through eq. (1)."""
    return forward_kinematics(q, params)


def _axis_pair(values) -> tuple[float, float]:
    """The two per-axis values (X, Y or slider 1, 3) of ``values`` as floats."""
    a, b = (float(x) for x in values)
    return a, b


def apparent_mass(model, q, params: Parameters | None = None) -> np.ndarray:
    """Cartesian inertia at G, ``Lambda = J^{-T} M J^{-1}`` [kg] of eq. (1)'s Jacobian; (..., 2, 2).

    Its diagonal is the mass felt pushing G along X and along Y: the
    simulation's counterpart of Table III's "moving mass in X / Y".
    """
    p = model.params if params is None else params
    M = model.mass_matrix(q)
    Jinv = np.linalg.inv(jacobian(q, p))
    return np.swapaxes(Jinv, -1, -2) @ M @ Jinv


@dataclasses.dataclass(frozen=True)
class ExperimentMetrics:
    """Table II / III quantities of one simulated run (SI units).

    Attributes:
        settling_time: ``(x, y)`` [s] (``inf`` = not settled in the record).
        accuracy: End-point (steady-state) error ``(x, y)`` [m].
        max_tracking_error: Largest ``|G - G_d|`` during the whole record ``(x, y)`` [m].
        max_joint_error: Largest ``|q^d - q|`` ``(d1, d3)`` [m].
        peak_force: ``(F1, F3)`` [N].
        peak_power: ``(P1, P3)`` [W].
        peak_current: ``(I1, I3)`` [A] or None when no force constant is given.
        moving_mass: Total moving mass [kg].
        apparent_mass: Cartesian mass at G at the goal ``(x, y)`` [kg].
        max_closure_gap: Largest loop-closure gap of the plant [m] (None without closures).
    """

    settling_time: tuple[float, float]
    accuracy: tuple[float, float]
    max_tracking_error: tuple[float, float]
    max_joint_error: tuple[float, float]
    peak_force: tuple[float, float]
    peak_power: tuple[float, float]
    peak_current: tuple[float, float] | None
    moving_mass: float
    apparent_mass: tuple[float, float]
    max_closure_gap: float | None

    def to_dict(self) -> dict:
        """JSON-ready dict in the paper's units (ms, um, N, W, A, kg); inf becomes None."""

        def ms(v):
            return [None if math.isinf(x) else 1e3 * x for x in v]

        return {
            "settling_time_ms": ms(self.settling_time),
            "accuracy_um": [1e6 * x for x in self.accuracy],
            "max_tracking_error_um": [1e6 * x for x in self.max_tracking_error],
            "max_joint_error_um": [1e6 * x for x in self.max_joint_error],
            "peak_force_N": list(self.peak_force),
            "peak_power_W": list(self.peak_power),
            "peak_current_A": None if self.peak_current is None else list(self.peak_current),
            "moving_mass_kg": self.moving_mass,
            "apparent_mass_kg": list(self.apparent_mass),
            "max_closure_gap_m": self.max_closure_gap,
        }


def experiment_metrics(
    result,
    params: Parameters,
    mass_model=None,
    t_settle_start: float | None = None,
    band: float = PAPER_EXPERIMENT.accuracy_band,
    accuracy_window: float = DEFAULT_ACCURACY_WINDOW,
    force_constant: float | None = None,
    run: int = 0,
) -> ExperimentMetrics:
    """Table II / III metrics of run ``run`` of a :class:`~ppm_pin.control.simulation.SimulationResult`.

    Args:
        result: The simulation.
        params: The plant's parameters (kinematics of G, moving mass).
        mass_model: Model for the apparent mass at the goal (default: none -> NaN).
        t_settle_start: Start of the settling interval [s] (default: end of the profile).
        band: Accuracy band [m].
        accuracy_window: Final window of the steady-state error [s].
        force_constant: Motor force constant [N/A] to convert forces to currents (None: no currents).
        run: Which run of a batch.
    """
    t0 = result.trajectory.duration if t_settle_start is None else t_settle_start
    G = end_effector_path(result.q[run], params)
    G_d = end_effector_path(result.q_des, params)
    err = (G - G_d).T  # (2, K)
    ts = settling_time(result.t, err, t0, band)
    acc = end_point_accuracy(result.t, err, accuracy_window)
    pf = peak_force(result.tau_applied[run])
    pp = peak_power(result.tau_applied[run], result.v[run])
    if force_constant is not None and not (force_constant > 0.0):
        raise ParameterError(f"force_constant must be > 0 N/A, got {force_constant!r}")
    current = None if force_constant is None else _axis_pair(pf / force_constant)
    if mass_model is None:
        lam = (math.nan, math.nan)
    else:
        L = apparent_mass(mass_model, result.trajectory.q1, params)
        lam = (float(L[0, 0]), float(L[1, 1]))
    gap = None if result.closure_gap is None else float(np.max(result.closure_gap[run]))
    joint_err = np.max(np.abs(result.q_des - result.q[run]), axis=0)
    return ExperimentMetrics(
        settling_time=_axis_pair(ts),
        accuracy=_axis_pair(acc),
        max_tracking_error=_axis_pair(np.max(np.abs(err), axis=-1)),
        max_joint_error=_axis_pair(joint_err),
        peak_force=_axis_pair(pf),
        peak_power=_axis_pair(pp),
        peak_current=current,
        moving_mass=params.moving_mass,
        apparent_mass=lam,
        max_closure_gap=gap,
    )
