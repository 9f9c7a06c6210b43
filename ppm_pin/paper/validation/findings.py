"""Findings: what the harness says is different about a model, in the model's own terms.

Each :class:`Finding` names the equation, the entry and the term it is about,
the evidence (numbers from the data or from dimensional analysis), its
magnitude (how much it changes M or C over the sample, and the accelerations),
and a suggested correction when one was identified *and verified* against the
reference.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ...errors import UnknownNameError

__all__ = ["Finding", "Magnitude", "FINDING_KINDS"]

FINDING_KINDS = (
    "convention",  # a row of eq. (3) in another sign or order (e.g. F3 along -X); not an error
    "dimension",  # a term whose units are not those of its entry (kg for M, N for C)
    "sign",  # a term with the wrong sign
    "coefficient",  # a term with a wrong numerical coefficient
    "form",  # a term with the right units but the wrong factor/subscripts (replaced by another form)
    "extra-term",  # a printed term that is not in the reference
    "missing-term",  # a term of the reference that is not printed
    "residual",  # a model without terms: the shape of its error
    "unexplained",  # an error no edit in the library reproduces
)
"""The kinds of finding, in the order they are reported."""


@dataclasses.dataclass(frozen=True)
class Magnitude:
    """How much a finding matters, measured over the validation sample (Table I parameters).

    Attributes:
        max_abs: Largest change of the entry the correction makes [unit].
        unit: ``"kg"`` or ``"N"``.
        max_rel: ``max_abs`` over the entry's scale (RMS of the reference entry).
        qdd_max_abs: Largest change of the accelerations the correction makes, under the
            reference forces of the typical accelerations [m/s^2] (NaN when not computed).
        force_max_abs: Largest change of the computed-torque force at the typical
            accelerations [N] (NaN when not computed).
        qdd_first_order_max_abs: The same acceleration change from the derivatives,
            ``-M^{-1}(dM qdd + dC)`` to first order in the correction [m/s^2] (NaN when not computed).
        qdd_first_order_agreement: ``max |first order - re-evaluated| / max |re-evaluated|``
            over the sample [-]: second order in the correction, ``O(|M^{-1} dM|)``.
    """

    max_abs: float
    unit: str
    max_rel: float
    qdd_max_abs: float = float("nan")
    force_max_abs: float = float("nan")
    qdd_first_order_max_abs: float = float("nan")
    qdd_first_order_agreement: float = float("nan")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class Finding:
    """One discrepancy (or convention) between a model and the reference.

    Attributes:
        kind: One of :data:`FINDING_KINDS`.
        entry: The model's entry (``"M11"`` ...), ``None`` for a whole-row or auxiliary finding.
        equation: Equation label of the model (``"8"`` for eq. (8)), or ``None``.
        term: The printed term as text (``None`` when the finding is not about one term).
        term_index: 0-based position of the term in its printed sum, or ``None``.
        evidence: Why the harness says so, with numbers.
        magnitude: How much it changes the entry and the accelerations.
        correction: The corrected expression (text), or ``None`` when none was identified.
        verified: True when the correction, together with all others, makes the model match
            the reference (to the harness's verification tolerance).
        details: Machine-readable numbers (fitted coefficient, residuals before/after, ...).
    """

    kind: str
    entry: str | None
    equation: str | None
    term: str | None
    term_index: int | None
    evidence: str
    magnitude: Magnitude | None = None
    correction: str | None = None
    verified: bool = False
    details: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in FINDING_KINDS:
            raise UnknownNameError(f"unknown finding kind {self.kind!r}; expected one of {FINDING_KINDS}")

    @property
    def where(self) -> str:
        """``"eq. (8), M11, term 3"`` style location."""
        parts = []
        if self.equation:
            parts.append(f"eq. ({self.equation})" if self.equation[:1].isdigit() else self.equation)
        if self.entry:
            parts.append(self.entry)
        if self.term_index is not None:
            parts.append(f"term {self.term_index + 1}")
        return ", ".join(parts) or "model"

    def summary(self) -> str:
        """One line: kind, location, term and correction."""
        text = f"[{self.kind}] {self.where}"
        if self.term:
            text += f": {self.term}"
        if self.correction:
            text += f" -> {self.correction}" + ("" if self.verified else " (unverified)")
        return text

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["magnitude"] = None if self.magnitude is None else self.magnitude.to_dict()
        return d
