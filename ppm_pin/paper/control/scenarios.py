"""Switchable non-idealities of the simulated experiment, and named presets.

The paper reports none of these quantities except the encoder resolution;
the preset magnitudes are assumptions, chosen as plausible for a small
direct-drive stage so that their effect on settling can be compared:

* **quantisation**: the 0.2 um/count encoders of Section IV (on by default).
* **noise**: Gaussian read noise before quantisation, 0.1 um (half a count).
* **friction**: Coulomb 1 N + viscous 2 N s/m on each slider (linear
  guides of ~1 kg carriages: about 10 % of the 10 N peak force).
* **mismatch**: all plant masses and inertias +10 % (or -10 %) against the
  controller's model (unmodelled payload, cables, bearing carriages).
* **disturbance**: a constant 0.5 N drag on both sliders (cable chain).
* **delay**: the force computed from the encoder sample at ``t_k`` acts
  from ``t_k + 0.5 ms``, one 2 kHz period (a PC-DSP that reads the encoders,
  computes eq. (18) and writes the D/A at the next interrupt).
* **delay+lag**: that delay plus a first-order current-loop / amplifier lag
  of 0.2 ms (a current-loop bandwidth of ~800 Hz).
"""

from __future__ import annotations

import dataclasses
import math

from ..._arrays import real_scalar
from ...control.plant import Friction, Plant, StepDisturbance
from ...control.sensing import Encoder
from ...errors import ArgumentTypeError, ParameterError
from ..experiment import PAPER_EXPERIMENT
from ..parameters import Parameters

__all__ = ["scaled_inertia", "PRESETS"]

_DEFAULT_FRICTION = Friction(coulomb=1.0, viscous=2.0)
"""Assumed slider friction: 1 N Coulomb, 2 N s/m viscous, per slider."""

_DEFAULT_DISTURBANCE = StepDisturbance(force=(0.5, 0.5), start=0.0)
"""Assumed constant 0.5 N drag force along +X on both sliders, from t = 0."""

_DEFAULT_NOISE_STD = 0.1e-6
"""Assumed encoder read noise [m] (standard deviation, before quantisation)."""

_DEFAULT_DELAY = 1.0 / PAPER_EXPERIMENT.control_rate
"""Assumed actuation delay [s]: one control period, 0.5 ms at 2 kHz."""

_DEFAULT_ACTUATOR_LAG = 0.2e-3
"""Assumed actuator (current loop + amplifier) time constant [s]: 0.2 ms, ~800 Hz bandwidth."""


def scaled_inertia(params: Parameters, scale: float) -> Parameters:
    """``params`` with every mass and link inertia multiplied by ``scale`` (plant-model mismatch)."""
    if not isinstance(params, Parameters):
        raise ArgumentTypeError(f"params must be Parameters (e.g. Parameters.paper()), got {params!r}")
    scale = real_scalar(scale, "inertia scale")
    if not (math.isfinite(scale) and scale > 0.0):
        raise ParameterError(f"inertia scale must be a finite number > 0, got {scale!r}")
    names = ("m1", "m2", "m3", "m4", "mp", "I2", "I4")
    return params.scaled(dict.fromkeys(names, scale))


@dataclasses.dataclass(frozen=True)
class _NonIdealities:
    """Which non-idealities the simulated experiment includes.

    Attributes:
        quantisation: Quantise the encoders at 0.2 um/count.
        noise_std: Encoder read-noise standard deviation [m].
        friction: Slider friction in the plant, or None.
        mass_scale: Plant masses and inertias times this factor (1 = matched model).
        disturbance: Force disturbance on the sliders, or None.
        delay: Actuation delay [s] (a whole multiple of the plant step; 0 = none).
        actuator_time_constant: First-order actuator lag [s] (0 = none).
    """

    quantisation: bool = True
    noise_std: float = 0.0
    friction: Friction | None = None
    mass_scale: float = 1.0
    disturbance: StepDisturbance | None = None
    delay: float = 0.0
    actuator_time_constant: float = 0.0

    def encoder(self) -> Encoder:
        """The encoder model of these settings."""
        return Encoder(
            resolution=PAPER_EXPERIMENT.encoder_resolution if self.quantisation else None,
            noise_std=self.noise_std,
        )

    def plant_params(self, params: Parameters) -> Parameters:
        """The plant's parameters (mismatched when ``mass_scale != 1``)."""
        return params if self.mass_scale == 1.0 else scaled_inertia(params, self.mass_scale)

    def plant(self, model, label: str | None = None) -> Plant:
        """A :class:`Plant` of ``model`` (already built with :meth:`plant_params`) with these effects."""
        return Plant(model, friction=self.friction, disturbance=self.disturbance, label=label)

    def describe(self) -> str:
        """One line for reports."""
        parts = []
        parts.append("0.2 um encoder" if self.quantisation else "exact encoder")
        if self.noise_std:
            parts.append(f"read noise {self.noise_std * 1e6:g} um")
        if self.friction is not None:
            fc, b = self.friction.coulomb, self.friction.viscous
            parts.append(f"friction {fc[0]:g} N + {b[0]:g} N s/m")
        if self.mass_scale != 1.0:
            parts.append(f"plant masses x{self.mass_scale:g}")
        if self.disturbance is not None:
            parts.append(f"drag {self.disturbance.force.tolist()} N")
        if self.delay:
            parts.append(f"delay {self.delay * 1e3:g} ms")
        if self.actuator_time_constant:
            parts.append(f"actuator lag {self.actuator_time_constant * 1e3:g} ms")
        return ", ".join(parts)


PRESETS: dict[str, _NonIdealities] = {
    "ideal": _NonIdealities(quantisation=False),
    "quantisation": _NonIdealities(),
    "noise": _NonIdealities(noise_std=_DEFAULT_NOISE_STD),
    "friction": _NonIdealities(friction=_DEFAULT_FRICTION),
    "mass+10%": _NonIdealities(mass_scale=1.1),
    "mass-10%": _NonIdealities(mass_scale=0.9),
    "disturbance": _NonIdealities(disturbance=_DEFAULT_DISTURBANCE),
    "delay": _NonIdealities(delay=_DEFAULT_DELAY),
    "delay+lag": _NonIdealities(delay=_DEFAULT_DELAY, actuator_time_constant=_DEFAULT_ACTUATOR_LAG),
    "all": _NonIdealities(
        noise_std=_DEFAULT_NOISE_STD,
        friction=_DEFAULT_FRICTION,
        mass_scale=1.1,
        disturbance=_DEFAULT_DISTURBANCE,
        delay=_DEFAULT_DELAY,
        actuator_time_constant=_DEFAULT_ACTUATOR_LAG,
    ),
}
"""Named settings for the study; each but ``ideal`` includes the 0.2 um quantisation."""
