"""Validate a candidate model of any mechanism against its reference: :func:`validate`.

The reference is a loaded mechanism (:func:`ppm_pin.load`, a
:class:`~ppm_pin.models.closed_chain.ClosedChainModel`: ``n`` independent coordinates, idle ones
and a free-flyer root included), or any model of the common interface together with the states
to validate at (``states=``, or its own ``validation_states(n_states, seed=...)``). Steps:

1. **States.** A loaded mechanism's are drawn through its closure around its closed reference
   configuration (:func:`~ppm_pin.validation.sampling._sample_chain_states`: angles within
   ``+-span`` [rad], lengths within ``+-span L`` [m], a floating base moved on its Lie group;
   nonzero velocities and typical accelerations; states where the loops do not close, or whose
   closure Jacobian is singular, left out).
2. **Entries.** The reference's and the candidate's ``M`` ``(N, n, n)`` and ``b`` ``(N, n)`` there;
   per-entry errors ``M11 ... Mnn``, ``C1 ... Cn`` relative to each entry's scale
   (:func:`~ppm_pin.validation.statistics._entry_scales`), the worst state of each, the effect on
   accelerations and computed-torque forces (:mod:`~ppm_pin.validation.statistics`).
3. **Properties of the candidate alone** (:mod:`~ppm_pin.validation.checks`): ``M`` symmetric and
   positive definite at every state, ``Mdot - 2C`` skew-symmetric (on a floating base in the
   tangent space of its root), the power balance along the sampled motion, each within its
   tolerance (:class:`~ppm_pin.validation.checks.Tolerances`: the defaults for an exact
   candidate, looser ones stated by the caller for, e.g., a model identified from data).
4. **Diagnosis**, when an entry fails: a map of coordinates or units under which the candidate is
   the reference (:mod:`~ppm_pin.validation.coordinate_maps`: order, reversed coordinates, mm for m,
   g for kg, an order together with a unit); the part of the bias the error is in, and the body whose inertial parameters
   explain it (:mod:`~ppm_pin.validation.inertial_attribution`). Each a
   :class:`~ppm_pin.validation.named_findings.NamedFinding` in the mechanism's own names.

The verdict: every check passed (entries within ``tol``, the properties within theirs). The
report carries the candidate object, so :func:`~ppm_pin.validation.gate.approve` accepts it when it
passed and refuses it otherwise.

**The candidate's coordinates** are the reference's (:attr:`ValidationReport.coordinates` names
them): ``dynamics(q, v)`` takes ``q`` of shape ``(N, nq)`` and ``v`` of ``(N, nv)``. With a fixed base
``q`` holds one scalar per independent joint (root-less order: actuated, then idle), ``v`` their
rates. With a free-flyer root, ``q`` starts with its 7 Pinocchio coordinates (position [m] of the
root frame in the world, unit quaternion ``(x, y, z, w)`` of its orientation) and ``v`` with its 6
LOCAL-frame velocities (linear [m/s] of the root frame's origin, then angular [rad/s], both in
the root frame), so ``nq = nv + 1``; ``M``, ``b`` and the forces ``F = M a + b`` are in those
velocity coordinates (the root's force and moment in its own frame).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .._json import json_safe
from ..errors import ArgumentTypeError, ParameterError, ValidationError
from ..models.interface import check_model, coordinates_of, model_dynamics
from .checks import (
    DEFAULT_TOLERANCE,
    Check,
    Tolerances,
    _bias_parts,
    _BiasParts,
    _coriolis_matrix,
    _entries_check,
    _mass_matrix_rate,
    _positive_definite_check,
    _power_balance_check,
    _skew_check,
    _symmetry_check,
    free_flyer_bracket,
)
from .coordinate_maps import CoordinateMap, _detect_coordinate_map
from .inertial_attribution import _FIT_STATES, _bias_part_findings, _body_findings
from .named_findings import _NAMED_FINDING_KINDS, NamedFinding
from .sampling import DEFAULT_A_MAX, DEFAULT_CHAIN_SPAN, DEFAULT_V_MAX, _ChainSample, _sample_chain_states
from .statistics import (
    EntryStats,
    MotionStats,
    _entry_scales,
    _entry_units,
    entry_names,
    entry_statistics,
    entry_values,
    motion_statistics,
)

__all__ = [
    "ValidationReport",
    "validate",
    "DEFAULT_N_STATES",
]

_REPORT_SCHEMA = "ppm_pin.chain_validation_report/3"
"""Identifier (and version) of the JSON layout of :meth:`ValidationReport.to_dict`."""

DEFAULT_N_STATES = 512
"""Default sample size: assembly and reduction per state (tens of microseconds each)."""
_DIFFERENCE_STATES = 512
"""Most states the skew and power-balance checks use (each costs ``4 nv + 8`` evaluations of the candidate);
a larger sample is thinned evenly for them."""

_CHAIN_ATTRIBUTES = ("nq", "nv", "coordinates", "linear_coordinates", "length_scale", "reference_coordinates")
_REGRESSOR_ATTRIBUTES = ("model", "assemble", "velocity_map", "inverse_dynamics", "solve_constrained")


@dataclasses.dataclass(frozen=True)
class ValidationReport:
    """A candidate model of a mechanism validated against its reference.

    Attributes:
        model: The validated candidate itself (the gate checks identity).
        model_name: Its name.
        reference_name: The reference's name (e.g. the file it was loaded from).
        coordinates: Names of the velocity coordinates ``v`` (the joints'; a floating base's
            six as ``{root}.vx`` ... ``{root}.wz``).
        position_coordinates: Names of the position coordinates ``q`` (a floating base's seven
            as ``{root}.x, .y, .z, .qx, .qy, .qz, .qw``).
        linear: Per velocity coordinate, whether it is a length (else an angle).
        floating_base: The free-flyer root joint, or ``None``.
        actuated: The actuated joints.
        idle: The idle (unactuated) joints among the coordinates.
        tolerance: Relative tolerance per entry (``tolerances.entries``).
        passed: Every check passed.
        sample: The states (and how they were drawn).
        span: Half-width of the sampled box [rad; times the length scale for a length] (NaN for
            states given by the caller).
        seed: Seed of the sample.
        entries: Per-entry statistics, ``M11 ... Mnn`` then ``C1 ... Cn``.
        motion: Effect on accelerations and computed-torque forces at the typical accelerations.
        checks: Every property tested (:data:`~ppm_pin.validation.checks.CHECK_KINDS` order).
        findings: What differs, named (:data:`~ppm_pin.validation.named_findings._NAMED_FINDING_KINDS`
            order); empty when the candidate passed.
        timing: Wall times [s] (``sample``, ``reference``, ``candidate``, ``checks``, ``diagnosis``, ``total``).
        notes: Remarks (states left out, checks not applicable).
        tolerances: The tolerance of every check (:class:`~ppm_pin.validation.checks.Tolerances`;
            each check's own is also its ``tolerance``).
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
    sample: _ChainSample
    span: float
    seed: int
    entries: dict[str, EntryStats]
    motion: MotionStats
    checks: tuple[Check, ...] = ()
    findings: tuple[NamedFinding, ...] = ()
    timing: dict[str, float] = dataclasses.field(default_factory=dict)
    notes: tuple[str, ...] = ()
    tolerances: Tolerances = dataclasses.field(default_factory=Tolerances)

    @property
    def n(self) -> int:
        """Number of velocity coordinates (the size of ``M``)."""
        return len(self.coordinates)

    @property
    def failed_entries(self) -> tuple[str, ...]:
        """Entries outside the tolerance, in order."""
        return tuple(e for e, s in self.entries.items() if not s.passed)

    @property
    def failed_checks(self) -> tuple[str, ...]:
        """The kinds of the checks that failed, in order."""
        return tuple(c.kind for c in self.checks if not c.passed)

    def check(self, kind: str) -> Check | None:
        """The check of that kind (``None`` when it was not run: ``skew`` and ``power-balance`` where
        ``q`` is no vector space for ``v`` and no free-flyer ``integrate`` steps along the motion)."""
        return next((c for c in self.checks if c.kind == kind), None)

    def findings_of(self, kind: str) -> tuple[NamedFinding, ...]:
        """The findings of one kind."""
        return tuple(f for f in self.findings if f.kind == kind)

    @property
    def worst_entry(self) -> EntryStats:
        """The entry with the largest relative error."""
        return max(self.entries.values(), key=lambda s: s.max_rel)

    def entry_label(self, entry: str) -> str:
        """``"M12 (hip, knee)"``: an entry with the coordinates of its row and column."""
        return _entry_label(entry, self.coordinates)

    def summary(self) -> str:
        """A few lines: verdict, worst entry, failing entries and checks, findings, effect on motion, notes."""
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
        bad = [c for c in self.checks if not c.passed and c.kind != "entries"]
        if bad:
            lines.append("failing checks: " + ", ".join(c.kind for c in bad))
        changed = self.tolerances.changed()
        if changed:
            lines.append(
                "tolerances set by the caller ("
                + ", ".join(changed)
                + "): "
                + ", ".join(f"{k} {t:.1e}" for k, t in self.tolerances.as_dict().items())
            )
        lines += [f.summary() for f in self.findings]
        lines.append(
            f"accelerations: max |da| {self.motion.a_max_abs:.3e} (coordinates' units /s^2); "
            f"computed-torque force error max {self.motion.tau_max_abs:.3e}"
        )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Machine-readable form (schema :data:`_REPORT_SCHEMA`, documented in ``docs/validation.md``)."""
        return json_safe(
            {
                "schema": _REPORT_SCHEMA,
                "model": self.model_name,
                "reference": self.reference_name,
                "passed": self.passed,
                "tolerance": self.tolerance,
                "tolerances": self.tolerances.as_dict(),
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
                "failed_checks": list(self.failed_checks),
                "checks": [c.to_dict() for c in self.checks],
                "findings": [f.to_dict() for f in self.findings],
                "entries": {e: s.to_dict() for e, s in self.entries.items()},
                "motion": self.motion.to_dict(),
                "timing": dict(self.timing),
                "notes": list(self.notes),
            }
        )


def _entry_label(entry: str, coordinates: tuple[str, ...]) -> str:
    n = len(coordinates)
    names = entry_names(n)
    k = names.index(entry)
    if k < n * n:
        return f"{entry} ({coordinates[k // n]}, {coordinates[k % n]})"
    return f"{entry} ({coordinates[k - n * n]})"


def _position_names(reference, labels: tuple[str, ...]) -> tuple[str, ...]:
    root = getattr(reference, "floating_base", None)
    if root is None:
        return labels
    return tuple(f"{root}.{s}" for s in ("x", "y", "z", "qx", "qy", "qz", "qw")) + labels[6:]


def _given_states(states, nq: int, nv: int) -> _ChainSample:
    from .._arrays import as_state_array

    if not (isinstance(states, (tuple, list)) and len(states) == 3):
        raise ArgumentTypeError(
            f"states must be a triple (q (N, {nq}), v (N, {nv}), typical accelerations (N, {nv})), "
            f"got {type(states).__name__} {states!r:.80}"
        )
    q = np.asarray(as_state_array(states[0], "states[0] (q)", nq), dtype=float).reshape(-1, nq)
    v = np.asarray(as_state_array(states[1], "states[1] (v)", nv), dtype=float).reshape(-1, nv)
    a = np.asarray(as_state_array(states[2], "states[2] (accelerations)", nv), dtype=float).reshape(-1, nv)
    if not (len(q) == len(v) == len(a)) or not len(q):
        raise ArgumentTypeError(
            f"states: q, v and accelerations must hold the same number (>= 1) of states, got "
            f"{len(q)}, {len(v)} and {len(a)}"
        )
    half = 0.5 * np.ptp(q, axis=0) if nq == nv else np.full(nv, np.nan)
    return _ChainSample(q, v, a, 0, half, q.mean(axis=0), (False,) * nv)


class _Candidate:
    """The candidate's checked values, with per-state fallback where a batch raises (states outside
    a user's model's domain count as undefined, NaN, for the check that asked)."""

    def __init__(self, model, name: str, nv: int) -> None:
        self.model, self.name, self.nv = model, name, nv

    def __call__(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The values at every state it takes, NaN elsewhere (a wrong shape raises ``ValidationError``).

        A batch that raises is halved until the states it refuses are found (a few states at the
        edge of a model's domain cost a few dozen calls, not one per state)."""
        try:
            return model_dynamics(self.model, q, v, "candidate")
        except ValidationError:
            raise
        except Exception:
            if len(q) == 1:
                return np.full((1, self.nv, self.nv), np.nan), np.full((1, self.nv), np.nan)
        half = len(q) // 2
        M1, b1 = self(q[:half], v[:half])
        M2, b2 = self(q[half:], v[half:])
        return np.concatenate([M1, M2]), np.concatenate([b1, b2])

    def exact(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The values at every state, in one call that raises where the model refuses one."""
        return model_dynamics(self.model, q, v, "candidate")


class _Mapped:
    """The candidate seen through a coordinate map (values in the reference's coordinates)."""

    def __init__(self, cand: _Candidate, cmap: CoordinateMap) -> None:
        self.cand, self.cmap = cand, cmap

    def __call__(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.cmap.to_reference(*self.cand(*self.cmap.to_candidate(q, v)))


def _defined(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.isfinite(M).all(axis=(1, 2)) & np.isfinite(b).all(axis=1)


def _recording(evaluate, mask: np.ndarray):
    """``evaluate``, clearing ``mask`` at the states where it gave no finite value."""

    def wrapped(q, v):
        M, b = evaluate(q, v)
        np.logical_and(mask, _defined(M, b), out=mask)
        return M, b

    return wrapped


def _checks(
    evaluate,
    reference,
    sample: _ChainSample,
    M_c: np.ndarray,
    b_c: np.ndarray,
    scales: dict[str, float],
    names: tuple[str, ...],
    linear: tuple[bool, ...],
    tolerances: Tolerances,
    notes: list[str],
) -> tuple[list[Check], _BiasParts | None]:
    """The properties of :mod:`~ppm_pin.validation.checks`, at the states where the candidate is defined.

    On a free-flyer root (``reference.floating_base``), ``Mdot`` is differenced on its Lie group
    (``reference.integrate``) and ``C`` has the bracket term of its LOCAL twist
    (:func:`~ppm_pin.validation.checks.free_flyer_bracket`). Returns the checks and the parts of the
    candidate's bias over the sample (NaN where undefined; ``None`` when the differences ran on a
    subset or did not run)."""
    n = len(names)
    defined = _defined(M_c, b_c)
    q, v, a = sample.q, sample.v, sample.a
    entry_scale = np.array([[scales[e] for e in entry_names(n)[i * n : (i + 1) * n]] for i in range(n)])
    diag = np.diag(entry_scale).copy()
    q_ok, v_ok = q[defined], v[defined]
    out = [
        _symmetry_check(M_c[defined], entry_scale, names, q_ok, v_ok, tolerances.of("symmetry")),
        _positive_definite_check(M_c[defined], diag, names, q_ok, v_ok, tolerances.of("positive-definite")),
    ]
    floating = getattr(reference, "floating_base", None) is not None
    integrate_ref: Callable[..., Any] | None = getattr(reference, "integrate", None)
    if not (floating and callable(integrate_ref)):
        integrate_ref = None
    on_manifold = integrate_ref is not None
    if q.shape[1] != v.shape[1] and not on_manifold:
        notes.append(
            f"the skew and power-balance checks were not run: the coordinates q ({q.shape[1]}) are not a "
            f"vector space for the velocities v ({v.shape[1]}), and the reference {type(reference).__name__} "
            "has no free-flyer root with integrate(q, v, dt) to step along the motion on the manifold"
        )
        return out, None

    def integrate(qs: np.ndarray, w: np.ndarray) -> np.ndarray:
        if integrate_ref is not None:
            return np.asarray(integrate_ref(qs, w, 1.0))
        return qs + w

    length = float(getattr(reference, "length_scale", 1.0) or 1.0)
    widths = np.where(linear, length, 1.0)
    thinned = len(q) > _DIFFERENCE_STATES
    if thinned:  # the differences on a spread subset of a large sample
        sub = np.linspace(0, len(q) - 1, _DIFFERENCE_STATES).round().astype(int)
        q, v, a, M_c, b_c, defined = q[sub], v[sub], a[sub], M_c[sub], b_c[sub], defined[sub]
        notes.append(
            f"the skew and power-balance checks ran on {_DIFFERENCE_STATES} states spread over the sample"
        )
    ok = defined.copy()
    recorded = _recording(evaluate, ok)
    Mdot, _ = _mass_matrix_rate(recorded, integrate, q, v, widths)
    parts = _bias_parts(recorded, q, v, b_c)
    C = _coriolis_matrix(recorded, q, v, parts.configuration)
    if floating:  # the LOCAL twist's frame fields do not commute: the bracket term of the connection
        C = C + free_flyer_bracket(M_c, v)
    keep = ok & np.isfinite(Mdot).all(axis=(1, 2))
    if not keep.any():
        notes.append(
            "the skew and power-balance checks were not run: the model could not be evaluated at the states "
            "a difference step away from the sample"
        )
        return out, None if thinned else parts
    if keep.sum() < defined.sum():
        notes.append(
            f"{int(defined.sum() - keep.sum())} of {len(q)} states left out of the skew and power-balance "
            "checks: the model does not take the states a difference step away from them (the edge of its domain)"
        )
    kept = _BiasParts(parts.configuration[keep], parts.quadratic[keep], parts.linear[keep])
    out.append(_skew_check(Mdot[keep], C[keep], diag, widths, names, q[keep], v[keep], tolerances.skew))
    out.append(
        _power_balance_check(M_c[keep], Mdot[keep], kept, q[keep], v[keep], a[keep], tolerances.power_balance)
    )
    return out, None if thinned else parts


def _finding_order(f: NamedFinding) -> int:
    return _NAMED_FINDING_KINDS.index(f.kind)


def validate(
    candidate: Any,
    reference: Any,
    *,
    states=None,
    n_states: int = DEFAULT_N_STATES,
    tol: float | None = None,
    tolerances: Tolerances | Mapping[str, float] | None = None,
    seed: int = 0,
    span: float = DEFAULT_CHAIN_SPAN,
    v_max: float = DEFAULT_V_MAX,
    a_max: float = DEFAULT_A_MAX,
    diagnose: bool = True,
    reference_values: tuple | None = None,
) -> ValidationReport:
    """Validate ``candidate`` against ``reference`` at the reference's feasible states; say why they differ.

    Args:
        candidate: The model under test, of the common interface (``dynamics(q, v)`` evaluated over
            batches), in the reference's coordinates (module docstring). A ``coordinates``
            attribute, if it has one, must name the reference's coordinates in order.
        reference: A loaded mechanism (``ppm_pin.load(path)``), or any model of the common interface
            with ``states`` given or a ``validation_states(n_states, seed=...)`` method returning
            ``(q, v, accelerations)``.
        states: ``(q (N, nq), v (N, nv), accelerations (N, nv))`` to validate at instead of sampling
            (in the reference's coordinates; use nonzero velocities).
        n_states: States drawn (those that do not close or are singular are left out).
        tol: Relative tolerance per entry, against each entry's scale (default
            :data:`~ppm_pin.validation.checks.DEFAULT_TOLERANCE`, 1e-8; twice it for ``M``'s
            symmetry; the floor of the scaled ``M``'s smallest eigenvalue); the skew and power checks
            have their own (:data:`~ppm_pin.validation.checks.DIFFERENCE_TOL`).
        tolerances: The tolerance of each check, for a candidate that agrees only to a known
            level (e.g. identified from measured data): a
            :class:`~ppm_pin.validation.checks.Tolerances`, or a mapping ``{check kind: tolerance}``
            with kinds of :data:`~ppm_pin.validation.checks.CHECK_KINDS` (those it does not name
            keep their defaults, derived from ``tol``). Give the entries' tolerance once: ``tol``
            or ``tolerances``.
        seed: Seed of the sample.
        span: Half-width of the sampled box [rad] (a length: times the length scale [m]).
        v_max: Largest speed per coordinate [rad/s or m/s].
        a_max: Largest typical acceleration per coordinate [rad/s^2 or m/s^2].
        diagnose: Look for coordinate maps and attribute the error when an entry fails.
        reference_values: ``(M, b)`` of the reference at ``states``, when the caller has them
            already (they are not evaluated again).

    Returns:
        A :class:`ValidationReport`; ``approve(candidate, report)`` accepts it when it passed.

    Raises:
        ArgumentTypeError: a ``candidate`` without the interface; a ``reference`` that is neither a
            loaded mechanism nor a model with states; ``coordinates`` that do not match; bad ``states``.
        ParameterError: a bad ``tol``, ``tolerances`` (a negative or non-finite value, a name that
            is no check), ``n_states``, ``seed``, ``span``, ``v_max`` or ``a_max``.
        ValidationError: a model whose outputs have the wrong shape; too many states left out.
    """
    t_start = time.perf_counter()
    check_model(candidate, "validate()")
    if tol is not None and (
        isinstance(tol, bool) or not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0)
    ):
        raise ParameterError(f"tol must be a finite number > 0, got {tol!r}")
    tolerances = _tolerances(tol, tolerances)
    tol = tolerances.entries
    is_chain = all(hasattr(reference, a) for a in _CHAIN_ATTRIBUTES)
    if states is None and not is_chain and not callable(getattr(reference, "validation_states", None)):
        raise ArgumentTypeError(
            "validate(reference=...) needs a loaded mechanism (ppm_pin.load(path), a ClosedChainModel), or a model "
            "of the common interface with states=(q, v, accelerations) or a validation_states(n_states, seed=...) "
            f"method; got {type(reference).__name__} {reference!r:.80}"
        )
    check_model(reference, "validate(reference=...)")
    names = coordinates_of(reference)
    nv = len(names)
    nq = int(getattr(reference, "nq", nv))
    linear = tuple(bool(f) for f in getattr(reference, "linear_coordinates", (False,) * nv))
    if states is not None:
        sample = _given_states(states, nq, nv)
        sample = dataclasses.replace(sample, linear=linear, labels=names)
        span_used = math.nan
    elif is_chain:
        sample = _sample_chain_states(reference, n_states, span=span, v_max=v_max, a_max=a_max, seed=seed)
        span_used = float(span)
    else:
        sample = dataclasses.replace(
            _given_states(reference.validation_states(n_states, seed=seed), nq, nv),
            linear=linear,
            labels=names,
        )
        span_used = math.nan
    t_sample = time.perf_counter() - t_start
    declared = getattr(candidate, "coordinates", None)
    joints = tuple(getattr(reference, "independent_joints", names))
    if declared is not None and tuple(declared) not in (joints, names):
        raise ArgumentTypeError(
            f"model {getattr(candidate, 'name', candidate)!r}: its coordinates {list(declared)} do not match the "
            f"independent coordinates of the reference: {list(joints)} (in that order)"
        )
    q, v, a = sample.q, sample.v, sample.a
    t0 = time.perf_counter()
    if reference_values is not None:
        M_r, b_r = (np.asarray(r, dtype=float) for r in reference_values)
    else:
        M_r, b_r = model_dynamics(reference, q, v, "reference")
    t_ref = time.perf_counter() - t0
    cand_name = str(getattr(candidate, "name", type(candidate).__name__))
    cand = _Candidate(candidate, cand_name, nv)
    t0 = time.perf_counter()
    M_c, b_c = cand(q, v)
    defined = _defined(M_c, b_c)
    t_cand = time.perf_counter() - t0
    if not defined.any():
        model_dynamics(candidate, q[:1], v[:1], "candidate")  # raises the candidate's own error, or
        raise ValidationError(f"candidate {cand_name!r} gave no finite value at any state of the sample")

    units = _entry_units(linear)
    ref_entries = entry_values(M_r, b_r)
    scales = _entry_scales(ref_entries)
    entries = entry_statistics(ref_entries, entry_values(M_c, b_c), q, v, tol, units=units, scales=scales)
    motion = motion_statistics(M_r, b_r, M_c, b_c, q, a)
    notes: list[str] = []
    if not defined.all():
        notes.append(
            f"the candidate gave no value at {int((~defined).sum())} of {len(q)} states (its entries count as "
            f"failed there), the first at q = {q[int(np.argmin(defined))].tolist()}"
        )
    checks = [_entries_check(entries, lambda e: _entry_label(e, names), tol)]
    t_diag = 0.0
    t0 = time.perf_counter()
    cmap, findings = None, []
    if diagnose and not checks[0].passed:
        cmap, findings = _maps(cand, reference, q, v, M_r, b_r, scales, names, linear, tol)
    t_diag += time.perf_counter() - t0
    t0 = time.perf_counter()
    view = cand if cmap is None else _Mapped(cand, cmap)
    M_v, b_v = (M_c, b_c) if cmap is None else view(q, v)
    if cmap is not None:
        notes.append(
            "the properties of M and b were checked on the candidate with the map of the findings undone "
            "(at the states of the sample in the reference's coordinates)"
        )
    more, parts_v = _checks(view, reference, sample, M_v, b_v, scales, names, linear, tolerances, notes)
    checks += more
    t_checks = time.perf_counter() - t0
    t0 = time.perf_counter()
    if diagnose and not checks[0].passed and not any(f.explains for f in findings):
        findings += _attribute(
            view, reference, sample, M_r, b_r, M_v, b_v, parts_v, scales, names, units, tol, notes
        )
    t_diag += time.perf_counter() - t0
    if sample.dropped:
        notes.append(
            f"{sample.dropped} of {n_states} states drawn were left out (the loops do not close there, or "
            "the closed pose is singular)"
        )
    passed = all(c.passed for c in checks)
    return ValidationReport(
        model=candidate,
        model_name=cand_name,
        reference_name=str(getattr(reference, "name", type(reference).__name__)),
        coordinates=names,
        position_coordinates=_position_names(reference, names),
        linear=linear,
        floating_base=getattr(reference, "floating_base", None),
        actuated=tuple(getattr(reference, "actuated_joints", ())),
        idle=tuple(getattr(reference, "idle_joints", ())),
        tolerance=float(tol),
        passed=bool(passed),
        sample=sample,
        span=span_used,
        seed=int(seed),
        entries=entries,
        motion=motion,
        checks=tuple(checks),
        findings=tuple(sorted(findings, key=_finding_order)),
        timing={
            "sample": t_sample,
            "reference": t_ref,
            "candidate": t_cand,
            "checks": t_checks,
            "diagnosis": t_diag,
            "total": time.perf_counter() - t_start,
        },
        notes=tuple(notes),
        tolerances=tolerances,
    )


def _tolerances(tol: float | None, tolerances) -> Tolerances:
    """The checks' tolerances from ``validate(tol=, tolerances=)`` (the entries' given once)."""
    if tolerances is None:
        return Tolerances(entries=DEFAULT_TOLERANCE if tol is None else tol)
    if isinstance(tolerances, Tolerances):
        if tol is not None and tol != tolerances.entries:
            raise ParameterError(
                f"tol={tol!r} and tolerances.entries={tolerances.entries!r}: give the entries' tolerance once"
            )
        return tolerances
    if isinstance(tolerances, Mapping) and tol is not None and "entries" in tolerances:
        raise ParameterError(
            f"tol={tol!r} and tolerances['entries']={tolerances['entries']!r}: give the entries' tolerance once"
        )
    return Tolerances.from_mapping(tolerances, entries=tol)


def _scales(scales: dict[str, float], n: int) -> tuple[np.ndarray, np.ndarray]:
    names = entry_names(n)
    return (
        np.array([[scales[e] for e in names[i * n : (i + 1) * n]] for i in range(n)]),
        np.array([scales[e] for e in names[n * n :]]),
    )


def _maps(cand, reference, q, v, M_r, b_r, scales, names, linear, tol):
    """Step 4's first part: a map of coordinates or units (:mod:`~ppm_pin.validation.coordinate_maps`)."""
    scale_M, scale_b = _scales(scales, len(names))
    root = 6 if getattr(reference, "floating_base", None) is not None else 0
    return _detect_coordinate_map(
        cand, q, v, M_r, b_r, scale_M, scale_b, names, linear, tol, root=root, exact=cand.exact
    )


def _attribute(
    view,
    reference,
    sample: _ChainSample,
    M_r: np.ndarray,
    b_r: np.ndarray,
    M_c: np.ndarray,
    b_c: np.ndarray,
    parts_c: _BiasParts | None,
    scales: dict[str, float],
    names: tuple[str, ...],
    units: dict[str, str],
    tol: float,
    notes: list[str],
) -> list[NamedFinding]:
    """Step 4's second part: the parts of b, then the bodies (:mod:`~ppm_pin.validation.inertial_attribution`)."""
    n = len(names)
    q, v, a = sample.q, sample.v, sample.a
    all_names = entry_names(n)
    scale_M, scale_b = _scales(scales, n)
    with np.errstate(invalid="ignore"):
        M_err = np.where(np.isfinite(M_c), np.abs(M_c - M_r), np.inf) / scale_M
        b_err = np.where(np.isfinite(b_c), np.abs(b_c - b_r), np.inf) / scale_b
    failing = tuple(
        _entry_label(e, names)
        for e, bad in zip(all_names, np.concatenate([M_err.max(axis=0).ravel(), b_err.max(axis=0)]) > tol)
        if bad
    )
    findings: list[NamedFinding] = []
    if not np.nanmax(np.where(np.isfinite(M_err), M_err, np.nan)) > tol:  # M agrees: the parts of b tell it
        try:
            ref_parts = _bias_parts(lambda qs, vs: model_dynamics(reference, qs, vs, "reference"), q, v, b_r)
            if parts_c is None:
                parts_c = _bias_parts(view, q, v, b_c)
            findings += _bias_part_findings(
                parts_c, ref_parts, scale_b, names, tuple(units[e] for e in all_names[n * n :]), tol
            )
        except Exception as exc:  # the reference refuses v = 0 or -v: the split is not available
            notes.append(
                f"the parts of b were not compared: evaluating them raised {type(exc).__name__}: {exc}"
            )
    if all(hasattr(reference, name) for name in _REGRESSOR_ATTRIBUTES):
        F_r = np.einsum("nij,nj->ni", M_r, a) + b_r
        F_c = np.einsum("nij,nj->ni", M_c, a) + b_c
        force_scale = np.sqrt(np.mean(F_r**2, axis=0))
        force_scale = np.where(force_scale > 0, force_scale, 1.0)
        usable = np.flatnonzero(np.isfinite(F_c).all(axis=1))  # the states the candidate takes
        k = usable[np.linspace(0, len(usable) - 1, min(_FIT_STATES, len(usable))).round().astype(int)]
        try:
            findings += _body_findings(reference, q[k], v[k], a[k], F_c[k] - F_r[k], force_scale, failing)
        except Exception as exc:
            notes.append(f"the body attribution was not run: {type(exc).__name__}: {exc}")
    else:
        notes.append(
            "the attribution to bodies needs a loaded mechanism as the reference (its tree and velocity map); "
            f"{type(reference).__name__} has none"
        )
        findings.append(
            NamedFinding(
                "unexplained",
                "failing entries " + ", ".join(failing),
                entries=tuple(f.split(" ")[0] for f in failing),
            )
        )
    return findings
