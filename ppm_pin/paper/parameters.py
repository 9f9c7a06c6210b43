"""Physical parameters of the planar parallel manipulator (Table I), in SI units.

Geometry and sign conventions (Cheung & Hung 2005, Fig. 1 and Section II):

.. code-block:: text

                    G = (x, y)           end-effector point, dy above P
                    |
                    P                    apex: both link tips and the platform
                   / \\
              l   /   \\   l             links 2 and 4, COM at r2 / r4 from
                 /θ2 θ4\\                their slider hinge (A and B)
      ----------A-------B----------> X   rails; sliders 1 and 3 at d1 < d3
               d1       d3

The plane XY is horizontal: gravity is along -Z and does no work.
Actuator forces F1, F3 act on sliders 1 and 3 along +X.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from ..errors import ArgumentTypeError, ParameterError

__all__ = ["Parameters", "as_parameters"]


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Kinematic and dynamic parameters of the manipulator, SI units.

    Math names follow the paper's symbols on purpose. ``Parameters.paper()``
    gives Table I. Construction validates every field and raises
    :class:`~ppm_pin.errors.ParameterError` naming the value and the allowed range.
    """

    d1_min: float
    """Lower bound of actuator 1 position d1 [m]."""
    d1_max: float
    """Upper bound of actuator 1 position d1 [m]."""
    d3_min: float
    """Lower bound of actuator 3 position d3 [m]."""
    d3_max: float
    """Upper bound of actuator 3 position d3 [m]."""
    l: float  # noqa: E741 - the paper's symbol l = l2 = l4
    """Length of links 2 and 4, hinge to apex (l2 = l4 = l) [m]."""
    r2: float
    """Distance from the slider-1 hinge A to the centre of mass of link 2 [m]."""
    r4: float
    """Distance from the slider-3 hinge B to the centre of mass of link 4 [m]."""
    dy: float
    """Offset of the end-effector point G above the apex P, along +Y [m]."""
    m1: float
    """Mass of slider (linear actuator carriage) 1 [kg]."""
    m2: float
    """Mass of link 2 [kg]."""
    m3: float
    """Mass of slider (linear actuator carriage) 3 [kg]."""
    m4: float
    """Mass of link 4 [kg]."""
    mp: float
    """Mass of the translating platform / end-effector [kg]."""
    I2: float
    """Moment of inertia of link 2 about its centre of mass, about Z [kg m^2]."""
    I4: float
    """Moment of inertia of link 4 about its centre of mass, about Z [kg m^2]."""

    @classmethod
    def paper(cls) -> "Parameters":
        """Table I of Cheung & Hung (2005), converted from mm to m."""
        return cls(
            d1_min=59.5 / 1000.0,
            d1_max=99.5 / 1000.0,
            d3_min=119.5 / 1000.0,
            d3_max=159.5 / 1000.0,
            l=70.0 / 1000.0,
            r2=43.0 / 1000.0,
            r4=46.0 / 1000.0,
            dy=10.0 / 1000.0,
            m1=0.7,
            m2=0.104,
            m3=0.7,
            m4=0.094,
            mp=0.034,
            I2=7.2e-5,
            I4=5.5e-5,
        )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{f.name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        for name in ("l", "m1", "m2", "m3", "m4", "mp", "I2", "I4"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("r2", "r4"):
            value = getattr(self, name)
            if not 0.0 <= value <= self.l:
                raise ParameterError(
                    f"{name} (COM offset along the link) must lie in [0, l] = [0, {self.l!r}] m, "
                    f"got {value!r}"
                )
        if not 0.0 < self.d1_min <= self.d1_max:
            raise ParameterError(
                f"need 0 < d1_min <= d1_max, got d1_min={self.d1_min!r}, d1_max={self.d1_max!r}"
            )
        if not self.d1_max < self.d3_min <= self.d3_max:
            raise ParameterError(
                f"need d1_max < d3_min <= d3_max, got d1_max={self.d1_max!r}, "
                f"d3_min={self.d3_min!r}, d3_max={self.d3_max!r}"
            )
        widest = self.d3_max - self.d1_min
        if not widest < 2.0 * self.l:
            raise ParameterError(
                "the loop must assemble over the whole actuator box: need d3_max - d1_min "
                f"< 2 l, got d3_max - d1_min = {widest!r} m and 2 l = {2.0 * self.l!r} m"
            )

    # Derived quantities used in several places.
    @property
    def actuator_lower(self) -> tuple[float, float]:
        """Lower bounds (d1_min, d3_min) [m]."""
        return (self.d1_min, self.d3_min)

    @property
    def actuator_upper(self) -> tuple[float, float]:
        """Upper bounds (d1_max, d3_max) [m]."""
        return (self.d1_max, self.d3_max)

    @property
    def moving_mass(self) -> float:
        """Total moving mass m1 + m2 + m3 + m4 + mp [kg]."""
        return self.m1 + self.m2 + self.m3 + self.m4 + self.mp

    def replace(self, **changes: float) -> "Parameters":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def scaled(self, factors: Mapping[str, float]) -> "Parameters":
        """A copy with each named field multiplied by its factor (validated again).

        The one way the toolkit perturbs parameters (plant-model mismatch, Monte-Carlo runs,
        the attribution's parameter sets): ``params.scaled({"m1": 1.1, "I2": 0.9})``.

        Raises:
            ParameterError: an unknown field name, a factor that is not a finite real number,
                or a scaled set that breaks a rule of :class:`Parameters`.
        """
        names = {f.name for f in dataclasses.fields(self)}
        changes = {}
        for name, factor in factors.items():
            if name not in names:
                raise ParameterError(f"no parameter {name!r} to scale; parameters are {sorted(names)}")
            try:
                value = float(factor)
            except (TypeError, ValueError):
                raise ParameterError(
                    f"scale factor of {name} must be a real number, got {factor!r}"
                ) from None
            if isinstance(factor, bool) or not math.isfinite(value):
                raise ParameterError(f"scale factor of {name} must be a finite real number, got {factor!r}")
            changes[name] = getattr(self, name) * value
        return self.replace(**changes)


def as_parameters(params: "Parameters | None", name: str = "params") -> Parameters:
    """``params``, or Table I (:meth:`Parameters.paper`) for ``None``.

    Raises :class:`~ppm_pin.errors.ArgumentTypeError` for anything else
    (e.g. the string ``"paper"``: pass ``Parameters.paper()`` or ``None``).
    """
    if params is None:
        return Parameters.paper()
    if not isinstance(params, Parameters):
        raise ArgumentTypeError(
            f"{name} must be None (Table I) or a Parameters (e.g. Parameters.paper().replace(mp=0.05)), "
            f"got {params!r} ({type(params).__name__})"
        )
    return params
