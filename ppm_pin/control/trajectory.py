"""Rest-to-rest 5th-order polynomial motion profiles in the independent coordinates.

Each coordinate follows

.. math:: q(t) = q_0 + (q_1 - q_0)\\,(10\\tau^3 - 15\\tau^4 + 6\\tau^5),\\qquad \\tau = t/T,

with zero velocity and acceleration at both ends. Before ``t = 0`` the
profile holds ``q0``, after ``t = T`` it holds ``q1``. The paper's end-effector move of
Section V (eq. (2) at both ends) is :func:`~ppm_pin.paper.control.trajectory.paper_move`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._arrays import as_real_array, as_state_array, real_scalar
from ..errors import InputShapeError, NonFiniteInputError, TrajectoryError

__all__ = ["JointTrajectory", "MIN_DURATION", "MAX_DURATION"]

MIN_DURATION = 1e-6
"""Shortest move [s] a profile accepts (1 us, far below one 0.5 ms control period).

Below it the peak acceleration ``10/sqrt(3) |dq| / T^2`` leaves any physical
range, and near 1e-154 s ``T^2`` underflows to 0 (infinite acceleration)."""
MAX_DURATION = 1e6
"""Longest move [s] a profile accepts (about 11.6 days); beyond it the profile
is indistinguishable from standing still at any simulated time scale."""


@dataclasses.dataclass(frozen=True)
class JointTrajectory:
    """A quintic rest-to-rest profile from ``q0`` to ``q1`` in ``duration`` [s].

    ``q0`` and ``q1`` are configurations of the independent coordinates ``(n,)``, each in its
    own unit (the paper's robot: the slider positions ``[d1, d3]`` [m]; a loaded mechanism:
    its joints, in rad or m).
    """

    q0: np.ndarray
    q1: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        duration = real_scalar(self.duration, "duration", "s")
        if not (MIN_DURATION <= duration <= MAX_DURATION):
            raise TrajectoryError(
                f"duration must be a finite number in [{MIN_DURATION:g}, {MAX_DURATION:g}] s, got {self.duration!r}"
            )
        object.__setattr__(self, "duration", duration)
        shapes = []
        for name in ("q0", "q1"):
            raw = getattr(self, name)
            try:
                size = int(np.shape(raw)[-1]) if np.ndim(raw) >= 1 else 1
            except (TypeError, ValueError):  # ragged input: as_state_array names it
                size = 1
            q = as_state_array(raw, name, size)
            if q.ndim != 1 or q.size == 0:
                raise InputShapeError(
                    f"{name} must be one configuration of the independent coordinates (shape (n,)), got shape {q.shape}"
                )
            shapes.append(q.shape)
            q = q.copy()
            q.setflags(write=False)
            object.__setattr__(self, name, q)
        if shapes[0] != shapes[1]:
            raise InputShapeError(f"q0 {shapes[0]} and q1 {shapes[1]} must have one shape (n,)")

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired ``(q, qd, qdd)`` at times ``t`` [s]; each of shape ``t.shape + (n,)``.

        Raises :class:`~ppm_pin.errors.NonFiniteInputError` for NaN or infinite
        times (before ``0`` the profile holds ``q0``, after ``duration`` ``q1``).
        """
        if type(t) is float:  # one time (the sampled loop): the same arithmetic on floats
            return self._sample_one(t)
        t = as_real_array(t, "t", "any shape [s]")
        if not np.isfinite(t).all():
            raise NonFiniteInputError(f"t must be finite times [s], got {t.tolist()!r}")
        T = self.duration
        tau = np.clip(t / T, 0.0, 1.0)[..., None]
        moving = ((t >= 0.0) & (t <= T))[..., None]
        # products, not powers: numpy's x**3 and Python's float ** 3 round differently, x * x * x
        # is the same IEEE arithmetic on arrays and floats (this route and _sample_one agree to the bit)
        tau2 = tau * tau
        rest = (1.0 - tau) * (1.0 - tau)
        s = tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2)
        ds = 30.0 * tau2 * rest / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        dq = self.q1 - self.q0
        return self.q0 + dq * s, np.where(moving, dq * ds, 0.0), np.where(moving, dq * dds, 0.0)

    def _sample_one(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`sample` at one float time (shapes ``(n,)``), without array temporaries of t."""
        if not math.isfinite(t):
            raise NonFiniteInputError(f"t must be finite times [s], got {t!r}")
        T = self.duration
        tau = min(max(t / T, 0.0), 1.0)
        dq = self.q1 - self.q0
        tau2 = tau * tau
        q = self.q0 + dq * (tau2 * tau * (10.0 - 15.0 * tau + 6.0 * tau2))
        if not (0.0 <= t <= T):
            return q, np.zeros(dq.shape), np.zeros(dq.shape)
        ds = 30.0 * tau2 * ((1.0 - tau) * (1.0 - tau)) / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        return q, dq * ds, dq * dds

    @property
    def n(self) -> int:
        """Number of coordinates."""
        return int(self.q0.shape[0])

    @property
    def peak_velocity(self) -> np.ndarray:
        """Peak speeds per coordinate (15/8 of the mean speed)."""
        return 1.875 * np.abs(self.q1 - self.q0) / self.duration

    @property
    def peak_acceleration(self) -> np.ndarray:
        """Peak accelerations per coordinate (10/sqrt(3) |dq| / T^2)."""
        return 10.0 / np.sqrt(3.0) * np.abs(self.q1 - self.q0) / self.duration**2
