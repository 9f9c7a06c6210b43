"""The checked single-state path of the closed forms (one generated frame per call).

``dynamics``, ``forward_dynamics`` and ``inverse_dynamics`` of one state given as float64 arrays
run a generated function that checks the inputs and evaluates the fused program inline. These
tests hold it to the formulas it fuses (the unchecked ``fast_dynamics`` entries with Cramer's
rule or ``M qdd + C``), on seeded states across the actuator box with nonzero velocities, and
to the paths it replaces for every input it declines: the same values or the same error type
and message as the same model with the single-state path switched off. The compiled route
(tests/test_compiled_closed_forms.py) is switched off here: it would answer first.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ppm_pin import Parameters
from ppm_pin.errors import PPMError
from ppm_pin.paper.symbolic import derived_model, paper_model

from .states import box_states

FUSED_REL = 1e-15
"""Single state vs the unfused formulas, relative to the largest entry of the result: the fused
program forms ``det M`` in the form variables and divides once (a few ulp, times the condition
of M, ~10 on the PPM)."""

N = 300


def _python(model):
    """``model`` with the compiled route off (the Python single-state frame answers first)."""
    model.use_compiled = False
    return model


MODELS = {
    "derived": lambda: _python(derived_model()),
    "paper": lambda: _python(paper_model()),
    "derived, other parameters": lambda: _python(
        derived_model(Parameters.paper().scaled({"m2": 1.7, "m4": 0.6, "I2": 1.3, "l": 1.1}))
    ),
    "derived, no range check": lambda: _python(derived_model(check_range=False)),
    "paper, no range check": lambda: _python(paper_model(check_range=False)),
}


def _without_single_state(model):
    """The same model with the single-state path off (its methods then take the older paths)."""
    other = _python(type(model)(model.params, model.check_range))
    other._one_dynamics = other._one_forward = other._one_inverse = lambda *args: None
    return other


def _states(model, seed):
    q, qd = box_states(N, seed, model.params)
    if not model.check_range:  # outside the box too, wherever the loop closes
        lo = np.array(model.params.actuator_lower) - 0.02
        q = np.random.default_rng(seed).uniform(lo, lo + 0.08, (N, 2))
        q[:, 1] = q[:, 0] + np.random.default_rng(seed + 1).uniform(0.01, 1.9 * model.params.l, N)
    x = np.random.default_rng(seed + 2).normal(scale=8.0, size=(N, 2))
    return q, qd, x


@pytest.mark.parametrize("name", list(MODELS))
def test_one_state_equals_the_formulas_it_fuses(name):
    model = MODELS[name]()
    q, qd, x = _states(model, 11)
    for i in range(N):
        args = (q[i], qd[i], x[i])
        m11, m12, m21, m22, c1, c2 = model.fast_dynamics(*q[i].tolist(), *qd[i].tolist())
        assert model._one_dynamics(q[i], qd[i]) is not None, "a clean state must take the single-state path"
        M, C = model.dynamics(q[i], qd[i])
        assert M.shape == (2, 2) and C.shape == (2,)
        np.testing.assert_array_equal(M, [[m11, m12], [m21, m22]])  # the same program: bit for bit
        np.testing.assert_array_equal(C, [c1, c2])
        r1, r3 = x[i, 0] - c1, x[i, 1] - c2
        det = m11 * m22 - m12 * m21
        qdd = np.array([(m22 * r1 - m12 * r3) / det, (m11 * r3 - m21 * r1) / det])
        assert model._one_forward(*args) is not None
        got = model.forward_dynamics(*args)
        assert got.shape == (2,)
        assert np.max(np.abs(got - qdd)) <= FUSED_REL * np.max(np.abs(qdd))
        F = np.array([m11 * x[i, 0] + m12 * x[i, 1] + c1, m21 * x[i, 0] + m22 * x[i, 1] + c2])
        got = model.inverse_dynamics(*args)
        assert np.max(np.abs(got - F)) <= FUSED_REL * np.max(np.abs(F))


@pytest.mark.parametrize("name", ["derived", "paper, no range check"])
def test_one_state_agrees_with_the_batched_kernels(name):
    model = MODELS[name]()
    q, qd, x = _states(model, 12)
    M, C = model.dynamics(q, qd)
    qdd = model.forward_dynamics(q, qd, x)
    F = model.inverse_dynamics(q, qd, x)
    for i in range(0, N, 7):
        Mi, Ci = model.dynamics(q[i], qd[i])
        assert_allclose(Mi, M[i], rtol=FUSED_REL)
        assert_allclose(Ci, C[i], rtol=0, atol=FUSED_REL * np.abs(C[i]).max())
        got = model.forward_dynamics(q[i], qd[i], x[i])
        assert np.max(np.abs(got - qdd[i])) <= FUSED_REL * np.max(np.abs(qdd[i]))
        got = model.inverse_dynamics(q[i], qd[i], x[i])
        assert np.max(np.abs(got - F[i])) <= FUSED_REL * np.max(np.abs(F[i]))


@pytest.mark.parametrize("name", ["derived", "paper"])
def test_a_batch_of_one_takes_the_single_state_frame_and_keeps_its_axis(name):
    """(1, 2) arrays (what a simulated run passes): the single-state numbers bit for bit, shapes (1, ...)."""
    model = MODELS[name]()
    q, qd, x = _states(model, 13)
    for i in range(0, N, 37):
        a, b, c = q[i : i + 1], qd[i : i + 1], x[i : i + 1]
        M1, C1 = model.dynamics(a, b)
        M, C = model.dynamics(q[i], qd[i])
        assert M1.shape == (1, 2, 2) and C1.shape == (1, 2)
        np.testing.assert_array_equal(M1[0], M)
        np.testing.assert_array_equal(C1[0], C)
        f1 = model.forward_dynamics(a, b, c)
        assert f1.shape == (1, 2)
        np.testing.assert_array_equal(f1[0], model.forward_dynamics(q[i], qd[i], x[i]))
        F1 = model.inverse_dynamics(a, b, c)
        assert F1.shape == (1, 2)
        np.testing.assert_array_equal(F1[0], model.inverse_dynamics(q[i], qd[i], x[i]))
    with pytest.raises(PPMError):  # a batch of one outside the box: the array path's error
        model.dynamics(np.array([[0.5, 0.6]]), np.zeros((1, 2)))


Q, QD, X = [0.08, 0.14], [0.3, -0.2], [1.5, -2.0]


class _Subclass(np.ndarray):
    """An ndarray subclass (its methods may differ: only exact ndarrays take the single-state path)."""


def _declined_inputs():
    """``(label, q, qd, x)`` the single-state path must decline (or accept with the same answer)."""
    f = np.array
    cases = [
        ("lists", Q, QD, X),
        ("tuples", tuple(Q), tuple(QD), tuple(X)),
        ("int forces", f(Q), f(QD), f([1, -2])),
        ("float32 positions", f(Q, dtype=np.float32), f(QD), f(X)),
        ("bool velocities", f(Q), f([True, False]), f(X)),
        ("complex forces", f(Q), f(QD), f(X, dtype=complex)),
        ("object positions", f(Q, dtype=object), f(QD), f(X)),
        ("big-endian", f(Q, dtype=">f8"), f(QD), f(X)),
        ("row (1, 2)", f([Q]), f(QD), f(X)),
        ("column (2, 1)", f(Q)[:, None], f(QD), f(X)),
        ("column velocities", f(Q), f(QD)[:, None], f(X)),
        ("column forces", f(Q), f(QD), f(X)[:, None]),
        ("0-d", f(0.1), f(QD), f(X)),
        ("three values", f([0.08, 0.14, 0.1]), f(QD), f(X)),
        ("batch of two", f([Q, Q]), f([QD, QD]), f([X, X])),
        ("ndarray subclass", f(Q).view(_Subclass), f(QD), f(X)),
        ("NaN position", f([np.nan, 0.14]), f(QD), f(X)),
        ("inf velocity", f(Q), f([np.inf, 0.0]), f(X)),
        ("NaN force", f(Q), f(QD), f([0.0, np.nan])),
        ("-inf and inf forces", f(Q), f(QD), f([-np.inf, np.inf])),
        ("out of range", f([0.5, 0.14]), f(QD), f(X)),
        ("crossed", f([0.14, 0.08]), f(QD), f(X)),
        ("overflowing velocity", f(Q), f([1e200, -1e200]), f(X)),
        ("overflowing sum", f(Q), f([1.5e308, 1.5e308]), f(X)),
        ("huge force", f(Q), f(QD), f([1e308, 1e308])),
        ("strided view", np.repeat(f(Q), 2)[::2], f(QD), f(X)),
        ("read-only", f(Q), f(QD), f(X)),
    ]
    cases[-1][1].setflags(write=False)
    return cases


def _outcome(fn, *args):
    try:
        with np.errstate(all="ignore"):
            return "ok", fn(*args)
    except PPMError as e:
        return type(e), str(e)


@pytest.mark.parametrize("name", ["derived", "paper", "derived, no range check"])
@pytest.mark.parametrize("case", _declined_inputs(), ids=lambda c: c[0])
def test_declined_inputs_give_the_answer_or_error_of_the_older_paths(name, case):
    model = MODELS[name]()
    older = _without_single_state(model)
    _, q, qd, x = case
    for method, args in (
        ("dynamics", (q, qd)),
        ("forward_dynamics", (q, qd, x)),
        ("inverse_dynamics", (q, qd, x)),
    ):
        got, want = _outcome(getattr(model, method), *args), _outcome(getattr(older, method), *args)
        assert got[0] == want[0], (method, got, want)
        if got[0] != "ok":
            assert got[1] == want[1], method  # the same message
            continue
        for g, w in zip(
            got[1] if isinstance(got[1], tuple) else (got[1],),
            want[1] if isinstance(want[1], tuple) else (want[1],),
        ):
            assert g.shape == w.shape and np.all(np.isfinite(g))
            assert np.max(np.abs(g - w)) <= FUSED_REL * np.max(np.abs(w)), method


def test_the_single_state_path_declines_what_it_cannot_check():
    model = derived_model()
    good = (np.array(Q), np.array(QD), np.array(X))
    assert model._one_forward(*good) is not None
    for label, q, qd, x in _declined_inputs():
        if label in ("strided view", "read-only"):
            assert model._one_forward(q, qd, x) is not None, label  # any float64 layout is fine
            continue
        assert model._one_forward(q, qd, x) is None, label
        assert model._one_inverse(q, qd, x) is None, label
    # a state the range check refuses but the loop closes: only the unchecked model takes it
    outside = (np.array([0.02, 0.14]), np.array(QD), np.array(X))
    assert model._one_forward(*outside) is None
    assert derived_model(check_range=False)._one_forward(*outside) is not None


def test_a_float_kernel_that_raises_hands_over_to_the_array_path():
    """Python floats raise (ZeroDivisionError, OverflowError) where numpy gives inf: every float
    path then declines and the array path decides (its answer, or the model's error naming the
    state), never a bare Python exception. Simulated by a float kernel that always raises."""
    from ppm_pin.paper.symbolic.numeric import _declining

    model = _python(derived_model())
    reference = _without_single_state(derived_model())
    model._one_dynamics = model._one_forward = model._one_inverse = lambda *args: None
    model._fast = model._fast_forward_derivatives = model._fast_inverse_derivatives = _declining(
        lambda *args: 1.0 / 0.0
    )
    q, qd, x = np.array(Q), np.array(QD), np.array(X)
    calls = {
        "dynamics": (q, qd),
        "mass_matrix": (q,),
        "bias": (q, qd),
        "forward_dynamics": (q, qd, x),
        "inverse_dynamics": (q, qd, x),
        "forward_dynamics_derivatives": (q, qd, x),
        "inverse_dynamics_derivatives": (q, qd, x),
    }
    for method, args in calls.items():
        for form in (args, [a.tolist() for a in args]):  # arrays and lists
            got, want = getattr(model, method)(*form), getattr(reference, method)(*form)
            for g, w in zip(
                got if isinstance(got, tuple) else (got,), want if isinstance(want, tuple) else (want,)
            ):
                assert_allclose(g, w, rtol=1e-13, atol=1e-13 * np.abs(w).max(), err_msg=method)
