"""The generated C (derived model, eq. (18)) compiled with the system compiler agrees with Python."""

from __future__ import annotations

import ctypes
import shutil
import subprocess

import numpy as np
import pytest
from numpy.testing import assert_allclose

import ppm_pin
from ppm_pin.paper.symbolic import derived_model
from ppm_pin.paper.symbolic.codegen import (
    C_PARAMETER_ORDER,
    HEADER_NAME,
    _c_sources,
    parameter_array,
    write_c_sources,
)

from .states import box_states

C_RTOL = 1e-12  # generated C vs the Python numerics
CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no system C compiler (cc)")

_D = ctypes.POINTER(ctypes.c_double)
SINGLE_STATE_FUNCTIONS = (
    "ppm_mass_matrix",
    "ppm_bias",
    "ppm_dynamics",
    "ppm_computed_torque",
    "ppm_forward_dynamics",
    "ppm_partials",
    "ppm_forward_dynamics_partials",
    "ppm_inverse_dynamics_partials",
)
N_COEFFS = int(_c_sources()[HEADER_NAME].split("#define PPM_N_COEFFS ")[1].split()[0])


def _ptr(a: np.ndarray):
    assert a.dtype == np.float64 and a.flags.c_contiguous
    return a.ctypes.data_as(_D)


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    out = tmp_path_factory.mktemp("ppm_c")
    paths = write_c_sources(out)
    source = [p for p in paths if p.suffix == ".c"][0]
    so = out / "libppm_dynamics.so"
    subprocess.run(
        [CC, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-shared", "-fPIC"]
        + ["-o", str(so), str(source), "-lm"],
        check=True,
        capture_output=True,
    )
    lib = ctypes.CDLL(str(so))
    for name in SINGLE_STATE_FUNCTIONS:
        getattr(lib, name).restype = ctypes.c_int
        getattr(lib, name + "_k").restype = ctypes.c_int
    lib.ppm_coefficients.restype = ctypes.c_int
    lib.ppm_coefficients.argtypes = [_D, _D]
    lib.ppm_dynamics_batch.restype = ctypes.c_long
    lib.ppm_dynamics_batch.argtypes = [_D, ctypes.c_long, _D, _D, _D, _D]
    lib.ppm_computed_torque_batch.restype = ctypes.c_long
    lib.ppm_computed_torque_batch.argtypes = [_D, ctypes.c_long] + [_D] * 10
    return lib


def _coefficients(lib, params=None):
    """The run-time coefficient array k from the parameter array p (ppm_coefficients)."""
    p = np.array(parameter_array(params))
    assert len(p) == len(C_PARAMETER_ORDER)
    k = np.full(N_COEFFS, np.nan)
    assert lib.ppm_coefficients(_ptr(p), _ptr(k)) == 0
    assert np.all(np.isfinite(k))
    return k


@pytest.mark.parametrize(
    "params",
    [ppm_pin.Parameters.paper(), ppm_pin.Parameters.paper().replace(l=0.08, r2=0.03, mp=0.3, I4=2e-4)],
)
def test_generated_c_matches_python(lib, params):
    n = 200
    q, qd = box_states(n, seed=404, params=params)
    rng = np.random.default_rng(405)
    p = np.array(parameter_array(params))
    assert len(p) == len(C_PARAMETER_ORDER)
    k = _coefficients(lib, params)
    M_py, C_py = derived_model(params).dynamics(q, qd)

    M, C = np.empty((n, 4)), np.empty((n, 2))
    assert lib.ppm_dynamics_batch(_ptr(p), n, _ptr(q), _ptr(qd), _ptr(M), _ptr(C)) == 0
    assert_allclose(M.reshape(n, 2, 2), M_py, rtol=C_RTOL)
    assert_allclose(C, C_py, rtol=C_RTOL)

    for i in (0, 7, n - 1):  # single-state functions, with p and with precomputed k
        qi, qdi = q[i].copy(), qd[i].copy()
        for suffix, first in (("", p), ("_k", k)):
            m1, c1, m2, c2 = np.empty(4), np.empty(2), np.empty(4), np.empty(2)
            assert getattr(lib, "ppm_mass_matrix" + suffix)(_ptr(first), _ptr(qi), _ptr(m1)) == 0
            assert getattr(lib, "ppm_bias" + suffix)(_ptr(first), _ptr(qi), _ptr(qdi), _ptr(c1)) == 0
            dynamics = getattr(lib, "ppm_dynamics" + suffix)
            assert dynamics(_ptr(first), _ptr(qi), _ptr(qdi), _ptr(m2), _ptr(c2)) == 0
            for got in (m1, m2):
                assert_allclose(got, M_py[i].reshape(4), rtol=C_RTOL)
            for got in (c1, c2):
                assert_allclose(got, C_py[i], rtol=C_RTOL)

    # Eq. (18): F = M (qdd_d + Kp e + Ki int e + Kd edot) + C, diagonal gains.
    qdd_d, e, e_int, e_dot = (rng.normal(scale=s, size=(n, 2)) for s in (5.0, 1e-4, 1e-6, 1e-2))
    kp, ki, kd = np.array([4e5, 3e5]), np.array([2e7, 1e7]), np.array([1.2e3, 1.0e3])
    w = qdd_d + kp * e + ki * e_int + kd * e_dot
    F_py = np.einsum("nij,nj->ni", M_py, w) + C_py
    F = np.empty((n, 2))
    args = [_ptr(a) for a in (q, qd, qdd_d, e, e_int, e_dot, kp, ki, kd, F)]
    assert lib.ppm_computed_torque_batch(_ptr(p), n, *args) == 0
    assert_allclose(F, F_py, rtol=C_RTOL, atol=1e-12 * np.abs(F_py).max())
    F1 = np.empty(2)
    inputs = [_ptr(a[5].copy()) for a in (q, qd, qdd_d, e, e_int, e_dot)] + [_ptr(a) for a in (kp, ki, kd)]
    for fn, first in ((lib.ppm_computed_torque, p), (lib.ppm_computed_torque_k, k)):
        assert fn(_ptr(first), *inputs, _ptr(F1)) == 0
        assert_allclose(F1, F_py[5], rtol=C_RTOL, atol=1e-12 * np.abs(F_py).max())


def test_generated_c_rejects_states_that_cannot_assemble(lib):
    p = np.array(parameter_array())
    q = np.array([[0.08, 0.14], [0.14, 0.08], [0.0, 0.2], [np.nan, 0.14]])
    qd = np.zeros((4, 2))
    M, C = np.empty((4, 4)), np.empty((4, 2))
    assert lib.ppm_dynamics_batch(_ptr(p), 4, _ptr(q), _ptr(qd), _ptr(M), _ptr(C)) == 3
    assert np.all(np.isfinite(M[0])) and np.all(np.isnan(M[1:])) and np.all(np.isnan(C[1:]))
    assert lib.ppm_mass_matrix(_ptr(p), _ptr(q[1].copy()), _ptr(np.empty(4))) == -1


def _c(*arrays):
    return [_ptr(np.ascontiguousarray(a, dtype=float)) for a in arrays]


def _scaled_close(got, want, rtol=C_RTOL):
    """Relative to the largest entry (single entries cancel to ~0, e.g. dqdd/dqd at qd1 = qd3)."""
    assert_allclose(got, want, rtol=rtol, atol=rtol * np.abs(want).max())


@pytest.mark.parametrize(
    "params",
    [ppm_pin.Parameters.paper(), ppm_pin.Parameters.paper().replace(l=0.08, r2=0.03, mp=0.3, I4=2e-4)],
)
def test_generated_c_partials_and_forward_dynamics_match_python(lib, params):
    model = derived_model(params)
    q, qd = box_states(25, seed=406, params=params)
    F = np.random.default_rng(407).uniform(-10, 10, q.shape)
    p, k = np.array(parameter_array(params)), _coefficients(lib, params)
    qdd_py = model.forward_dynamics(q, qd, F)
    fwd = model.forward_dynamics_derivatives(q, qd, F)
    inv = model.inverse_dynamics_derivatives(q, qd, qdd_py)
    partials = model.partials(q, qd)
    names = list(partials)
    for i in range(len(q)):
        qi, qdi, Fi, ai = (np.ascontiguousarray(a[i]) for a in (q, qd, F, qdd_py))
        for suffix, first in (("", p), ("_k", k)):
            qdd = np.empty(2)
            assert getattr(lib, "ppm_forward_dynamics" + suffix)(*_c(first, qi, qdi, Fi), _ptr(qdd)) == 0
            _scaled_close(qdd, qdd_py[i])
            dM, dC = np.empty(8), np.empty(8)
            assert getattr(lib, "ppm_partials" + suffix)(*_c(first, qi, qdi), _ptr(dM), _ptr(dC)) == 0
            want = np.array([partials[n][i] for n in names])
            _scaled_close(dM, want[:8])
            _scaled_close(dC, want[8:])
            outs = [np.empty(2)] + [np.empty(4) for _ in range(3)]
            fn = getattr(lib, "ppm_forward_dynamics_partials" + suffix)
            assert fn(*_c(first, qi, qdi, Fi), *(_ptr(o) for o in outs)) == 0
            _scaled_close(outs[0], qdd_py[i])
            for got, want in zip(outs[1:], fwd):
                _scaled_close(got.reshape(2, 2), want[i])
            fn = getattr(lib, "ppm_inverse_dynamics_partials" + suffix)
            assert fn(*_c(first, qi, qdi, ai), *(_ptr(o) for o in outs)) == 0
            _scaled_close(outs[0], Fi)
            for got, want in zip(outs[1:], inv):
                _scaled_close(got.reshape(2, 2), want[i])


GOOD_STATE = ([0.08, 0.14], [0.1, -0.2])  # q [m], qd [m/s]
GAINS = (np.array([4e5, 3e5]), np.array([2e7, 1e7]), np.array([1.2e3, 1.0e3]))


def _computed_torque(lib, p, q, qd, qdd_d, e, e_int, e_dot, kp, ki, kd):
    F = np.zeros(2)
    rc = lib.ppm_computed_torque(*_c(p, q, qd, qdd_d, e, e_int, e_dot, kp, ki, kd), _ptr(F))
    return rc, F


@pytest.mark.parametrize("which", range(9))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_computed_torque_returns_minus_one_for_any_non_finite_input_or_gain(lib, which, bad):
    p = np.array(parameter_array())
    args = [np.array(GOOD_STATE[0]), np.array(GOOD_STATE[1]), np.array([1.0, -2.0]), np.array([1e-5, 2e-5])]
    args += [np.array([1e-7, 0.0]), np.array([1e-3, 0.0]), *GAINS]
    rc, F = _computed_torque(lib, p, *args)
    assert rc == 0 and np.all(np.isfinite(F))
    args[which] = args[which].copy()
    args[which][1] = bad
    rc, F = _computed_torque(lib, p, *args)
    assert rc == -1 and np.all(np.isnan(F)), (which, bad, F)


def test_computed_torque_batch_counts_non_finite_rows(lib):
    p = np.array(parameter_array())
    n = 6
    q = np.tile(GOOD_STATE[0], (n, 1))
    qd = np.tile(GOOD_STATE[1], (n, 1))
    qdd_d, e, e_int, e_dot = (np.full((n, 2), x) for x in (1.0, 1e-5, 1e-7, 1e-3))
    e[1, 0] = np.nan
    e_int[2, 1] = np.inf
    qdd_d[3, 0] = np.nan
    qd[4, 0] = 1e200  # finite, but C overflows
    F = np.empty((n, 2))
    kp, ki, kd = GAINS
    failed = lib.ppm_computed_torque_batch(*_c(p), n, *_c(q, qd, qdd_d, e, e_int, e_dot, kp, ki, kd), _ptr(F))
    assert failed == 4
    assert np.all(np.isnan(F[1:5])) and np.all(np.isfinite(F[[0, 5]]))


@pytest.mark.parametrize("index", range(len(C_PARAMETER_ORDER)))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -1.0, 0.0])
def test_invalid_parameters_do_not_pass_through(lib, index, bad):
    p = np.array(parameter_array())
    name = C_PARAMETER_ORDER[index]
    if bad == 0.0 and name in ("r2", "r4"):
        pytest.skip("a COM offset of 0 is a valid parameter")
    p[index] = bad
    k = np.zeros(N_COEFFS)
    assert lib.ppm_coefficients(_ptr(p), _ptr(k)) == -1 and np.all(np.isnan(k))
    M = np.zeros(4)
    assert lib.ppm_mass_matrix(*_c(p, GOOD_STATE[0]), _ptr(M)) == -1
    assert np.all(np.isnan(M)), (name, bad, M)


def test_a_com_offset_beyond_the_link_is_refused(lib):
    p = np.array(parameter_array())
    p[C_PARAMETER_ORDER.index("r2")] = 2.0 * p[0]
    assert lib.ppm_mass_matrix(*_c(p, GOOD_STATE[0]), _ptr(np.zeros(4))) == -1


def test_a_finite_velocity_whose_square_overflows_is_a_failure_not_infinity(lib):
    p = np.array(parameter_array())
    q, qd = np.array(GOOD_STATE[0]), np.array([1e200, -1e200])
    C, M = np.zeros(2), np.zeros(4)
    assert lib.ppm_bias(*_c(p, q, qd), _ptr(C)) == -1 and np.all(np.isnan(C))
    assert lib.ppm_dynamics(*_c(p, q, qd), _ptr(M), _ptr(C)) == -1 and np.all(np.isnan(M))
    qdd = np.zeros(2)
    assert lib.ppm_forward_dynamics(*_c(p, q, qd, [1.0, 1.0]), _ptr(qdd)) == -1 and np.all(np.isnan(qdd))
    outs = [np.zeros(2)] + [np.zeros(4) for _ in range(3)]
    assert lib.ppm_forward_dynamics_partials(*_c(p, q, qd, [1.0, 1.0]), *(_ptr(o) for o in outs)) == -1
    assert all(np.all(np.isnan(o)) for o in outs)
    n = 2
    qs, qds = np.tile(q, (n, 1)), np.array([GOOD_STATE[1], qd])
    Ms, Cs = np.empty((n, 4)), np.empty((n, 2))
    assert lib.ppm_dynamics_batch(*_c(p), n, *_c(qs, qds), _ptr(Ms), _ptr(Cs)) == 1
    assert np.all(np.isfinite(Ms[0])) and np.all(np.isnan(Cs[1]))
