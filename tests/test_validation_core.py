"""Building blocks of the harness: sampling, the reference cache, statistics, conventions, dimensions."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from ppm_pin.errors import ParameterError
from ppm_pin.paper.models.closed_form import ENTRIES, ENTRY_UNITS
from ppm_pin.paper.symbolic.symbols import I2, SYMBOL_DIMENSIONS, d1dot, l, m2, mp, r2, theta2
from ppm_pin.paper.validation import SampleSpec, sample_states
from ppm_pin.paper.validation.conventions import RowConvention, _detect_convention
from ppm_pin.paper.validation.dimensions import (
    _FORCE,
    _MASS,
    _DimensionIssue,
    _format_dimension,
    dimension_of,
)
from ppm_pin.paper.validation.reference_data import reference_data
from ppm_pin.validation.statistics import entry_statistics, entry_values, motion_statistics

from .validation_models import correct_terms, term_model

EXACT = 1e-14


def test_sample_covers_the_box_with_grid_first(params):
    spec = SampleSpec(n_states=500, grid=10, qd_max=0.3, seed=4)
    s = sample_states(params, spec)
    assert len(s) == 500 and s.n_grid == 100
    assert np.all(s.q >= np.array(params.actuator_lower)) and np.all(s.q <= np.array(params.actuator_upper))
    assert np.all(np.abs(s.qd) <= 0.3) and np.all(np.abs(s.qdd) <= spec.qdd_max)
    np.testing.assert_array_equal(s.qd[:100], np.broadcast_to([0.3, -0.3], (100, 2)))
    np.testing.assert_array_equal(s.q[:100].reshape(10, 10, 2)[3, 7], [s.grid_d1[3], s.grid_d3[7]])
    assert s.grid_d1[0] == params.d1_min and s.grid_d3[-1] == params.d3_max
    again = sample_states(params, spec)
    np.testing.assert_array_equal(again.q, s.q)
    other = sample_states(params, SampleSpec(n_states=500, grid=10, qd_max=0.3, seed=5))
    assert not np.array_equal(other.q[100:], s.q[100:])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_states": 0},
        {"n_states": 10, "grid": 4},
        {"qd_max": -1.0},
        {"qdd_max": float("nan")},
        {"grid": -1},
        {"n_states": 2.5},
    ],
)
def test_bad_sample_specs_raise(kwargs):
    with pytest.raises(ParameterError):
        _ = SampleSpec(**kwargs).grid_side


def test_reference_is_evaluated_once_per_sample(params):
    spec = SampleSpec(n_states=64, grid=4, seed=123)
    first = reference_data(params, spec)
    assert reference_data(params, spec) is first
    assert reference_data(params, SampleSpec(n_states=64, grid=4, seed=124)) is not first


def test_statistics_scale_worst_state_and_tolerance():
    rng = np.random.default_rng(0)
    n = 200
    q, qd = rng.uniform(size=(n, 2)), rng.uniform(size=(n, 2))
    ref = {e: rng.normal(size=n) for e in ENTRIES}
    cand = {e: v.copy() for e, v in ref.items()}
    cand["M12"][17] += 0.5
    stats = entry_statistics(ref, cand, q, qd, tol=1e-3, units=ENTRY_UNITS)
    s = stats["M12"]
    scale = np.sqrt(np.mean(ref["M12"] ** 2))
    assert s.scale == pytest.approx(scale, rel=EXACT)
    assert s.max_abs == pytest.approx(0.5, rel=EXACT) and s.max_rel == pytest.approx(0.5 / scale, rel=EXACT)
    assert s.rms_abs == pytest.approx(0.5 / np.sqrt(n), rel=1e-12)
    assert s.worst_q == tuple(q[17]) and s.worst_v == tuple(qd[17])
    assert not s.passed
    assert all(stats[e].passed and stats[e].max_abs == 0.0 for e in ENTRIES if e != "M12")
    on_the_edge = entry_statistics(ref, cand, q, qd, tol=0.5 / scale * (1 + 1e-12), units=ENTRY_UNITS)
    assert on_the_edge["M12"].passed


def test_motion_statistics_zero_for_identical_and_positive_for_wrong(params, ref):
    s = sample_states(params, SampleSpec(n_states=100, grid=0, seed=2))
    M, C = ref.dynamics(s.q, s.qd)
    same = motion_statistics(M, C, M, C, s.q, s.qdd)
    assert same.a_max_abs <= 1e-12 and same.tau_max_abs == 0.0  # [m/s^2]: round-off of the 2x2 solve
    M2 = M.copy()
    M2[:, 0, 0] += 0.1  # [kg]
    off = motion_statistics(M, C, M2, C, s.q, s.qdd)
    F = np.einsum("nij,nj->ni", M, s.qdd) + C
    expected_force = 0.1 * np.abs(s.qdd[:, 0])
    assert off.tau_max_abs == pytest.approx(expected_force.max(), rel=1e-12)
    qdd2 = np.linalg.solve(M2, (F - C)[..., None])[..., 0]
    assert off.a_max_abs == pytest.approx(np.linalg.norm(qdd2 - s.qdd, axis=-1).max(), rel=1e-9)


def test_convention_detection_on_exact_data(params):
    model = term_model(correct_terms())
    s = sample_states(params, SampleSpec(n_states=200, grid=0, seed=9))
    ref = entry_values(*model.dynamics(s.q, s.qd))
    scales = {e: float(np.sqrt(np.mean(ref[e] ** 2))) for e in ENTRIES}
    conv, _ = _detect_convention(ref, ref, scales)
    assert conv.is_identity
    flipped = RowConvention(signs=(1, -1)).apply(ref)  # its own inverse
    conv, ev = _detect_convention(ref, flipped, scales)
    assert conv == RowConvention(signs=(1, -1))
    assert ev["mass_matrix_antisymmetry_defect"] < EXACT < ev["mass_matrix_symmetry_defect"]
    # A row that is simply wrong (not a sign or an order) is not called a convention.
    garbage = dict(ref, M21=ref["M21"] * 3.0, M22=ref["M22"] * 0.2, C2=ref["C2"] + 1.0)
    conv, _ = _detect_convention(ref, garbage, scales)
    assert conv.is_identity


def test_dimensions_of_printed_terms():
    assert dimension_of(m2 * r2**2 / l, SYMBOL_DIMENSIONS) != _MASS
    assert _format_dimension(dimension_of(m2 * r2**2 / l, SYMBOL_DIMENSIONS)) == "kg m"
    assert dimension_of((m2 * r2**2 + I2) / (4 * l**2 * sp.sin(theta2) ** 2), SYMBOL_DIMENSIONS) == _MASS
    assert dimension_of(mp * d1dot**2 / l, SYMBOL_DIMENSIONS) == _FORCE
    with pytest.raises(_DimensionIssue, match="summands of different dimensions"):
        dimension_of(m2 * r2 + I2, SYMBOL_DIMENSIONS)
    with pytest.raises(_DimensionIssue, match="sin of an argument"):
        dimension_of(sp.sin(l), SYMBOL_DIMENSIONS)
    with pytest.raises(_DimensionIssue, match="no dimension"):
        dimension_of(sp.Symbol("zeta"), SYMBOL_DIMENSIONS)


def test_without_diagnosis_only_numbers_are_reported():
    from ppm_pin.paper.symbolic import paper_model
    from ppm_pin.paper.validation import validate

    report = validate(paper_model(), n_states=200, diagnose=False)
    assert not report.passed and report.findings == () and report.corrected is None
    assert report.failed_entries == ("M11", "M12", "M21", "M22")
    assert not report.convention.is_identity  # detected all the same


def test_bad_tolerance_raises():
    from ppm_pin.paper.validation import validate

    with pytest.raises(ParameterError, match="tol"):
        validate(term_model(correct_terms()), n_states=50, tol=0.0)
