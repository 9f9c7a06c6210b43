"""Generality of the harness: known errors injected into a hand-written correct model are found, each
of them and nothing else; a correct model gets no findings; conventions are conventions, not errors."""

from __future__ import annotations

import dataclasses

import pytest
import sympy as sp

from ppm_pin.errors import UnvalidatedModelError
from ppm_pin.paper.symbolic.symbols import I2, I4, d1, d1dot, d3, d3dot, l, m2, m3, m4, r2, r4, theta2
from ppm_pin.paper.validation import validate
from ppm_pin.validation import approve

from .validation_models import (
    OffsetBlackBox,
    add_term,
    correct_terms,
    inject,
    negate_row,
    parse,
    swap_rows,
    term_model,
)

N_STATES = 400
VERIFY_TOL = 1e-10  # the harness's verification tolerance for corrected models

_K = m2 * r2**2 + I2 + m4 * r4**2 + I4
_S, _C = sp.sin(theta2), sp.cos(theta2)


def _keys(report):
    return {(f.kind, f.entry, f.term_index) for f in report.findings}


def _same(a, b) -> bool:
    return sp.simplify(a - b) == 0


def test_correct_model_passes_with_no_findings():
    model = term_model(correct_terms())
    report = validate(model, n_states=N_STATES)
    assert report.passed
    assert report.findings == ()
    assert report.corrected is None
    assert report.convention.is_identity
    assert approve(model, report).model is model


def test_three_injected_errors_are_found_and_nothing_else():
    base = correct_terms()
    wrong = inject(
        base,
        {
            ("M12", 0): -(m2 * r2 + m4 * r4) / (2 * l),  # sign flip
            ("C1", 0): -_K * _C * (d3dot - d1dot) ** 2 / (4 * l**3 * _S**4),  # missing factor 1/2 (8 -> 4)
            ("M22", 2): -m4 * r4**2 / l,  # dimensionally wrong (kg m)
        },
    )
    model = term_model(wrong)
    report = validate(model, n_states=N_STATES)
    assert not report.passed
    assert _keys(report) == {("sign", "M12", 0), ("coefficient", "C1", 0), ("dimension", "M22", 2)}
    by_entry = {f.entry: f for f in report.findings}
    for entry, index in (("M12", 0), ("C1", 0), ("M22", 2)):
        assert _same(parse(by_entry[entry].correction), base.terms[entry][index].expr), entry
        assert by_entry[entry].verified
    assert "kg m" in by_entry["M22"].evidence
    assert report.corrected.verified
    assert report.corrected.max_rel_error <= VERIFY_TOL
    assert report.corrected.max_rel_error_perturbed <= VERIFY_TOL
    # The corrected model is a model like any other: it validates and can be approved.
    again = validate(report.corrected.model, n_states=N_STATES)
    assert again.passed and again.findings == ()
    with pytest.raises(UnvalidatedModelError):
        approve(model, report)


@pytest.mark.parametrize(
    "make, expected",
    [
        (lambda b: inject(b, {("M22", 4): sp.S.Zero}), {("missing-term", "M22", None)}),
        (lambda b: add_term(b, "M11", m3), {("extra-term", "M11", 5)}),
        (lambda b: inject(b, {("M11", 2): -m4 * r4 / l}), {("form", "M11", 2)}),  # subscripts 2 <-> 4
    ],
    ids=["missing-term", "extra-term", "subscript-typo"],
)
def test_single_injected_error_kinds(make, expected):
    base = correct_terms()
    report = validate(term_model(make(base)), n_states=N_STATES)
    assert _keys(report) == expected
    assert report.corrected is not None and report.corrected.verified


def test_missing_term_correction_is_the_removed_term():
    base = correct_terms()
    report = validate(term_model(inject(base, {("M22", 4): sp.S.Zero})), n_states=N_STATES)
    (finding,) = report.findings
    assert _same(parse(finding.correction), base.terms["M22"][4].expr)


@pytest.mark.parametrize(
    "make, signs, order, label",
    [
        (lambda b: negate_row(b, 1), (1, -1), (0, 1), "F3 defined along -X"),
        (lambda b: negate_row(b, 0), (-1, 1), (0, 1), "F1 defined along -X"),
        (swap_rows, (1, 1), (1, 0), "order [F3, F1]"),
    ],
    ids=["F3-along-minus-X", "F1-along-minus-X", "rows-swapped"],
)
def test_conventions_are_reported_separately_from_errors(make, signs, order, label):
    report = validate(term_model(make(correct_terms())), n_states=N_STATES)
    assert [f.kind for f in report.findings] == ["convention"]
    assert report.convention.signs == signs and report.convention.order == order
    assert label in report.convention.label()
    # Errors are measured after undoing the convention: every entry agrees ...
    assert all(s.passed for s in report.entries.values())
    # ... but the model as given cannot drive a +X controller, so it does not pass.
    assert not report.passed
    assert report.raw_motion.tau_max_abs > 1.0  # [N]: the row-2 force has the wrong sign


def test_convention_plus_error_reports_both():
    base = correct_terms()
    wrong = negate_row(inject(base, {("M11", 2): -m2 * r2**2 / l}), 1)
    report = validate(term_model(wrong), n_states=N_STATES)
    assert _keys(report) == {("convention", None, None), ("dimension", "M11", 2)}


def test_black_box_model_gets_the_shape_of_its_error_only():
    report = validate(OffsetBlackBox(0.01), n_states=N_STATES)
    assert [(f.kind, f.entry) for f in report.findings] == [("residual", "M11")]
    assert report.failed_entries == ("M11",)
    assert report.corrected is None
    assert report.findings[0].magnitude.max_abs == pytest.approx(0.01, rel=1e-9)


@pytest.mark.parametrize(
    "definition, kind",
    [(sp.acos((d3 - d1) / l), "form"), (sp.acos((d3 - d1) / 2), "dimension")],
    ids=["missing-factor-2", "missing-length"],
)
def test_wrong_auxiliary_definition_is_named_not_its_terms(definition, kind):
    base = correct_terms()
    wrong = dataclasses.replace(base, auxiliary={theta2: definition}, auxiliary_equations={theta2: "theta"})
    report = validate(term_model(wrong), n_states=N_STATES)
    (finding,) = report.findings
    assert finding.kind == kind and finding.equation == "theta" and finding.entry is None
    assert finding.correction == f"theta2 = {sp.sstr(base.auxiliary[theta2])}"
    assert finding.verified and report.corrected.verified


def test_any_reference_with_a_factory_gives_the_same_diagnosis():
    from ppm_pin.paper.symbolic import derived_model

    wrong = inject(correct_terms(), {("M22", 2): -m4 * r4**2 / l})
    report = validate(
        term_model(wrong), n_states=N_STATES, reference=derived_model(), reference_factory=derived_model
    )
    assert report.reference_name == "derived"
    assert _keys(report) == {("dimension", "M22", 2)}
    assert report.corrected.verified and report.notes == ()
