"""One validation for any mechanism: ``validate(candidate, reference)``, its checks and its findings.

The five-bar's candidates are closed forms written by hand (``chain_closed_forms.py``: the loop
closed by the circle intersection, Jourdain's principle; independent of Pinocchio's tree and its
numerical closure), correct or with one planted error: a reversed coordinate, the coordinates in
another order, a dropped velocity term, a wrong mass, every mass in grams, gravity's sign. The
spatial tripod's and the geared four-bar's candidates are a second load of the same file, with
one body's inertia changed (``with_inertias``) or seen in other coordinates. Each planted error
is caught (the gate refuses) and named in the mechanism's own coordinates and bodies; each
correct candidate passes every check.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.errors import ArgumentTypeError, UnvalidatedModelError
from ppm_pin.validation.checks import CHECK_KINDS, DIFFERENCE_TOL
from ppm_pin.validation.gate import approve
from ppm_pin.validation.inertial_attribution import body_labels, inertial_parameters, reduced_regressor
from ppm_pin.validation.validator import validate

from . import chain_closed_forms as cf

HERE = Path(__file__).parent / "mechanisms"
N_STATES = 96
SEED = 4
ROUNDING = 1e-10  # two exact routes to the same numbers (closure solves, hand kinematics)


class InOtherCoordinates:
    """A correct model written in other coordinates ``x_c = T x`` (``T`` a signed permutation or a diagonal
    of unit factors), its forces the duals ``F_c = T^{-T} F``: ``M_c = T^{-T} M T^{-1}``."""

    def __init__(self, model, T, name: str):
        self.model, self.T, self.name = model, np.asarray(T, dtype=float), name
        self.Ti = np.linalg.inv(self.T)

    def dynamics(self, xc, uc):
        x = np.asarray(xc, dtype=float) @ self.Ti.T
        u = np.asarray(uc, dtype=float) @ self.Ti.T
        M, b = self.model.dynamics(x, u)
        return np.einsum("ji,njk,kl->nil", self.Ti, M, self.Ti), np.einsum("ji,nj->ni", self.Ti, b)

    def mass_matrix(self, x):
        return self.dynamics(x, np.zeros_like(np.atleast_2d(x)))[0]

    def bias(self, x, u):
        return self.dynamics(x, u)[1]


def _in_grams(mech: cf.Planar) -> cf.Planar:
    """The five-bar with every mass entered in grams (its inertias follow the mass, as in ``Bar``)."""
    return dataclasses.replace(mech, bars=tuple(dataclasses.replace(b, mass=1e3 * b.mass) for b in mech.bars))


@pytest.fixture(scope="module")
def chains(tmp_path_factory):
    path = tmp_path_factory.mktemp("five_bar") / "five_bar.urdf"
    path.write_text(cf.five_bar().urdf())
    return {
        "five_bar": lambda: ppm_pin.load(path),
        "tripod": lambda: ppm_pin.load(HERE / "tripod_yaml" / "robot.urdf"),
        "geared": lambda: ppm_pin.load(HERE / "geared_fourbar_urdfplus.urdf"),
        "leg": lambda: ppm_pin.load(HERE / "leg.xml"),
    }


@pytest.fixture(scope="module")
def references(chains):
    return {k: make() for k, make in chains.items()}


def _changed(chain, body: str, *, mass: float = 1.0, inertia: float = 1.0, name: str):
    """``chain`` with one body's mass (centre of mass and inertia at it kept) or rotational inertia scaled."""
    labels = body_labels(chain.model)
    out = [pin.Inertia(i) for i in chain.body_inertias()]
    j = labels.index(body)
    old = out[j]
    out[j] = pin.Inertia(old.mass * mass, old.lever, old.inertia * inertia)
    return chain.with_inertias(out, name=name)


# ------------------------------------------------------------------------------------ correct models
CORRECT = {
    "five_bar": lambda chains: cf.PlanarClosedForm(cf.five_bar(), name="five-bar by hand"),
    "tripod": lambda chains: chains["tripod"](),
    "geared": lambda chains: chains["geared"](),
    "leg": lambda chains: chains["leg"](),  # a free-flyer root: the skew check does not apply
}


@pytest.mark.parametrize("key", sorted(CORRECT))
def test_a_correct_candidate_passes_every_check(key, chains, references):
    candidate = CORRECT[key](chains)
    report = validate(candidate, references[key], n_states=N_STATES, seed=SEED)
    assert report.passed, report.summary()
    assert report.findings == ()
    kinds = tuple(c.kind for c in report.checks)
    floating = references[key].floating_base is not None
    assert kinds == tuple(k for k in CHECK_KINDS if not (floating and k == "skew"))
    assert report.check("entries").measured < ROUNDING
    assert report.check("symmetry").measured < ROUNDING
    assert report.check("positive-definite").measured > 1e-3  # scaled M: its diagonal about 1
    for kind in ("skew", "power-balance"):  # well inside the difference tolerance
        c = report.check(kind)
        assert c is None if (floating and kind == "skew") else c.measured < DIFFERENCE_TOL / 10, c
    assert approve(candidate, report).model is candidate


# ------------------------------------------------------------------------------------ planted errors
def _five(drop=(), mech=None, name="five-bar"):
    return cf.PlanarClosedForm(mech or cf.five_bar(), name=name, drop=drop)


PLANTED = {
    # key: (reference, candidate factory, the finding's kind, its coordinates or bodies, entries, failing checks)
    "five_bar: hip_a reversed": (
        "five_bar",
        lambda c: InOtherCoordinates(_five(), np.diag([-1.0, 1.0]), "hip_a measured the other way"),
        "coordinate-sign",
        {"coordinates": ("hip_a",)},
        {"entries"},
    ),
    "five_bar: coordinates swapped": (
        "five_bar",
        lambda c: InOtherCoordinates(_five(), [[0.0, 1.0], [1.0, 0.0]], "hip_b first"),
        "coordinate-order",
        {"coordinates": ("hip_a", "hip_b")},
        {"entries"},
    ),
    "five_bar: rod_b's velocity term dropped": (
        "five_bar",
        lambda c: _five(("velocity", "rod_b")),
        "velocity-terms",
        {"coordinates": ("hip_a", "hip_b"), "entries": ("C1", "C2")},
        {"entries", "skew", "power-balance"},
    ),
    "five_bar: rod_a 20 % heavy": (
        "five_bar",
        lambda c: _five(("mass", "rod_a", 1.2)),
        "body",
        {"bodies": ("rod_a",)},
        {"entries"},
    ),
    "five_bar: masses in grams": (
        "five_bar",
        lambda c: _five(mech=_in_grams(cf.five_bar()), name="five-bar in grams"),
        "scale",
        {},
        {"entries"},
    ),
    "five_bar: gravity along +z": (
        "five_bar",
        lambda c: _five(("gravity_sign",)),
        "configuration-terms",
        {"coordinates": ("hip_a", "hip_b"), "entries": ("C1", "C2")},
        {"entries"},
    ),
    "tripod: platform 10 % heavy": (
        "tripod",
        lambda c: _changed(c["tripod"](), "platform", mass=1.1, name="heavy platform"),
        "body",
        {"bodies": ("platform",)},
        {"entries"},
    ),
    "tripod: slides in the order 2, 3, 1": (
        "tripod",
        lambda c: InOtherCoordinates(c["tripod"](), np.eye(3)[[1, 2, 0]], "slides rotated"),
        "coordinate-order",
        {"coordinates": ("slide_1", "slide_2", "slide_3")},
        {"entries"},
    ),
    "tripod: slide_2 in mm": (
        "tripod",
        lambda c: InOtherCoordinates(c["tripod"](), np.diag([1.0, 1e3, 1.0]), "slide_2 in mm"),
        "coordinate-unit",
        {"coordinates": ("slide_2",)},
        {"entries"},
    ),
    "geared: pinion's inertia 50 % high": (
        "geared",
        lambda c: _changed(c["geared"](), "pinion", inertia=1.5, name="heavy pinion"),
        "body",
        {"bodies": ("pinion",)},
        {"entries"},
    ),
}


@pytest.mark.parametrize("key", sorted(PLANTED))
def test_a_planted_error_is_caught_and_named(key, chains, references):
    ref_key, make, kind, names, failing = PLANTED[key]
    candidate = make(chains)
    report = validate(candidate, references[ref_key], n_states=N_STATES, seed=SEED)
    assert not report.passed
    assert set(report.failed_checks) == failing, report.summary()
    with pytest.raises(UnvalidatedModelError, match="failed validation"):
        approve(candidate, report)
    found = report.findings_of(kind)
    assert len(found) == 1, report.summary()
    finding = found[0]
    for field, expected in names.items():
        assert set(getattr(finding, field)) == set(expected), finding
    for name in (*names.get("coordinates", ()), *names.get("bodies", ())):
        assert name in finding.text
    assert finding.summary() in report.summary()


def test_the_findings_say_what_the_error_is(chains, references):
    """The numbers of the findings: the mass fitted, the unit named, the map undone."""
    five = references["five_bar"]
    heavy = validate(_five(("mass", "rod_a", 1.2)), five, n_states=N_STATES, seed=SEED)
    (body,) = heavy.findings
    assert body.details["hypothesis"] == "mass" and body.explains
    assert body.details["mass"] == pytest.approx(0.36, rel=1e-9)
    assert body.details["reference_mass"] == pytest.approx(0.30, rel=1e-12)
    assert "mass 0.36 kg where the reference has 0.3 kg (+20.0 %)" in body.text
    grams = validate(_five(mech=_in_grams(cf.five_bar())), five, n_states=N_STATES, seed=SEED)
    (scale,) = grams.findings
    assert scale.details["factor"] == 1e3 and "g for kg" in scale.text and scale.explains
    dropped = validate(_five(("velocity", "rod_b")), five, n_states=N_STATES, seed=SEED)
    kinds = [f.kind for f in dropped.findings]
    assert kinds == ["velocity-terms", "unexplained"]  # no body's inertial parameters make it
    assert (
        "velocity-product part" in dropped.findings[0].text
        and "configuration part" in dropped.findings[0].text
    )
    assert dropped.check("skew").coordinates and dropped.check("skew").measured > 1e3 * DIFFERENCE_TOL
    mm = validate(
        InOtherCoordinates(chains["tripod"](), np.diag([1.0, 1e3, 1.0]), "mm"),
        references["tripod"],
        n_states=N_STATES,
        seed=SEED,
    )
    (unit,) = mm.findings
    assert unit.details["factor"] == 1e3 and "mm for m" in unit.text


def test_a_map_and_an_error_together(references):
    """hip_b reversed *and* rod_a heavy: the map is undone, then the body named."""
    wrong = InOtherCoordinates(_five(("mass", "rod_a", 1.2)), np.diag([1.0, -1.0]), "both")
    report = validate(wrong, references["five_bar"], n_states=N_STATES, seed=SEED)
    assert [f.kind for f in report.findings] == ["coordinate-sign", "body"]
    sign, body = report.findings
    assert sign.coordinates == ("hip_b",) and not sign.explains
    assert body.bodies == ("rod_a",) and body.details["mass"] == pytest.approx(0.36, rel=1e-9)


def test_symmetry_and_positive_definiteness_are_checked(references):
    good = _five()

    class Broken:
        name = "broken"

        def __init__(self, how):
            self.how = how

        def dynamics(self, x, u):
            M, b = good.dynamics(x, u)
            M = M.copy()
            if self.how == "asymmetric":
                M[:, 0, 1] *= 1.1  # M12 transcribed wrong, M21 right
            else:  # an indefinite M: hip_b's diagonal with the wrong sign
                M[:, 1, 1] *= -1.0
            return M, b

        def mass_matrix(self, x):
            return self.dynamics(x, np.zeros_like(np.atleast_2d(x)))[0]

        def bias(self, x, u):
            return self.dynamics(x, u)[1]

    asym = validate(Broken("asymmetric"), references["five_bar"], n_states=N_STATES, seed=SEED)
    assert "symmetry" in asym.failed_checks and asym.check("symmetry").coordinates in (
        ("hip_a", "hip_b"),
        ("hip_b", "hip_a"),
    )
    assert "M(hip_a, hip_b) - M(hip_b, hip_a)" in asym.check("symmetry").evidence
    indefinite = validate(Broken("indefinite"), references["five_bar"], n_states=N_STATES, seed=SEED)
    pd = indefinite.check("positive-definite")
    assert not pd.passed and pd.measured < 0 and "hip_b" in pd.evidence


# ------------------------------------------------------------------------------------ the regressor
@pytest.mark.parametrize("key", ["five_bar", "tripod", "geared", "leg"])
def test_the_reduced_regressor_is_the_inverse_dynamics(key, references):
    """``S^T Y(q, v, S u' + s) pi`` is the chain's own inverse dynamics (no armature or springs in these files)."""
    chain = references[key]
    report = validate(chain, chain, n_states=24, seed=SEED)  # its states: closed, nonsingular
    x, u, a = report.sample.q, report.sample.v, report.sample.a
    A = reduced_regressor(chain, x, u, a)
    F = chain.inverse_dynamics(x, u, a)
    np.testing.assert_allclose(
        A @ inertial_parameters(chain.model), F, rtol=0, atol=ROUNDING * np.abs(F).max()
    )


def test_a_coupling_reflects_the_rotor_and_hides_its_mass(chains, references):
    """The gear's ratio is a row of the closure, so it is in S: the pinion's inertia about its axis enters the
    motor coordinate (and is named when wrong); its mass, on the axis, moves nothing and cannot be seen."""
    ref = references["geared"]
    hidden = validate(_changed(chains["geared"](), "pinion", mass=3.0, name="pinion 3x heavier"), ref)
    assert hidden.passed  # the same dynamics: no test can see it
    seen = validate(
        _changed(chains["geared"](), "pinion", inertia=1.5, name="pinion"), ref, n_states=N_STATES
    )
    (body,) = seen.findings
    assert body.bodies == ("pinion",) and body.details["hypothesis"] in ("scale", "inertia")


# ------------------------------------------------------------------------------------ the API
def test_any_model_with_states_is_a_reference(references):
    """A reference that is no loaded mechanism: the states given; no body attribution (it has no tree)."""
    chain = references["five_bar"]
    states = validate(chain, chain, n_states=40, seed=SEED).sample
    hand = _five()
    hand.nq = hand.nv = 2
    report = validate(_five(("mass", "rod_a", 1.2)), hand, states=(states.q, states.v, states.a))
    assert not report.passed and report.coordinates == ("hip_a", "hip_b")
    assert [f.kind for f in report.findings] == ["unexplained"]
    assert any("attribution to bodies needs a loaded mechanism" in n for n in report.notes)
    assert validate(_five(), hand, states=(states.q, states.v, states.a)).passed
    with pytest.raises(ArgumentTypeError, match="states=.*validation_states"):
        validate(_five(), hand)

    class Sampled(cf.PlanarClosedForm):  # a reference with its own state sampler
        nx = nu = 2

        def validation_states(self, n_states, seed=0):
            k = np.random.default_rng(seed).integers(0, len(states.q), n_states)
            return states.q[k], states.v[k], states.a[k]

    sampled = validate(_five(("velocity", "rod_b")), Sampled(cf.five_bar()), n_states=30, seed=1)
    assert len(sampled.sample.q) == 30 and not sampled.passed
    assert [f.kind for f in sampled.findings] == ["velocity-terms", "unexplained"]
    with pytest.raises(ArgumentTypeError, match="states must be a triple"):
        validate(_five(), hand, states=(states.q, states.v))


def test_the_report_is_machine_readable(references):
    import json

    report = validate(_five(("velocity", "rod_b")), references["five_bar"], n_states=32, seed=SEED)
    data = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    assert data["schema"] == "ppm_pin.chain_validation_report/2"
    assert data["failed_checks"] == ["entries", "skew", "power-balance"]
    assert [f["kind"] for f in data["findings"]] == ["velocity-terms", "unexplained"]
    assert {c["kind"] for c in data["checks"]} == set(CHECK_KINDS)


# ------------------------------------------------------------------------------------ the paper's plug-in
def test_the_papers_harness_runs_the_engines_checks():
    """The paper's harness adds its diagnosis on top of the engine's checks, run at its own states."""
    from ppm_pin.paper.symbolic import derived_model, paper_model
    from ppm_pin.paper.validation import validate as validate_paper

    derived = validate_paper(derived_model(), n_states=600)
    assert derived.passed and [c.kind for c in derived.checks] == [k for k in CHECK_KINDS if k != "entries"]
    assert all(c.passed for c in derived.checks)
    assert derived.to_dict()["checks"][0]["kind"] == "symmetry"
    printed = validate_paper(paper_model(), n_states=600)
    # its row convention undone, the printed model is a Lagrangian model: its errors are in the terms
    assert not printed.passed and not printed.convention.is_identity
    assert all(c.passed for c in printed.checks), [c.summary() for c in printed.checks]
    assert (
        max(c.measured for c in printed.checks if c.kind in ("skew", "power-balance")) < DIFFERENCE_TOL / 100
    )
