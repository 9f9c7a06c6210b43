"""Rows of the general closed-chain engine: the paper's manipulator and the engine's test mechanisms.

For every mechanism (the PPM's :class:`~ppm_pin.ReferenceModel`, and ``five_bar``,
``four_bar_point``, ``four_bar_axis``, ``four_bar_weld``, ``ball_rod``, ``geared_pair``,
``floating_leg`` of :mod:`ppm_pin.description.examples`), keys ``cc_<name>_*``:

- ``anchor``: one bare ``pin.constraintDynamics`` call on the same tree and closures at
  consistent full states (``pin.aba`` for the geared pair, which has no loop; the axis-closed
  four-bar, which Pinocchio cannot express, takes the point-closed four-bar's anchor: the same
  physical mechanism). The PPM's anchor is the table's anchor row;
- ``full_state``: ``dynamics_from_full_state`` (M and C, no assembly);
- ``dynamics``, ``forward``, ``inverse``: from the independent coordinates; the engine mechanisms
  run along a closed periodic path (steps of about 3e-3 rad), so assembly is warm-started, as in a
  simulation; the PPM's assembly starts from its exact closed-form guess;
- ``forward_derivatives``, ``inverse_derivatives``: the analytical derivatives, ratio to the
  row of the dynamics they differentiate;

``pin_aba`` and ``pin_aba_derivatives`` time Pinocchio's own ``aba`` and
``computeABADerivatives`` on the PPM tree: the cost ratio of derivatives Pinocchio itself reaches.

Checks before timing (independent routes): reduced accelerations ``M^{-1}(F - C)`` against
``pin.constraintDynamics`` (against the point-closed four-bar for the axis-closed one, and the
inverse dynamics through ``rnea`` for the geared pair); the inverse dynamics returning the
forces; derivatives against central finite differences.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from ..models.closed_chain import ClosedChainModel
from ..models.pinocchio_constraints import pinocchio_constraints
from .core import (
    ANCHOR,
    REFERENCE_RTOL,
    BenchContext,
    Case,
    Check,
    Prepared,
    Target,
    Unavailable,
    _ratio_target,
    rel_error,
)

__all__ = ["MECHANISMS", "file_cases"]

MECHANISMS = (
    "ppm",
    "five_bar",
    "four_bar_point",
    "four_bar_axis",
    "four_bar_weld",
    "ball_rod",
    "geared_pair",
    "floating_leg",
)
DERIVATIVE_FD_RTOL = 1e-6
"""Analytical vs central-difference derivatives (step 1e-6; assembly noise ~1e-13 / 1e-6)."""
_FD_STATES = 2
_PATH_AMPLITUDE = 0.1  # [rad], or [m] per length scale L on a slide, per coordinate of the periodic path
_LIMITED_BY = (  # what bounds the per-state rows, measured (docs/benchmarks.md)
    "one call from Python: the compiled core's C++ work (warm-started Newton with a QR dependent solve, crba "
    "and nonLinearEffects, the reduced products and Cholesky: 0.8-1.5x) plus ~1 us of Python and binding "
    "around it (the front's exact-input test, the PPM's closed-form seed); a batch pays them once "
    "(docs/benchmarks.md: where the time goes)"
)
DERIVATIVES_LIMITED_BY = (
    "both run in the compiled core: the derivatives add one computeRNEADerivatives (about a third of "
    "their time; its world-frame kinematics also give the closure rows' derivatives), the closure rows' "
    "and the closure-force term's loops over the frames' support columns, and the small algebra of the "
    "implicit-function theorem (products with S, one S^T W, the Cholesky solves); where the dynamics "
    "themselves are cheap (the floating leg's free-flyer tree with one small loop: 0.5-0.6 anchors) that "
    "work is 2.5-3x theirs (docs/benchmarks.md: Derivatives)"
)


@dataclasses.dataclass
class _Mechanism:
    name: str
    model: ClosedChainModel
    x: np.ndarray
    u: np.ndarray
    F: np.ndarray
    full: list
    tau: list


def _mechanism(ctx: BenchContext, name: str) -> _Mechanism:
    def build():
        if name == "ppm":
            model, s = ctx.reference, ctx.states
            x, u, F = s.q, s.qd, s.F
        else:
            model = _model_of(ctx, name)
            n = ctx.config.n_states
            rng = np.random.default_rng(ctx.config.seed)
            phase = rng.uniform(0.0, 2.0 * np.pi, model.nv)
            t = 2.0 * np.pi * np.arange(n) / n
            x0 = model.reference_coordinates()
            # an angle moves by the amplitude [rad], a slide by the amplitude times the length scale [m]
            root = 6 if model.floating_base is not None else 0
            slide = np.array([lin and i >= root for i, lin in enumerate(model.linear_coordinates)])
            amplitude = np.where(slide, _PATH_AMPLITUDE * model.length_scale, _PATH_AMPLITUDE)
            x = np.array([model.integrate(x0, amplitude * np.sin(ti + phase), 1.0) for ti in t])
            u = rng.uniform(-1.0, 1.0, (n, model.nv))
            F = rng.uniform(-1.0, 1.0, (n, model.nv))
        full = [model.full_state(xi, ui) for xi, ui in zip(x, u)]
        tau = []
        for f in F:
            t_full = np.zeros(model.model.nv)
            t_full[model.independent_velocity_indices] = f
            tau.append(t_full)
        return _Mechanism(name, model, x, u, F, full, tau)

    return ctx.cached(f"mechanism:{name}", build)


def _sources(ctx: BenchContext) -> dict:
    """Builders of the mechanisms given by the user (``file_cases``), by row name."""
    return ctx.cached("closed_chain_sources", dict)


def _model_of(ctx: BenchContext, name: str):
    from ..description import examples
    from ..models import ClosedChainModel

    build = _sources(ctx).get(name)
    return build() if build is not None else ClosedChainModel.from_description(examples.EXAMPLES[name]())


def _per_state(fn, jobs):
    results = [fn(*job) for job in jobs]

    def run():
        for job in jobs:
            fn(*job)

    return results, run


def _reduced_qdd(mech: _Mechanism) -> np.ndarray:
    M, C = zip(*(mech.model.dynamics_from_full_state(q, v) for q, v in mech.full))
    return np.array([np.linalg.solve(Mi, f - Ci) for Mi, Ci, f in zip(M, C, mech.F)])


def _independent_qdd(ctx: BenchContext, mech: _Mechanism) -> tuple[np.ndarray, str]:
    """Accelerations of the same states by a route that is not the reduced one."""
    import pinocchio as pin

    model = mech.model
    if mech.name == "four_bar_axis":
        point = _mechanism(ctx, "four_bar_point").model
        return point.forward_dynamics(mech.x, mech.u, mech.F), "the point-closed four-bar"
    closures = pinocchio_constraints(model)
    if closures is not None and len(closures[0]):
        cms, cds, prox, route = closures
        m, d = model.model, model.data
        ind = model.independent_velocity_indices
        qdd = [
            pin.constraintDynamics(m, d, q, v, tau, cms, cds, prox)[ind]
            for (q, v), tau in zip(mech.full, mech.tau)
        ]
        return np.array(qdd), route
    raise Unavailable(f"{mech.name}: no route independent of the reduced one")


def _is_file(ctx: BenchContext, name: str) -> bool:
    """Whether ``name`` is a mechanism given by the user (:func:`file_cases`)."""
    return name in _sources(ctx)


def _anchor(ctx: BenchContext, name: str) -> Prepared:
    import pinocchio as pin

    mech = _mechanism(ctx, name)
    model = mech.model
    closures = pinocchio_constraints(model)  # None with a coupling
    if closures is None and _is_file(ctx, name):
        raise Unavailable(f"{name}: joint couplings have no pin.constraintDynamics equivalent")
    cms, cds, prox = closures[:3] if closures is not None else ((), None, None)  # the example's tree: aba
    m, d = model.model, model.data
    jobs = [(q, v, tau) for (q, v), tau in zip(mech.full, mech.tau)]
    if len(cms):

        def call(q, v, tau):
            return pin.constraintDynamics(m, d, q, v, tau, cms, cds, prox)

        what = "pin.constraintDynamics accelerations vs M^-1 (F - C) of the reduced route (relative)"
    else:

        def call(q, v, tau):
            return pin.aba(m, d, q, v, tau)

        what = "pin.aba accelerations vs crba/nle solve (relative)"
    out, run = _per_state(lambda *j: call(*j).copy(), jobs)
    ind = model.independent_velocity_indices
    if len(cms):
        error = rel_error(np.array(out)[:, ind], _reduced_qdd(mech))
    else:
        ref = [
            np.linalg.solve(pin.crba(m, d, q), tau - pin.nonLinearEffects(m, d, q, v)) for q, v, tau in jobs
        ]
        error = rel_error(np.array(out), np.array(ref))
    return Prepared(run, len(jobs), len(jobs), Check(what, error, REFERENCE_RTOL), {"is_anchor": True})


def _qdd_check(ctx: BenchContext, mech: _Mechanism, qdd: np.ndarray, what: str) -> Check:
    if pinocchio_constraints(mech.model) is None:  # couplings: back through the inverse dynamics (rnea)
        F = np.array([mech.model.inverse_dynamics(x, u, a) for x, u, a in zip(mech.x, mech.u, qdd)])
        return Check(
            f"{what}: inverse dynamics (rnea) of the accelerations vs F (relative)",
            rel_error(F, mech.F),
            REFERENCE_RTOL,
        )
    ref, route = _independent_qdd(ctx, mech)
    return Check(f"{what}: accelerations vs {route} (relative)", rel_error(qdd, ref), REFERENCE_RTOL)


def _full_state(ctx: BenchContext, name: str) -> Prepared:
    mech = _mechanism(ctx, name)
    out, run = _per_state(mech.model.dynamics_from_full_state, mech.full)
    qdd = np.array([np.linalg.solve(M, f - C) for (M, C), f in zip(out, mech.F)])
    return Prepared(run, len(out), len(out), _qdd_check(ctx, mech, qdd, "M^-1 (F - C) from full states"))


def _dynamics(ctx: BenchContext, name: str) -> Prepared:
    mech = _mechanism(ctx, name)
    out, run = _per_state(mech.model.dynamics, list(zip(mech.x, mech.u)))
    qdd = np.array([np.linalg.solve(M, f - C) for (M, C), f in zip(out, mech.F)])
    return Prepared(run, len(out), len(out), _qdd_check(ctx, mech, qdd, "M^-1 (F - C)"))


def _forward(ctx: BenchContext, name: str) -> Prepared:
    mech = _mechanism(ctx, name)
    out, run = _per_state(mech.model.forward_dynamics, list(zip(mech.x, mech.u, mech.F)))
    return Prepared(run, len(out), len(out), _qdd_check(ctx, mech, np.array(out), "forward_dynamics"))


def _inverse(ctx: BenchContext, name: str) -> Prepared:
    mech = _mechanism(ctx, name)
    qdd = _reduced_qdd(mech)
    out, run = _per_state(mech.model.inverse_dynamics, list(zip(mech.x, mech.u, qdd)))
    check = Check(
        "F of inverse dynamics at qdd = M^-1 (F - C) vs F (relative)",
        rel_error(np.array(out), mech.F),
        REFERENCE_RTOL,
    )
    return Prepared(run, len(out), len(out), check)


def _central(fun, model, x, u, w, step=1e-6):
    n = model.nv
    cols = []
    for block in range(3):
        for e in np.eye(n) * step:
            args_p = (
                [model.integrate(x, e, 1.0), u, w]
                if block == 0
                else [x, u + e, w]
                if block == 1
                else [x, u, w + e]
            )
            args_m = (
                [model.integrate(x, -e, 1.0), u, w]
                if block == 0
                else [x, u - e, w]
                if block == 1
                else [x, u, w - e]
            )
            cols.append((fun(*args_p) - fun(*args_m)) / (2.0 * step))
    c = np.array(cols)
    return c[:n].T, c[n : 2 * n].T, c[2 * n :].T


def _derivatives(ctx: BenchContext, name: str, forward: bool) -> Prepared:
    mech = _mechanism(ctx, name)
    model = mech.model
    fn: Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]  # (q, v, tau or a) -> the three blocks
    value: Callable[..., np.ndarray]  # (q, v, tau or a) -> a or tau
    if forward:
        jobs = list(zip(mech.x, mech.u, mech.F))
        fn, value = model.forward_dynamics_derivatives, model.forward_dynamics
    else:
        jobs = list(zip(mech.x, mech.u, _reduced_qdd(mech)))
        fn, value = model.inverse_dynamics_derivatives, model.inverse_dynamics
    out, run = _per_state(fn, jobs)
    error = 0.0
    for i in range(_FD_STATES):
        numeric = _central(value, model, *jobs[i])
        scale = max(float(np.max(np.abs(b))) for b in numeric)
        error = max(error, max(float(np.max(np.abs(a - b))) for a, b in zip(out[i], numeric)) / scale)
    what = "forward" if forward else "inverse"
    check = Check(f"{what}_dynamics_derivatives vs central differences (relative)", error, DERIVATIVE_FD_RTOL)
    return Prepared(run, len(jobs), len(jobs), check)


def _pin_aba(ctx: BenchContext, derivatives: bool) -> Prepared:
    import pinocchio as pin

    mech = _mechanism(ctx, "ppm")
    m, d = mech.model.model, mech.model.model.createData()
    jobs = [(q, v, tau) for (q, v), tau in zip(mech.full, mech.tau)]
    if derivatives:
        out, run = _per_state(lambda q, v, t: np.array(pin.computeABADerivatives(m, d, q, v, t)[2]), jobs)
        Minv = [np.linalg.inv(pin.crba(m, d, q)) for q, _, _ in jobs]
        check = Check(
            "computeABADerivatives ddq/dtau vs inverse of crba (relative)",
            rel_error(np.array(out), np.array(Minv)),
            1e-9,
        )
    else:
        out, run = _per_state(lambda q, v, t: pin.aba(m, d, q, v, t).copy(), jobs)
        ref = [np.linalg.solve(pin.crba(m, d, q), t - pin.nonLinearEffects(m, d, q, v)) for q, v, t in jobs]
        check = Check(
            "aba vs crba/nle solve (relative)", rel_error(np.array(out), np.array(ref)), REFERENCE_RTOL
        )
    return Prepared(run, len(jobs), len(jobs), check, {"is_anchor": not derivatives})


def _anchor_key(name: str) -> str:
    if name == "ppm":
        return ANCHOR
    if name == "four_bar_axis":
        return "cc_four_bar_point_anchor"
    return f"cc_{name}_anchor"


def _limited_target(limit: float, what: str) -> Target:
    return _ratio_target(limit, what, _LIMITED_BY)


def _mechanism_cases(name: str, anchor: str, label: str) -> list[Case]:
    """The full-state, dynamics, forward, inverse and derivative rows of one mechanism."""
    k = f"cc_{name}"
    cases = [
        Case(
            f"{k}_full_state",
            f"{label}: dynamics_from_full_state (M, C)",
            "state",
            functools.partial(_full_state, name=name),
            anchor=anchor,
            target=_limited_target(2.0, "constraintDynamics"),
        ),
        Case(
            f"{k}_forward_derivatives",
            f"{label}: forward_dynamics_derivatives",
            "state",
            functools.partial(_derivatives, name=name, forward=True),
            anchor="reference_forward_dynamics" if name == "ppm" else f"{k}_forward",
            target=_ratio_target(3.0, "forward_dynamics", DERIVATIVES_LIMITED_BY),
        ),
        Case(
            f"{k}_inverse_derivatives",
            f"{label}: inverse_dynamics_derivatives",
            "state",
            functools.partial(_derivatives, name=name, forward=False),
            anchor="reference_inverse_dynamics" if name == "ppm" else f"{k}_inverse",
            target=_ratio_target(3.0, "inverse_dynamics", DERIVATIVES_LIMITED_BY),
        ),
    ]
    if name != "ppm":  # the PPM's are the reference_* rows
        warm = (  # key, label, row function, target ratio to constraintDynamics
            ("dynamics", "dynamics (M, C), warm-started assembly", _dynamics, 3.0),
            ("forward", "forward_dynamics, warm-started", _forward, 2.0),
            ("inverse", "inverse_dynamics, warm-started", _inverse, 2.0),
        )
        cases += [
            Case(
                f"{k}_{row}",
                f"{label}: {text}",
                "state",
                functools.partial(fn, name=name),
                anchor=anchor,
                target=_limited_target(limit, "constraintDynamics"),
            )
            for row, text, fn, limit in warm
        ]
    return cases


def _closed_chain_cases() -> list[Case]:
    """The rows of this module, per mechanism, anchor first."""
    cases = [
        Case("pin_aba", "PPM tree: pin.aba (anchor of the next row)", "call", lambda c: _pin_aba(c, False)),
        Case(
            "pin_aba_derivatives",
            "PPM tree: pin.computeABADerivatives",
            "call",
            lambda c: _pin_aba(c, True),
            anchor="pin_aba",
        ),
    ]
    for name in MECHANISMS:
        if name not in ("ppm", "four_bar_axis"):
            cases.append(
                Case(
                    f"cc_{name}_anchor",
                    f"{name}: bare constraintDynamics (anchor)",
                    "call",
                    functools.partial(_anchor, name=name),
                )
            )
        cases += _mechanism_cases(name, _anchor_key(name), name)
    return cases


def _registered(
    prepare: Callable[[BenchContext], Prepared], register: Callable[[BenchContext], BenchContext]
) -> Callable[[BenchContext], Prepared]:
    """``prepare`` of a row once ``register`` has put the file's mechanism into the context."""
    return lambda ctx: prepare(register(ctx))


FILE_ROW_NAME = "file"
"""Row keys of :func:`file_cases`: ``cc_file_anchor``, ``cc_file_dynamics``, ..."""


def file_cases(path, *, model=None, **load_options) -> list[Case]:
    """The rows of :func:`_closed_chain_cases` for the mechanism of a robot file (``ppm-pin bench --model FILE``).

    The file is read with :func:`ppm_pin.load` (``load_options``: ``actuated``, ``floating_base``,
    ...) when the rows are prepared (or ``model``, the file already loaded, is used); a file that
    does not load makes every row report the error.
    The anchor is one bare ``pin.constraintDynamics`` call on the same tree and closures (an axis
    closure as two points on its axis,
    :func:`~ppm_pin.models.pinocchio_constraints.pinocchio_constraints`; ``pin.aba`` for a tree
    without loops); with a joint coupling there is no anchor, and the rows are checked through
    the inverse dynamics (``rnea``) instead of an independent forward route.
    """
    from ..models.loader import load

    name = FILE_ROW_NAME
    label = str(path)
    models: dict = {} if model is None else {"model": model}

    def build():
        if "model" not in models:
            models["model"] = load(path, **load_options)
        return models["model"]

    def register(ctx: BenchContext) -> BenchContext:
        _sources(ctx)[name] = build
        return ctx

    anchor = Case(
        f"cc_{name}_anchor",
        f"{label}: bare constraintDynamics (anchor)",
        "call",
        lambda c: _anchor(register(c), name),
    )
    rows = _mechanism_cases(name, anchor.key, label)
    rows = [dataclasses.replace(r, prepare=_registered(r.prepare, register)) for r in rows]
    return [anchor, *rows]
