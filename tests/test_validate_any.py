"""One validation for any mechanism: ``validate(candidate, reference)``, its checks and its findings.

The five-bar's candidates are closed forms written by hand (``chain_closed_forms.py``: the loop
closed by the circle intersection, Jourdain's principle; independent of Pinocchio's tree and its
numerical closure), correct or with one planted error: a reversed coordinate, the coordinates in
another order, a dropped velocity term, a wrong mass, every mass in grams, gravity's sign. The
spatial tripod's and the geared four-bar's candidates are a second load of the same file, with
one body's inertia changed (``with_inertias``) or seen in other coordinates. Each planted error
is caught (the gate refuses) and named in the mechanism's own coordinates and bodies; each
correct candidate passes every check. On a floating base (the MJCF leg; a four-bar on a free
trunk, with its hand-derived Kirchhoff equations) the skew of ``Mdot - 2C`` is checked in the
tangent space. A candidate identified from data passes with looser, stated tolerances.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin.errors import ArgumentTypeError, ParameterError, UnvalidatedModelError
from ppm_pin.validation.checks import CHECK_KINDS, DEFAULT_TOLERANCE, DIFFERENCE_TOL, Tolerances
from ppm_pin.validation.gate import approve
from ppm_pin.validation.inertial_attribution import _body_labels, _inertial_parameters, _reduced_regressor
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
    labels = _body_labels(chain.model)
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
    "leg": lambda chains: chains["leg"](),  # a free-flyer root: the skew in its tangent space
}


@pytest.mark.parametrize("key", sorted(CORRECT))
def test_a_correct_candidate_passes_every_check(key, chains, references):
    candidate = CORRECT[key](chains)
    report = validate(candidate, references[key], n_states=N_STATES, seed=SEED)
    assert report.passed, report.summary()
    assert report.findings == ()
    assert tuple(c.kind for c in report.checks) == CHECK_KINDS
    assert report.check("entries").measured < ROUNDING
    assert report.check("symmetry").measured < ROUNDING
    assert report.check("positive-definite").measured > 1e-3  # scaled M: its diagonal about 1
    for kind in ("skew", "power-balance"):  # well inside the difference tolerance
        c = report.check(kind)
        assert c.measured < DIFFERENCE_TOL / 10, c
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


COMPOSED = {
    # key: (reference, candidate factory, {finding kind: its coordinates}, the unit named)
    "tripod: slides in the order 2, 3, 1, the second of them (slide_3) in mm": (
        "tripod",
        lambda c: InOtherCoordinates(
            c["tripod"](), np.diag([1.0, 1e3, 1.0]) @ np.eye(3)[[1, 2, 0]], "mm, rotated"
        ),
        {"coordinate-order": ("slide_1", "slide_2", "slide_3"), "coordinate-unit": ("slide_3",)},
        "mm for m",
    ),
    "tripod: slide_3 in inches, then the slides in the order 2, 3, 1": (
        "tripod",
        lambda c: InOtherCoordinates(
            c["tripod"](), np.eye(3)[[1, 2, 0]] @ np.diag([1.0, 1.0, 1 / 0.0254]), "in"
        ),
        {"coordinate-order": ("slide_1", "slide_2", "slide_3"), "coordinate-unit": ("slide_3",)},
        "inches for m",
    ),
    "tripod: slide_1 reversed and in mm": (
        "tripod",
        lambda c: InOtherCoordinates(c["tripod"](), np.diag([-1e3, 1.0, 1.0]), "slide_1 in -mm"),
        {"coordinate-sign": ("slide_1",), "coordinate-unit": ("slide_1",)},
        "mm for m",
    ),
    "five_bar: hip_b first, hip_a in degrees": (
        "five_bar",
        lambda c: InOtherCoordinates(
            _five(), np.diag([1.0, 180.0 / np.pi]) @ [[0.0, 1.0], [1.0, 0.0]], "deg"
        ),
        {"coordinate-order": ("hip_a", "hip_b"), "coordinate-unit": ("hip_a",)},
        "degrees for radians",
    ),
}


@pytest.mark.parametrize("key", sorted(COMPOSED))
def test_a_permutation_with_a_unit_is_found_and_both_named(key, chains, references):
    """A composition of maps (an order or a sign, and a unit on one coordinate): both named, undone
    together every entry agrees, and the properties hold on the candidate with the map undone."""
    ref_key, make, expected, unit = COMPOSED[key]
    candidate = make(chains)
    report = validate(candidate, references[ref_key], n_states=N_STATES, seed=SEED)
    assert report.failed_checks == ("entries",), report.summary()
    assert [f.kind for f in report.findings] == list(expected), report.summary()
    for finding in report.findings:
        assert finding.explains and set(finding.coordinates) == set(expected[finding.kind]), finding
        assert all(c in finding.text for c in expected[finding.kind])
    assert unit in report.findings_of("coordinate-unit")[0].text
    with pytest.raises(UnvalidatedModelError):
        approve(candidate, report)


def test_a_composed_map_and_an_error_together(chains, references):
    """The slides reordered, one in mm, *and* the platform 10 % heavy: the map explains in part, its
    mirror image fits as well (the tripod's symmetry) and is named, then the body is found."""
    heavy = _changed(chains["tripod"](), "platform", mass=1.1, name="heavy platform")
    wrong = InOtherCoordinates(heavy, np.diag([1.0, 1e3, 1.0]) @ np.eye(3)[[1, 2, 0]], "all three")
    report = validate(wrong, references["tripod"], n_states=N_STATES, seed=SEED)
    assert [f.kind for f in report.findings] == ["coordinate-order", "coordinate-unit", "body"]
    order, unit, body = report.findings
    assert not order.explains and not unit.explains and unit.coordinates == ("slide_3",)
    assert order.details["order"] == ["slide_2", "slide_3", "slide_1"]
    assert order.details["equivalent_maps"] == ["order (slide_3, slide_2, slide_1), factors (1, 1000, 1)"]
    assert "a symmetry of the mechanism" in order.text
    assert body.bodies == ("platform",) and body.explains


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
    A = _reduced_regressor(chain, x, u, a)
    F = chain.inverse_dynamics(x, u, a)
    np.testing.assert_allclose(
        A @ _inertial_parameters(chain.model), F, rtol=0, atol=ROUNDING * np.abs(F).max()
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
    assert data["schema"] == "ppm_pin.chain_validation_report/3"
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


# ------------------------------------------------------------------------------------ a floating base
class WithoutGyroscopicTorque(cf.FloatingClosedForm):
    """The four-bar on a free trunk with ``w x p_w`` (Euler's gyroscopic torque) left out of the trunk's
    angular rows: a velocity-product error that does no work (``w . (w x p_w) = 0``), so the power
    balance cannot see it; the skew of ``Mdot - 2C`` can."""

    def dynamics(self, x, u):
        M, C = super().dynamics(x, u)
        u = np.atleast_2d(np.asarray(u, dtype=float))
        p = np.einsum("nij,nj->ni", M, u)
        C = C.copy()
        C[:, 3:6] -= np.cross(u[:, 3:6], p[:, 3:6])
        return M, C


@pytest.fixture(scope="module")
def free_four_bar(tmp_path_factory):
    path = tmp_path_factory.mktemp("floating") / "four_bar_on_a_trunk.urdf"
    path.write_text(cf.four_bar().urdf(floating=True))
    return ppm_pin.load(path, floating_base=True)


def test_the_skew_is_checked_in_the_tangent_space_of_a_floating_base(free_four_bar):
    """A free-flyer root's LOCAL twist is no coordinate rate: Mdot is differenced on its Lie group and C
    has the bracket term of the twist; the hand-derived Kirchhoff equations then hold the skew like a
    second load of the file does, and a work-free error the power balance misses fails it."""
    for candidate in (cf.FloatingClosedForm(), free_four_bar):
        report = validate(candidate, free_four_bar, n_states=N_STATES, seed=SEED)
        assert report.passed, report.summary()
        skew = report.check("skew")
        assert skew is not None and skew.measured < DIFFERENCE_TOL / 100, skew
        assert not any("skew" in n for n in report.notes)
    wrong = validate(WithoutGyroscopicTorque(), free_four_bar, n_states=N_STATES, seed=SEED)
    assert set(wrong.failed_checks) == {"entries", "skew"}, wrong.summary()
    assert wrong.check("power-balance").measured < DIFFERENCE_TOL / 100  # it does no work
    skew = wrong.check("skew")
    assert skew.measured > 1e3 * DIFFERENCE_TOL
    assert set(skew.coordinates) <= {f"root_joint.{c}" for c in ("wx", "wy", "wz")}, skew
    assert wrong.failed_entries == ("C4", "C5", "C6")


# ------------------------------------------------------------------------------------ tolerances
class Identified:
    """A model identified from measured data: every entry of M and b the reference's times its own
    factor ``1 + eps r`` (``r`` seeded in [-1, 1]; M12 and M21 fitted apart, so M is not quite
    symmetric, and b's rows apart from M, so C is not quite M's): right to ``eps``, no better."""

    def __init__(self, model, eps: float, n: int, seed: int = 7):
        rng = np.random.default_rng(seed)
        self.model, self.name = model, f"identified to {eps:g}"
        self.fM = 1.0 + eps * rng.uniform(-1.0, 1.0, (n, n))
        self.fb = 1.0 + eps * rng.uniform(-1.0, 1.0, n)

    def dynamics(self, q, v):
        M, b = self.model.dynamics(q, v)
        return M * self.fM, b * self.fb

    def mass_matrix(self, q):
        return self.dynamics(q, np.zeros_like(np.atleast_2d(q)))[0]

    def bias(self, q, v):
        return self.dynamics(q, v)[1]


NOISY_RUN = {"n_states": N_STATES, "seed": SEED, "a_max": 1.0}
LOOSE = {"entries": 1e-3, "symmetry": 1e-3, "skew": 1e-3, "power-balance": 1e-3}


def test_a_noisy_candidate_passes_with_stated_tolerances(references):
    five = references["five_bar"]  # accelerations within 1: the power's defect is not lost under M a
    noisy = Identified(_five(), 1e-4, 2)
    strict = validate(noisy, five, **NOISY_RUN)
    assert set(strict.failed_checks) == {"entries", "symmetry", "skew", "power-balance"}, strict.summary()
    loose = validate(noisy, five, **NOISY_RUN, tolerances=LOOSE)
    assert loose.passed, loose.summary()
    assert approve(noisy, loose).model is noisy
    used = {c.kind: c.tolerance for c in loose.checks}
    assert used == {**LOOSE, "positive-definite": 1e-3}  # its margin follows the entries' tolerance
    assert loose.tolerances.as_dict() == used and loose.tolerance == 1e-3
    assert loose.to_dict()["tolerances"] == used
    line = next(s for s in loose.summary().splitlines() if s.startswith("tolerances set by the caller"))
    assert "entries 1.0e-03" in line and "skew 1.0e-03" in line and "power-balance 1.0e-03" in line
    # the same through the dataclass, and a tolerance between the noise and its double fails again
    same = validate(
        noisy,
        five,
        n_states=N_STATES,
        seed=SEED,
        tolerances=Tolerances(entries=1e-3, symmetry=1e-3, skew=1e-3, power_balance=1e-3),
    )
    assert same.passed and same.tolerances == loose.tolerances
    tight_skew = validate(noisy, five, **NOISY_RUN, tolerances={**LOOSE, "skew": 1e-7})
    assert tight_skew.failed_checks == ("skew",)


def test_the_default_tolerances_are_unchanged(references):
    report = validate(_five(), references["five_bar"], n_states=32, seed=SEED)
    assert report.tolerances == Tolerances()
    assert {c.kind: c.tolerance for c in report.checks} == {
        "entries": DEFAULT_TOLERANCE,
        "symmetry": 2 * DEFAULT_TOLERANCE,
        "positive-definite": DEFAULT_TOLERANCE,
        "skew": DIFFERENCE_TOL,
        "power-balance": DIFFERENCE_TOL,
    }
    assert not any(s.startswith("tolerances set") for s in report.summary().splitlines())
    assert validate(_five(), references["five_bar"], n_states=32, seed=SEED, tol=1e-6).tolerances == (
        Tolerances(entries=1e-6)
    )


@pytest.mark.parametrize(
    "tolerances, match",
    [
        ({"skew": -1e-3}, r"skew=-0\.001"),
        ({"entries": float("nan")}, r"entries=nan"),
        ({"positive-definite": float("inf")}, r"positive-definite=inf"),
        ({"power-balance": True}, r"power-balance=True"),
        ({"symmetry": "1e-3"}, r"symmetry='1e-3'"),
        ({"power": 1e-3, "skew": 1e-3}, r"unknown check name\(s\) 'power'; the checks are entries, symmetry"),
        ([1e-3], r"a Tolerances or a mapping"),
    ],
)
def test_bad_tolerances_are_refused_by_name(references, tolerances, match):
    with pytest.raises(ParameterError, match=match):
        validate(_five(), references["five_bar"], n_states=8, tolerances=tolerances)


def test_the_entries_tolerance_is_given_once(references):
    with pytest.raises(ParameterError, match="give the entries' tolerance once"):
        validate(_five(), references["five_bar"], n_states=8, tol=1e-6, tolerances={"entries": 1e-3})
    with pytest.raises(ParameterError, match="give the entries' tolerance once"):
        validate(_five(), references["five_bar"], n_states=8, tol=1e-6, tolerances=Tolerances(entries=1e-3))
    # tol and the other checks' tolerances together are fine
    both = validate(_five(), references["five_bar"], n_states=8, tol=1e-6, tolerances={"skew": 1e-4})
    assert (both.tolerances.entries, both.tolerances.symmetry, both.tolerances.skew) == (1e-6, 2e-6, 1e-4)


def test_the_sampled_speeds_and_accelerations_are_v_max_and_a_max(references):
    report = validate(_five(), references["five_bar"], n_states=64, seed=SEED, v_max=0.05, a_max=0.5)
    assert np.abs(report.sample.v).max() <= 0.05 and np.abs(report.sample.v).max() > 0.04
    assert np.abs(report.sample.a).max() <= 0.5 and np.abs(report.sample.a).max() > 0.4
    with pytest.raises(TypeError, match="qd_max"):  # the old name is gone, no alias
        validate(_five(), references["five_bar"], n_states=8, qd_max=0.05)
    with pytest.raises(ParameterError, match="a_max must be a finite number > 0"):
        validate(_five(), references["five_bar"], n_states=8, a_max=-1.0)
