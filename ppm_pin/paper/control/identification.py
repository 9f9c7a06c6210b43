"""Which of the paper's unreported choices reproduce Table II? A seeded global search with refinement.

Table II gives four numbers for the manipulator: settling time of G into
+-10 um after the 70 ms profile, 34.4 ms (X) and 36.8 ms (Y), and end-point
accuracy 1.82 um (X) and 2.73 um (Y), measured with the laser displacement
system on G (Section IV). The paper leaves out the gains, how eq. (18) is
sampled, the delay and lag of the actuation, friction, mass mismatch, and the
measurement chain. This module searches over those choices
(:data:`DEFAULT_SPACE`, one :class:`Dimension` each) on the batched closed-form
plant and says which combinations reproduce the four numbers.

**Simulation of a candidate** (:func:`evaluate`): the closed loop of
:func:`~ppm_pin.control.simulation.simulate` (eq. (18) at 2 kHz with
:class:`~ppm_pin.control.controller.ComputedTorqueController`, zero-order
hold, RK4 at 20 kHz, 200 ms record) with, per run: gains (``Kp = wn^2``,
``Kd = 2 zeta wn``, ``Ki = ki_ratio Kd Kp``, Section III), actuation delay and
first-order actuator lag, plant masses and inertias times ``mass_scale``
(:class:`~ppm_pin.paper.symbolic.perturbed.PerturbedPlantModel`), :class:`~ppm_pin.control.plant.StribeckFriction`
(Coulomb ``F_c``, breakaway ``F_s = static_ratio F_c``, viscous ``b``; no
creep at rest), encoder read noise before the 0.2 um quantisation, the
derivative filter's cutoff; the categorical choices: the feed-forward
sampling, the derivative source, the derivative filter (low-pass or raw
backward difference) and the velocity in ``C`` per run, and per batch the
controller's model (validated derived model, or eqs. (8)-(14) as printed
with only the row convention undone, through an override). The recorded G (eq. (1)) is read by
a :class:`~ppm_pin.paper.control.rig.LaserSensor` (0.91 um steps, noise,
bandwidth, quantiser phase), and the settling time and end-point accuracy
of :mod:`~ppm_pin.control.metrics` are taken on the reading minus the
reading of the goal.

**Fit error** (:class:`Target`): each of the four numbers' difference from the
paper's in units of its printed precision (half a unit of the last digit:
0.05 ms, 0.005 um); a candidate *fits* when all four are within 1. Ranking
uses a smooth loss: settling differences in ms, accuracy differences in laser
steps (0.91 um), squared and summed (an unsettled axis counts 130 ms).
Optionally (:attr:`Target.shape`, a :class:`ShapeTarget`) the shapes of
Figs. 13-14 as Section V describes them are added as a secondary objective;
every evaluation records each axis' :class:`BandShape` either way.

**Search** (:func:`search`): a Latin hypercube (:class:`scipy.stats.qmc.LatinHypercube`) over the
real dimensions, with the categorical combinations stratified (each gets the same share), then
rounds of local refinement around the best candidates (Gaussian steps in the
unit cube, shrinking; at most a quarter of the refined candidates share a
categorical combination, so more than one basin is refined). The batches of runs are computed by
:func:`~ppm_pin.studies.backends.map_chunks`, the Monte-Carlo studies' backend (serial, local
``joblib`` processes or Dask: :attr:`SearchSettings.backend`, :attr:`SearchSettings.n_jobs`).
Seeded: the same seed gives the same samples and, since encoder and laser noise are drawn from the
seed and each batch's position as well (a batch carries its own seed), the same numbers on every
backend and any number of processes.

**Identifiability** (:func:`identifiability`): among the fits, how many
distinct explanations there are (categorical combinations and clusters in
the unit cube), which dimensions are pinned (the fits span a small part of
the searched range) and which pairs trade off (rank correlation among fits). Clusters are
single-linkage (:mod:`scipy.cluster.hierarchy`), ranks :func:`scipy.stats.rankdata`'s.

No I/O here: :mod:`ppm_pin.paper.reports.identification_report` writes the report.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ...control.controller import DEFAULT_DERIVATIVE_CUTOFF, ComputedTorqueController
from ...control.gains import PIDGains
from ...control.metrics import end_point_accuracy, settling_time
from ...control.plant import Plant, StribeckFriction
from ...control.sensing import Encoder
from ...control.simulation import simulate
from ...control.trajectory import JointTrajectory
from ...errors import OptionalDependencyError, ParameterError
from ..experiment import PAPER_EXPERIMENT, TABLE_II
from ..parameters import Parameters
from ..symbolic.perturbed import PERTURBED_PARAMETERS, PerturbedPlantModel
from .metrics import end_effector_path
from .rig import LASER_RESOLUTION, PAPER_FORCE_LIMIT, PAPER_PLANT_RATE, LaserSensor
from .trajectory import paper_move

__all__ = [
    "CATEGORICAL",
    "DEFAULT_SPACE",
    "ControllerApprovals",
    "IMPLAUSIBLE",
    "Candidate",
    "Dimension",
    "Evaluation",
    "FitCheck",
    "Identifiability",
    "SearchResult",
    "SearchSpace",
    "SearchSettings",
    "Target",
    "TABLE_II_TARGET",
    "evaluate",
    "identifiability",
    "plausibility",
    "search",
    "check_fits",
    "default_workers",
    "latin_hypercube",
    "BandShape",
    "FIG_13_14_SHAPE",
    "ShapeTarget",
]

_LASER_RECORD_STRIDE = 2
"""Plant steps per record of G (2 at 20 kHz: the laser is read at 10 kHz, 0.1 ms, the last digit of
Table II's settling times; at the 2 kHz control rate they could only fall on a 0.5 ms grid)."""

_UNSETTLED_MS = 130.0
"""Settling time [ms] charged to an axis that does not settle within the 200 ms record."""


# ------------------------------------------------------------------ space
@dataclasses.dataclass(frozen=True)
class Dimension:
    """One searched quantity, in the paper's units.

    Attributes:
        name: Identifier (also the key in :class:`Candidate`).
        low, high: Searched range (``low < high``), or the single value when fixed (``low == high``).
        unit: Unit text (``Hz``, ``ms``, ``um``, ``N``, ...).
        log: Sample uniformly in ``log`` (``low > 0``).
        step: Snap to multiples of ``step`` (e.g. the 0.05 ms plant step for delays), or 0.
        description: One line for reports.
    """

    name: str
    low: float
    high: float
    unit: str
    description: str
    log: bool = False
    step: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ParameterError(
                f"dimension {self.name!r}: need finite low <= high, got {self.low!r}, {self.high!r}"
            )
        if self.log and not self.low > 0.0:
            raise ParameterError(f"dimension {self.name!r}: a log dimension needs low > 0, got {self.low!r}")

    @property
    def fixed(self) -> bool:
        return self.low == self.high

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Values of unit-cube coordinates ``u`` in [0, 1]."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        if self.fixed:
            return np.full(u.shape, self.low)
        if self.log:
            x = self.low * (self.high / self.low) ** u
        else:
            x = self.low + (self.high - self.low) * u
        if self.step:
            x = np.clip(np.round(x / self.step) * self.step, self.low, self.high)
        return x

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """Unit-cube coordinates of values ``x``."""
        x = np.asarray(x, dtype=float)
        if self.fixed:
            return np.zeros(x.shape)
        if self.log:
            return np.log(x / self.low) / math.log(self.high / self.low)
        return (x - self.low) / (self.high - self.low)


CATEGORICAL: dict[str, tuple[str, ...]] = {
    "feedforward": ("period-mean", "sample"),
    "derivative_source": ("error", "measurement"),
    "derivative_filter": ("low-pass", "none"),
    "velocity_source": ("estimate", "profile"),
    "model": ("derived", "paper-convention"),
}
"""The categorical choices and their options (the first is the toolkit's default).

``feedforward``: desired acceleration of eq. (18) averaged over the hold or at
the sample; ``derivative_source``: the derivative term from the error or the
measured position; ``derivative_filter``: the backward difference through a
first-order low-pass (its cutoff is the real dimension ``derivative_cutoff_hz``)
or raw; ``velocity_source``: the velocity in ``C`` from the
estimate or the profile; ``model``: the validated derived model or the
printed eqs. (8)-(14) with only their row convention undone."""


@dataclasses.dataclass(frozen=True)
class SearchSpace:
    """Real dimensions and the allowed options of each categorical choice.

    Attributes:
        dimensions: The real dimensions (names must be those of :data:`DEFAULT_SPACE`).
        categorical: Allowed options per categorical choice (subsets of :data:`CATEGORICAL`).
    """

    dimensions: tuple[Dimension, ...]
    categorical: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=lambda: dict(CATEGORICAL))

    def __post_init__(self) -> None:
        names = [d.name for d in self.dimensions]
        known = {d.name for d in _DEFAULT_DIMENSIONS}
        unknown = sorted(set(names) - known)
        if unknown or len(set(names)) != len(names):
            raise ParameterError(f"dimensions must be distinct names from {sorted(known)}, got {names}")
        cat = {}
        for key, options in dict(self.categorical).items():
            if key not in CATEGORICAL:
                raise ParameterError(f"unknown categorical choice {key!r}; choose from {list(CATEGORICAL)}")
            options = tuple(options)
            bad = [o for o in options if o not in CATEGORICAL[key]]
            if bad or not options:
                raise ParameterError(
                    f"{key}: options must be a non-empty subset of {CATEGORICAL[key]}, got {options}"
                )
            cat[key] = options
        for key in CATEGORICAL:
            cat.setdefault(key, CATEGORICAL[key][:1])
        object.__setattr__(self, "categorical", cat)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dimensions)

    @property
    def free(self) -> tuple[Dimension, ...]:
        """The dimensions actually searched (not fixed)."""
        return tuple(d for d in self.dimensions if not d.fixed)

    def combos(self) -> list[dict[str, str]]:
        """Every combination of the allowed categorical options."""
        keys = list(self.categorical)
        return [dict(zip(keys, values)) for values in itertools.product(*(self.categorical[k] for k in keys))]

    def dimension(self, name: str) -> Dimension:
        for d in self.dimensions:
            if d.name == name:
                return d
        raise ParameterError(f"no dimension {name!r}; dimensions: {list(self.names)}")

    def replace(self, fixed: Mapping[str, float] | None = None, **categorical) -> "SearchSpace":
        """A copy with some dimensions fixed at a value and some categorical choices restricted."""
        fixed = dict(fixed or {})
        dims = []
        for d in self.dimensions:
            if d.name in fixed:
                v = float(fixed.pop(d.name))
                dims.append(dataclasses.replace(d, low=v, high=v))
            else:
                dims.append(d)
        if fixed:
            raise ParameterError(
                f"cannot fix unknown dimension(s) {sorted(fixed)}; dimensions: {list(self.names)}"
            )
        cat = dict(self.categorical)
        for key, options in categorical.items():
            cat[key] = (options,) if isinstance(options, str) else tuple(options)
        return SearchSpace(tuple(dims), cat)


_DEFAULT_DIMENSIONS = (
    Dimension(
        "wn_hz", 5.0, 80.0, "Hz", "natural frequency wn of Kp = wn^2, Kd = 2 zeta wn (Section III)", log=True
    ),
    Dimension("zeta", 0.3, 2.0, "-", "damping ratio zeta", log=True),
    Dimension("ki_ratio", 0.01, 0.95, "-", "Ki / (Kd Kp), < 1 by Routh-Hurwitz (Section III)", log=True),
    Dimension(
        "delay_ms",
        0.0,
        1.0,
        "ms",
        "actuation delay (whole 0.05 ms plant steps; 0.5 ms = one sample)",
        step=0.05,
    ),
    Dimension("lag_ms", 0.0, 1.0, "ms", "first-order actuator (current loop) time constant"),
    Dimension(
        "derivative_cutoff_hz",
        50.0,
        1000.0,
        "Hz",
        "cutoff of the low-pass on the backward difference (with derivative_filter=low-pass)",
        log=True,
    ),
    Dimension("mass_scale", 0.8, 1.3, "-", "plant masses and inertias / the controller model's (Table I)"),
    Dimension("coulomb_n", 0.0, 3.0, "N", "Coulomb friction F_c per slider"),
    Dimension("static_ratio", 1.0, 2.0, "-", "breakaway / Coulomb friction F_s / F_c (Stribeck, 1 mm/s)"),
    Dimension("viscous", 0.0, 20.0, "N s/m", "viscous friction b per slider"),
    Dimension("encoder_noise_um", 0.0, 0.3, "um", "encoder read noise (std) before the 0.2 um quantisation"),
    Dimension("laser_noise_um", 0.0, 0.5, "um", "laser read noise (std) before its 0.91 um quantisation"),
    Dimension("laser_bandwidth_hz", 100.0, 1e4, "Hz", "laser sensor bandwidth (first-order)", log=True),
    Dimension("laser_phase", 0.0, 1.0, "step", "where the laser quantiser's steps fall relative to the goal"),
)

DEFAULT_SPACE = SearchSpace(_DEFAULT_DIMENSIONS, dict(CATEGORICAL))
"""Every dimension of :data:`_DEFAULT_DIMENSIONS` and every categorical option."""


# ------------------------------------------------------------------ target
_APPROACH_SIDES = ("any", "short", "beyond")
"""How G enters the band, per axis: ``short`` of the goal (it has not yet arrived: no overshoot),
``beyond`` it (it overshot and comes back), or ``any`` (not constrained)."""

_SIDE_CODE = {"short": -1, "beyond": 1}


_BAND_CHATTER_MS = 1.0
"""A reading that leaves the band for less than this [ms] and comes back (laser noise at the band's
edge) has not left it, for :class:`BandShape`'s count of entries (a figure at the paper's scale
would not show it)."""


@dataclasses.dataclass(frozen=True)
class BandShape:
    """How the laser reading of G enters the +-10 um band after the 70 ms profile, per axis ``(n, 2)``.

    Attributes:
        first_entry_ms: Time after 70 ms of the first record inside the band [ms] (0: inside at
            70 ms; inf: never inside). Equal to the settling time when the reading enters once and stays.
        entries: Number of entries into the band after 70 ms (0 when inside from 70 ms on); an exit
            shorter than :data:`_BAND_CHATTER_MS` does not count.
        approach: Side of the goal of the last reading outside the band, along the axis' move:
            -1 short of the goal (no overshoot), +1 beyond it (overshoot), 0 never outside.
    """

    first_entry_ms: np.ndarray
    entries: np.ndarray
    approach: np.ndarray

    @staticmethod
    def of(t: np.ndarray, error: np.ndarray, direction: np.ndarray) -> "BandShape":
        """From records ``t`` (K,) [s] and errors ``(n, 2, K)`` [m] (reading minus goal reading),
        ``direction`` ``(2,)`` the sign of the move along X and Y."""
        band = PAPER_EXPERIMENT.accuracy_band
        i0 = int(np.searchsorted(t, PAPER_EXPERIMENT.duration - 1e-12))
        e = error[..., i0:]
        inside = np.abs(e) <= band
        tt = (t[i0:] - PAPER_EXPERIMENT.duration) * 1e3
        any_in = inside.any(axis=-1)
        first = np.where(any_in, tt[np.argmax(inside, axis=-1)], np.inf)
        # an exit shorter than _BAND_CHATTER_MS between two readings inside (noise dithering at the
        # band's edge) does not count as leaving the band
        k = inside.shape[-1]
        idx = np.arange(k)
        last_in = np.maximum.accumulate(np.where(inside, idx, -1), axis=-1)
        next_in = np.flip(np.minimum.accumulate(np.flip(np.where(inside, idx, k), axis=-1), axis=-1), axis=-1)
        dt_ms = (t[1] - t[0]) * 1e3 if len(t) > 1 else 1.0
        short_gap = (last_in >= 0) & (next_in < k) & ((next_in - last_in - 1) * dt_ms < _BAND_CHATTER_MS)
        held = inside | short_gap
        entries = np.sum(held[..., 1:] & ~held[..., :-1], axis=-1)
        outside = ~inside
        any_out = outside.any(axis=-1)
        last_out = outside.shape[-1] - 1 - np.argmax(outside[..., ::-1], axis=-1)
        e_last = np.take_along_axis(e, last_out[..., None], axis=-1)[..., 0]
        side = np.sign(e_last) * np.asarray(direction)[None, :]
        return BandShape(first, entries.astype(int), np.where(any_out, side, 0).astype(int))

    def take(self, idx) -> "BandShape":
        return BandShape(self.first_entry_ms[idx], self.entries[idx], self.approach[idx])

    @staticmethod
    def concatenate(parts: Sequence["BandShape"]) -> "BandShape":
        return BandShape(
            np.concatenate([p.first_entry_ms for p in parts]),
            np.concatenate([p.entries for p in parts]),
            np.concatenate([p.approach for p in parts]),
        )

    @staticmethod
    def empty(n: int) -> "BandShape":
        return BandShape(np.full((n, 2), np.inf), np.zeros((n, 2), dtype=int), np.zeros((n, 2), dtype=int))


@dataclasses.dataclass(frozen=True)
class ShapeTarget:
    """The shapes of Figs. 13-14 as Section V describes them: an optional secondary objective.

    Section V says only that each figure shows the laser reading of G "over an
    interval covering the end of motion profile (dotted vertical line
    corresponds to t = 70 ms) and the time when the position accuracy falls
    within +-10 um (solid vertical line)". Read literally: the reading is
    outside the band at 70 ms and *falls within* it once, at the settling
    time (one solid line, no earlier visit to the band). The text does not
    say from which side G enters (short of the goal or after overshooting
    it): :attr:`approach` leaves it free unless set.

    :meth:`loss` adds, per axis, ``(settling - first entry)^2`` [ms^2]
    (zero for a single entry at the settling time; an axis inside the band
    at 70 ms or leaving it again after a first entry pays the time between)
    and, where :attr:`approach` names a side and the axis enters from the
    other, ``side_penalty_ms^2``.

    Attributes:
        approach: Required side per axis ``(x, y)``, each one of :data:`_APPROACH_SIDES`.
        side_penalty_ms: Penalty of a wrong side, as a settling miss of this many ms.
    """

    approach: tuple[str, str] = ("any", "any")
    side_penalty_ms: float = 10.0

    def __post_init__(self) -> None:
        sides = tuple(self.approach)
        if len(sides) != 2 or any(a not in _APPROACH_SIDES for a in sides):
            raise ParameterError(f"approach must be two of {_APPROACH_SIDES} (X, Y), got {self.approach!r}")
        object.__setattr__(self, "approach", sides)
        if not (math.isfinite(self.side_penalty_ms) and self.side_penalty_ms >= 0.0):
            raise ParameterError(f"side_penalty_ms must be finite and >= 0, got {self.side_penalty_ms!r}")

    def matches(self, settling_ms: np.ndarray, shape: BandShape) -> np.ndarray:
        """``(n, 2)`` True where an axis has the described shape: outside at 70 ms, one entry into the band
        at the settling time, from the required side."""
        ok = np.isfinite(settling_ms) & (shape.entries == 1) & (shape.first_entry_ms > 0.0)
        for i, side in enumerate(self.approach):
            if side != "any":
                ok[:, i] &= shape.approach[:, i] == _SIDE_CODE[side]
        return ok

    def loss(self, settling_ms: np.ndarray, shape: BandShape) -> np.ndarray:
        """Secondary loss ``(n,)`` [ms^2] (see the class docstring); an unsettled axis adds nothing here
        (the primary loss already charges it)."""
        ts = np.where(np.isfinite(settling_ms), settling_ms, 0.0)
        first = np.where(np.isfinite(shape.first_entry_ms), shape.first_entry_ms, ts)
        out = np.sum((ts - np.minimum(first, ts)) ** 2, axis=-1)
        for i, side in enumerate(self.approach):
            if side != "any":
                wrong = shape.approach[:, i] == -_SIDE_CODE[side]
                out = out + np.where(wrong, self.side_penalty_ms**2, 0.0)
        return out

    def to_dict(self) -> dict:
        return {"approach": list(self.approach), "side_penalty_ms": self.side_penalty_ms}


FIG_13_14_SHAPE = ShapeTarget()
"""Figs. 13-14 as the text describes them: out of the band at 70 ms, one entry at the settling time,
either side."""


@dataclasses.dataclass(frozen=True)
class Target:
    """The four numbers to reproduce and their printed precision.

    Attributes:
        settling_ms: ``(x, y)`` settling times [ms].
        accuracy_um: ``(x, y)`` end-point accuracies [um].
        settling_precision_ms: Half a unit of the printed last digit [ms] (0.05).
        accuracy_precision_um: Same for the accuracies [um] (0.005).
        label: Where the numbers come from.
    """

    settling_ms: tuple[float, float]
    accuracy_um: tuple[float, float]
    settling_precision_ms: float = 0.05
    accuracy_precision_um: float = 0.005
    label: str = "Table II"
    shape: "ShapeTarget | None" = None

    def __post_init__(self) -> None:
        if self.shape is not None and not isinstance(self.shape, ShapeTarget):
            raise ParameterError(f"shape must be None or a ShapeTarget, got {self.shape!r}")
        values = (
            *self.settling_ms,
            *self.accuracy_um,
            self.settling_precision_ms,
            self.accuracy_precision_um,
        )
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise ParameterError(f"target numbers must be finite and >= 0, got {values}")
        if not (self.settling_precision_ms > 0 and self.accuracy_precision_um > 0):
            raise ParameterError("target precisions must be > 0")

    def residuals(self, settling_ms: np.ndarray, accuracy_um: np.ndarray) -> np.ndarray:
        """``(n, 4)`` differences in printed-precision units: settling X, Y, accuracy X, Y (inf = unsettled)."""
        ts = np.where(np.isfinite(settling_ms), settling_ms, np.inf)
        r_ts = (ts - np.asarray(self.settling_ms)) / self.settling_precision_ms
        r_acc = (accuracy_um - np.asarray(self.accuracy_um)) / self.accuracy_precision_um
        return np.concatenate([r_ts, r_acc], axis=-1)

    def loss(
        self, settling_ms: np.ndarray, accuracy_um: np.ndarray, step_um: float, shape=None
    ) -> np.ndarray:
        """Ranking loss ``(n,)``: settling in ms and accuracy in sensor steps, squared and summed.

        With a :attr:`shape` target and the candidates' ``shape`` (:class:`BandShape`), its
        :meth:`ShapeTarget.loss` is added.
        """
        ts = np.where(np.isfinite(settling_ms), settling_ms, _UNSETTLED_MS)
        d_ts = ts - np.asarray(self.settling_ms)
        d_acc = (accuracy_um - np.asarray(self.accuracy_um)) / step_um
        out = np.sum(d_ts**2, axis=-1) + np.sum(d_acc**2, axis=-1)
        if self.shape is not None and shape is not None:
            out = out + self.shape.loss(settling_ms, shape)
        return out

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["shape"] = None if self.shape is None else self.shape.to_dict()
        return d


_T2 = TABLE_II["Planar manipulator"]
TABLE_II_TARGET = Target(
    settling_ms=(_T2["settling_time_x_ms"], _T2["settling_time_y_ms"]),
    accuracy_um=(_T2["accuracy_x_um"], _T2["accuracy_y_um"]),
)
"""Table II, planar manipulator: 34.4 / 36.8 ms, 1.82 / 2.73 um."""


# -------------------------------------------------------------- candidates
@dataclasses.dataclass(frozen=True)
class Candidate:
    """One configuration: real values (paper units) and categorical choices."""

    values: Mapping[str, float]
    choices: Mapping[str, str]

    def to_dict(self) -> dict:
        return {**{k: float(v) for k, v in self.values.items()}, **dict(self.choices)}


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Outcomes of a batch of candidates (paper units), rows aligned with the inputs.

    Attributes:
        values: ``name -> (n,)`` real values [paper units].
        choices: ``name -> (n,)`` categorical options (object arrays).
        settling_ms: ``(n, 2)`` settling of the laser reading of G, X and Y [ms] (inf = not settled).
        accuracy_um: ``(n, 2)`` end-point accuracy X and Y [um].
        peak_force_n: ``(n,)`` largest ``|F|`` on the sliders [N].
        saturated: ``(n,)`` True where an actuator reached the force limit.
        failed: ``(n,)`` text of a failure ("" when the run completed).
        shape: How each axis' laser reading enters the band (:class:`BandShape`).
    """

    values: Mapping[str, np.ndarray]
    choices: Mapping[str, np.ndarray]
    settling_ms: np.ndarray
    accuracy_um: np.ndarray
    peak_force_n: np.ndarray
    saturated: np.ndarray
    failed: np.ndarray
    shape: BandShape

    def __len__(self) -> int:
        return self.settling_ms.shape[0]

    def candidate(self, i: int) -> Candidate:
        return Candidate(
            {k: float(v[i]) for k, v in self.values.items()}, {k: str(v[i]) for k, v in self.choices.items()}
        )

    def take(self, idx) -> "Evaluation":
        idx = np.asarray(idx)
        return Evaluation(
            {k: v[idx] for k, v in self.values.items()},
            {k: v[idx] for k, v in self.choices.items()},
            self.settling_ms[idx],
            self.accuracy_um[idx],
            self.peak_force_n[idx],
            self.saturated[idx],
            self.failed[idx],
            self.shape.take(idx),
        )

    @staticmethod
    def concatenate(parts: Sequence["Evaluation"]) -> "Evaluation":
        first = parts[0]
        return Evaluation(
            {k: np.concatenate([p.values[k] for p in parts]) for k in first.values},
            {k: np.concatenate([p.choices[k] for p in parts]) for k in first.choices},
            np.concatenate([p.settling_ms for p in parts]),
            np.concatenate([p.accuracy_um for p in parts]),
            np.concatenate([p.peak_force_n for p in parts]),
            np.concatenate([p.saturated for p in parts]),
            np.concatenate([p.failed for p in parts]),
            BandShape.concatenate([p.shape for p in parts]),
        )


def _full_values(space: SearchSpace, values: Mapping[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """Every default dimension's value per run: searched ones from ``values``, others at their neutral value."""
    neutral = {
        "wn_hz": 50.0,
        "zeta": 1.0,
        "ki_ratio": 0.1,
        "delay_ms": 0.0,
        "lag_ms": 0.0,
        "derivative_cutoff_hz": DEFAULT_DERIVATIVE_CUTOFF / (2.0 * math.pi),
        "mass_scale": 1.0,
        "coulomb_n": 0.0,
        "static_ratio": 1.0,
        "viscous": 0.0,
        "encoder_noise_um": 0.0,
        "laser_noise_um": 0.0,
        "laser_bandwidth_hz": math.inf,
        "laser_phase": 0.0,
    }
    out = {}
    for name, default in neutral.items():
        v = values.get(name)
        out[name] = (
            np.full(n, default) if v is None else np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
        )
    return out


def _laser_errors(t, G, G_d, values, rows, seed) -> np.ndarray:
    """Laser reading of G minus the reading of the desired path, ``(n, 2, K)`` [m], per-run sensor settings."""
    err = np.empty((len(rows), 2, len(t)))
    rng = np.random.default_rng(seed)
    for j, i in enumerate(rows):
        bw = values["laser_bandwidth_hz"][i]
        sensor = LaserSensor(
            noise_std=values["laser_noise_um"][i] * 1e-6,
            bandwidth=None if not math.isfinite(bw) else float(bw),
            phase=float(values["laser_phase"][i]) % 1.0,
        )
        reading = sensor.measure(t, G[j].T, rng)  # (2, K)
        err[j] = reading - sensor.quantise(G_d.T)
    return err


def _simulate_candidate(
    approval,
    choices: Mapping[str, Any],
    values: Mapping[str, np.ndarray],
    *,
    params: Parameters,
    trajectory: JointTrajectory,
    horizon: float = 0.2,
    seed: int = 0,
    plant_model=None,
    force_limit: float = PAPER_FORCE_LIMIT,
    record: str = "state",
    record_stride: int = _LASER_RECORD_STRIDE,
):
    """Simulate runs sharing a controller model; returns the :class:`SimulationResult`.

    ``choices`` holds each categorical option, as one string or (every one but
    ``model``) one per run.

    ``values`` holds every real dimension per run (``(n,)`` each, paper units).
    ``plant_model`` defaults to :class:`~ppm_pin.paper.symbolic.perturbed.PerturbedPlantModel` (batched, masses
    and inertias times ``mass_scale``); pass another model (e.g. a
    :class:`~ppm_pin.ReferenceModel` of scaled parameters, one run) to check it.
    """
    n = len(values["wn_hz"])
    wn = 2.0 * math.pi * values["wn_hz"]
    gains = PIDGains(
        kp=np.repeat((wn**2)[:, None], 2, axis=1),
        kd=np.repeat((2.0 * values["zeta"] * wn)[:, None], 2, axis=1),
        ki=np.repeat((values["ki_ratio"] * 2.0 * values["zeta"] * wn**3)[:, None], 2, axis=1),
    )
    # per-run cutoffs [rad/s]; an infinite one is the raw backward difference (derivative_filter=none)
    unfiltered = np.broadcast_to(np.asarray(choices["derivative_filter"], dtype=object) == "none", (n,))
    cutoff = np.where(unfiltered, math.inf, 2.0 * math.pi * values["derivative_cutoff_hz"])
    controller = ComputedTorqueController(
        approval,
        gains=gains,
        rate=PAPER_EXPERIMENT.control_rate,
        force_limit=force_limit,
        derivative_cutoff=cutoff,
        feedforward=choices["feedforward"],
        derivative_source=choices["derivative_source"],
        velocity_source=choices["velocity_source"],
    )
    if plant_model is None:
        factors = np.ones((n, len(PERTURBED_PARAMETERS)))
        for k, name in enumerate(PERTURBED_PARAMETERS):
            if name not in ("r2", "r4"):  # masses and inertias scale; COM offsets are geometry
                factors[:, k] = values["mass_scale"]
        plant_model = PerturbedPlantModel(params, factors)
    fc = np.repeat(values["coulomb_n"][:, None], 2, axis=1)
    friction = StribeckFriction(
        coulomb=fc,
        static=fc * np.repeat(values["static_ratio"][:, None], 2, axis=1),
        viscous=np.repeat(values["viscous"][:, None], 2, axis=1),
    )
    encoder = Encoder(
        resolution=PAPER_EXPERIMENT.encoder_resolution, noise_std=values["encoder_noise_um"] * 1e-6
    )
    return simulate(
        trajectory,
        controller,
        Plant(plant_model, friction=friction),
        horizon=horizon,
        plant_rate=PAPER_PLANT_RATE,
        encoder=encoder,
        n_runs=n,
        seed=seed,
        record=record,
        record_stride=record_stride,
        on_error="truncate",
        delay=values["delay_ms"] * 1e-3,
        actuator_time_constant=values["lag_ms"] * 1e-3,
    )


def _table_ii_numbers(
    result, values, params: Parameters, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Settling [ms] ``(n, 2)``, accuracy [um] ``(n, 2)`` of the laser reading, peak force [N] ``(n,)``."""
    return _outcomes(result, values, params, seed)[:3]


def _outcomes(result, values, params: Parameters, seed: int):
    """:func:`_table_ii_numbers` and the :class:`BandShape` of the same laser readings."""
    n = result.q.shape[0]
    G = end_effector_path(result.q, params)
    G_d = end_effector_path(result.q_des, params)
    err = _laser_errors(result.t, G, G_d, values, range(n), seed)
    band = PAPER_EXPERIMENT.accuracy_band
    ts = np.asarray(settling_time(result.t, err, result.trajectory.duration, band)).reshape(n, 2) * 1e3
    acc = np.asarray(end_point_accuracy(result.t, err)).reshape(n, 2) * 1e6
    peak = np.max(np.abs(result.tau_applied), axis=(1, 2))
    shape = BandShape.of(result.t, err, np.sign(G_d[-1] - G_d[0]))
    return ts, acc, peak, shape


class ControllerApprovals:
    """The controller models of :data:`CATEGORICAL` ``model``, built, validated and cleared once each.

    ``approvals(key)`` returns the :class:`~ppm_pin.validation.gate.ModelApproval` of
    :func:`~ppm_pin.paper.control.study.controller_models` (the printed model through an override);
    ``known`` holds approvals already made (``key -> ModelApproval``), used as they are.
    """

    def __init__(
        self,
        params: Parameters,
        progress: Callable[[str], None] | None = None,
        n_states: int | None = None,
        known: Mapping[str, object] | None = None,
    ) -> None:
        self.params = params
        self._cache: dict[str, object] = dict(known or {})
        self._progress = progress
        self._n_states = n_states

    def __call__(self, key: str):
        if key not in self._cache:
            from .study import controller_models

            self._cache[key] = controller_models(
                [key], self.params, n_states=self._n_states, progress=self._progress
            )[0].approval
        return self._cache[key]


@dataclasses.dataclass(frozen=True)
class _Batch:
    """One batch of :func:`evaluate`: everything a process needs to simulate it (picklable).

    Attributes:
        rows: The batch's rows in the evaluation.
        model_key: Its controller model (:data:`CATEGORICAL` ``model``).
        seed: Seeds its encoder and laser noise (from the evaluation's seed and the batch's position).
        clearance: The model and how it was cleared (:class:`_Clearance`).
        values: ``name -> (k,)`` every real dimension of the batch's runs.
        choices: ``name -> (k,)`` every categorical choice but ``model`` of the batch's runs.
        params, trajectory, horizon: The experiment.
    """

    rows: np.ndarray
    model_key: str
    seed: int
    clearance: _Clearance
    values: dict[str, np.ndarray]
    choices: dict[str, np.ndarray]
    params: Parameters
    trajectory: JointTrajectory
    horizon: float


@dataclasses.dataclass(frozen=True)
class _ModelRecipe:
    """How a batch's process rebuilds a closed-form controller model (which does not pickle: its
    compiled route does not survive it): class, parameters, settings, and the row convention it is
    seen through (:class:`~ppm_pin.paper.models.convention.ConventionAdapted`), if any."""

    cls: type
    params: Parameters
    check_range: bool
    settings: tuple[tuple[str, Any], ...] = ()
    signs: tuple[int, int] | None = None
    order: tuple[int, int] = (0, 1)
    adapted_name: str = ""

    @staticmethod
    def of(model) -> "_ModelRecipe | None":
        """The recipe of ``model``, or None for a model of another kind (it then travels as it is)."""
        from ..models.convention import ConventionAdapted
        from ..symbolic.numeric import SymbolicModel

        if isinstance(model, ConventionAdapted):
            inner = _ModelRecipe.of(model.model)
            if inner is None or inner.signs is not None:
                return None
            signs, order = model.convention.signs, model.convention.order
            return dataclasses.replace(
                inner,
                signs=(int(signs[0]), int(signs[1])),
                order=(int(order[0]), int(order[1])),
                adapted_name=model.name,
            )
        if isinstance(model, SymbolicModel):
            own = tuple(
                (k, model.__dict__[k]) for k in ("name", "use_compiled", "block_size") if k in model.__dict__
            )
            return _ModelRecipe(type(model), model.params, model.check_range, own)
        return None

    def build(self):
        model = self.cls(self.params, self.check_range)
        for name, value in self.settings:
            setattr(model, name, value)
        if self.signs is None:
            return model
        from ..models.convention import ConventionAdapted
        from ..validation.conventions import RowConvention

        return ConventionAdapted(model, RowConvention(self.signs, self.order), name=self.adapted_name)


@dataclasses.dataclass(frozen=True)
class _Clearance:
    """A controller model's approval as a batch carries it: the recipe of its model and how it was
    cleared (an :class:`~ppm_pin.validation.gate.ApprovalRecord`), rebuilt and cleared the same way
    wherever the batch runs (:meth:`ModelApproval.from_record`, as the Monte-Carlo studies do); a
    model without a recipe travels as its approval (``approval``)."""

    recipe: _ModelRecipe | None
    record: Any = None
    approval: Any = None

    @staticmethod
    def of(approval) -> "_Clearance":
        from ...validation.gate import ModelApproval

        recipe = _ModelRecipe.of(approval.model) if isinstance(approval, ModelApproval) else None
        if recipe is None:
            return _Clearance(None, approval=approval)
        return _Clearance(recipe, record=approval.record())

    def approval_here(self):
        """The approval in this process."""
        if self.recipe is None:
            return self.approval
        from ...validation.gate import ModelApproval

        return ModelApproval.from_record(self.recipe.build(), self.record)


def _simulate_rows(local: np.ndarray, chunk_seed: int, batch: _Batch, approval) -> dict:
    """Simulate the runs ``local`` (indices into ``batch``) together; a batch that stops early is
    split in halves until the failing runs are alone (their halves' seeds: ``chunk_seed`` + offset)."""
    sub = {k: v[local] for k, v in batch.values.items()}
    per_run: dict[str, Any] = {k: v[local] for k, v in batch.choices.items()}
    per_run["model"] = batch.model_key
    result = _simulate_candidate(
        approval,
        per_run,
        sub,
        params=batch.params,
        trajectory=batch.trajectory,
        horizon=batch.horizon,
        seed=chunk_seed,
    )
    if not result.completed:
        if len(local) == 1:
            return {"rows": local, "failed": result.failure}
        half = len(local) // 2
        a = _simulate_rows(local[:half], chunk_seed, batch, approval)
        b = _simulate_rows(local[half:], chunk_seed + half, batch, approval)
        return {"parts": [a, b]}
    ts, acc, peak, shape = _outcomes(result, sub, batch.params, chunk_seed + 1)
    return {"rows": local, "ts": ts, "acc": acc, "peak": peak, "shape": shape}


def _simulate_batch(batch: _Batch) -> dict:
    """A worker's job (:func:`~ppm_pin.studies.backends.map_chunks`): the outcomes of one batch's runs,
    aligned with ``batch.rows``."""
    k = len(batch.rows)
    out: dict[str, Any] = {
        "ts": np.full((k, 2), np.inf),
        "acc": np.full((k, 2), np.inf),
        "peak": np.full(k, np.nan),
        "failed": np.full(k, "", dtype=object),
        "shape": BandShape.empty(k),
    }

    def store(part: dict) -> None:
        for p in part.get("parts", ()):
            store(p)
        if "parts" in part:
            return
        rows = part["rows"]
        if "failed" in part:
            out["failed"][rows] = part["failed"]
            return
        out["ts"][rows], out["acc"][rows], out["peak"][rows] = part["ts"], part["acc"], part["peak"]
        for name in ("first_entry_ms", "entries", "approach"):
            getattr(out["shape"], name)[rows] = getattr(part["shape"], name)

    store(_simulate_rows(np.arange(k), batch.seed, batch, batch.clearance.approval_here()))
    return out


def default_workers() -> int:
    """Processes of :func:`search` by default: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def _check_jobs(name: str, value, low: int = 1) -> None:
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise ParameterError(f"{name} must be None or an integer >= {low}, got {value!r}")


def _resolve_jobs(n_jobs, workers, default: int) -> int:
    """``n_jobs``, or ``workers`` (its old name), or ``default``; both given must agree."""
    _check_jobs("n_jobs", n_jobs)
    _check_jobs("workers", workers)
    if n_jobs is not None and workers is not None and int(n_jobs) != int(workers):
        raise ParameterError(
            f"workers is the old name of n_jobs: give one, got n_jobs={n_jobs}, workers={workers}"
        )
    chosen = n_jobs if n_jobs is not None else workers
    return default if chosen is None else int(chosen)


def _check_backend(backend, address) -> None:
    from ...studies.backends import BACKENDS

    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if address is not None and (backend != "dask" or not isinstance(address, str) or not address.strip()):
        raise ParameterError(
            f"address is a Dask scheduler address for backend 'dask', got {address!r} ({backend})"
        )


def evaluate(
    values: Mapping[str, np.ndarray],
    choices: Mapping[str, np.ndarray],
    *,
    space: SearchSpace = DEFAULT_SPACE,
    params: Parameters | None = None,
    approvals=None,
    seed: int = 0,
    chunk: int = 2000,
    horizon: float = 0.2,
    progress: Callable[[int], None] | None = None,
    backend: str = "joblib",
    n_jobs: int | None = None,
    client=None,
    address: str | None = None,
    workers: int | None = None,
) -> Evaluation:
    """Simulate candidates, batched per controller model, ``chunk`` runs at a time.

    Every other choice (feed-forward, derivative source and filter cutoff, velocity in ``C``) and
    every real dimension varies per run inside a batch. The batches are independent: they run on
    ``backend`` through :func:`~ppm_pin.studies.backends.map_chunks`, each carrying its runs, its
    seed and its controller model. Batch boundaries and seeds depend on ``seed`` and ``chunk``
    only, so the numbers are the same on every backend and for any ``n_jobs``.

    Args:
        values: ``name -> (n,)`` real values [paper units] (missing dimensions take neutral values:
            no delay, lag, friction, noise or mismatch; 50 Hz, zeta 1, Ki/(Kd Kp) 0.1, a 250 Hz
            derivative filter; ideal laser bandwidth).
        choices: ``name -> (n,)`` categorical options (missing: the toolkit's default).
        seed: Seeds the encoder and laser noise (each batch from ``seed`` and its position).
        chunk: Largest batch [runs]. A batch's fixed cost (the Python work of its 16 000 RK4
            stages) is several seconds, so few large batches are cheaper than many small ones.
        progress: Called with the number of runs just finished.
        backend: ``serial``, ``joblib`` (local ``loky`` processes) or ``dask``
            (:func:`~ppm_pin.studies.backends.map_chunks`).
        n_jobs: Processes (``joblib``; a local Dask cluster's workers); default 1 (with ``joblib``:
            this process, as ``serial``).
        client: A ``dask.distributed.Client`` (``dask`` only).
        address: A Dask scheduler address (``dask`` only).
        workers: The old name of ``n_jobs`` (kept; give one of the two).
    """
    n_jobs = _resolve_jobs(n_jobs, workers, default=1)
    _check_backend(backend, address)
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ParameterError(f"chunk must be an integer >= 1, got {chunk!r}")
    p = Parameters.paper() if params is None else params
    n = len(next(iter(values.values())))
    vals = _full_values(space, values, n)
    ch = {k: np.asarray(choices.get(k, np.full(n, CATEGORICAL[k][0])), dtype=object) for k in CATEGORICAL}
    approvals = ControllerApprovals(p) if approvals is None else approvals
    trajectory = paper_move(p)
    # batches split by the controller model; every other choice varies per run inside a batch
    batches = []
    for g, key in enumerate(sorted(set(ch["model"].tolist()))):
        rows_all = np.flatnonzero(ch["model"] == key)
        clearance = _Clearance.of(approvals(key))  # built (and validated) here, once, for every batch
        for start in range(0, len(rows_all), chunk):
            rows = rows_all[start : start + chunk]
            batches.append(
                _Batch(
                    rows=rows,
                    model_key=key,
                    seed=seed + 7919 * g + start,
                    clearance=clearance,
                    values={k: v[rows] for k, v in vals.items()},
                    choices={k: ch[k][rows] for k in CATEGORICAL if k != "model"},
                    params=p,
                    trajectory=trajectory,
                    horizon=horizon,
                )
            )
    # largest batches first, so the last ones to finish are short (results are stored by rows)
    batches.sort(key=lambda b: -len(b.rows))
    sizes = [len(b.rows) for b in batches]

    def tick(done: int, _total: int) -> None:
        if progress is not None:
            # serial and joblib finish in order (exact); dask may credit another batch's size (same sum)
            progress(sizes[done - 1])

    from ...studies.backends import map_chunks

    outs = map_chunks(
        _simulate_batch,
        batches,
        backend=backend,
        n_jobs=n_jobs,
        client=client,
        address=address,
        progress=tick,
    )
    ts = np.full((n, 2), np.inf)
    acc = np.full((n, 2), np.inf)
    peak = np.full(n, np.nan)
    failed = np.full(n, "", dtype=object)
    shape = BandShape.empty(n)
    for batch, out in zip(batches, outs):
        rows = batch.rows
        ts[rows], acc[rows], peak[rows], failed[rows] = out["ts"], out["acc"], out["peak"], out["failed"]
        shape.first_entry_ms[rows] = out["shape"].first_entry_ms
        shape.entries[rows] = out["shape"].entries
        shape.approach[rows] = out["shape"].approach
    saturated = peak >= PAPER_FORCE_LIMIT * (1.0 - 1e-9)
    return Evaluation(vals, ch, ts, acc, peak, saturated, failed, shape)


# --------------------------------------------------------------- search
@dataclasses.dataclass(frozen=True)
class SearchSettings:
    """Cost and seed of :func:`search`.

    Attributes:
        n_global: Latin-hypercube samples (shared among the categorical combinations).
        n_rounds: Local refinement rounds.
        n_elite: Best candidates refined each round.
        n_children: New candidates per elite per round.
        step: Initial refinement step in the unit cube (halved each round).
        seed: Seed of every draw.
        chunk: Largest batch of runs simulated together (see :func:`evaluate`).
        backend: Where the batches run (:func:`~ppm_pin.studies.backends.map_chunks`): ``serial``
            (this process), ``joblib`` (local ``loky`` processes) or ``dask``.
        n_jobs: Processes (``joblib``; a local Dask cluster's workers); None: ``workers`` if set,
            else :func:`default_workers`.
        address: A Dask scheduler address (``tcp://host:8786``; ``dask`` only, default a local
            cluster started for the search).
        workers: The old name of ``n_jobs`` (0: unset); kept, give one of the two.

    The numbers depend on none of ``backend``, ``n_jobs``, ``address`` and ``workers``: batch
    boundaries and seeds come from ``seed`` and ``chunk`` only.
    """

    n_global: int = 3200
    n_rounds: int = 3
    n_elite: int = 16
    n_children: int = 40
    step: float = 0.08
    seed: int = 0
    chunk: int = 2000
    workers: int = 0
    backend: str = "joblib"
    n_jobs: int | None = None
    address: str | None = None

    def __post_init__(self) -> None:
        for name in ("n_global", "n_elite", "n_children", "chunk"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"{name} must be an integer >= 1, got {v!r}")
        if (
            isinstance(self.workers, bool)
            or not isinstance(self.workers, (int, np.integer))
            or self.workers < 0
        ):
            raise ParameterError(f"workers must be an integer >= 0 (0 = one per CPU), got {self.workers!r}")
        _resolve_jobs(self.n_jobs, self.workers or None, default=1)
        _check_backend(self.backend, self.address)
        if (
            isinstance(self.n_rounds, bool)
            or not isinstance(self.n_rounds, (int, np.integer))
            or self.n_rounds < 0
        ):
            raise ParameterError(f"n_rounds must be an integer >= 0, got {self.n_rounds!r}")
        if not (math.isfinite(self.step) and 0.0 < self.step <= 0.5):
            raise ParameterError(f"step must lie in (0, 0.5] (unit cube), got {self.step!r}")

    @property
    def jobs(self) -> int:
        """The processes the batches run in: ``n_jobs``, else ``workers``, else :func:`default_workers`."""
        return _resolve_jobs(self.n_jobs, self.workers or None, default=default_workers())

    @property
    def n_runs(self) -> int:
        """Closed-loop runs the search simulates."""
        return self.n_global + self.n_rounds * self.n_elite * self.n_children


@dataclasses.dataclass(frozen=True)
class SearchResult:
    """All evaluated candidates of :func:`search`, with fit errors.

    Attributes:
        space, target, settings: What was searched.
        evaluation: Every candidate's outcomes.
        unit: ``(n, n_free)`` unit-cube coordinates of the free dimensions.
        residuals: ``(n, 4)`` fit errors in printed-precision units (settling X, Y; accuracy X, Y).
        loss: ``(n,)`` ranking loss (smaller is better).
        stage: ``(n,)`` 0 = global sample, k = refinement round k.
        seconds: Wall time [s].
    """

    space: SearchSpace
    target: Target
    settings: SearchSettings
    evaluation: Evaluation
    unit: np.ndarray
    residuals: np.ndarray
    loss: np.ndarray
    stage: np.ndarray
    seconds: float

    @property
    def fit_error(self) -> np.ndarray:
        """``max |residual|`` per candidate (<= 1: all four numbers within printed precision)."""
        return np.max(np.abs(self.residuals), axis=1)

    def fits(self, axes: str = "xy", tolerance: float = 1.0) -> np.ndarray:
        """Indices of candidates whose numbers on ``axes`` ("x", "y", "xy") are within ``tolerance`` units."""
        cols = [i for i, a in enumerate("xy") if a in axes]
        cols = cols + [c + 2 for c in cols]
        ok = np.all(np.abs(self.residuals[:, cols]) <= tolerance, axis=1)
        return np.flatnonzero(ok & (self.evaluation.failed == ""))

    def best(self, k: int = 10, among=None) -> np.ndarray:
        """Indices of the ``k`` lowest-loss candidates (optionally among ``among``)."""
        idx = np.arange(len(self.loss)) if among is None else np.asarray(among)
        return idx[np.argsort(self.loss[idx], kind="stable")[:k]]


def latin_hypercube(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """Latin hypercube ``(n, d)`` in [0, 1): one point in each of the ``n`` strata of every dimension.

    :class:`scipy.stats.qmc.LatinHypercube` (scrambled: uniform inside each stratum, the strata
    permuted per dimension) drawing from ``rng``, which it advances: the same generator state gives
    the same points. The samples of :func:`search`'s global stage (also drawn by
    :mod:`ppm_pin.benchmarking.identification_cases`).
    """
    if d == 0:
        return np.empty((n, 0))
    from scipy.stats import qmc

    return qmc.LatinHypercube(d=d, seed=rng).random(n)


@contextlib.contextmanager
def _search_client(settings: SearchSettings, client):
    """The Dask client of a search's stages: ``client``, else one opened once for the whole search
    (on ``settings.address``, or a local cluster of ``settings.jobs`` workers); None off Dask."""
    if settings.backend != "dask" or client is not None:
        yield client
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise OptionalDependencyError(
            "the dask backend needs dask.distributed: pip install 'ppm_pin[dask]'"
        ) from exc
    if settings.address is not None:
        with Client(settings.address) as own:
            yield own
        return
    with (
        LocalCluster(
            n_workers=settings.jobs, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as own,
    ):
        yield own


def _elites(loss: np.ndarray, combo: np.ndarray, n: int) -> np.ndarray:
    """The ``n`` best candidates with at most ``max(1, n // 4)`` per categorical combination.

    Capping each combination keeps the refinement from collapsing into the
    first basin it finds, so distinct explanations get refined too.
    """
    cap = max(1, n // 4)
    taken: dict[int, int] = {}
    out = []
    for i in np.argsort(loss, kind="stable"):
        if not np.isfinite(loss[i]):
            break
        c = int(combo[i])
        if taken.get(c, 0) < cap:
            taken[c] = taken.get(c, 0) + 1
            out.append(int(i))
            if len(out) == n:
                break
    return np.array(out, dtype=int)


def _decode(space: SearchSpace, unit: np.ndarray) -> dict[str, np.ndarray]:
    out = {}
    free = space.free
    for d in space.dimensions:
        if d.fixed:
            out[d.name] = np.full(unit.shape[0], d.low)
        else:
            out[d.name] = d.from_unit(unit[:, free.index(d)])
    return out


def search(
    target: Target = TABLE_II_TARGET,
    space: SearchSpace = DEFAULT_SPACE,
    settings: SearchSettings | None = None,
    *,
    params: Parameters | None = None,
    approvals=None,
    progress: Callable[[int, int], None] | None = None,
    client=None,
) -> SearchResult:
    """Global Latin-hypercube search with local refinement (see the module docstring).

    Args:
        target: The numbers to reproduce (default Table II).
        space: What to search.
        settings: Cost and seed.
        params: Parameters (default Table I).
        approvals: ``key -> ModelApproval`` for the controller models (default: built and
            validated here, the printed model through an override).
        progress: Called with ``(runs done, runs planned)``.
        client: A ``dask.distributed.Client`` for ``settings.backend == "dask"`` (default: one on
            ``settings.address`` or a local cluster, opened for the search and closed after it).

    Where the batches run (``settings.backend``, ``settings.n_jobs``) does not change the result.

    Returns:
        :class:`SearchResult` with every evaluated candidate.
    """
    settings = SearchSettings() if settings is None else settings
    p = Parameters.paper() if params is None else params
    approvals = ControllerApprovals(p) if approvals is None else approvals
    t0 = time.perf_counter()
    rng = np.random.default_rng(settings.seed)
    free = space.free
    combos = space.combos()
    total = settings.n_runs
    done = [0]

    def tick(k: int) -> None:
        done[0] += k
        if progress is not None:
            progress(done[0], total)

    def run(unit: np.ndarray, combo_idx: np.ndarray, stage_seed: int) -> Evaluation:
        values = _decode(space, unit)
        choices = {k: np.array([combos[c][k] for c in combo_idx], dtype=object) for k in CATEGORICAL}
        return evaluate(
            values,
            choices,
            space=space,
            params=p,
            approvals=approvals,
            seed=stage_seed,
            chunk=settings.chunk,
            backend=settings.backend,
            n_jobs=settings.jobs,
            client=dask_client,  # the search's, opened below
            progress=tick,
        )

    with _search_client(settings, client) as dask_client:
        unit = latin_hypercube(settings.n_global, len(free), rng)
        combo_idx = rng.permutation(np.arange(settings.n_global) % len(combos))
        parts = [run(unit, combo_idx, settings.seed)]
        units, cidx, stages = [unit], [combo_idx], [np.zeros(settings.n_global, dtype=int)]
        step = settings.step
        step_um = LASER_RESOLUTION * 1e6

        def current():
            ev = Evaluation.concatenate(parts)
            loss = target.loss(ev.settling_ms, ev.accuracy_um, step_um, ev.shape)
            loss = np.where(ev.failed == "", loss, np.inf)
            return ev, loss

        for rnd in range(1, settings.n_rounds + 1):
            ev, loss = current()
            all_unit, all_c = np.concatenate(units), np.concatenate(cidx)
            elites = _elites(loss, all_c, settings.n_elite)
            parent = np.repeat(elites, settings.n_children)
            child = all_unit[parent] + step * rng.standard_normal((len(parent), len(free)))
            child = np.abs(child)  # reflect at the faces of the unit cube
            child = np.where(child > 1.0, 2.0 - child, child).clip(0.0, 1.0)
            c_child = all_c[parent]
            parts.append(run(child, c_child, settings.seed + 1000 * rnd))
            units.append(child)
            cidx.append(c_child)
            stages.append(np.full(len(parent), rnd))
            step *= 0.5
    ev, loss = current()
    return SearchResult(
        space=space,
        target=target,
        settings=settings,
        evaluation=ev,
        unit=np.concatenate(units),
        residuals=target.residuals(ev.settling_ms, ev.accuracy_um),
        loss=loss,
        stage=np.concatenate(stages),
        seconds=time.perf_counter() - t0,
    )


# ---------------------------------------------------------- interpretation
IMPLAUSIBLE = {
    "delay_ms": (
        0.5,
        "an actuation delay longer than one 0.5 ms sample: a 2 kHz DSP writes its output "
        "within the period it computes it",
    ),
    "lag_ms": (
        0.5,
        "an actuator time constant above 0.5 ms (current-loop bandwidth below ~320 Hz): "
        "ironless linear servomotors' current loops run at kHz bandwidths",
    ),
    "coulomb_n": (
        2.0,
        "Coulomb friction above 2 N per slider: a 0.7 kg carriage on linear guides "
        "(mu ~ 0.005-0.02 on 7 N of weight, seals, preload and cable drag) stays near 1 N",
    ),
    "viscous": (10.0, "viscous friction above 10 N s/m per slider: guides of this size give a few N s/m"),
    "mass_scale": (
        1.25,
        "plant masses more than 25 % above Table I's (Table III's 0.97 kg moving mass "
        "is below Table I's 1.63 kg, not above)",
    ),
}
"""Upper bounds ``name -> (value, why)`` beyond which a configuration is physically implausible.

Also implausible: a run that saturates the 30 N actuators (3 A peak of Table
III x 10 N/A) and a loop frequency above 1/20 of the 2 kHz sampling rate
(:func:`plausibility`)."""

_WN_SAMPLING_LIMIT_HZ = PAPER_EXPERIMENT.control_rate / 20.0


def plausibility(evaluation: Evaluation, rows: Sequence[int] | np.ndarray) -> list[list[str]]:
    """Why each candidate in ``rows`` is implausible (empty list: plausible)."""
    out = []
    for i in rows:
        why = []
        for name, (limit, text) in IMPLAUSIBLE.items():
            v = float(evaluation.values[name][i])
            if v > limit + 1e-12:
                why.append(f"{name} = {v:.3g} > {limit:g}: {text}")
        if evaluation.values["mass_scale"][i] < 0.8 - 1e-12:
            why.append("plant masses more than 20 % below Table I's")
        if evaluation.values["wn_hz"][i] > _WN_SAMPLING_LIMIT_HZ:
            why.append(
                f"wn = {evaluation.values['wn_hz'][i]:.3g} Hz > {_WN_SAMPLING_LIMIT_HZ:g} Hz, 1/20 of the 2 kHz "
                "sampling rate (the sampled loop departs from the eq. (19) design)"
            )
        if evaluation.saturated[i]:
            why.append(f"the actuators saturate (peak {evaluation.peak_force_n[i]:.3g} N at the 30 N limit)")
        out.append(why)
    return out


@dataclasses.dataclass(frozen=True)
class Identifiability:
    """What the fits say about the unreported choices.

    Attributes:
        n_fits: Candidates within tolerance.
        tolerance: In printed-precision units.
        n_explanations: Distinct explanations: clusters of fits (same categorical
            combination, within ``cluster_radius`` in the unit cube of the free dimensions).
        combos: ``(combination text, number of fits)`` per categorical combination that fits.
        spread: ``name -> fraction`` of the searched range the fits span (5-95 % percentiles).
        pinned: Dimensions whose fits span < 25 % of the searched range (needs >= 5 fits).
        free: Dimensions whose fits span > 60 % of the searched range (not identifiable; >= 5 fits).
        tradeoffs: ``(a, b, rank correlation)`` for pairs with ``|rho| >= 0.6`` among the fits.
        influence: ``name -> share`` of the ranking loss's variance explained by each dimension
            over the global samples (binned main effect), largest first.
    """

    n_fits: int
    tolerance: float
    n_explanations: int
    combos: tuple[tuple[str, int], ...]
    spread: Mapping[str, float]
    pinned: tuple[str, ...]
    free: tuple[str, ...]
    tradeoffs: tuple[tuple[str, str, float], ...]
    influence: Mapping[str, float]

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["spread"] = dict(self.spread)
        d["influence"] = dict(self.influence)
        return d


def _clusters(points: np.ndarray, radius: float) -> int:
    """Number of single-linkage clusters of ``points`` ``(n, d)`` at distance ``radius``.

    The connected groups of the graph that links two points at most ``radius`` apart (Euclidean):
    a pair exactly ``radius`` apart is linked. :func:`scipy.cluster.hierarchy.linkage` (``single``)
    cut by :func:`~scipy.cluster.hierarchy.fcluster` at ``t = radius`` (``criterion="distance"``
    keeps the merges at a distance ``<= t``). No point: 0 clusters; one point: 1.
    """
    points = np.asarray(points, dtype=float)
    n = len(points)
    if n < 2:
        return n
    if points.ndim == 1:
        points = points[:, None]
    if points.shape[1] == 0:  # no free dimension: every point is the same point
        return 1
    from scipy.cluster.hierarchy import fcluster, linkage

    labels = fcluster(linkage(points, method="single"), t=radius, criterion="distance")
    return int(len(np.unique(labels)))


def influence(result: SearchResult, bins: int = 8) -> dict[str, float]:
    """Share of the (log) loss variance of the global samples explained by each free dimension alone."""
    g = np.flatnonzero((result.stage == 0) & np.isfinite(result.loss))
    if len(g) < 4 * bins:
        return {}
    y = np.log1p(result.loss[g])
    var = float(np.var(y))
    out = {}
    for j, d in enumerate(result.space.free):
        u = result.unit[g, j]
        b = np.minimum((u * bins).astype(int), bins - 1)
        means = np.array([y[b == k].mean() if np.any(b == k) else y.mean() for k in range(bins)])
        counts = np.array([np.sum(b == k) for k in range(bins)])
        out[d.name] = float(np.sum(counts * (means - y.mean()) ** 2) / len(y) / var) if var > 0 else 0.0
    for key in result.space.categorical:
        if len(result.space.categorical[key]) < 2:
            continue
        labels = result.evaluation.choices[key][g]
        label_means = {o: y[labels == o].mean() for o in set(labels)}
        out[key] = float(
            sum(np.sum(labels == o) * (m - y.mean()) ** 2 for o, m in label_means.items()) / len(y) / var
        )
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def identifiability(
    result: SearchResult,
    rows: Sequence[int] | np.ndarray | None = None,
    *,
    tolerance: float = 1.0,
    axes: str = "xy",
    cluster_radius: float = 0.25,
    pinned_below: float = 0.25,
    free_above: float = 0.6,
    tradeoff_rho: float = 0.6,
) -> Identifiability:
    """Summarise the fits (``rows``, default :meth:`SearchResult.fits`) of a search."""
    sel = result.fits(axes, tolerance) if rows is None else np.asarray(rows, dtype=int)
    ev = result.evaluation
    free = result.space.free
    combos_text = np.array(
        [
            ", ".join(f"{k}={ev.choices[k][i]}" for k in CATEGORICAL if len(result.space.categorical[k]) > 1)
            or "-"
            for i in sel
        ],
        dtype=object,
    )
    combos = tuple(
        sorted(((c, int(np.sum(combos_text == c))) for c in set(combos_text)), key=lambda kv: -kv[1])
    )
    n_expl = sum(_clusters(result.unit[sel[combos_text == c]], cluster_radius) for c, _ in combos)
    spread, pinned, loose, trade = {}, [], [], []
    if len(sel) >= 2:
        for j, d in enumerate(free):
            lo, hi = np.percentile(result.unit[sel, j], [5, 95])
            spread[d.name] = float(hi - lo)
            if len(sel) < 5:  # too few fits to call a dimension pinned or free
                continue
            if hi - lo < pinned_below:
                pinned.append(d.name)
            elif hi - lo > free_above:
                loose.append(d.name)
    if len(sel) >= 8:
        from scipy.stats import rankdata

        # Spearman's rho: the Pearson correlation of the average ranks (ties share their mean rank)
        ranks = rankdata(result.unit[sel][:, : len(free)], axis=0).T
        for a, b in itertools.combinations(range(len(free)), 2):
            if np.std(ranks[a]) == 0 or np.std(ranks[b]) == 0:
                continue
            rho = float(np.corrcoef(ranks[a], ranks[b])[0, 1])
            if abs(rho) >= tradeoff_rho:
                trade.append((free[a].name, free[b].name, rho))
    return Identifiability(
        n_fits=len(sel),
        tolerance=tolerance,
        n_explanations=int(n_expl),
        combos=combos,
        spread=spread,
        pinned=tuple(pinned),
        free=tuple(loose),
        tradeoffs=tuple(sorted(trade, key=lambda t: -abs(t[2]))),
        influence=influence(result),
    )


# ---------------------------------------------------------------- checks
@dataclasses.dataclass(frozen=True)
class FitCheck:
    """A reported candidate re-simulated alone on both plants, and with other noise draws.

    Attributes:
        index: Row of the candidate in the search.
        candidate: Its configuration.
        plausible: True when :func:`plausibility` found nothing against it.
        max_q_difference: ``max |q_closed_form - q_pinocchio|`` over the record [m].
        settling_ms, accuracy_um: Closed-form plant, ``(x, y)`` [ms], [um].
        settling_ms_pinocchio, accuracy_um_pinocchio: Pinocchio plant, same seed.
        replicates: ``(n_seeds, 4)`` settling X, Y [ms], accuracy X, Y [um] with other noise seeds
            (closed form), or None.
        t: Record times [s]; true_error, laser_error: ``(2, K)`` G error and its laser reading [m] (closed form).
    """

    index: int
    candidate: Candidate
    plausible: bool
    max_q_difference: float
    settling_ms: np.ndarray
    accuracy_um: np.ndarray
    settling_ms_pinocchio: np.ndarray
    accuracy_um_pinocchio: np.ndarray
    replicates: np.ndarray | None
    t: np.ndarray
    true_error: np.ndarray
    laser_error: np.ndarray

    def to_dict(self) -> dict:
        return {
            "index": self.index,
            "candidate": self.candidate.to_dict(),
            "plausible": self.plausible,
            "max_q_difference_m": self.max_q_difference,
            "settling_ms": self.settling_ms.tolist(),
            "accuracy_um": self.accuracy_um.tolist(),
            "settling_ms_pinocchio": self.settling_ms_pinocchio.tolist(),
            "accuracy_um_pinocchio": self.accuracy_um_pinocchio.tolist(),
            "replicates": None if self.replicates is None else self.replicates.tolist(),
        }


def check_fits(
    result: SearchResult,
    rows: Sequence[int] | np.ndarray,
    *,
    params: Parameters | None = None,
    approvals=None,
    n_replicates: int = 8,
    seed: int = 0,
) -> list[FitCheck]:
    """Re-simulate candidates ``rows`` alone on the closed-form and the Pinocchio plant (same seed), and
    with ``n_replicates`` other noise seeds on the closed-form plant."""
    from ..models.reference import ReferenceModel
    from .scenarios import scaled_inertia

    p = Parameters.paper() if params is None else params
    approvals = ControllerApprovals(p) if approvals is None else approvals
    trajectory = paper_move(p)
    ev = result.evaluation
    why = plausibility(ev, rows)
    out = []
    for i, w in zip(rows, why):
        i = int(i)
        cand = ev.candidate(i)
        one = {k: np.array([v]) for k, v in cand.values.items()}
        approval = approvals(cand.choices["model"])
        kw: dict[str, Any] = dict(params=p, trajectory=trajectory, seed=seed)
        closed = _simulate_candidate(approval, cand.choices, one, **kw)
        plant_params = scaled_inertia(p, cand.values["mass_scale"]) if cand.values["mass_scale"] != 1.0 else p
        pin = _simulate_candidate(approval, cand.choices, one, plant_model=ReferenceModel(plant_params), **kw)
        ts_c, acc_c, _ = _table_ii_numbers(closed, one, p, seed + 1)
        ts_p, acc_p, _ = _table_ii_numbers(pin, one, p, seed + 1)
        G = end_effector_path(closed.q, p)
        G_d = end_effector_path(closed.q_des, p)
        laser = _laser_errors(closed.t, G, G_d, one, [0], seed + 1)[0]
        reps = None
        if n_replicates > 0:
            many = {k: np.repeat(v, n_replicates) for k, v in one.items()}
            res = _simulate_candidate(
                approval, cand.choices, many, params=p, trajectory=trajectory, seed=seed + 101
            )
            # one batch of replicates: each run draws its own encoder and laser noise
            ts_r, acc_r, _ = _table_ii_numbers(res, many, p, seed + 202)
            reps = np.concatenate([ts_r, acc_r], axis=1)
        out.append(
            FitCheck(
                index=i,
                candidate=cand,
                plausible=not w,
                max_q_difference=float(np.max(np.abs(closed.q - pin.q))),
                settling_ms=ts_c[0],
                accuracy_um=acc_c[0],
                settling_ms_pinocchio=ts_p[0],
                accuracy_um_pinocchio=acc_p[0],
                replicates=reps,
                t=closed.t,
                true_error=(G[0] - G_d).T,
                laser_error=laser,
            )
        )
    return out
