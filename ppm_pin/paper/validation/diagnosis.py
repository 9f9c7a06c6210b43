"""The diagnosis of a failed comparison: which printed term, sign, factor or convention explains the error.

:class:`Diagnosis` is step 5 of :func:`~ppm_pin.paper.validation.validate`: dimensional
analysis of every printed term (:mod:`~ppm_pin.paper.validation.dimensions`),
attribution of each failing entry's residual to printed terms
(:mod:`~ppm_pin.paper.validation.attribution`), and a corrected model verified against
the reference (:class:`~ppm_pin.paper.validation.report.CorrectedModel`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import sympy as sp

from ...errors import ValidationError
from ...validation.statistics import (
    entry_values,
    first_order_accelerations,
    motion_statistics,
    solve_accelerations,
    with_entries,
)
from ..models.closed_form import ENTRIES, ENTRY_UNITS
from ..parameters import Parameters
from ..symbolic.terms import ModelTerm, TermModel, TermSet, term_set_of
from .attribution import (
    _EXPLAIN_TOL,
    _attribute_entry,
    _build_fit_set,
    _Edit,
    _EntryAttribution,
    _fit_black_box,
)
from .conventions import RowConvention
from .dimensions import _ENTRY_DIMENSIONS, _DimensionIssue, _format_dimension, _to_dim, dimension_of
from .findings import Finding, Magnitude
from .library import AttributionLibrary, default_library
from .report import CorrectedModel
from .sampling import SampleSpec

__all__ = ["Diagnosis", "VERIFY_TOL"]

VERIFY_TOL = 1e-10
"""A corrected model is *verified* when every entry matches the reference to this relative error."""
_TERMS_SUM_TOL = 1e-12
"""A model's terms are used for diagnosis only if they sum to its outputs to this relative error."""
_FIT_SHARE, _ATTRIBUTION_SHARE = 0.3, 0.6  # of a progress bar: the fit set, then the entries' attribution


def _with_library_auxiliaries(terms: TermSet, library: AttributionLibrary) -> TermSet:
    """``terms`` plus the library's auxiliary definitions (``theta2``, ...) that it does not define.

    Library shapes and factors are written in those symbols; a model written directly in
    ``d1, d3`` defines none of them, and its own terms do not use them, so adding them
    changes none of its values."""
    extra = {s: x for s, x in library.auxiliary.items() if s not in terms.auxiliary}
    if not extra:
        return terms
    return dataclasses.replace(terms, auxiliary={**dict(terms.auxiliary), **extra})


@dataclasses.dataclass(kw_only=True)
class Diagnosis:
    """Why a model disagrees with the reference, in the model's own terms (step 5 of :func:`validate`).

    Built by keyword from what the comparison measured; :meth:`run` returns
    ``(findings, corrected model or None, attributions, notes)``.

    Attributes:
        model: The candidate model.
        params: Parameters of the validation.
        spec: The sample specification; ``sample``: the states; ``data``: the reference's values there.
        ref: Reference entries ``{entry: (N,)}``; ``raw``: the candidate's as given;
            ``cand``: the candidate's with its row convention undone.
        scales: RMS of each reference entry (the relative errors' denominators).
        convention: The detected row convention; ``conv_evidence``: the numbers behind it.
        entries: Per-entry error statistics (:class:`~ppm_pin.validation.statistics.EntryStats`).
        terms: The model's additive terms, or None (then :func:`~ppm_pin.paper.symbolic.terms.term_set_of`).
        library: Term shapes and variants to attribute errors to (None: the default library).
        reference: A custom truth, or None (Pinocchio).
        reference_factory: ``params -> reference`` for the perturbed parameter sets.
        n_parameter_sets: Perturbed parameter sets of the attribution fit.
        n_fit_states: States per parameter set of the fit.
        seed: Seed of the fit's parameter sets and states.
        qd_max: Largest actuator speed of the fit's states [m/s].
        progress: Called with the fraction of the diagnosis done, or None.
    """

    model: Any
    params: Parameters
    spec: SampleSpec
    sample: Any
    data: Any
    ref: dict
    raw: dict
    cand: dict
    scales: dict
    convention: RowConvention
    conv_evidence: dict
    entries: dict
    terms: TermSet | None
    library: AttributionLibrary | None
    reference: Any
    reference_factory: Any
    n_parameter_sets: int
    n_fit_states: int
    seed: int
    qd_max: float
    progress: Any = None
    _fit: Any = dataclasses.field(default=None, init=False, repr=False)

    def run(self):
        say = self.progress or (lambda _fraction: None)
        findings: list[Finding] = []
        notes: list[str] = []
        if not self.convention.is_identity:
            findings.append(self._convention_finding())
        terms = self.terms if self.terms is not None else term_set_of(self.model)
        if terms is not None and not self._terms_sum_to_model(terms, notes):
            terms = None
        library = self.library
        failing = [e for e in ENTRIES if not self.entries[e].passed]
        if library is None and (terms is not None or failing):
            library = default_library()
        if terms is not None and library is not None:
            terms = _with_library_auxiliaries(terms, library)
        attributions: dict[str, _EntryAttribution] = {}
        corrected = None
        # ``library`` is set whenever there are terms or failing entries (above).
        wrong_units = (
            self._dimension_problems(terms, library) if terms is not None and library is not None else {}
        )
        edits: list[_Edit] = []
        if terms is not None and library is not None and failing:
            aux_findings, terms = self._check_auxiliaries(terms, library, wrong_units)
            findings += aux_findings
            factory = self.reference_factory
            n_sets = self.n_parameter_sets
            if self.reference is not None and factory is None:
                # A custom truth without a way to re-parametrise it: fit at the nominal parameters only.
                factory, n_sets = (lambda _p: self.reference), 0
                notes.append(
                    "attribution at the nominal parameters only (a custom reference without "
                    "reference_factory): terms that are constant over the workspace cannot be told apart"
                )
            fit = _build_fit_set(self.params, n_sets, self.n_fit_states, self.seed, self.qd_max, factory)
            self._fit = fit
            say(_FIT_SHARE)
            for k, e in enumerate(failing):
                att = _attribute_entry(e, terms, self.convention, fit, library)
                attributions[e] = att
                say(_FIT_SHARE + _ATTRIBUTION_SHARE * (k + 1) / len(failing))
                if att.explained:
                    edits += att.edits
                    if not att.edits and not aux_findings:
                        rel = self.entries[e].max_rel
                        notes.append(
                            f"{e} fails the tolerance ({rel:.2e} of its scale) but matches the reference "
                            f"to {_EXPLAIN_TOL:.0e} with no edit: below what the attribution resolves; "
                            "the tolerance may be tighter than the numerics"
                        )
                else:
                    findings.append(self._unexplained(e, att))
            if (edits or aux_findings) and all(a.explained for a in attributions.values()):
                corrected = self._corrected(terms, edits, library, fit)
                findings = [
                    dataclasses.replace(f, verified=corrected.verified) if f in aux_findings else f
                    for f in findings
                ]
            findings += [
                self._edit_finding(ed, attributions, terms, library, wrong_units, corrected) for ed in edits
            ]
        elif failing and library is not None:
            for e in failing:
                findings.append(self._black_box(e, library))
        # Dimension problems the data did not already account for.
        edited = {(ed.entry, ed.term.index) for ed in edits if ed.term is not None}
        aux_found = {f.details.get("symbol") for f in findings if f.details.get("symbol")}
        for (entry, index), (t, text) in wrong_units.items():
            if entry.startswith("aux:"):
                sym = entry[4:]
                if sym not in aux_found and terms is not None:  # wrong_units is empty without terms
                    label = next((v for k, v in terms.auxiliary_equations.items() if str(k) == sym), None)
                    expr = next(v for k, v in terms.auxiliary.items() if str(k) == sym)
                    findings.append(
                        Finding(
                            "dimension",
                            None,
                            label,
                            f"{sym} = {sp.sstr(expr)}",
                            None,
                            text,
                            details={"symbol": sym},
                        )
                    )
            elif (entry, index) not in edited and t is not None:  # only aux: problems lack a term
                findings.append(Finding("dimension", entry, t.equation, t.text, t.index, text))
        return findings, corrected, attributions, notes

    def _check_auxiliaries(self, terms: TermSet, library: AttributionLibrary, wrong_units: dict):
        """Auxiliary definitions that differ from the library's: findings, and the terms with them fixed."""
        findings = []
        fixed = dict(terms.auxiliary)
        s = self.sample
        trusted = TermSet(terms.terms, dict(library.auxiliary), {}, terms.state_symbols, "library")
        for sym, expr in terms.auxiliary.items():
            if sym not in library.auxiliary or sp.simplify(expr - library.auxiliary[sym]) == 0:
                continue
            mine = terms.evaluate([sym], s.q, s.qd, self.params)[:, 0]
            theirs = trusted.evaluate([sym], s.q, s.qd, self.params)[:, 0]
            scale = float(np.sqrt(np.mean(theirs**2))) or 1.0
            diff = float(np.max(np.abs(mine - theirs))) / scale
            if np.isfinite(diff) and diff <= _TERMS_SUM_TOL:
                continue
            fixed[sym] = library.auxiliary[sym]
            label = terms.auxiliary_equations.get(sym)
            units = wrong_units.get((f"aux:{sym}", -1))
            text = (
                f"the definition {sym} = {sp.sstr(expr)} differs from the library's "
                f"{sym} = {sp.sstr(library.auxiliary[sym])} by up to {diff:.3e} of its RMS over the sample"
                + (f"; {units[1]}" if units else "")
                + ". Terms are attributed with the library's definition."
            )
            findings.append(
                Finding(
                    "dimension" if units else "form",
                    None,
                    label,
                    f"{sym} = {sp.sstr(expr)}",
                    None,
                    text,
                    correction=f"{sym} = {sp.sstr(library.auxiliary[sym])}",
                    details={"symbol": str(sym), "max_rel_difference": diff},
                )
            )
        if not findings:
            return [], terms
        return findings, dataclasses.replace(terms, auxiliary=fixed)

    # -- pieces -----------------------------------------------------------------------------------
    def _terms_sum_to_model(self, terms: TermSet, notes: list[str]) -> bool:
        s = self.sample
        sums = terms.entry_sums(s.q, s.qd, self.params)
        worst = max(float(np.max(np.abs(sums[e] - self.raw[e]))) / self.scales[e] for e in ENTRIES)
        if not np.isfinite(worst) or worst > _TERMS_SUM_TOL:
            notes.append(
                f"the terms '{terms.name}' do not sum to the model's outputs "
                f"(max rel difference {worst:.2e}); "
                "the model is treated as a black box"
            )
            return False
        return True

    def _dimension_problems(self, terms: TermSet, library: AttributionLibrary) -> dict:
        dims = library.symbol_dimensions
        out: dict[tuple[str, int], tuple[ModelTerm | None, str]] = {}
        for e in ENTRIES:
            want = _ENTRY_DIMENSIONS[e]
            for t in terms.terms[e]:
                if t.expr == 0:  # an empty term has any dimension
                    continue
                try:
                    have = dimension_of(t.expr, dims)
                except _DimensionIssue as exc:
                    out[(e, t.index)] = (
                        t,
                        f"{t.where} ({e}): {exc}; every term of {e} must be {_format_dimension(want)}",
                    )
                    continue
                if have != want:
                    out[(e, t.index)] = (
                        t,
                        f"{t.where} ({e}) `{t.text}` has units {_format_dimension(have)}; every term of {e} "
                        f"must be {_format_dimension(want)}",
                    )
        for sym, expr in terms.auxiliary.items():
            label = terms.auxiliary_equations.get(sym, "definition")
            if sym not in dims:
                continue
            want = _to_dim(dims[sym])
            try:
                have = dimension_of(expr, dims)
            except _DimensionIssue as exc:
                out[(f"aux:{sym}", -1)] = (None, f"definition of {sym} (eq. ({label})): {exc}")
                continue
            if have != want:
                out[(f"aux:{sym}", -1)] = (
                    None,
                    f"definition of {sym} (eq. ({label})) has units {_format_dimension(have)}, "
                    f"but {sym} is used as {_format_dimension(want)}",
                )
        return out

    def _convention_finding(self) -> Finding:
        ev = self.conv_evidence
        before = ", ".join(f"{x:.3g}" for x in ev["rows_rms_rel_before"])
        after = ", ".join(f"{x:.3g}" for x in ev["rows_rms_rel_after"])
        sym = ev["mass_matrix_symmetry_defect"]
        anti = ev["mass_matrix_antisymmetry_defect"]
        text = (
            f"{self.convention.label()}: RMS relative error of the two rows of eq. (3) goes from [{before}] "
            f"as given to [{after}] after undoing it. The model's mass matrix has "
            f"max |M12 - M21| = {sym:.3g} and max |M12 + M21| = {anti:.3g} of the M12 scale "
            "(a mass matrix with both forces along +X is symmetric). This is a convention, not an error: "
            "errors below are measured after undoing it, and the model must be converted before it "
            "drives a controller that applies F along +X."
        )
        raw_motion = motion_statistics(
            self.data.M, self.data.C, *with_entries(self.raw), self.sample.q, self.sample.qdd
        )
        conv_motion = motion_statistics(
            self.data.M, self.data.C, *with_entries(self.cand), self.sample.q, self.sample.qdd
        )
        mag = Magnitude(
            max_abs=raw_motion.tau_max_abs,
            unit="N",
            max_rel=raw_motion.tau_max_rel,
            qdd_max_abs=raw_motion.a_max_abs,
            force_max_abs=raw_motion.tau_max_abs,
        )
        return Finding(
            "convention",
            None,
            None,
            None,
            None,
            text,
            mag,
            correction=f"multiply the model's rows by {list(self.convention.signs)} in the order "
            f"{[i + 1 for i in self.convention.order]}",
            verified=True,
            details={
                **self.convention.to_dict(),
                **ev,
                "force_error_as_given_N": raw_motion.tau_max_abs,
                "force_error_after_N": conv_motion.tau_max_abs,
            },
        )

    def _delta(self, edit: _Edit, terms: TermSet, library: AttributionLibrary, q, qd, params) -> np.ndarray:
        new = edit.new
        if edit.uses_library_auxiliaries and library.auxiliary:
            new = new.xreplace(dict(library.auxiliary))
        vals = terms.evaluate([new] + ([edit.old] if edit.old is not None else []), q, qd, params)
        return vals[:, 0] - (vals[:, 1] if edit.old is not None else 0.0)

    def _ours(self, printed_entry: str) -> tuple[str, int]:
        for e in ENTRIES:
            src, s = self.convention.source(e)
            if src == printed_entry:
                return e, s
        raise ValidationError(f"no entry comes from {printed_entry}")  # pragma: no cover

    def _magnitude(self, our: str, delta: np.ndarray) -> Magnitude:
        s = self.sample
        values = dict(self.cand)
        F = np.einsum("nij,nj->ni", self.data.M, s.qdd) + self.data.C
        M0, C0 = with_entries(values)
        values[our] = values[our] + delta
        M1, C1 = with_entries(values)
        exact = solve_accelerations(M1, C1, F) - solve_accelerations(M0, C0, F)  # re-evaluated
        linear = first_order_accelerations(M0, C0, M1 - M0, C1 - C0, F)  # from the derivatives
        dq = np.linalg.norm(exact, axis=-1)
        top = float(np.nanmax(dq))
        gap = float(np.nanmax(np.linalg.norm(linear - exact, axis=-1)))
        dF = np.linalg.norm(np.einsum("nij,nj->ni", M1 - M0, s.qdd) + (C1 - C0), axis=-1)
        m = float(np.max(np.abs(delta)))
        return Magnitude(
            m,
            ENTRY_UNITS[our],
            m / self.scales[our],
            top,
            float(np.max(dF)),
            qdd_first_order_max_abs=float(np.nanmax(np.linalg.norm(linear, axis=-1))),
            qdd_first_order_agreement=gap / top if top > 0.0 else 0.0,
        )

    def _edit_finding(self, edit: _Edit, atts, terms, library, wrong_units, corrected) -> Finding:
        our, sign = self._ours(edit.entry)
        s = self.sample
        delta = sign * self._delta(edit, terms, library, s.q, s.qd, self.params)
        mag = self._magnitude(our, delta)
        residual = self.ref[our] - self.cand[our]
        before = float(np.max(np.abs(residual))) / self.scales[our]
        alone = float(np.max(np.abs(residual - delta))) / self.scales[our]
        att = atts[our]
        t = edit.term
        new_text = "drop the term" if edit.new == 0 else sp.sstr(edit.new)
        n_sets = len(self._fit.params)
        if edit.kind == "missing-term" or t is None:  # a missing term has no printed term
            what = f"missing term `{sp.sstr(edit.new)}` ({edit.label})"
        else:
            what = f"{t.where} `{t.text}`: {edit.label}, fitted coefficient change {edit.coefficient:+.10g}"
        evidence = (
            f"{what}. Least-squares attribution of the {our} residual over the workspace and {n_sets} "
            f"parameter sets: max residual {att.residual_before:.3e} -> {att.residual_after:.1e} of the "
            f"entry scale with the {len(att.edits)} edit(s) of this entry; on the validation sample this "
            f"edit alone takes the max error from {before:.3e} to {alone:.3e}."
        )
        if t is not None and (edit.entry, t.index) in wrong_units:
            evidence = wrong_units[(edit.entry, t.index)][1] + ". " + evidence
        verified = corrected is not None and corrected.verified
        return Finding(
            kind=edit.kind,
            entry=edit.entry,
            equation=t.equation
            if t is not None
            else (terms.terms[edit.entry][0].equation if terms.terms[edit.entry] else None),
            term=None if t is None else t.text,
            term_index=None if t is None else t.index,
            evidence=evidence,
            magnitude=mag,
            correction=new_text,
            verified=verified,
            details={
                "label": edit.label,
                "coefficient": edit.coefficient,
                "stage": att.stage,
                "entry_residual_before": att.residual_before,
                "entry_residual_after": att.residual_after,
                "sample_error_before": before,
                "sample_error_with_this_edit_alone": alone,
                "our_entry": our,
            },
        )

    def _unexplained(self, e: str, att: _EntryAttribution) -> Finding:
        st = self.entries[e]
        src, _ = self.convention.source(e)
        return Finding(
            "unexplained",
            src,
            None,
            None,
            None,
            f"no combination of the printed terms' coefficients, dimension repairs, library shapes, factor "
            f"variants and split terms ({att.n_columns[1]} independent of {att.n_columns[0]} columns) "
            f"reproduces the {e} residual (max {att.residual_before:.3e} of the entry scale)",
            Magnitude(st.max_abs, st.unit, st.max_rel),
        )

    def _black_box(self, e: str, library: AttributionLibrary) -> Finding:
        st = self.entries[e]
        s = self.sample
        n = min(len(s), 2000)
        resid = (self.ref[e] - self.cand[e])[:n]
        from ..symbolic.symbols import STATE_SYMBOLS

        fitted, after = _fit_black_box(
            e, resid, s.q[:n], s.qd[:n], self.params, library, STATE_SYMBOLS, self.scales[e]
        )
        if after <= 1e-9 and fitted:
            shapes = "; ".join(f"{c:+.6g} x ({shape})" for shape, c in fitted)
            text = (
                f"the model gives no terms; at the validation parameters reference minus model in {e} is "
                f"fitted exactly (max residual {after:.1e} of scale) by library shapes: {shapes}. "
                "Shapes that "
                "differ only in parameters (e.g. all constants) cannot be told apart without terms, so this "
                "names the shape of the error, not a printed term."
            )
        else:
            text = (
                f"the model gives no terms; its {e} error (max {st.max_rel:.3e} of scale) is not fitted "
                f"by the library shapes (residual {after:.3e} of scale)"
            )
        return Finding(
            "residual" if after <= 1e-9 and fitted else "unexplained",
            e,
            None,
            None,
            None,
            text,
            Magnitude(st.max_abs, st.unit, st.max_rel),
            details={"shapes": fitted},
        )

    def _corrected(
        self, terms: TermSet, edits: list[_Edit], library: AttributionLibrary, fit
    ) -> CorrectedModel:
        new_terms = {e: list(ts) for e, ts in terms.terms.items()}
        for ed in edits:
            ts = new_terms[ed.entry]
            new = ed.new
            if (
                ed.uses_library_auxiliaries
                and library.auxiliary
                and any(
                    terms.auxiliary.get(s) != library.auxiliary.get(s)
                    for s in new.free_symbols
                    if s in library.auxiliary
                )
            ):
                new = new.xreplace(dict(library.auxiliary))
            if ed.term is None:
                eq = ts[0].equation if ts else "added"
                ts.append(
                    ModelTerm(ed.entry, eq, len(ts), new, f"added by the validation harness ({ed.label})")
                )
            else:
                i = next(k for k, t in enumerate(ts) if t is ed.term)
                ts[i] = dataclasses.replace(ed.term, expr=new, description=f"corrected: {ed.label}")
        printed = terms.replace_terms(
            {e: [t for t in ts if t.expr != 0] for e, ts in new_terms.items()},
            name=f"{terms.name} (corrected)",
        )
        ours = {}
        for e in ENTRIES:
            src, s = self.convention.source(e)
            ours[e] = [
                ModelTerm(e, t.equation, t.index, s * t.expr, t.description) for t in printed.terms[src]
            ]
        model = TermModel(printed.replace_terms(ours), self.params, name=f"{terms.name} (corrected)")
        smp = self.sample
        vals = entry_values(*model.dynamics(smp.q, smp.qd))
        err = max(float(np.max(np.abs(vals[e] - self.ref[e]))) / self.scales[e] for e in ENTRIES)
        err_p = 0.0
        for p, q, qd, r in zip(fit.params[1:], fit.q[1:], fit.qd[1:], fit.ref[1:]):
            sums = model.terms.entry_sums(q, qd, p)
            for e in ENTRIES:
                sc = float(np.sqrt(np.mean(r[e] ** 2))) or 1.0
                err_p = max(err_p, float(np.max(np.abs(sums[e] - r[e]))) / sc)
        if len(fit.params) == 1:
            err_p = float("nan")  # no perturbed parameter sets to check on
        ok = bool(err <= VERIFY_TOL and (err_p <= VERIFY_TOL or len(fit.params) == 1))
        return CorrectedModel(model, printed, err, err_p, VERIFY_TOL, ok)
