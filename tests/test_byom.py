"""Bring your own model: the natural first attempts get typed errors, a model written in d1, d3 alone is
diagnosed, compare() for another mechanism (docs/byom.md's blocks run in tests/test_readme.py)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from ppm_pin.errors import (
    ArgumentTypeError,
    InputShapeError,
    ParameterError,
    UnknownNameError,
    ValidationError,
)
from ppm_pin.paper.models.closed_form import ENTRIES
from ppm_pin.paper.symbolic import TermModel, TermSet
from ppm_pin.paper.symbolic.symbols import I2, I4, d1, d1dot, d3, d3dot, l, m1, m2, m3, m4, mp, r2, r4
from ppm_pin.paper.validation import validate
from ppm_pin.validation import compare

from .validation_models import correct_terms

ROOT = Path(__file__).resolve().parents[1]
N_STATES = 400
SEED = 11
AGREE = 1e-12  # two exact routes over well-conditioned states (round-off of a 2x2 model)

# A hand-written model in d1, d3 only: no theta2, no auxiliary definitions.
_c = (d3 - d1) / (2 * l)
_s2 = 1 - _c**2
_K = m2 * r2**2 + I2 + m4 * r4**2 + I4
_w2 = (d3dot - d1dot) ** 2
PLAIN = {
    "M11": [m1, m2, -m2 * r2 / l, _K / (4 * l**2 * _s2), mp / (4 * _s2)],
    "M12": [(m2 * r2 + m4 * r4) / (2 * l), -_K / (4 * l**2 * _s2), mp / 2, -mp / (4 * _s2)],
    "M21": [(m2 * r2 + m4 * r4) / (2 * l), -_K / (4 * l**2 * _s2), mp / 2, -mp / (4 * _s2)],
    "M22": [m3, m4, -m4 * r4 / l, _K / (4 * l**2 * _s2), mp / (4 * _s2)],
    "C1": [-_K * _c * _w2 / (8 * l**3 * _s2**2), -mp * _c * _w2 / (8 * l * _s2**2)],
    "C2": [_K * _c * _w2 / (8 * l**3 * _s2**2), mp * _c * _w2 / (8 * l * _s2**2)],
}


def _all(value):
    return {e: list(value) for e in ENTRIES}


@pytest.mark.parametrize(
    "terms, error, words",
    [
        ({"M11": [m1, m2]}, ValidationError, "missing ['M12'"),
        (_all(["m1"]), ArgumentTypeError, "is the text 'm1'"),
        ({e: m1 for e in ENTRIES}, ArgumentTypeError, "must be a list of terms"),
        ({e: "m1" for e in ENTRIES}, ArgumentTypeError, "must be a list of terms"),
        ([m1] * 6, ArgumentTypeError, "must be a mapping"),
        ({**_all([m1]), "M13": [m1]}, UnknownNameError, "['M13']"),
        (_all([None]), ArgumentTypeError, "must be a sympy expression"),
        (_all([object()]), ArgumentTypeError, "must be a sympy expression"),
        (_all([sp.Eq(m1, m2)]), ArgumentTypeError, "must be a sympy expression"),
    ],
    ids=[
        "one-entry",
        "text",
        "bare-expr",
        "bare-text",
        "list",
        "unknown-entry",
        "none",
        "object",
        "equation",
    ],
)
def test_from_terms_refuses_by_name(terms, error, words):
    with pytest.raises(error) as caught:
        TermSet.from_terms(terms)
    assert words in str(caught.value)


def test_from_terms_takes_bare_expressions_numbered_in_order():
    ts = TermSet.from_terms(PLAIN, name="plain")
    assert [t.index for t in ts.terms["M11"]] == list(range(5))
    assert ts.terms["M12"][1].where == "term 2"
    model = TermModel(ts)
    ref = TermModel(correct_terms())
    q = np.array([[0.07, 0.13], [0.09, 0.15]])
    qd = np.array([[0.3, -0.2], [-0.4, 0.1]])
    np.testing.assert_allclose(model.mass_matrix(q), ref.mass_matrix(q), rtol=AGREE)
    np.testing.assert_allclose(model.bias(q, qd), ref.bias(q, qd), rtol=AGREE)


@pytest.mark.parametrize(
    "aux, words",
    [
        ({"theta2": d1}, "keys must be sympy Symbols"),
        ({sp.Symbol("x"): "d1"}, "is the text"),
        ({sp.Symbol("x"): ("a", "b", "c")}, "(label, expression) pair"),
        ([d1], "auxiliary must be a mapping"),
    ],
)
def test_from_terms_refuses_bad_auxiliaries(aux, words):
    with pytest.raises(ArgumentTypeError, match=re.escape(words)):
        TermSet.from_terms(_all([m1]), auxiliary=aux)


def test_term_model_and_validate_refuse_what_is_not_a_model():
    ts = TermSet.from_terms(_all([m1]))
    with pytest.raises(ArgumentTypeError, match=r"TermSet \(build one with TermSet.from_terms"):
        TermModel(_all([m1]))
    with pytest.raises(ArgumentTypeError, match=r"wrap a TermSet in ppm_pin.paper.symbolic.TermModel"):
        validate(ts)
    for bad in ({"M11": [m1]}, lambda q: q, None, "paper"):
        with pytest.raises(ArgumentTypeError, match="mass_matrix"):
            validate(bad)


@pytest.mark.parametrize(
    "kwargs, error, words",
    [
        ({"terms": [m1]}, ArgumentTypeError, "terms must be None"),
        ({"terms": {"M11": [m1]}}, ValidationError, "missing"),
        ({"library": 3}, ArgumentTypeError, "AttributionLibrary"),
        ({"reference": 3}, ArgumentTypeError, "validate(reference=...)"),
        ({"reference_factory": 3}, ArgumentTypeError, "reference_factory"),
        ({"seed": "x"}, ArgumentTypeError, "seed must be an integer >= 0"),
        ({"seed": -1}, ArgumentTypeError, "seed must be an integer >= 0"),
        ({"diagnose": "no"}, ArgumentTypeError, "diagnose must be True or False"),
        ({"params": "paper"}, ArgumentTypeError, "params must be None"),
        ({"tol": True}, ParameterError, "tol must be"),
    ],
)
def test_validate_checks_its_arguments_before_any_work(kwargs, error, words):
    with pytest.raises(error) as caught:
        validate(TermModel(correct_terms()), n_states=16, **kwargs)
    assert words in str(caught.value)


def test_validate_takes_terms_as_a_mapping():
    model = TermModel(TermSet.from_terms(PLAIN))
    report = validate(model, n_states=N_STATES, terms=PLAIN)
    assert report.passed and report.findings == ()


def test_a_model_in_d1_d3_alone_is_diagnosed_term_by_term():
    """Its terms define no theta2; the library's shapes and factors use it (this failed with a
    ValidationError about an unknown symbol theta2 inside the diagnosis)."""
    wrong = {e: list(v) for e, v in PLAIN.items()}
    wrong["C2"][1] = -wrong["C2"][1]
    report = validate(TermModel(TermSet.from_terms(wrong, name="plain")), n_states=N_STATES, seed=SEED)
    assert not report.passed
    assert [(f.kind, f.entry, f.term_index) for f in report.findings] == [("sign", "C2", 1)]
    assert sp.simplify(sp.sympify(report.findings[0].correction, locals=_names()) - PLAIN["C2"][1]) == 0
    assert report.corrected.verified


def _names():
    from ppm_pin.paper.symbolic import symbols as S

    return {s.name: s for s in S.STATE_SYMBOLS + S._PARAMETER_SYMBOLS}


class _TwoMass:
    """A mechanism of our own with two coordinates [rad]: M = [[a + b cos q2, c], [c, a]] (a made-up,
    symmetric positive-definite inertia) and the Christoffel bias of that M, written out by hand."""

    name = "two-mass"

    def __init__(self, b: float = 0.3, christoffel_sign: float = 1.0):
        self.a, self.b, self.c, self.sign = 2.0, b, 0.4, christoffel_sign

    def mass_matrix(self, q):
        q = np.atleast_2d(q)
        m11 = self.a + self.b * np.cos(q[:, 1])
        M = np.empty((q.shape[0], 2, 2))
        M[:, 0, 0], M[:, 0, 1], M[:, 1, 0], M[:, 1, 1] = m11, self.c, self.c, self.a
        return M

    def bias(self, q, qd):
        q, qd = np.atleast_2d(q), np.atleast_2d(qd)
        s = self.b * np.sin(q[:, 1])
        # dM11/dq2 = -b sin q2: C1 = -b sin q2 qd1 qd2, C2 = +b sin q2 qd1^2 / 2
        return np.stack([-s * qd[:, 0] * qd[:, 1], self.sign * 0.5 * s * qd[:, 0] ** 2], -1)

    def dynamics(self, q, qd):
        return self.mass_matrix(q), self.bias(q, qd)


class _TwoMassByDifferences(_TwoMass):
    """The same bias from central differences of M (Christoffel symbols), an independent route."""

    def bias(self, q, qd):
        q, qd = np.atleast_2d(q), np.atleast_2d(qd)
        h = 1e-6
        dM = []
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            dM.append((self.mass_matrix(q + e) - self.mass_matrix(q - e)) / (2 * h))
        C = np.zeros_like(qd)
        for i in range(2):
            for j in range(2):
                for k in range(2):
                    g = dM[k][:, i, j] - 0.5 * dM[i][:, j, k]
                    C[:, i] += g * qd[:, j] * qd[:, k]
        return C


def _states(n=64):
    rng = np.random.default_rng(SEED)
    return rng.uniform(-3, 3, (n, 2)), rng.uniform(-2, 2, (n, 2)), rng.uniform(-5, 5, (n, 2))


def test_compare_agrees_on_two_routes_and_catches_a_sign():
    q, qd, qdd = _states()
    ok = compare(_TwoMass(), _TwoMassByDifferences(), q, qd, qdd, tol=1e-8, units=("kg m^2", "N m"))
    assert ok.passed and ok.n_states == 64 and ok.entries["C1"].unit == "N m"
    assert ok.motion is not None and ok.motion.a_max_abs < 1e-7
    bad = compare(_TwoMass(christoffel_sign=-1.0), _TwoMassByDifferences(), q, qd, tol=1e-8)
    assert bad.failed_entries == ("C2",) and bad.motion is None
    assert "FAIL  C2" in bad.summary() and "ok    C1" in bad.summary()


def test_compare_refuses_bad_arguments():
    q, qd, _ = _states(4)
    with pytest.raises(ArgumentTypeError, match="compare"):
        compare(None, _TwoMass(), q, qd)
    with pytest.raises(ArgumentTypeError, match=r"compare\(reference"):
        compare(_TwoMass(), "x", q, qd)
    with pytest.raises(ParameterError, match="tol"):
        compare(_TwoMass(), _TwoMass(), q, qd, tol=-1.0)
    with pytest.raises(ArgumentTypeError, match="units"):
        compare(_TwoMass(), _TwoMass(), q, qd, units="kg")
    with pytest.raises(InputShapeError):
        compare(_TwoMass(), _TwoMass(), np.zeros((4, 3)), qd)

    class Scalar(_TwoMass):
        def mass_matrix(self, q):
            return np.zeros((2, 2))

    with pytest.raises(ValidationError, match=r"expected \(4, 2, 2\)"):
        compare(Scalar(), _TwoMass(), q, qd)


FIVEBAR = ROOT / "tests" / "mechanisms" / "fivebar_urdfplus.urdf"
FIVEBAR_Q_REFERENCE = [2.0, -1.4455, 1.1, 0.6103]  # hips 2.0 and 1.1 rad, apex up (the closed pose)


def test_a_loaded_mechanism_refuses_to_return_nan_from_finite_input():
    import ppm_pin
    from ppm_pin.errors import ModelEvaluationError

    robot = ppm_pin.load(FIVEBAR, q_reference=FIVEBAR_Q_REFERENCE)
    q, qd = np.array([2.0, 1.1]), np.array([1e200, -1e200])  # finite, but its square overflows
    with np.errstate(all="ignore"), pytest.raises(ModelEvaluationError, match="1e"):
        robot.bias(q, qd)
