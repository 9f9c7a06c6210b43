"""The paper's rig as the simulation models it: its 2 kHz controller, its sensors, its actuators.

The engine's defaults are the neutral ones (a controller takes its rate; no force limit; exact
encoder readings; 10 plant steps per control period): everything of the paper's experimental
set-up (Section IV) is named here, and the paper's pipeline passes it explicitly.

- :func:`paper_controller`: eq. (18) as run on the paper's DSP (2 kHz,
  :data:`~ppm_pin.paper.experiment.PAPER_EXPERIMENT`), saturated at :data:`PAPER_FORCE_LIMIT`;
- :data:`PAPER_ENCODER`: the linear encoders of the sliders, 0.2 um/count;
- :class:`LaserSensor`: the laser displacement system (Keyence LB-041, "0.91 um/mV resolution"),
  the independent measurement of G behind Table II and Figs. 13-14; it does not feed the
  controller. Its reading is a first-order low-pass (its bandwidth, when given) followed by
  quantisation to one output step and optional white noise;
- :data:`PAPER_PLANT_RATE`: the plant's RK4 rate of the paper's studies, 10 steps per period.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...control.controller import ComputedTorqueController
from ...control.sensing import Encoder
from ...errors import ParameterError
from ..experiment import PAPER_EXPERIMENT

__all__ = [
    "LASER_RESOLUTION",
    "PAPER_ENCODER",
    "PAPER_FORCE_LIMIT",
    "PAPER_PLANT_RATE",
    "LaserSensor",
    "paper_controller",
]

PAPER_ENCODER = Encoder(resolution=PAPER_EXPERIMENT.encoder_resolution)
"""0.2 um/count, no added noise (Section IV)."""

_ASSUMED_FORCE_CONSTANT = 10.0
"""Motor force constant [N/A] assumed for the force limit only.

The paper gives the peak current (3 A, Table III) but no force constant; 10 N/A
is typical of small ironless linear servomotors. It is not used to report
currents: pass a force constant explicitly for that."""

PAPER_FORCE_LIMIT = 3.0 * _ASSUMED_FORCE_CONSTANT
"""Actuator force limit of the paper's robot [N]: 3 A peak (Table III) x :data:`_ASSUMED_FORCE_CONSTANT`.

The paper's move needs about 10 N peak (0.78 kg x 11.8 m/s^2), so the limit
only acts on large errors, which is where anti-windup matters."""

PAPER_PLANT_RATE = 20_000.0
"""Plant integration rate [Hz] of the paper's studies: 10 RK4 steps per 2 kHz control period."""


def paper_controller(approval, gains=None, **options) -> ComputedTorqueController:
    """Eq. (18) as run on the paper's DSP: :class:`~ppm_pin.control.controller.ComputedTorqueController`
    at ``PAPER_EXPERIMENT.control_rate`` (2 kHz) with the force limit :data:`PAPER_FORCE_LIMIT`.

    ``options`` are the controller's own (``force_limit``, ``derivative_cutoff``, ``anti_windup``,
    ...); a ``rate`` or ``force_limit`` given there replaces the paper's.
    """
    options.setdefault("rate", PAPER_EXPERIMENT.control_rate)
    options.setdefault("force_limit", PAPER_FORCE_LIMIT)
    return ComputedTorqueController(approval, gains, **options)


LASER_RESOLUTION = 0.91e-6
"""Resolution of the laser displacement system on G [m]: 0.91 um per mV of output (Section IV)."""


@dataclasses.dataclass(frozen=True)
class LaserSensor:
    """The laser displacement measurement of G's X and Y (Section IV), applied to a recorded path.

    Reading of a true coordinate ``x(t)``: a first-order low-pass of
    bandwidth ``f_b`` (exact for an input held over each record interval), plus white
    Gaussian noise, then quantised to steps of ``resolution`` shifted by
    ``phase`` steps (where the quantiser's edges fall relative to the goal is
    unknown):

    .. math:: y = \\Delta\\,\\mathrm{round}\\big((x_f + n)/\\Delta - \\phi\\big) + \\phi\\,\\Delta

    Attributes:
        resolution: Output step ``Delta`` [m] (0.91 um), or None for no quantisation.
        noise_std: Read-noise standard deviation [m] (0 = none).
        bandwidth: -3 dB bandwidth [Hz] of the sensor, or None for an instantaneous reading.
        phase: Position of the quantiser's grid, in steps, in [0, 1).
    """

    resolution: float | None = LASER_RESOLUTION
    noise_std: float = 0.0
    bandwidth: float | None = None
    phase: float = 0.0

    def __post_init__(self) -> None:
        if self.resolution is not None and not (math.isfinite(self.resolution) and self.resolution > 0.0):
            raise ParameterError(
                f"laser resolution must be None or a finite number > 0 m, got {self.resolution!r}"
            )
        if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
            raise ParameterError(f"laser noise_std must be a finite number >= 0 m, got {self.noise_std!r}")
        if self.bandwidth is not None and not (math.isfinite(self.bandwidth) and self.bandwidth > 0.0):
            raise ParameterError(
                f"laser bandwidth must be None or a finite number > 0 Hz, got {self.bandwidth!r}"
            )
        if not (math.isfinite(self.phase) and 0.0 <= self.phase < 1.0):
            raise ParameterError(f"laser quantiser phase must lie in [0, 1) steps, got {self.phase!r}")

    def quantise(self, x) -> np.ndarray:
        """``x`` [m] rounded to the sensor's output steps (no filter, no noise)."""
        x = np.asarray(x, dtype=float)
        if self.resolution is None:
            return x
        return (np.round(x / self.resolution - self.phase) + self.phase) * self.resolution

    def measure(self, t, x, rng: np.random.Generator | None = None) -> np.ndarray:
        """Readings [m] of true coordinates ``x`` [m] recorded at times ``t`` (K,) [s], time on the last axis.

        The filter starts at rest on ``x[..., 0]``.
        """
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        if t.ndim != 1 or x.shape[-1] != t.shape[0] or t.shape[0] < 2:
            raise ParameterError(f"x must have the time axis last matching t {t.shape}, got {x.shape}")
        if self.bandwidth is not None:
            dt = np.diff(t)
            if not np.allclose(dt, dt[0], rtol=1e-9):
                raise ParameterError("the laser bandwidth filter needs uniformly spaced records")
            import scipy.signal

            a = 1.0 - math.exp(-2.0 * math.pi * self.bandwidth * dt[0])
            zi = (1.0 - a) * x[..., :1]
            x, _ = scipy.signal.lfilter([a], [1.0, -(1.0 - a)], x, axis=-1, zi=zi)
        if self.noise_std > 0.0:
            if rng is None:
                raise ParameterError("a LaserSensor with noise_std > 0 needs a numpy Generator (rng)")
            x = x + rng.normal(0.0, self.noise_std, size=x.shape)
        return self.quantise(x)
