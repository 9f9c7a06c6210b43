"""Analytical derivatives of the reduced closed-chain dynamics against finite differences.

``inverse_dynamics_derivatives`` and ``forward_dynamics_derivatives`` of any
``ClosedChainModel`` (the paper's manipulator and every mechanism of
ppm_pin/description/examples.py: point, axis and weld closures, an idle DoF, a coupling with a
spring, a free-flyer root) are compared with fourth-order central differences of
``inverse_dynamics`` / ``forward_dynamics`` themselves, configuration steps taken along the
tangent with ``ClosedChainModel.integrate`` (so the assembly is differentiated too).
"""

import numpy as np
import pytest

from ppm_pin import ReferenceModel
from ppm_pin.models import ClosedChainModel

from .test_closed_chain_engine import BUILDERS, _states

DERIVATIVE_RTOL = 1e-7  # relative to the largest entry of the whole derivative (all three blocks)
FD_STEP = 1e-5  # fourth-order differences: truncation ~1e-20, assembly noise ~1e-13 / 1e-5
N_STATES = 3


@pytest.fixture(scope="module")
def models():
    out = {name: ClosedChainModel.from_description(build()) for name, build in BUILDERS.items()}
    out["ppm"] = ReferenceModel()
    return out


def _ppm_states(model, n, seed):
    rng = np.random.default_rng(seed)
    p = model.params
    x = rng.uniform(p.actuator_lower, p.actuator_upper, (n, 2))
    return x, rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-10.0, 10.0, (n, 2))


def _fd(fun, n, step=FD_STEP):
    """Columns ``d fun(t e_j) / dt`` at t = 0, fourth-order central differences."""
    cols = []
    for e in np.eye(n):
        f = {k: fun(k * step * e) for k in (-2, -1, 1, 2)}
        cols.append((8.0 * (f[1] - f[-1]) - (f[2] - f[-2])) / (12.0 * step))
    return np.column_stack(cols)


def _numeric(fun, model, x, u, w):
    """Differences of ``fun(x, u, w)`` along the tangent of ``x``, then in ``u`` and ``w``."""
    n = model.nv
    return (
        _fd(lambda d: fun(model.integrate(x, d, 1.0), u, w), n),
        _fd(lambda d: fun(x, u + d, w), n),
        _fd(lambda d: fun(x, u, w + d), n),
    )


def _compare(analytic, numeric):
    scale = max(float(np.max(np.abs(b))) for b in numeric)
    return max(float(np.max(np.abs(a - b))) for a, b in zip(analytic, numeric)) / scale


def _states_for(name, model, seed):
    return _ppm_states(model, N_STATES, seed) if name == "ppm" else _states(model, N_STATES, seed)


NAMES = ["ppm", *BUILDERS]


@pytest.mark.parametrize("name", NAMES)
def test_inverse_dynamics_derivatives_match_finite_differences(models, name):
    model = models[name]
    xs, us, Fs = _states_for(name, model, 11)
    for x, u, F in zip(xs, us, Fs):
        ud = model.forward_dynamics(x, u, F)
        analytic = model.inverse_dynamics_derivatives(x, u, ud)
        numeric = _numeric(model.inverse_dynamics, model, x, u, ud)
        assert _compare(analytic, numeric) < DERIVATIVE_RTOL
        # dF/dqdd is the reduced mass matrix
        np.testing.assert_allclose(analytic[2], model.mass_matrix(x), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", NAMES)
def test_forward_dynamics_derivatives_match_finite_differences(models, name):
    model = models[name]
    xs, us, Fs = _states_for(name, model, 12)
    for x, u, F in zip(xs, us, Fs):
        analytic = model.forward_dynamics_derivatives(x, u, F)
        numeric = _numeric(model.forward_dynamics, model, x, u, F)
        assert _compare(analytic, numeric) < DERIVATIVE_RTOL
        assert np.abs(analytic[0]).max() > 0.0  # the configuration dependence is really there


def test_derivatives_are_batched_like_the_dynamics(models):
    model = models["five_bar"]
    xs, us, Fs = _states(model, 4, 13)
    batched = model.forward_dynamics_derivatives(
        xs.reshape(2, 2, -1), us.reshape(2, 2, -1), Fs.reshape(2, 2, -1)
    )
    assert [b.shape for b in batched] == [(2, 2, model.nv, model.nv)] * 3
    for i, (x, u, F) in enumerate(zip(xs, us, Fs)):
        one = model.forward_dynamics_derivatives(x, u, F)
        for b, o in zip(batched, one):
            np.testing.assert_allclose(b.reshape(4, model.nv, model.nv)[i], o, rtol=1e-9, atol=1e-12)
    inv = model.inverse_dynamics_derivatives(xs, us, Fs)
    assert [b.shape for b in inv] == [(4, model.nv, model.nv)] * 3


def test_force_derivative_follows_the_given_force_entries(models):
    """On a model with idle DoFs, F may be given on the actuated entries only."""
    model = models["ball_rod"]
    assert model.nu < model.nv
    xs, us, _ = _states(model, 1, 14)
    Fa = np.array([0.4])
    full = np.zeros(model.nv)
    full[: model.nu] = Fa
    dx, du, dF = model.forward_dynamics_derivatives(xs[0], us[0], Fa)
    dx_full, du_full, dF_full = model.forward_dynamics_derivatives(xs[0], us[0], full)
    assert dF.shape == (model.nv, model.nu)
    np.testing.assert_allclose(dF, dF_full[:, : model.nu], rtol=1e-12)
    np.testing.assert_allclose(dx, dx_full, rtol=1e-12)


def test_derivative_inputs_are_checked(models):
    from ppm_pin.errors import InputShapeError, NonFiniteInputError

    model = models["four_bar_point"]
    x = model.reference_coordinates()
    with pytest.raises(InputShapeError, match="^v must have shape"):
        model.forward_dynamics_derivatives(x, np.zeros(model.nv + 1), np.zeros(model.nv))
    with pytest.raises(NonFiniteInputError, match="^a must be finite"):
        model.inverse_dynamics_derivatives(x, np.zeros(model.nv), np.full(model.nv, np.nan))


def test_floating_leg_derivatives_have_the_tangent_size(models):
    model = models["floating_leg"]
    assert model.nq == model.nv + 1
    xs, us, Fs = _states(model, 1, 15)
    d = model.forward_dynamics_derivatives(xs[0], us[0], Fs[0])
    assert d[0].shape == (model.nv, model.nv)
