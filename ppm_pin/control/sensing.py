"""Position sensing on the independent coordinates: encoders with a resolution and read noise.

An :class:`Encoder` quantises each coordinate to counts of its resolution (none: an exact
reading) after optional Gaussian measurement noise, which models electrical noise or
interpolation error of the read head. Velocity is not measured: the controller
estimates it (see :mod:`ppm_pin.control.controller`). The paper's encoders (0.2 um/count) and
the laser sensor on G are :mod:`ppm_pin.paper.control.rig`'s.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .._arrays import as_real_array, real_scalar
from ..errors import ParameterError

__all__ = ["IDEAL_ENCODER", "Encoder"]


@dataclasses.dataclass(frozen=True)
class Encoder:
    """Position encoders on the independent coordinates (the paper's robot: two linear encoders).

    Attributes:
        resolution: Size of one count, in each coordinate's unit [m or rad]: one for every
            coordinate, or one per coordinate ``(n,)``; ``None`` (the default) for an ideal,
            unquantised reading (the paper's: 0.2 um, :data:`~ppm_pin.paper.control.rig.PAPER_ENCODER`).
        noise_std: Standard deviation of white Gaussian noise added before
            quantisation (0 = none), in the coordinates' units; a scalar, or one value per run
            (``(n_runs,)``, for batched identification studies).
    """

    resolution: float | np.ndarray | None = None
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


IDEAL_ENCODER = Encoder(resolution=None)
"""Exact position readings (for ideal-case tests and studies)."""
