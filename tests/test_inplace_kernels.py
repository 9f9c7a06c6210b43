"""The out= kernels of the closed forms equal the plain numpy kernels and a direct sympy evaluation."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose

from ppm_pin.paper.parameters import Parameters
from ppm_pin.paper.symbolic import derived_model, paper_model
from ppm_pin.paper.symbolic.inplace import _inplace_source
from ppm_pin.paper.symbolic.numeric import INPLACE_KERNELS

ROUNDING_REL = 1e-13
"""Same arithmetic, but products of three or more factors may associate differently and a
quotient replaces a reciprocal times a product: a few ulp, amplified by at most the condition
of the 2x2 solve (~10 on the PPM's M) and of ``1/(1 - c^2)`` near the box edge."""

N = 3000


def _inputs(model, rng, n=N):
    p = model.params
    q = np.stack([rng.uniform(p.d1_min, p.d1_max, n), rng.uniform(p.d3_min, p.d3_max, n)], 1)
    return q, rng.normal(scale=0.3, size=(n, 2)), rng.normal(scale=5.0, size=(n, 2))


@pytest.mark.parametrize(
    "make",
    [
        lambda: derived_model(),
        lambda: paper_model(),
        lambda: derived_model(Parameters.paper().scaled({"m2": 1.7, "m4": 0.6, "I2": 1.3})),
    ],
)
def test_every_inplace_kernel_equals_the_plain_kernel(make):
    model = make()
    k = model.kernels
    q, qd, x = _inputs(model, np.random.default_rng(3))
    cols = {
        "mass": (q[:, 0], q[:, 1]),
        "bias": (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1]),
        "partials": (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1]),
        "both": (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1]),
    }
    for name in ("forward", "inverse", "forward_derivatives", "inverse_derivatives"):
        cols[name] = (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1], x[:, 0], x[:, 1])
    assert set(cols) == set(INPLACE_KERNELS)
    for name in INPLACE_KERNELS:
        plain = np.array(np.broadcast_arrays(*getattr(k, name)(*cols[name])))
        fn, n_buffers = k.inplace[name]
        out = np.full((plain.shape[0], N), np.nan)
        fn(list(out), [np.empty(N) for _ in range(n_buffers)], *cols[name])
        scale = np.abs(plain).max(axis=1, keepdims=True) + 1e-300
        assert np.all(np.abs(out - plain) <= ROUNDING_REL * scale), name


def test_batched_methods_use_them_and_agree():
    rng = np.random.default_rng(5)
    model = derived_model()
    q, qd, F = _inputs(model, rng, 20_000)  # more than two blocks
    qdd = model.forward_dynamics(q, qd, F)
    assert_allclose(model.inverse_dynamics(q, qd, qdd), F, rtol=0, atol=1e-12 * np.abs(F).max())
    M, C = model.dynamics(q, qd)
    assert_allclose(np.einsum("nij,nj->ni", M, qdd) + C, F, rtol=0, atol=1e-12 * np.abs(F).max())


def test_the_emitter_on_every_operation_it_knows():
    a, b, c = sp.symbols("a b c", real=True)
    x = sp.Symbol("x0")
    program = [(x, a * b - 3 * c)]
    outputs = [
        -x / (a + 2) + sp.sin(b) ** 2,
        sp.sqrt(a) * c**3 - 1 / b**2,
        sp.cos(x) - a ** sp.Rational(3, 2) + 2.5,
        -a,
        (a - b) * (b - c) * 0.5 / c,
    ]
    src, n = _inplace_source("k", (a, b, c), program, outputs)
    ns = {k: getattr(np, k) for k in ("add", "subtract", "multiply", "divide", "negative", "positive")}
    ns["array"] = np.array
    ns.update({k: getattr(np, k) for k in ("power", "sqrt", "sin", "cos")})
    exec(src, ns)
    rng = np.random.default_rng(0)
    va, vb, vc = rng.uniform(0.5, 2.0, (3, 100))
    out = np.empty((len(outputs), 100))
    ns["k"](list(out), [np.empty(100) for _ in range(n)], va, vb, vc)
    full = [e.xreplace({x: program[0][1]}) for e in outputs]
    want = np.array([sp.lambdify((a, b, c), e, "numpy")(va, vb, vc) * np.ones(100) for e in full])
    assert_allclose(out, want, rtol=0, atol=1e-14 * np.abs(want).max())  # cancellation near zero
    assert n <= 6  # buffers are recycled


def test_single_state_shortcut_falls_back_on_other_shapes():
    """Shapes that are not (2,) take the checked path and keep their own result shape or error."""
    from ppm_pin.errors import PPMError

    model = derived_model()
    q, qd = np.array([0.08, 0.14]), np.array([0.1, -0.2])
    M, C = model.dynamics(q, qd)
    Mb, Cb = model.dynamics(q[None, :], qd[None, :])
    assert Mb.shape == (1, 2, 2) and Cb.shape == (1, 2)
    assert_allclose(Mb[0], M, rtol=1e-15) and assert_allclose(Cb[0], C, rtol=1e-15)
    assert model.forward_dynamics(q[None], qd[None], np.ones((1, 2))).shape == (1, 2)
    for bad in (q[:, None], np.array(0.1), np.array([0.08, np.nan]), np.array([0.5, 0.14])):
        with pytest.raises(PPMError):
            model.dynamics(bad, qd)
    with pytest.raises(PPMError):
        model.forward_dynamics(q, qd, np.array([np.inf, 0.0]))


def _random_expression(rng, leaves, depth):
    """A random expression over ``leaves`` with every operation the emitter has a rule for."""
    if depth == 0 or rng.random() < 0.2:
        pick = rng.integers(len(leaves) + 1)
        return sp.Float(round(float(rng.uniform(0.5, 3.0)), 3)) if pick == len(leaves) else leaves[pick]
    a, b = (_random_expression(rng, leaves, depth - 1) for _ in range(2))
    ops = [
        lambda: a + b,
        lambda: a - b,
        lambda: a * b,
        lambda: a / (b**2 + 1),
        lambda: a**2 * b**2,
        lambda: -a * b * 2.5,
        lambda: sp.sqrt(a**2 + 1) - b,
        lambda: sp.cos(a / (b**2 + 4)) * b**3,  # a bounded argument: cos of a large one amplifies rounding
        lambda: (a**2 + 1) ** -2 + b,
        lambda: 1 / (a**2 + 2) - 3 * b,
    ]
    return ops[rng.integers(len(ops))]()


def test_the_emitter_on_random_programs_with_shared_subexpressions():
    """Buffer reuse and in-place writes on CSE'd programs (values live across many statements)."""
    syms = sp.symbols("a b c d", real=True)
    rng = np.random.default_rng(7)
    ns = {k: getattr(np, k) for k in ("add", "subtract", "multiply", "divide", "negative", "positive")}
    ns.update({k: getattr(np, k) for k in ("power", "sqrt", "sin", "cos", "exp", "log")})
    ns["array"] = np.array
    values = rng.uniform(0.5, 2.0, (4, 64))
    for trial in range(20):
        outputs = [_random_expression(rng, syms, 3) for _ in range(4)]
        reps, reduced = sp.cse(outputs, symbols=sp.numbered_symbols("x"), optimizations="basic")
        src, n = _inplace_source(f"k{trial}", syms, reps, reduced)
        exec(src, ns)
        out = np.full((len(outputs), 64), np.nan)
        ns[f"k{trial}"](list(out), [np.full(64, np.nan) for _ in range(n)], *values)
        want = np.array([np.broadcast_to(w, (64,)) for w in sp.lambdify(syms, outputs, "numpy")(*values)])
        scale = np.abs(want).max(axis=1, keepdims=True) + 1e-300
        assert np.all(np.abs(out - want) <= ROUNDING_REL * scale), (trial, src)
