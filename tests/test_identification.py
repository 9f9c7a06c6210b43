"""Table II identification: the search recovers what the simulator itself generated, reports trade-offs,
is reproducible, and its plant equals the Pinocchio plant on the fits it reports.

Small searches on a reduced space keep these fast; every synthetic target is produced by the simulator
with known values, so recovery can fail.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ppm_pin.errors import ParameterError
from ppm_pin.paper.control.identification import (
    CATEGORICAL,
    DEFAULT_SPACE,
    SearchSettings,
    SearchSpace,
    Target,
    check_fits,
    evaluate,
    identifiability,
    search,
)
from ppm_pin.paper.parameters import Parameters
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.validation import override

PINOCCHIO_Q_TOL = 1e-9  # [m] closed-form vs Pinocchio plant over a 200 ms record
# The laser reading is quantised and recorded every 0.1 ms, so a settling time can only move in 0.1 ms
# steps (2 units of the 0.05 ms printed precision): a small search must land within one record.
ONE_RECORD_UNITS = 2.0 + 1e-6

_KNOWN = {"wn_hz": 18.0}
_DELAY_MS = (
    0.5  # known and fixed: with the delay free too, (wn, delay) partly trade off on two settling times
)
RECOVERY_TOL_UNIT = 0.05  # recovered wn within this fraction of the (log) searched range


@pytest.fixture(scope="module")
def approvals():
    model = derived_model(Parameters.paper())
    approval = override(model, "test fixture: the derived model is validated in test_symbolic")
    return lambda key: approval


_NEUTRAL = {
    "wn_hz": 50.0,
    "zeta": 1.0,
    "ki_ratio": 0.1,
    "delay_ms": 0.0,
    "lag_ms": 0.0,
    "derivative_cutoff_hz": 250.0,
    "mass_scale": 1.0,
    "coulomb_n": 0.0,
    "static_ratio": 1.0,
    "viscous": 0.0,
    "encoder_noise_um": 0.0,
    "laser_noise_um": 0.0,
    "laser_bandwidth_hz": 1e4,
    "laser_phase": 0.0,
}


def _space(free: dict, **values) -> SearchSpace:
    """``free`` dimensions searched over the given ranges, all others fixed; the default categorical choices."""
    fixed = {k: values.get(k, v) for k, v in _NEUTRAL.items() if k not in free}
    dims = tuple(
        dataclasses.replace(d, low=free[d.name][0], high=free[d.name][1])
        if d.name in free
        else dataclasses.replace(d, low=fixed[d.name], high=fixed[d.name])
        for d in DEFAULT_SPACE.dimensions
    )
    return SearchSpace(dims, {k: v[:1] for k, v in CATEGORICAL.items()})


def _synthetic_target(approvals, values, space) -> Target:
    ev = evaluate({k: np.array([v]) for k, v in values.items()}, {}, space=space, approvals=approvals)
    ts, acc = ev.settling_ms[0], ev.accuracy_um[0]
    assert np.all(np.isfinite(ts)), "the synthetic case must settle"
    return Target(settling_ms=tuple(ts), accuracy_um=tuple(acc), label="synthetic")


@pytest.fixture(scope="module")
def recovery(approvals):
    space = _space({"wn_hz": (12.0, 30.0)}, delay_ms=_DELAY_MS)
    values = {**_NEUTRAL, **_KNOWN, "delay_ms": _DELAY_MS}
    target = _synthetic_target(approvals, values, space)
    # 32 samples + 3 rounds of 8 refinements (one elite: a single categorical combination). With
    # scipy's Latin hypercube 2 rounds left the best fit 2 records off for 3 of seeds 0-7 (wn still
    # within 1 % of its range); with 3 rounds every seed 0-9 lands within one record.
    settings = SearchSettings(n_global=32, n_rounds=3, n_elite=2, n_children=8, seed=3, chunk=200)
    return space, target, search(target, space, settings, approvals=approvals)


def test_search_recovers_known_parameters(recovery):
    space, target, result = recovery
    assert target.settling_ms[0] > 1.0, "the synthetic X error must leave the band (else nothing to fit)"
    best = int(result.best(1)[0])
    assert result.fit_error[best] <= ONE_RECORD_UNITS, f"best fit error {result.fit_error[best]}"
    for name, true in _KNOWN.items():
        d = space.dimension(name)
        got = result.evaluation.values[name][best]
        assert abs(d.to_unit(got) - d.to_unit(true)) <= RECOVERY_TOL_UNIT, (name, got, true)


def test_search_is_reproducible(recovery, approvals):
    space, target, result = recovery
    again = search(target, space, result.settings, approvals=approvals)
    np.testing.assert_array_equal(again.unit, result.unit)
    np.testing.assert_array_equal(again.evaluation.settling_ms, result.evaluation.settling_ms)
    other = search(target, space, SearchSettings(**{**vars(result.settings), "seed": 4}), approvals=approvals)
    assert not np.array_equal(other.unit, result.unit)


def test_search_is_the_same_on_every_backend(approvals):
    """Encoder and laser noise drawn per batch from the seed (each batch carries its seed and its
    controller model's recipe): this process (``serial``) and two ``joblib`` processes, with several
    batches per stage, give the same candidates and numbers bit for bit."""
    space = _space(
        {"wn_hz": (12.0, 30.0), "derivative_cutoff_hz": (50.0, 1000.0)},
        encoder_noise_um=0.1,
        laser_noise_um=0.3,
    )
    space = space.replace(derivative_filter=("low-pass", "none"))
    target = Target(settling_ms=(20.0, 15.0), accuracy_um=(1.82, 2.73), label="synthetic")
    kw = dict(n_global=8, n_rounds=1, n_elite=1, n_children=4, seed=11, chunk=4)
    one = search(target, space, SearchSettings(**kw, backend="serial"), approvals=approvals)
    two = search(target, space, SearchSettings(**kw, backend="joblib", n_jobs=2), approvals=approvals)
    np.testing.assert_array_equal(two.unit, one.unit)
    for name in ("settling_ms", "accuracy_um", "peak_force_n", "failed"):
        np.testing.assert_array_equal(getattr(two.evaluation, name), getattr(one.evaluation, name))
    for name in ("first_entry_ms", "entries", "approach"):
        np.testing.assert_array_equal(
            getattr(two.evaluation.shape, name), getattr(one.evaluation.shape, name)
        )
    np.testing.assert_array_equal(two.loss, one.loss)
    # the noise is real (another seed changes the numbers) and both filter options ran
    first = one.evaluation.take(np.arange(4))
    other = evaluate(first.values, first.choices, space=space, approvals=approvals, seed=12, chunk=4)
    assert not np.array_equal(other.accuracy_um, first.accuracy_um)
    assert set(one.evaluation.choices["derivative_filter"]) == {"low-pass", "none"}


def test_backend_settings():
    """``workers`` is the old name of ``n_jobs``; a bad backend, a scheduler off Dask and two
    different process counts are refused."""
    assert SearchSettings(workers=2).jobs == 2
    assert SearchSettings(n_jobs=3).jobs == 3
    assert SearchSettings(n_jobs=2, workers=2).jobs == 2
    assert SearchSettings().backend == "joblib"
    SearchSettings(backend="dask", address="tcp://127.0.0.1:8786")  # accepted (not contacted here)
    with pytest.raises(ParameterError, match="backend"):
        SearchSettings(backend="threads")
    with pytest.raises(ParameterError, match="address"):
        SearchSettings(backend="joblib", address="tcp://127.0.0.1:8786")
    with pytest.raises(ParameterError, match="old name"):
        SearchSettings(n_jobs=2, workers=3)
    with pytest.raises(ParameterError, match="n_jobs"):
        SearchSettings(n_jobs=0)


def test_controller_models_travel_as_recipes():
    """A batch carries its controller model as a recipe (the closed forms' compiled route does not
    pickle) and is rebuilt equal, the printed model seen through its row convention included."""
    import pickle

    from ppm_pin.paper.control.identification import _Clearance
    from ppm_pin.paper.models.convention import ConventionAdapted
    from ppm_pin.paper.symbolic import paper_model
    from ppm_pin.paper.validation.conventions import RowConvention

    p = Parameters.paper()
    rng = np.random.default_rng(0)
    q = np.array(p.actuator_lower) + rng.random((5, 2)) * (np.array(p.actuator_upper) - p.actuator_lower)
    qd = rng.normal(0.0, 0.2, (5, 2))
    printed = ConventionAdapted(paper_model(p), RowConvention((1, -1), (0, 1)), name="printed, undone")
    for model in (derived_model(p), printed):
        approval = override(model, "test: the recipe only")
        clearance = pickle.loads(pickle.dumps(_Clearance.of(approval)))  # the standard pickle suffices
        again = clearance.approval_here()
        assert clearance.recipe is not None and again.model is not model
        assert type(again.model) is type(model) and again.model.name == model.name
        assert again.overridden and again.reason == approval.reason
        np.testing.assert_array_equal(again.model.mass_matrix(q), model.mass_matrix(q))
        np.testing.assert_array_equal(again.model.bias(q, qd), model.bias(q, qd))


def test_latin_hypercube_is_scipys_seeded_and_stratified():
    """The global samples: :class:`scipy.stats.qmc.LatinHypercube` on the search's generator, one point
    per stratum of every dimension, the same points for the same seed."""
    from scipy.stats import qmc

    from ppm_pin.paper.control.identification import latin_hypercube

    n, d = 16, 3
    u = latin_hypercube(n, d, np.random.default_rng(5))
    np.testing.assert_array_equal(u, qmc.LatinHypercube(d=d, seed=np.random.default_rng(5)).random(n))
    np.testing.assert_array_equal(u, latin_hypercube(n, d, np.random.default_rng(5)))
    assert not np.array_equal(u, latin_hypercube(n, d, np.random.default_rng(6)))
    assert np.all((u >= 0.0) & (u < 1.0))
    for j in range(d):
        np.testing.assert_array_equal(np.sort(np.floor(u[:, j] * n)), np.arange(n))
    assert latin_hypercube(4, 0, np.random.default_rng(0)).shape == (4, 0)


def _clusters_by_hand(points: np.ndarray, radius: float) -> int:
    """The previous definition (a flood fill): points at most ``radius`` apart are linked."""
    n = len(points)
    label = -np.ones(n, dtype=int)
    c = 0
    for i in range(n):
        if label[i] >= 0:
            continue
        stack = [i]
        label[i] = c
        while stack:
            j = stack.pop()
            near = np.flatnonzero((label < 0) & (np.linalg.norm(points - points[j], axis=1) <= radius))
            label[near] = c
            stack.extend(near.tolist())
        c += 1
    return c


def test_clusters_are_single_linkage_at_the_radius():
    """scipy's single linkage cut at the radius counts what the flood fill counted. Boundary: a pair
    exactly ``radius`` apart is linked (the distances below are exact in binary)."""
    from ppm_pin.paper.control.identification import _clusters

    r = 0.25
    beyond = np.nextafter(r, 1.0)  # the smallest distance beyond the radius
    diagonal = np.array([[0.0, 0.0], [0.375, 0.5]])  # 0.625 apart, exactly
    sets = [
        ("none", np.empty((0, 2)), r, 0),
        ("one", np.array([[0.5, 0.5]]), r, 1),
        ("exactly the radius apart", np.array([[0.0, 0.0], [0.25, 0.0]]), r, 1),
        ("just beyond the radius", np.array([[0.0, 0.0], [beyond, 0.0]]), r, 2),
        ("diagonal, exactly the radius", diagonal, 0.625, 1),
        ("diagonal, radius just short", diagonal, np.nextafter(0.625, 0.0), 2),
        ("chain longer than the radius", np.array([[0.0, 0.0], [0.25, 0.0], [0.5, 0.0], [0.75, 0.0]]), r, 1),
        ("two groups", np.array([[0.0, 0.0], [0.125, 0.0], [0.875, 0.875], [0.9375, 0.875]]), r, 2),
        ("duplicates", np.array([[0.3, 0.3], [0.3, 0.3], [0.3, 0.3]]), r, 1),
        ("three apart", np.eye(3), r, 3),
    ]
    for name, points, radius, expected in sets:
        assert _clusters_by_hand(points, radius) == expected, name
        assert _clusters(points, radius) == expected, name
    rng = np.random.default_rng(1)
    for _ in range(20):
        points = rng.random((int(rng.integers(2, 40)), int(rng.integers(1, 5))))
        assert _clusters(points, r) == _clusters_by_hand(points, r)


def test_tradeoff_is_reported_not_identifiable(approvals):
    """A delay and an actuator lag both make the feed-forward act late: X settling fixes only their sum."""
    space = _space({"delay_ms": (0.0, 0.5), "lag_ms": (0.0, 0.5)}, wn_hz=20.0)
    values = {**_NEUTRAL, "wn_hz": 20.0, "delay_ms": 0.25, "lag_ms": 0.25}
    truth = _synthetic_target(approvals, values, space)
    assert truth.settling_ms[0] > 1.0
    # a target on the settling of X with a 3 ms tolerance (about +-0.15 ms of delay + lag at 20 Hz)
    target = Target(
        settling_ms=truth.settling_ms,
        accuracy_um=truth.accuracy_um,
        settling_precision_ms=3.0,
        accuracy_precision_um=100.0,
        label="synthetic",
    )
    result = search(
        target, space, SearchSettings(n_global=48, n_rounds=0, seed=5, chunk=200), approvals=approvals
    )
    ident = identifiability(result, result.fits("x"))
    assert ident.n_fits >= 5, ident
    pairs = {(a, b): rho for a, b, rho in ident.tradeoffs}
    assert pairs.get(("delay_ms", "lag_ms"), 0.0) < -0.6, ident  # more delay needs less lag
    assert not ({"delay_ms", "lag_ms"} <= set(ident.pinned)), ident


def test_batched_plant_equals_pinocchio_on_reported_fits(recovery, approvals):
    _, _, result = recovery
    checks = check_fits(result, result.best(1), approvals=approvals, n_replicates=0)
    c = checks[0]
    assert c.max_q_difference < PINOCCHIO_Q_TOL
    np.testing.assert_allclose(c.settling_ms, c.settling_ms_pinocchio, atol=1e-6)
    np.testing.assert_allclose(c.accuracy_um, c.accuracy_um_pinocchio, atol=1e-9)
    np.testing.assert_allclose(c.settling_ms, result.evaluation.settling_ms[c.index], atol=1e-9)


def test_bad_space_and_settings_are_refused():
    with pytest.raises(ParameterError, match="wn_hzz"):
        DEFAULT_SPACE.replace({"wn_hzz": 1.0})
    with pytest.raises(ParameterError, match="feedforward"):
        DEFAULT_SPACE.replace(feedforward="later")
    with pytest.raises(ParameterError, match="n_global"):
        SearchSettings(n_global=0)
    with pytest.raises(ParameterError):
        Target(settling_ms=(math.nan, 1.0), accuracy_um=(1.0, 1.0))
