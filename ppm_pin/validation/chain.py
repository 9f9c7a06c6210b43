"""Validate a model of any loaded mechanism against its reduced dynamics: :func:`validate_chain`.

:func:`~ppm_pin.paper.validation.validate` is the paper's harness: it samples the manipulator's
actuator box and diagnoses errors in the symbols of eqs. (8)-(14). Any other mechanism,
loaded with :func:`ppm_pin.load` (a :class:`~ppm_pin.models.closed_chain.ClosedChainModel`:
``n`` independent coordinates, idle ones and a free-flyer root included), is validated here:

1. states sampled around the mechanism's closed reference configuration
   (:func:`~ppm_pin.validation.sampling.sample_chain_states`: angles within ``+-span`` [rad],
   lengths within ``+-span L`` [m], a floating base moved on its Lie group; nonzero
   velocities; states where the loops do not close or the pose is singular left out);
2. the reference's and the candidate's ``dynamics(x, u)`` there (``M`` ``(N, nu, nu)``,
   ``C`` ``(N, nu)``);
3. per-entry errors ``M11 ... Mnn``, ``C1 ... Cn`` relative to each entry's scale
   (:func:`~ppm_pin.validation.statistics.entry_scales`), the worst state of each, and the
   effect on accelerations and computed-torque forces
   (:mod:`~ppm_pin.validation.statistics`).

The verdict is the PPM's: every entry within ``tol`` of its scale. The report carries the
model object, so :func:`~ppm_pin.validation.approve` accepts it when it passed and refuses it
otherwise, as for the manipulator.

**The candidate's coordinates** are the reference's (:attr:`ChainValidationReport.coordinates`
names them): ``dynamics(x, u)`` takes ``x`` of shape ``(N, nx)`` and ``u`` of ``(N, nu)``. With a
fixed base ``x`` holds one scalar per independent joint (root-less order: actuated, then idle),
``u`` their rates. With a free-flyer root, ``x`` starts with its 7 Pinocchio coordinates
(position [m] of the root frame in the world, unit quaternion ``(x, y, z, w)`` of its
orientation) and ``u`` with its 6 LOCAL-frame velocities (linear [m/s] of the root frame's
origin, then angular [rad/s], both in the root frame), so ``nx = nu + 1``; ``M``, ``C`` and the
forces ``F = M u' + C`` are in those velocity coordinates (the root's force and moment in its
own frame).

**Not done here** (they are the paper's manipulator's): the row-convention detection of
eq. (3), the term-by-term attribution of eqs. (8)-(14) and the perturbed parameter sets. The
report says so in :attr:`ChainValidationReport.notes`; a failing entry is named with its size and
worst state, not traced to a term.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

from .._json import json_safe
from ..errors import ArgumentTypeError, ParameterError, ValidationError
from ..models.interface import check_model
from .comparison import compare
from .sampling import DEFAULT_CHAIN_SPAN, DEFAULT_QD_MAX, DEFAULT_QDD_MAX, ChainSample, sample_chain_states
from .statistics import EntryStats, MotionStats, entry_names, entry_units

__all__ = [
    "ChainValidationReport",
    "validate_chain",
    "CHAIN_SCHEMA",
    "DEFAULT_CHAIN_N_STATES",
    "PPM_ONLY_NOTE",
]

CHAIN_SCHEMA = "ppm_pin.chain_validation_report/1"
"""Identifier (and version) of the JSON layout of :meth:`ChainValidationReport.to_dict`."""

DEFAULT_CHAIN_N_STATES = 512
"""Default sample size: assembly and reduction per state (tens of microseconds each)."""

PPM_ONLY_NOTE = (
    "the term-by-term diagnosis (attribution to the printed terms of eqs. (8)-(14), perturbed "
    "parameter sets, row-convention detection of eq. (3)) is for the paper's manipulator in its "
    "symbols and was not run for this mechanism: failing entries are named with their size and "
    "worst state, not traced to a term"
)
"""The note every report of another mechanism carries."""


@dataclasses.dataclass(frozen=True)
class ChainValidationReport:
    """A model of a loaded mechanism validated against its reduced dynamics.

    Attributes:
        model: The validated model object itself (the gate checks identity).
        model_name: Its name.
        reference_name: The reference's name (e.g. the file it was loaded from).
        coordinates: Names of the velocity coordinates ``u`` (the joints'; a floating base's
            six as ``{root}.vx`` ... ``{root}.wz``).
        position_coordinates: Names of the position coordinates ``x`` (a floating base's seven
            as ``{root}.x, .y, .z, .qx, .qy, .qz, .qw``).
        linear: Per velocity coordinate, whether it is a length (else an angle).
        floating_base: The free-flyer root joint, or ``None``.
        actuated: The actuated joints.
        idle: The idle (unactuated) joints among the coordinates.
        tolerance: Relative tolerance per entry.
        passed: Every entry within tolerance.
        sample: The states (and how they were drawn).
        span: Half-width of the sampled box [rad; times the length scale for a length].
        seed: Seed of the sample.
        entries: Per-entry statistics, ``M11 ... Mnn`` then ``C1 ... Cn``.
        motion: Effect on accelerations and computed-torque forces at the typical accelerations.
        timing: Wall times [s] (``sample``, ``reference``, ``candidate``, ``total``).
        notes: Remarks (what was not run for this mechanism, states left out).
    """

    model: Any
    model_name: str
    reference_name: str
    coordinates: tuple[str, ...]
    position_coordinates: tuple[str, ...]
    linear: tuple[bool, ...]
    floating_base: str | None
    actuated: tuple[str, ...]
    idle: tuple[str, ...]
    tolerance: float
    passed: bool
    sample: ChainSample
    span: float
    seed: int
    entries: dict[str, EntryStats]
    motion: MotionStats
    timing: dict[str, float]
    notes: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of velocity coordinates (the size of ``M``)."""
        return len(self.coordinates)

    @property
    def failed_entries(self) -> tuple[str, ...]:
        """Entries outside the tolerance, in order."""
        return tuple(e for e, s in self.entries.items() if not s.passed)

    @property
    def worst_entry(self) -> EntryStats:
        """The entry with the largest relative error."""
        return max(self.entries.values(), key=lambda s: s.max_rel)

    def entry_label(self, entry: str) -> str:
        """``"M12 (hip, knee)"``: an entry with the coordinates of its row and column."""
        n = self.n
        names = entry_names(n)
        k = names.index(entry)
        if k < n * n:
            return f"{entry} ({self.coordinates[k // n]}, {self.coordinates[k % n]})"
        return f"{entry} ({self.coordinates[k - n * n]})"

    def summary(self) -> str:
        """A few lines: verdict, worst entry, failing entries, effect on motion, notes."""
        verdict = "PASSED" if self.passed else "FAILED"
        worst = self.worst_entry
        lines = [
            f"{self.model_name}: {verdict} validation against {self.reference_name} over "
            f"{len(self.sample.q)} states (tol {self.tolerance:.1e} relative, {self.n} coordinates); "
            f"worst entry {self.entry_label(worst.entry)}: max rel error {worst.max_rel:.3e} "
            f"({worst.max_abs:.3e} {worst.unit})",
        ]
        failed = self.failed_entries
        if failed:
            shown = ", ".join(failed[:12]) + (f" and {len(failed) - 12} more" if len(failed) > 12 else "")
            lines.append(f"failing entries ({len(failed)} of {len(self.entries)}): {shown}")
        lines.append(
            f"accelerations: max |dqdd| {self.motion.qdd_max_abs:.3e} (coordinates' units /s^2); "
            f"computed-torque force error max {self.motion.force_max_abs:.3e}"
        )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Machine-readable form (schema :data:`CHAIN_SCHEMA`, documented in ``docs/byom.md``)."""
        return json_safe(
            {
                "schema": CHAIN_SCHEMA,
                "model": self.model_name,
                "reference": self.reference_name,
                "passed": self.passed,
                "tolerance": self.tolerance,
                "coordinates": list(self.coordinates),
                "position_coordinates": list(self.position_coordinates),
                "linear": list(self.linear),
                "floating_base": self.floating_base,
                "actuated": list(self.actuated),
                "idle": list(self.idle),
                "sample": {
                    "n_states": len(self.sample.q),
                    "dropped": self.sample.dropped,
                    "span": self.span,
                    "half_width": self.sample.half_width.tolist(),
                    "centre": self.sample.centre.tolist(),
                    "seed": self.seed,
                },
                "failed_entries": list(self.failed_entries),
                "entries": {e: s.to_dict() for e, s in self.entries.items()},
                "motion": self.motion.to_dict(),
                "timing": dict(self.timing),
                "notes": list(self.notes),
            }
        )


def _position_names(chain, labels: tuple[str, ...]) -> tuple[str, ...]:
    if chain.floating_base is None:
        return labels
    root = chain.floating_base
    return tuple(f"{root}.{s}" for s in ("x", "y", "z", "qx", "qy", "qz", "qw")) + labels[6:]


def validate_chain(
    model: Any,
    reference: Any,
    *,
    n_states: int = DEFAULT_CHAIN_N_STATES,
    tol: float = 1e-8,
    seed: int = 0,
    span: float = DEFAULT_CHAIN_SPAN,
    qd_max: float = DEFAULT_QD_MAX,
    qdd_max: float = DEFAULT_QDD_MAX,
) -> ChainValidationReport:
    """Validate ``model`` against the reduced dynamics of ``reference`` (a loaded mechanism).

    Args:
        model: The candidate, of the common interface (``dynamics(x, u)`` evaluated over
            batches), in the reference's coordinates (module docstring). A ``coordinates``
            attribute, if it has one, must name the reference's velocity coordinates in order.
        reference: A :class:`~ppm_pin.models.closed_chain.ClosedChainModel`
            (e.g. ``ppm_pin.load(path)``).
        n_states: States drawn (those that do not close or are singular are left out).
        tol: Relative tolerance per entry, against each entry's scale.
        seed: Seed of the sample.
        span: Half-width of the sampled box [rad] (a length: times the length scale [m]).
        qd_max: Largest speed per coordinate [rad/s or m/s].
        qdd_max: Largest typical acceleration per coordinate [rad/s^2 or m/s^2].

    Returns:
        A :class:`ChainValidationReport`; ``approve(model, report)`` accepts it when it passed.

    Raises:
        ArgumentTypeError: a ``model`` without the interface; a ``reference`` that is not a
            loaded closed chain; ``coordinates`` that do not match.
        ParameterError: a bad ``tol``, ``n_states``, ``seed``, ``span``, ``qd_max`` or ``qdd_max``.
        ValidationError: a model whose outputs have the wrong shape; too many states left out.
    """
    t_start = time.perf_counter()
    check_model(model, "validate_chain()")
    needed = ("nx", "nu", "model", "independent_joints", "reference_coordinates", "velocity_map")
    if any(not hasattr(reference, n) for n in needed):
        raise ArgumentTypeError(
            "validate_chain(reference=...) needs a loaded closed chain (ppm_pin.load(path), a "
            f"ClosedChainModel), got {type(reference).__name__} {reference!r:.80}"
        )
    if isinstance(tol, bool) or not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a finite number > 0, got {tol!r}")
    sample = sample_chain_states(reference, n_states, span=span, qd_max=qd_max, qdd_max=qdd_max, seed=seed)
    t_sample = time.perf_counter() - t_start
    labels, linear = sample.labels, sample.linear
    declared = getattr(model, "coordinates", None)
    if (
        declared is not None
        and tuple(declared) != tuple(reference.independent_joints)
        and tuple(declared) != tuple(labels)
    ):
        raise ArgumentTypeError(
            f"model {getattr(model, 'name', model)!r}: its coordinates {list(declared)} do not match the "
            f"independent coordinates of the reference: {list(reference.independent_joints)} (in that order)"
        )
    t0 = time.perf_counter()
    M_r, C_r = reference.dynamics(sample.q, sample.qd)
    t_ref = time.perf_counter() - t0

    class _Evaluated:  # the reference's values, evaluated once (timed apart from the candidate)
        name = str(getattr(reference, "name", type(reference).__name__))
        nx, nu = reference.nx, reference.nu

        @staticmethod
        def dynamics(q, qd):
            return M_r, C_r

        mass_matrix = bias = dynamics

    t0 = time.perf_counter()
    result = compare(model, _Evaluated(), sample.q, sample.qd, sample.qdd, tol=tol, units=entry_units(linear))
    t_cand = time.perf_counter() - t0  # compare() evaluates only the candidate here
    assert result.motion is not None  # accelerations were given
    notes = [PPM_ONLY_NOTE]
    if sample.dropped:
        notes.append(
            f"{sample.dropped} of {n_states} states drawn were left out (the loops do not close there, or "
            "the closed pose is singular)"
        )
    if not len(sample.q):  # pragma: no cover - sample_chain_states keeps at least half
        raise ValidationError("no state of the sample closes")
    return ChainValidationReport(
        model=model,
        model_name=str(getattr(model, "name", type(model).__name__)),
        reference_name=_Evaluated.name,
        coordinates=labels,
        position_coordinates=_position_names(reference, labels),
        linear=linear,
        floating_base=getattr(reference, "floating_base", None),
        actuated=tuple(getattr(reference, "actuated_joints", ())),
        idle=tuple(getattr(reference, "idle_joints", ())),
        tolerance=float(tol),
        passed=bool(result.passed),
        sample=sample,
        span=float(span),
        seed=int(seed),
        entries=result.entries,
        motion=result.motion,
        timing={
            "sample": t_sample,
            "reference": t_ref,
            "candidate": t_cand,
            "total": time.perf_counter() - t_start,
        },
        notes=tuple(notes),
    )
