"""The result of a validation: :class:`ValidationReport` (what the gate checks) and its parts.

Pure data: writing it to the terminal, Markdown, PNG and JSON is
:mod:`ppm_pin.paper.reports.validation_report`'s job.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..._json import json_safe
from ...errors import UnknownNameError
from ...validation.checks import Check
from ...validation.statistics import EntryStats, MotionStats
from ..models.closed_form import ENTRIES
from ..parameters import Parameters
from .conventions import RowConvention
from .findings import FINDING_KINDS, Finding
from .sampling import SampleSpec, StateSample

__all__ = ["ValidationReport", "CorrectedModel"]

_SCHEMA = "ppm_pin.validation_report/2"
"""Identifier (and version) of the JSON layout of :meth:`ValidationReport.to_dict`."""


@dataclasses.dataclass(frozen=True)
class CorrectedModel:
    """The candidate with every identified correction applied, checked against the reference.

    Attributes:
        model: A :class:`~ppm_pin.paper.symbolic.terms.TermModel` in this toolkit's convention
            (F along +X): it can itself be validated and approved.
        printed_terms: The corrected terms in the candidate's own convention and layout
            (e.g. eqs. (8)-(12) as they should have been printed).
        max_rel_error: Largest entry error over the validation sample, relative to each
            entry's scale (Table I parameters).
        max_rel_error_perturbed: The same over the perturbed parameter sets of the fit (NaN
            when there were none, e.g. a custom reference without a factory).
        tolerance: The verification tolerance.
        verified: Both errors are within ``tolerance`` (the first alone without perturbed sets).
    """

    model: Any
    printed_terms: Any
    max_rel_error: float
    max_rel_error_perturbed: float
    tolerance: float
    verified: bool

    def to_dict(self) -> dict:
        terms = {e: [t.text for t in ts] for e, ts in self.printed_terms.terms.items()}
        return {
            "verified": self.verified,
            "tolerance": self.tolerance,
            "max_rel_error": self.max_rel_error,
            "max_rel_error_perturbed": self.max_rel_error_perturbed,
            "printed_terms": terms,
        }


@dataclasses.dataclass(frozen=True)
class ValidationReport:
    """A model validated against the reference over the actuator box.

    Attributes:
        model: The validated model object itself (the gate checks identity).
        model_name: Its name.
        params: Parameters of the validation.
        tolerance: Relative tolerance per entry (against the entry scale, see
            :mod:`ppm_pin.validation.statistics`).
        passed: Same convention as ours and every entry within tolerance.
        spec: How the states were sampled.
        sample: The states.
        reference_name: The reference model's name.
        convention: Row convention detected (identity when the model uses ours).
        convention_evidence: Numbers behind the convention decision.
        entries: Per-entry statistics (after undoing ``convention``).
        motion: Effect on accelerations and forces (after undoing ``convention``).
        raw_motion: The same for the model as given (differs only under a convention).
        findings: What is different and why (empty when the model agrees).
        corrected: The corrected model when corrections were identified, else ``None``.
        attributions: Per failing entry, the raw attribution result (for inspection).
        reference_values: Reference entries over the sample, ``{entry: (N,)}``.
        candidate_values: Candidate entries after undoing the convention, ``{entry: (N,)}``.
        timing: Wall times [s] (``reference``, ``candidate``, ``checks``, ``diagnosis``, ``total``).
        notes: Remarks (e.g. terms that do not sum to the model).
        checks: The engine's properties of ``M`` and ``C`` (:class:`~ppm_pin.validation.Check`:
            ``symmetry``, ``positive-definite``, ``skew``, ``power-balance``), on the model with its
            row convention undone; ``passed`` needs every one.
        check_notes: The engine's remarks on them (states left out of the differences).
    """

    model: Any
    model_name: str
    params: Parameters
    tolerance: float
    passed: bool
    spec: SampleSpec
    sample: StateSample
    reference_name: str
    convention: RowConvention
    convention_evidence: dict
    entries: dict[str, EntryStats]
    motion: MotionStats
    raw_motion: MotionStats
    findings: tuple[Finding, ...]
    corrected: CorrectedModel | None
    attributions: dict
    reference_values: dict[str, np.ndarray]
    candidate_values: dict[str, np.ndarray]
    timing: dict[str, float]
    notes: tuple[str, ...] = ()
    checks: tuple[Check, ...] = ()
    check_notes: tuple[str, ...] = ()

    coordinates = ("d1", "d3")
    """The coordinates validated: the paper's actuator positions [m] (eq. (5))."""

    @property
    def failed_entries(self) -> tuple[str, ...]:
        """Entries outside the tolerance."""
        return tuple(e for e in ENTRIES if not self.entries[e].passed)

    def findings_of(self, kind: str) -> tuple[Finding, ...]:
        """Findings of one kind."""
        if kind not in FINDING_KINDS:
            raise UnknownNameError(f"unknown finding kind {kind!r}; expected one of {FINDING_KINDS}")
        return tuple(f for f in self.findings if f.kind == kind)

    def summary(self) -> str:
        """A few lines: verdict, worst entry, convention and findings."""
        verdict = "PASSED" if self.passed else "FAILED"
        worst = max(self.entries.values(), key=lambda s: s.max_rel)
        lines = [
            f"{self.model_name}: {verdict} validation against {self.reference_name} over {len(self.sample)} "
            f"states (tol {self.tolerance:.1e} relative); worst entry {worst.entry}: max rel error "
            f"{worst.max_rel:.3e} ({worst.max_abs:.3e} {worst.unit})",
        ]
        if not self.convention.is_identity:
            lines.append(f"convention: {self.convention.label()} (errors measured after undoing it)")
        lines.append(
            f"accelerations: max |dqdd| {self.motion.a_max_abs:.3e} m/s^2; computed-torque force error "
            f"max {self.motion.tau_max_abs:.3e} N"
        )
        for f in self.findings:
            lines.append("  " + f.summary())
        failed = [c for c in self.checks if not c.passed]
        if failed:
            lines.append("failing checks: " + "; ".join(c.summary() for c in failed))
        if self.corrected is not None:
            state = "verified" if self.corrected.verified else "NOT verified"
            lines.append(
                f"corrected model {state}: max rel error {self.corrected.max_rel_error:.2e} (Table I), "
                f"{self.corrected.max_rel_error_perturbed:.2e} (perturbed parameters)"
            )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Machine-readable form; the schema is documented in ``docs/validation.md``."""
        s = self.spec
        d = {
            "schema": _SCHEMA,
            "model": self.model_name,
            "reference": self.reference_name,
            "passed": self.passed,
            "tolerance": self.tolerance,
            "params": dataclasses.asdict(self.params),
            "sample": {
                "n_states": len(self.sample),
                "grid": s.grid_side,
                "n_random": len(self.sample) - self.sample.n_grid,
                "qd_max": s.qd_max,
                "qdd_max": s.qdd_max,
                "grid_qd": list(s.grid_velocity),
                "seed": s.seed,
            },
            "convention": {**self.convention.to_dict(), "evidence": self.convention_evidence},
            "entries": {e: self.entries[e].to_dict() for e in ENTRIES},
            "motion": self.motion.to_dict(),
            "raw_motion": self.raw_motion.to_dict(),
            "findings": [f.to_dict() for f in self.findings],
            "corrected_model": None if self.corrected is None else self.corrected.to_dict(),
            "timing": dict(self.timing),
            "notes": list(self.notes),
            "checks": [c.to_dict() for c in self.checks],
            "check_notes": list(self.check_notes),
        }
        return json_safe(d)
