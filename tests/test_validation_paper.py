"""The harness on the paper's printed eqs. (8)-(14): every discrepancy named, none where they agree."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ppm_pin.errors import UnvalidatedModelError
from ppm_pin.paper.symbolic import derived_model, paper_model
from ppm_pin.paper.symbolic.symbols import l, m2, r2
from ppm_pin.paper.symbolic.terms import TermModel, paper_term_set
from ppm_pin.paper.validation import validate
from ppm_pin.validation import approve

from .validation_models import parse

N_STATES = 600
VERIFY_TOL = 1e-10


@pytest.fixture(scope="module")
def paper_report():
    return validate(paper_model(), n_states=N_STATES)


def test_paper_findings_are_exactly_the_discrepancies(paper_report):
    keys = {(f.kind, f.equation, f.entry, f.term_index) for f in paper_report.findings}
    assert keys == {
        ("convention", None, None, None),
        ("dimension", "8", "M11", 2),  # -m2 r2^2 / l2: kg m, should be -m2 r2 / l2
        ("sign", "8", "M11", 5),  # -mp/4 -> +mp/4
        ("sign", "9", "M12", 3),  # -mp/4 -> +mp/4
        ("sign", "10", "M21", 3),  # M21 = -M12 carries eq. (9)'s sign error
        ("sign", "11", "M22", 5),  # +mp/4 -> -mp/4 (in the printed, F3 along -X, row)
    }
    assert not any(f.entry in ("C1", "C2") for f in paper_report.findings)  # eqs. (12)-(14) agree


def test_paper_convention_is_f3_along_minus_x(paper_report):
    assert paper_report.convention.signs == (1, -1) and paper_report.convention.order == (0, 1)
    assert paper_report.entries["C1"].passed and paper_report.entries["C2"].passed
    assert not paper_report.passed


def test_paper_corrections(paper_report):
    printed = paper_term_set().terms
    by_key = {(f.entry, f.term_index): f for f in paper_report.findings if f.entry}
    assert sp.simplify(parse(by_key[("M11", 2)].correction) + m2 * r2 / l) == 0
    for key in (("M11", 5), ("M12", 3), ("M21", 3), ("M22", 5)):
        flipped = -printed[key[0]][key[1]].expr
        assert sp.simplify(parse(by_key[key].correction) - flipped) == 0, key
    assert all(f.verified for f in paper_report.findings)


def test_paper_corrected_model_matches_reference(paper_report, ref):
    c = paper_report.corrected
    assert c.verified
    assert c.max_rel_error <= VERIFY_TOL and c.max_rel_error_perturbed <= VERIFY_TOL
    # Independent check on fresh states, straight against the Pinocchio reference.
    rng = np.random.default_rng(11)
    p = ref.params
    q = rng.uniform(p.actuator_lower, p.actuator_upper, size=(50, 2))
    qd = rng.uniform(-0.5, 0.5, size=(50, 2))
    M_ref, C_ref = ref.dynamics(q, qd)
    M, C = c.model.dynamics(q, qd)
    np.testing.assert_allclose(M, M_ref, rtol=0, atol=VERIFY_TOL * np.abs(M_ref).max())
    np.testing.assert_allclose(C, C_ref, rtol=0, atol=VERIFY_TOL * np.abs(C_ref).max())


def test_paper_model_and_its_terms_agree(paper_report):
    # The harness recognised paper_model()'s terms; the same terms as a TermModel give the same findings.
    again = validate(TermModel(paper_term_set()), n_states=N_STATES)
    summary = [f.summary() for f in again.findings]
    assert summary == [f.summary() for f in paper_report.findings]


def test_gate_refuses_the_paper_and_accepts_the_derived_model(paper_report):
    with pytest.raises(UnvalidatedModelError):
        approve(paper_report.model, paper_report)
    model = derived_model()
    report = validate(model, n_states=N_STATES)
    assert report.passed and report.findings == ()
    assert approve(model, report).model is model
    with pytest.raises(UnvalidatedModelError):
        approve(derived_model(), report)  # another object: the report does not validate it


def test_finding_magnitudes_are_physical(paper_report):
    f = next(f for f in paper_report.findings if (f.entry, f.term_index) == ("M12", 3))
    # Flipping -mp/4 changes M12 by mp/2 everywhere [kg].
    assert f.magnitude.max_abs == pytest.approx(paper_report.params.mp / 2, rel=1e-9)
    assert f.magnitude.unit == "kg"
    assert f.magnitude.qdd_max_abs > 0 and f.magnitude.force_max_abs > 0


FIRST_ORDER_MARGIN = 1.5
"""The first-order acceleration change of a finding, ``-M^{-1}(dM qdd + dC)``, differs from the
re-evaluated one by ``M1^{-1} dM`` times it (exact identity), so its relative disagreement is at
most ``max_n |M1^{-1} dM|``; each of the paper's findings changes M by at most ~8 % of its scale.
Margin 1.5 on that bound."""


def test_finding_sensitivity_cross_checked_by_the_derivatives(paper_report):
    mass = [f for f in paper_report.findings if f.magnitude is not None and f.magnitude.unit == "kg"]
    assert mass
    for f in mass:
        mg = f.magnitude
        assert mg.qdd_first_order_max_abs == pytest.approx(mg.qdd_max_abs, rel=0.1), f.summary()
        # second order: the disagreement is bounded by the relative size of the correction
        assert mg.qdd_first_order_agreement <= FIRST_ORDER_MARGIN * 0.08, f.summary()
    # the report shows both routes
    from ppm_pin.paper.reports.validation_report import format_findings

    assert "first order -M^-1 (dM qdd + dC)" in format_findings(paper_report)
