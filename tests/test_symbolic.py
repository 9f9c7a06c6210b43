"""Tests of ppm_pin.paper.symbolic: the printed model, the derived model and their numerics."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose
from sympy.physics.units import mass
from sympy.physics.units.systems.si import dimsys_SI

import ppm_pin
from ppm_pin.errors import ActuatorRangeError, AssemblyError, InputShapeError, NonFiniteInputError
from ppm_pin.paper.symbolic import (
    AUXILIARY,
    ENTRIES,
    derived_model,
    evaluate_terms,
    paper_entry,
    paper_model,
    paper_terms,
)
from ppm_pin.paper.symbolic import symbols as S
from ppm_pin.paper.symbolic.derived import (
    _derived_entry,
    _derived_entry_in_auxiliaries,
    derived_dynamics,
    derived_terms,
)

from .states import box_corners_and_centre, box_states

REFERENCE_RTOL = 1e-10  # derived model vs Pinocchio
SELF_RTOL = 1e-12  # compiled numerics vs their own sympy expressions evaluated at 30 digits
PARAMS = ppm_pin.Parameters.paper()


@pytest.fixture(scope="module")
def reference(ref):
    return ref  # the session's ReferenceModel (conftest)


# --- derived model against Pinocchio -------------------------------------------------------------


def test_derived_equals_reference(reference):
    q, qd = box_states(500, seed=20261213)
    M_ref, C_ref = reference.dynamics(q, qd)
    M, C = derived_model().dynamics(q, qd)
    assert_allclose(M, M_ref, rtol=REFERENCE_RTOL, atol=0)
    # C relative to the batch's largest |C|: where d1dot ~ d3dot the bias cancels to ~1e-8 N and
    # the reference's own round-off (~1e-17 N, see the next test) is above 1e-10 of it elementwise.
    assert_allclose(C, C_ref, rtol=REFERENCE_RTOL, atol=REFERENCE_RTOL * np.abs(C_ref).max())


def test_derived_bias_exact_where_it_nearly_cancels(reference):
    """Near d1dot = d3dot, C -> 0: the closed form stays exact, the reference keeps ~1e-17 N round-off."""
    q = np.array([[0.0939, 0.1263], [0.0600, 0.1590], [0.0990, 0.1200]])
    qd = np.array([[0.4148, 0.4139], [-0.3, -0.3001], [0.25, 0.2500001]])
    C = derived_model().bias(q, qd)
    values = {s: sp.Float(v, 30) for s, v in S._parameter_values(PARAMS).items()}
    exact = [
        float(
            _derived_entry("C1").xreplace(values).evalf(30, subs={S.d1: a, S.d3: b, S.d1dot: c, S.d3dot: d})
        )
        for (a, b), (c, d) in zip(q, qd)
    ]
    assert_allclose(C[:, 0], exact, rtol=1e-13)
    assert_allclose(C[:, 1], -C[:, 0], rtol=0)
    assert_allclose(reference.bias(q, qd), C, rtol=0, atol=1e-15)


def test_derived_dynamics_directions_match_reference(reference):
    q, qd = box_states(10, seed=7)
    rng = np.random.default_rng(8)
    qdd = rng.uniform(-20, 20, (10, 2))
    model = derived_model()
    F = model.inverse_dynamics(q, qd, qdd)
    assert_allclose(F, reference.inverse_dynamics(q, qd, qdd), rtol=REFERENCE_RTOL, atol=1e-12)
    assert_allclose(model.forward_dynamics(q, qd, F), qdd, rtol=REFERENCE_RTOL, atol=1e-10)


def test_derived_equals_reference_other_parameters():
    params = PARAMS.replace(r2=0.030, r4=0.055, m2=0.2, mp=0.5, I2=1e-4, l=0.075)
    ref = ppm_pin.ReferenceModel(params)
    q, qd = box_states(10, seed=99, params=params)
    M_ref, C_ref = ref.dynamics(q, qd)
    M, C = derived_model(params).dynamics(q, qd)
    assert_allclose(M, M_ref, rtol=REFERENCE_RTOL, atol=0)
    assert_allclose(C, C_ref, rtol=REFERENCE_RTOL, atol=0)


def test_derived_mass_matrix_symmetric_positive_definite():
    M_sym, _ = derived_dynamics()
    assert sp.simplify(M_sym[0, 1] - M_sym[1, 0]) == 0
    q, _ = box_states(2000, seed=3)
    M = derived_model().mass_matrix(np.vstack([q, box_corners_and_centre(PARAMS)]))
    assert_allclose(M, np.swapaxes(M, -1, -2), rtol=0, atol=0)
    assert np.all(np.linalg.eigvalsh(M) > 0)


def test_kinetic_energy_matches_reference(reference):
    q, qd = box_states(5, seed=11)
    M = derived_model().mass_matrix(q)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, M, qd)
    assert_allclose(T, reference.kinetic_energy(q, qd), rtol=REFERENCE_RTOL)


# --- the printed model ------------------------------------------------------------------------------


def _printed_by_hand(q, qd, p=PARAMS):
    """Eqs. (8)-(14) typed a second time, independently, in plain numpy (l2 = l4 = l)."""
    d1, d3 = q[:, 0], q[:, 1]
    d1d, d3d = qd[:, 0], qd[:, 1]
    l, J = p.l, p.m4 * p.r4**2 + p.I4 + p.m2 * p.r2**2 + p.I2
    th = np.arccos((d3 - d1) / (2 * l))
    s, c = np.sin(th), np.cos(th)
    root = np.sqrt(l**2 - (d3 - d1) ** 2 / 4)
    h1 = -((d3 - d1) ** 2) * (d3d - d1d) ** 2 / (16 * root**3) - (d3d - d1d) ** 2 / (4 * root)
    h2 = -(d3 - d1) / (4 * root)
    M11 = p.m1 + p.m2 - p.m2 * p.r2**2 / l + J / (4 * l**2 * s**2) - p.mp * h2 * c / (2 * s) - p.mp / 4
    M12 = (p.m4 * p.r4 + p.m2 * p.r2) / (2 * l) - J / (4 * l**2 * s**2) + p.mp * h2 * c / (2 * s) - p.mp / 4
    M22 = -p.m3 - p.m4 + p.m4 * p.r4 / l - J / (4 * l**2 * s**2) + p.mp * h2 * c / (2 * s) + p.mp / 4
    C1 = -J * c * (d1d - d3d) ** 2 / (8 * l**3 * s**4) + p.mp * h1 * c / (2 * s)
    M = np.stack([np.stack([M11, M12], -1), np.stack([-M12, M22], -1)], -2)
    return M, np.stack([C1, C1], -1)


def test_paper_model_matches_independent_transcription():
    q, qd = box_states(50, seed=5)
    M, C = paper_model().dynamics(q, qd)
    M_hand, C_hand = _printed_by_hand(q, qd)
    assert_allclose(M, M_hand, rtol=1e-12)
    assert_allclose(C, C_hand, rtol=1e-12)


def test_paper_model_numerics_equal_its_sympy_expressions():
    q, qd = box_states(6, seed=6)
    values = {s: sp.Float(v, 30) for s, v in S._parameter_values(PARAMS).items()}
    exprs = {e: paper_entry(e).xreplace(values) for e in ENTRIES}
    M, C = paper_model().dynamics(q, qd)
    got = dict(zip(ENTRIES, np.concatenate([M.reshape(-1, 4), C], axis=1).T))
    for e in ENTRIES:
        want = [
            float(exprs[e].evalf(30, subs={S.d1: a, S.d3: b, S.d1dot: c, S.d3dot: d}))
            for (a, b), (c, d) in zip(q, qd)
        ]
        assert_allclose(got[e], want, rtol=SELF_RTOL, err_msg=e)


def test_evaluate_terms_columns_are_the_printed_terms():
    q, qd = box_states(4, seed=12)
    cols = evaluate_terms(q, qd)
    values = {s: sp.Float(v, 30) for s, v in S._parameter_values(PARAMS).items()}
    for entry, terms in paper_terms().items():
        assert cols[entry].shape == (4, len(terms))
        for n, ((a, b), (c, d)) in enumerate(zip(q, qd)):
            state = {S.d1: a, S.d3: b, S.d1dot: c, S.d3dot: d}
            aux = {s: e.xreplace(values).evalf(30, subs=state) for s, (_, e) in AUXILIARY.items()}
            for k, t in enumerate(terms):
                want = float(t.expr.xreplace(values).xreplace(aux).evalf(30, subs=state))
                assert cols[entry][n, k] == pytest.approx(want, rel=SELF_RTOL, abs=1e-300), (entry, k)
    M, C = paper_model().dynamics(q, qd)
    assert_allclose(cols["M11"].sum(-1), M[:, 0, 0], rtol=1e-13)
    assert_allclose(cols["C2"].sum(-1), C[:, 1], rtol=1e-13)


def test_printed_pattern_of_second_row():
    terms = paper_terms()
    assert [len(terms[e]) for e in ENTRIES] == [6, 4, 4, 6, 2, 2]
    assert all(sp.simplify(a.expr + b.expr) == 0 for a, b in zip(terms["M12"], terms["M21"]))
    assert [t.expr for t in terms["C1"]] == [t.expr for t in terms["C2"]]
    assert {t.equation for t in terms["M21"]} == {"10"} and {t.equation for t in terms["C2"]} == {"12"}
    assert [t.equation for e in ("M11", "M12", "M22", "C1") for t in terms[e][:1]] == ["8", "9", "11", "12"]
    # The printed signs, kept: M22 starts with -m3 - m4, M11 ends with -mp/4, M22 with +mp/4.
    assert terms["M22"][0].expr == -S.m3 and terms["M22"][1].expr == -S.m4
    assert terms["M11"][-1].expr == -S.mp / 4 and terms["M22"][-1].expr == S.mp / 4


def test_printed_term_dimensions_kept_as_printed():
    """Every printed M term is a mass except -m2 r2^2 / l2 of eq. (8), kept as printed (mass x length)."""
    for entry, terms in paper_terms().items():
        for t in terms:
            dim = dimsys_SI.get_dimensional_dependencies(S.dimension_of(t.expr))
            if (entry, t.index) == ("M11", 2):
                assert dim == dimsys_SI.get_dimensional_dependencies(mass * S.SYMBOL_DIMENSIONS[S.l])
            elif entry.startswith("M"):
                assert dim == dimsys_SI.get_dimensional_dependencies(mass), (entry, t.index)


def test_every_symbol_has_a_dimension():
    for entry in ENTRIES:
        assert paper_entry(entry).free_symbols <= set(S.SYMBOL_DIMENSIONS)


# --- derived layout ---------------------------------------------------------------------------------


def test_derived_layout_sums_to_derived_entries():
    q, qd = box_states(5, seed=13)
    values = {s: sp.Float(v, 30) for s, v in S._parameter_values(PARAMS).items()}
    for entry in ENTRIES:
        layout = _derived_entry_in_auxiliaries(entry).xreplace({s: e for s, (_, e) in AUXILIARY.items()})
        for (a, b), (c, d) in zip(q, qd):
            state = {S.d1: a, S.d3: b, S.d1dot: c, S.d3dot: d}
            x = float(layout.xreplace(values).evalf(30, subs=state))
            y = float(_derived_entry(entry).xreplace(values).evalf(30, subs=state))
            assert x == pytest.approx(y, rel=SELF_RTOL), entry


def test_derived_terms_are_dimensionally_consistent():
    for entry, terms in derived_terms().items():
        want = mass if entry.startswith("M") else mass * S.SYMBOL_DIMENSIONS[S.h1]
        for t in terms:
            assert dimsys_SI.equivalent_dims(S.dimension_of(t.expr), want), (entry, t.expr)


# --- numerics: shapes, fast path, bad input ---------------------------------------------------------


@pytest.mark.parametrize("make", [paper_model, derived_model])
def test_batch_shapes_and_single_state(make):
    model = make()
    q, qd = box_states(12, seed=21)
    M, C = model.dynamics(q.reshape(3, 4, 2), qd.reshape(3, 4, 2))
    assert M.shape == (3, 4, 2, 2) and C.shape == (3, 4, 2)
    M1, C1 = model.dynamics(q[5], qd[5])
    assert M1.shape == (2, 2) and C1.shape == (2,)
    assert_allclose(M1, M.reshape(12, 2, 2)[5], rtol=1e-15)
    assert_allclose(model.mass_matrix(q), M.reshape(12, 2, 2), rtol=1e-15)
    assert_allclose(model.bias(q, qd), C.reshape(12, 2), rtol=1e-15)
    # broadcasting one q against many qd
    assert model.bias(q[0], qd).shape == (12, 2)
    fast = model.fast_dynamics(*map(float, q[5]), *map(float, qd[5]))
    assert all(isinstance(x, float) for x in fast)
    assert_allclose(fast, np.concatenate([M1.reshape(4), C1]), rtol=1e-14)


@pytest.mark.parametrize("make", [paper_model, derived_model])
def test_bad_inputs_raise_project_errors(make):
    model = make()
    q, qd = box_states(3, seed=31)
    with pytest.raises(InputShapeError):
        model.mass_matrix([0.08, 0.14, 0.1])
    with pytest.raises(InputShapeError):
        model.dynamics(q, qd[:2])
    bad = q.copy()
    bad[1, 0] = np.nan
    with pytest.raises(NonFiniteInputError):
        model.dynamics(bad, qd)
    bad_qd = qd.copy()
    bad_qd[2, 1] = np.inf
    with pytest.raises(NonFiniteInputError):
        model.dynamics(q, bad_qd)
    out = q.copy()
    out[0, 1] = PARAMS.d3_max + 1e-3
    with pytest.raises(ActuatorRangeError, match="outside the actuator ranges"):
        model.dynamics(out, qd)
    with pytest.raises(ActuatorRangeError):
        model.inverse_dynamics(out, qd, qd)
    with pytest.raises(ActuatorRangeError):
        evaluate_terms(out, qd)
    with pytest.raises(NonFiniteInputError):
        evaluate_terms(q, bad_qd)


def test_models_have_interface_names():
    assert paper_model().name == "paper-printed"
    assert derived_model().name == "derived"
    assert isinstance(derived_model(), ppm_pin.models.DynamicsModel)
    assert math.isfinite(derived_model().fast_dynamics(0.08, 0.14, 0.1, -0.2)[4])


@pytest.mark.parametrize("make", [paper_model, derived_model])
def test_single_state_path_equals_batch_path(make):
    model = make()
    q, qd = box_states(3, seed=41)
    qdd = np.array([[3.0, -2.0], [0.5, 7.0], [-4.0, 1.0]])
    for k in range(3):
        for as_list in (False, True):
            a, b, c = (x[k].tolist() if as_list else x[k] for x in (q, qd, qdd))
            assert_allclose(model.mass_matrix(a), model.mass_matrix(q)[k], rtol=1e-15)
            assert_allclose(model.bias(a, b), model.bias(q, qd)[k], rtol=1e-15)
            F = model.inverse_dynamics(a, b, c)
            assert_allclose(F, model.inverse_dynamics(q, qd, qdd)[k], rtol=1e-14)
            assert_allclose(model.forward_dynamics(a, b, F), qdd[k], rtol=1e-12)
            F_batch = model.inverse_dynamics(q, qd, qdd)
            assert_allclose(model.forward_dynamics(q, qd, F_batch)[k], qdd[k], rtol=1e-12)


@pytest.mark.parametrize("make", [paper_model, derived_model])
def test_single_state_bad_inputs_raise(make):
    model = make()
    with pytest.raises(NonFiniteInputError):
        model.dynamics([0.08, 0.14], [np.nan, 0.0])
    with pytest.raises(NonFiniteInputError):
        model.mass_matrix(np.array([np.nan, 0.14]))
    with pytest.raises(ActuatorRangeError):
        model.inverse_dynamics([0.05, 0.14], [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(InputShapeError):
        model.bias([0.08, 0.14], [0.0])
    unchecked = make(check_range=False)
    assert np.all(np.isfinite(unchecked.mass_matrix([0.05, 0.14])))
    assert unchecked.dynamics(np.array([[0.05, 0.14], [0.08, 0.17]]), np.zeros((2, 2)))[0].shape == (2, 2, 2)
    for q in ([0.14, 0.08], [0.0, 0.2], np.array([[0.08, 0.14], [0.08, 0.08 + 2 * PARAMS.l]])):
        with pytest.raises(AssemblyError, match="cannot assemble"):
            unchecked.mass_matrix(q)
        with pytest.raises(AssemblyError):
            unchecked.dynamics(q, np.zeros_like(q))
    with pytest.raises(NonFiniteInputError):
        unchecked.mass_matrix([np.nan, 0.14])


def test_evaluation_form_rewrites_exactly_or_keeps_the_entry():
    from ppm_pin.paper.symbolic import _forms
    from ppm_pin.paper.symbolic.paper import AUXILIARY as AUX

    root = sp.sqrt(S.l**2 - (S.d3 - S.d1) ** 2 / 4)
    form = _forms.evaluation_form({"odd": root, "even": AUX[S.h2][1] ** 2 * S.mp})
    assert not form.rational["odd"] and form.exprs["odd"] == root
    assert form.rational["even"] and form.exprs["even"].free_symbols <= {
        _forms.c_sym,
        _forms.z_sym,
        S.mp,
        S.l,
    }
    values = {S.l: 0.07, S.mp: 0.034}
    for a, b in [(0.06, 0.12), (0.099, 0.1595)]:
        c = (b - a) / (2 * 0.07)
        got = float(form.exprs["even"].subs(values).subs({_forms.c_sym: c, _forms.z_sym: 1 / (1 - c * c)}))
        want = float((AUX[S.h2][1] ** 2 * S.mp).subs(values).subs({S.d1: a, S.d3: b}))
        assert got == pytest.approx(want, rel=1e-14)
