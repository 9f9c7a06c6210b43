"""Position sensing: the linear encoders of the actuators and the laser sensor on G (Section IV).

The encoders read the slider positions with 0.2 um/count resolution
(:data:`~ppm_pin.paper.experiment.PAPER_EXPERIMENT`). Optional Gaussian
measurement noise (before quantisation) models electrical noise or
interpolation error of the read head. Velocity is not measured: the controller
estimates it (see :mod:`ppm_pin.control.controller`).

The laser displacement system (Keyence LB-041, "0.91 um/mV resolution") is
the independent measurement of G behind Table II and Figs. 13-14; it does not
feed the controller. :class:`LaserSensor` models its reading as a first-order
low-pass (its bandwidth, when given) followed by quantisation to one output
step and optional white noise.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._arrays import as_real_array, real_scalar
from ..errors import ParameterError
from ..paper.experiment import PAPER_EXPERIMENT

__all__ = ["IDEAL_ENCODER", "LASER_RESOLUTION", "PAPER_ENCODER", "Encoder", "LaserSensor"]


@dataclasses.dataclass(frozen=True)
class Encoder:
    """Position encoders on the independent coordinates (the paper's robot: two linear encoders).

    Attributes:
        resolution: Size of one count (0.2 um in the paper), in each coordinate's unit [m or
            rad]: one for every coordinate, or one per coordinate ``(n,)``; ``None`` for an
            ideal, unquantised reading.
        noise_std: Standard deviation of white Gaussian noise added before
            quantisation (0 = none), in the coordinates' units; a scalar, or one value per run
            (``(n_runs,)``, for batched identification studies).
    """

    resolution: float | np.ndarray | None = PAPER_EXPERIMENT.encoder_resolution
    noise_std: float | np.ndarray = 0.0

    def __post_init__(self) -> None:
        if self.resolution is not None and (
            isinstance(self.resolution, (str, bytes)) or np.ndim(self.resolution) == 0
        ):
            object.__setattr__(self, "resolution", real_scalar(self.resolution, "encoder resolution", "m"))
        elif self.resolution is not None:
            res = as_real_array(self.resolution, "encoder resolution", "a number or one per coordinate (n,)")
            if res.ndim != 1 or res.size == 0 or not np.all(np.isfinite(res) & (res > 0.0)):
                raise ParameterError(
                    f"encoder resolution must be None, a number > 0 or one finite number > 0 per coordinate, got {res.tolist()}"
                )
            res = res.copy()
            res.setflags(write=False)
            object.__setattr__(self, "resolution", res)
        if isinstance(self.noise_std, (str, bytes)) or np.ndim(self.noise_std) == 0:
            object.__setattr__(self, "noise_std", real_scalar(self.noise_std, "encoder noise_std", "m"))
        if isinstance(self.resolution, float) and not (
            math.isfinite(self.resolution) and self.resolution > 0.0
        ):
            raise ParameterError(
                f"encoder resolution must be None or a finite number > 0 m, got {self.resolution!r}"
            )
        if np.ndim(self.noise_std) == 0:
            if not (math.isfinite(self.noise_std) and self.noise_std >= 0.0):
                raise ParameterError(
                    f"encoder noise_std must be a finite number >= 0 m, got {self.noise_std!r}"
                )
        else:
            std = np.asarray(self.noise_std, dtype=float)
            if std.ndim != 1 or not np.all(np.isfinite(std) & (std >= 0.0)):
                raise ParameterError(
                    f"per-run encoder noise_std must be a 1-D array of finite numbers >= 0 m, got {std.tolist()}"
                )
            object.__setattr__(self, "noise_std", std)

    @property
    def ideal(self) -> bool:
        """True when the reading is the exact position."""
        return self.resolution is None and not np.any(self.noise_std)

    def measure(self, q: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """Encoder readings of true positions ``q`` ``(..., n)``, same shape and units.

        Quantisation rounds to the nearest count (counts measured from the
        rail origin).
        """
        q = np.asarray(q, dtype=float)
        std = self.noise_std  # a float, or a 1-D array with one value per run (see __post_init__)
        if type(std) is float and std == 0.0:  # no noise (the common case): nothing to draw
            pass
        elif isinstance(std, np.ndarray) and std.ndim and np.any(std):
            if rng is None:
                raise ParameterError("an Encoder with noise_std > 0 needs a numpy Generator (rng)")
            if q.ndim != 2 or q.shape[0] != std.shape[0]:
                raise ParameterError(
                    f"per-run noise_std has {std.shape[0]} runs, readings have shape {q.shape}"
                )
            q = q + rng.standard_normal(size=q.shape) * std[:, None]
        elif np.ndim(std) == 0 and std > 0.0:
            if rng is None:
                raise ParameterError("an Encoder with noise_std > 0 needs a numpy Generator (rng)")
            q = q + rng.normal(0.0, std, size=q.shape)
        if self.resolution is not None:
            # np.round to 0 decimals is np.rint (numpy's PyArray_Round), without its Python wrapper
            q = np.rint(q / self.resolution) * self.resolution
        return q


PAPER_ENCODER = Encoder()
"""0.2 um/count, no added noise (Section IV)."""

IDEAL_ENCODER = Encoder(resolution=None)
"""Exact position readings (for ideal-case tests and studies)."""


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
