"""The compiled closed forms (ppm_pin.paper.symbolic.compiled) against the numpy and math-module paths.

Same numbers on seeded states across the workspace with nonzero velocities, for every kind the
symbolic models serve (the paper's printed model, the derived one, other parameters, without
the range check), one state ``(2,)``, a batch of one ``(1, 2)`` and ``(N, 2)`` batches, every
method the compiled route serves (derivatives included); the derivatives also against a
40-digit evaluation of the same formulas (an independent route). Bad inputs give exactly what
the numpy path gives (error type and message, or the same values); a missing module (a source
tree that was not installed) gives the numpy path's results. The modules are built when the
package is installed, from the generated sources committed in ``cpp/closed_form``: they must be
what the generator writes today.
"""

from __future__ import annotations

import logging
from pathlib import Path

import mpmath
import numpy as np
import pytest
import sympy as sp

from ppm_pin import Parameters
from ppm_pin.errors import PPMError
from ppm_pin.paper.symbolic import _forms, compiled, derived_model, paper_model
from ppm_pin.paper.symbolic.programs import _partial_form, _symbolic_form
from ppm_pin.paper.symbolic.symbols import _parameter_values

from .states import box_states

EPS = np.finfo(float).eps
AGREE_REL = 2e-15
"""Compiled vs numpy, relative to the largest entry of each state's result: the compiled code
computes the parameter coefficients in double at run time, the numpy kernels fold them at 17
digits; a few ulps of the largest term (measured <= 7e-16 over 1e5 states)."""
CANCEL_ULPS = 32.0
"""Where terms cancel (``F = M qdd + C``, ``dF/dq = dM/dq qdd + dC/dq``, the solves of the forward
direction with an ill-conditioned M), both routes are compared elementwise to ``CANCEL_ULPS *
eps`` times the size of their rounding errors (:func:`_error_scales`)."""
REFERENCE_REL = 1e-13
"""Either route vs 40 digits, relative to the largest entry of the block (measured <= 5e-14 on
``dqdd/dq``, where the terms cancel; ~1e-16 elsewhere)."""
N = 400

MODELS = {
    "derived": lambda: derived_model(),
    "paper": lambda: paper_model(),
    "derived, other parameters": lambda: derived_model(
        Parameters.paper().scaled({"m2": 1.7, "m4": 0.6, "I2": 1.3, "l": 1.1, "r2": 0.9})
    ),
    "paper, other parameters": lambda: paper_model(Parameters.paper().scaled({"m3": 2.1, "I4": 0.7})),
    "derived, no range check": lambda: derived_model(check_range=False),
    "paper, no range check": lambda: paper_model(check_range=False),
}
METHODS = {  # method -> the third input ("" for none)
    "dynamics": "",
    "forward_dynamics": "F",
    "inverse_dynamics": "qdd",
    "forward_dynamics_derivatives": "F",
    "inverse_dynamics_derivatives": "qdd",
}


SOURCES = Path(__file__).resolve().parents[1] / compiled.GENERATED_DIR


@pytest.fixture(scope="module", autouse=True)
def modules():
    """The modules built at install (a missing one is an install fault, not a skip)."""
    mods = {kind: compiled.module(kind) for kind in compiled.KINDS}
    assert all(m is not None for m in mods.values()), "the compiled closed forms are not installed"
    return mods


@pytest.mark.parametrize("kind", compiled.KINDS)
def test_the_committed_sources_are_what_the_generator_writes(kind):
    """The sources CMake builds at install are today's: regenerate with ``python -m ppm_pin.paper.symbolic.compiled``."""
    committed = (SOURCES / f"closed_form_{kind}.c").read_text()
    assert committed == compiled._extension_source(kind), (
        f"cpp/closed_form/closed_form_{kind}.c is stale: run `python -m ppm_pin.paper.symbolic.compiled` and rebuild"
    )


def _pair(name):
    fast, slow = MODELS[name](), MODELS[name]()
    slow.use_compiled = False
    assert fast._compiled is not None, f"{name}: no compiled route"
    return fast, slow


def _states(model, n, seed):
    q, qd = box_states(n, seed, model.params)
    if not model.check_range:  # outside the box too, wherever the loop closes
        rng = np.random.default_rng(seed)
        lo = np.array(model.params.actuator_lower) - 0.02
        q = rng.uniform(lo, lo + 0.08, (n, 2))
        q[:, 1] = q[:, 0] + rng.uniform(0.02, 1.9 * model.params.l, n)
    x = np.random.default_rng(seed + 2).normal(scale=8.0, size=(n, 2))
    return q, qd * 3.0, x


def _tuple(out):
    return out if isinstance(out, tuple) else (out,)


def _error_scales(model, method, q, qd, x):
    """Per block, the elementwise size of the rounding errors of a result whose terms cancel (None:
    compare relative to the result's largest entry).

    ``F = M qdd + C`` and ``dF/dq = dM/dq qdd + dC/dq`` round like ``R = |M| |qdd| + |C|`` and
    ``|dM/dq| |qdd| + |dC/dq|``; a solve ``-M^-1 R`` like ``|M^-1| R`` plus the perturbation of
    ``M`` (a few ulps of each row's largest entry: the printed model's entries cancel too) carried
    through, ``|M^-1| |M|_row |M^-1| R`` (near ``d3 - d1 = 2 l``, without the range
    check, M is ill-conditioned and both routes round apart by that much).
    """
    if method == "dynamics":
        return {}
    M = model.mass_matrix(q)
    A = np.broadcast_to(np.abs(M).max(axis=-1, keepdims=True), M.shape)  # M's rows round as a whole
    Ai = np.abs(np.linalg.inv(model.mass_matrix(q)))
    C = np.abs(model.bias(q, qd))
    forward = method.startswith("forward")
    qdd = np.abs(model.forward_dynamics(q, qd, x) if forward else x)

    def mv(P, v):
        return np.einsum("nij,nj->ni", P, v)

    def mm(P, Q):
        return np.einsum("nij,njk->nik", P, Q)

    def solved(R):  # R: (n, 2) or (n, 2, 2)
        if R.ndim == 2:
            return mv(Ai, R) + mv(Ai, mv(A, mv(Ai, R)))
        return mm(Ai, R) + mm(Ai, mm(A, mm(Ai, R)))

    if method == "inverse_dynamics":
        return {0: mv(A, qdd) + C}
    if method == "forward_dynamics":
        return {0: solved(np.abs(x) + C)}
    p = model.partials(q, qd)
    cols = []
    for v in ("d1", "d3"):
        dM = np.abs(
            np.stack(
                [
                    np.stack([p[f"dM11_d{v}"], p[f"dM12_d{v}"]], -1),
                    np.stack([p[f"dM21_d{v}"], p[f"dM22_d{v}"]], -1),
                ],
                -2,
            )
        )
        cols.append(mv(dM, qdd) + np.abs(np.stack([p[f"dC1_d{v}"], p[f"dC2_d{v}"]], -1)))
    T = np.stack(cols, -1)
    if not forward:
        return {0: T}
    dC_dqd = np.abs(
        np.stack([np.stack([p[f"dC{i}_dd{w}dot"] for w in ("1", "3")], -1) for i in ("1", "2")], -2)
    )
    return {0: solved(T), 1: solved(dC_dqd), 2: solved(np.broadcast_to(np.eye(2), T.shape).copy())}


def _assert_agree(got, want, label, scales=None):
    scales = scales or {}
    for b, (g, w) in enumerate(zip(_tuple(got), _tuple(want))):
        assert g.shape == w.shape and g.dtype == np.float64, label
        if b in scales:
            bound = CANCEL_ULPS * EPS * scales[b].reshape(g.shape)
            assert np.all(np.abs(g - w) <= bound), (
                f"{label} block {b}: {(np.abs(g - w) / bound).max():.2f} of the bound"
            )
            continue
        if not g.size:
            continue
        rows = max(1, g.size // (4 if g.shape[-2:] == (2, 2) else 2))
        row_max = np.abs(w).reshape(rows, -1).max(axis=1, keepdims=True)
        err = np.abs(g - w).reshape(rows, -1)
        assert np.all(err <= AGREE_REL * row_max), f"{label} block {b}: {(err / row_max).max():.2e}"


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("method", list(METHODS))
def test_compiled_equals_the_numpy_path(name, method):
    fast, slow = _pair(name)
    q, qd, x = _states(fast, N, seed=10 * list(MODELS).index(name) + list(METHODS).index(method))
    args = (q, qd) if not METHODS[method] else (q, qd, x)
    if method == "inverse_dynamics_derivatives" or method == "inverse_dynamics":
        args = (q, qd, slow.forward_dynamics(q, qd, x))
    scales = _error_scales(slow, method, *args) if len(args) == 3 else {}
    op = {"dynamics": "dynamics", "forward_dynamics": "forward", "inverse_dynamics": "inverse"}.get(
        method, method.replace("_dynamics", "")
    )
    c = fast._compiled
    assert getattr(c, op)(c.config, *args) is not None, "a clean batch must take the compiled route"
    _assert_agree(
        getattr(fast, method)(*args), getattr(slow, method)(*args), f"{name} {method} (N, 2)", scales
    )
    for i in range(0, N, 37):  # one state and a batch of one
        one = tuple(a[i] for a in args)
        assert getattr(c, op)(c.config, *one) is not None
        s1 = {b: v[i] for b, v in scales.items()}
        _assert_agree(getattr(fast, method)(*one), getattr(slow, method)(*one), f"{name} {method} (2,)", s1)
        b1 = tuple(a[i : i + 1] for a in args)
        _assert_agree(getattr(fast, method)(*b1), getattr(slow, method)(*b1), f"{name} {method} (1, 2)", s1)


def _reference_derivatives(model, q, qd, x):
    """``dqdd/dq, dqdd/dqd, dqdd/dF`` and ``dF/dq, dF/dqd, dF/dqdd`` at 40 digits (mpmath), from the
    evaluation form and its sympy partials (``x`` the forces)."""
    mpmath.mp.dps = 40
    form, parts = _symbolic_form(model.kind), _partial_form(model.kind)
    values = {s: sp.Float(v, 40) for s, v in _parameter_values(model.params).items()}
    syms = [_forms.c_sym, _forms.z_sym, _forms.v_sym, *sp.symbols("d1 d3 d1dot d3dot", real=True)]
    lam = {k: sp.lambdify(syms, e.xreplace(values), "mpmath") for k, e in {**form.exprs, **parts}.items()}
    st = [mpmath.mpf(float(t)) for t in (*q, *qd)]
    c = (st[1] - st[0]) / (2 * mpmath.mpf(model.params.l))
    v = [c, 1 / (1 - c * c), st[3] - st[2], *st]
    e = {k: f(*v) for k, f in lam.items()}
    M = mpmath.matrix([[e["M11"], e["M12"]], [e["M21"], e["M22"]]])
    C = mpmath.matrix([e["C1"], e["C2"]])
    Mi = M**-1
    qdd = Mi * (mpmath.matrix([mpmath.mpf(float(x[0])), mpmath.mpf(float(x[1]))]) - C)

    def dM(w):
        return mpmath.matrix([[e[f"dM11_d{w}"], e[f"dM12_d{w}"]], [e[f"dM21_d{w}"], e[f"dM22_d{w}"]]])

    def dC(w):
        return mpmath.matrix([e[f"dC1_d{w}"], e[f"dC2_d{w}"]])

    def arr(cols):
        return np.array([[float(cols[j][i]) for j in range(2)] for i in range(2)])

    fwd = (
        arr([-Mi * (dM(w) * qdd + dC(w)) for w in ("d1", "d3")]),
        arr([-Mi * dC(w) for w in ("d1dot", "d3dot")]),
        arr([Mi[:, 0], Mi[:, 1]]),
    )
    inv = (
        arr([dM(w) * qdd + dC(w) for w in ("d1", "d3")]),
        arr([dC(w) for w in ("d1dot", "d3dot")]),
        arr([M[:, 0], M[:, 1]]),
    )
    return fwd, inv, np.array([float(t) for t in qdd])


@pytest.mark.parametrize("name", ["derived", "paper", "derived, other parameters"])
def test_derivatives_against_forty_digits(name):
    fast, slow = _pair(name)
    q, qd, x = _states(fast, 12, seed=5)
    for i in range(len(q)):
        fwd, inv, qdd = _reference_derivatives(fast, q[i], qd[i], x[i])
        for model in (fast, slow):
            for got, want in zip(model.forward_dynamics_derivatives(q[i], qd[i], x[i]), fwd):
                assert np.abs(got - want).max() <= REFERENCE_REL * np.abs(want).max(), model.use_compiled
            for got, want in zip(model.inverse_dynamics_derivatives(q[i], qd[i], qdd), inv):
                assert np.abs(got - want).max() <= REFERENCE_REL * np.abs(want).max(), model.use_compiled


Q, QD, X = [0.08, 0.14], [0.1, -0.2], [3.0, -1.0]


def _bad_inputs():
    """(label, q, qd, x): inputs the compiled route must decline (or answer exactly as numpy does)."""
    q, qd, x = np.array(Q), np.array(QD), np.array(X)
    nan, inf = float("nan"), float("inf")
    wide = np.array([[0.08, 0.0, 0.14, 0.0]])[:, ::2].reshape(2)  # a strided (2,) view
    batch = np.tile(q, (3, 1))
    yield "nan position", np.array([nan, 0.14]), qd, x
    yield "inf position", np.array([0.08, inf]), qd, x
    yield "nan velocity", q, np.array([0.1, nan]), x
    yield "inf third input", q, qd, np.array([-inf, 1.0])
    yield "out of range", np.array([0.02, 0.14]), qd, x
    yield "crossed sliders", np.array([0.09, 0.07]), qd, x
    yield "far apart", np.array([0.06, 0.5]), qd, x
    yield "huge velocity", q, np.array([1e160, -1e160]), x
    yield "shape (3,)", np.array([0.08, 0.14, 0.1]), qd, x
    yield "shape (2, 1)", q.reshape(2, 1), qd, x
    yield "mixed (1, 2) and (2,)", q.reshape(1, 2), qd, x
    yield "lists", list(Q), list(QD), list(X)
    yield "int dtype", np.array([0, 0]), qd.astype(int), x
    yield "float32", q.astype(np.float32), qd, x
    yield "strided view", wide, qd, x
    yield (
        "fortran batch",
        np.asfortranarray(batch),
        np.asfortranarray(np.tile(qd, (3, 1))),
        np.tile(x, (3, 1)),
    )
    yield "batch with one nan", np.vstack([batch, [[nan, 0.14]]]), np.tile(qd, (4, 1)), np.tile(x, (4, 1))
    yield "batch out of range", np.vstack([batch, [[0.2, 0.14]]]), np.tile(qd, (4, 1)), np.tile(x, (4, 1))
    yield "empty batch", np.empty((0, 2)), np.empty((0, 2)), np.empty((0, 2))
    yield "3-d batch", np.tile(q, (2, 3, 1)), np.tile(qd, (2, 3, 1)), np.tile(x, (2, 3, 1))
    yield "complex", q.astype(complex), qd, x
    yield "read-only", np.array(Q), np.array(QD), np.array(X)


def _outcome(fn, *args):
    try:
        return "ok", _tuple(fn(*args))
    except PPMError as exc:
        return type(exc), str(exc)


@pytest.mark.parametrize("name", ["derived", "paper", "derived, no range check"])
@pytest.mark.parametrize("case", [c[0] for c in _bad_inputs()])
def test_bad_inputs_raise_exactly_what_the_numpy_path_raises(name, case):
    fast, slow = _pair(name)
    _, q, qd, x = next(c for c in _bad_inputs() if c[0] == case)
    if case == "read-only":
        for a in (q, qd, x):
            a.flags.writeable = False
    for method, third in METHODS.items():
        args = (q, qd) if not third else (q, qd, x)
        got, want = _outcome(getattr(fast, method), *args), _outcome(getattr(slow, method), *args)
        assert got[0] == want[0], f"{case} {method}: {got} vs {want}"
        if got[0] == "ok":
            _assert_agree(got[1], want[1], f"{case} {method}")
        else:
            assert got[1] == want[1], f"{case} {method}"


def test_the_compiled_route_declines_what_it_cannot_check():
    c = derived_model()._compiled
    for label, q, qd, x in _bad_inputs():
        if label in ("strided view", "fortran batch", "read-only"):
            assert c.forward(c.config, q, qd, x) is not None, label  # any float64 layout is fine
            continue
        assert c.forward(c.config, q, qd, x) is None, label
        assert c.forward_derivatives(c.config, q, qd, x) is None, label
        assert c.inverse(c.config, q, qd, x) is None, label
        if label != "inf third input":  # the only case whose fault is in the third input alone
            assert c.dynamics(c.config, q, qd) is None, label
    with pytest.raises(TypeError, match="config"):
        c.forward(np.zeros(3), np.array(Q), np.array(QD), np.array(X))
    assert not c.config.flags.writeable


def test_a_missing_module_gives_the_numpy_path_once_warned(monkeypatch, caplog):
    q, qd, x = _states(derived_model(), 50, seed=9)
    want = derived_model().forward_dynamics_derivatives(q, qd, x)
    scales = _error_scales(derived_model(), "forward_dynamics_derivatives", q, qd, x)
    monkeypatch.setattr(compiled, "_modules", {})
    compiled._route.cache_clear()

    def missing(name):
        raise ImportError(f"No module named {name!r}")

    monkeypatch.setattr(compiled.importlib, "import_module", missing)
    with caplog.at_level(logging.WARNING, logger="ppm_pin.paper.symbolic.compiled"):
        none = derived_model()
        assert none._compiled is None
        assert derived_model()._compiled is None
    assert caplog.text.count("not installed") == 1
    _assert_agree(none.forward_dynamics_derivatives(q, qd, x), want, "not installed", scales)
    compiled._route.cache_clear()


@pytest.mark.parametrize("use_compiled", [True, False])
def test_check_range_changed_after_construction_is_followed(use_compiled):
    """Setting ``check_range`` on a built model changes what every fast path accepts: a state out of
    range raises once it is switched on and is evaluated once it is switched off, one state,
    a batch of one and a batch alike (the single-state frame and the compiled module are
    generated for the setting)."""
    from ppm_pin.errors import ActuatorRangeError

    q = np.array([0.05, 0.14])  # d1 below its range, the loops close
    qd, F = np.array([0.1, -0.2]), np.array([1.0, 2.0])
    for start in (True, False):
        model = derived_model(check_range=start)
        model.use_compiled = use_compiled
        model.check_range = not start
        for qs, qds, Fs in ((q, qd, F), (q[None], qd[None], F[None]), (np.tile(q, (3, 1)), qd, F)):
            if model.check_range:
                with pytest.raises(ActuatorRangeError):
                    model.forward_dynamics(qs, qds, Fs)
                with pytest.raises(ActuatorRangeError):
                    model.dynamics(qs, qds)
            else:
                want = derived_model(check_range=False).forward_dynamics(qs, qds, Fs)
                np.testing.assert_allclose(model.forward_dynamics(qs, qds, Fs), want, rtol=1e-14)
                assert np.isfinite(model.dynamics(qs, qds)[1]).all()


@pytest.mark.parametrize("bad", ["no", 0, None, 1.0])
def test_check_range_must_be_a_bool_when_set(bad):
    """Setting check_range to anything but True/False is refused by name (not taken by truthiness),
    on a symbolic model and on the Pinocchio reference."""
    from ppm_pin import ReferenceModel
    from ppm_pin.errors import ArgumentTypeError

    for model in (derived_model(), ReferenceModel()):
        with pytest.raises(ArgumentTypeError, match="check_range must be True or False"):
            model.check_range = bad
        assert model.check_range is True
    with pytest.raises(ArgumentTypeError, match="check_range must be True or False"):
        ReferenceModel(check_range=bad)
