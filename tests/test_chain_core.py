"""The compiled closed-chain core (:mod:`ppm_pin.models._chain`, through ``ClosedChainModel``) checked
against an independent oracle (tests/oracle.py: the same reduced dynamics in numpy on Pinocchio's
Python frame kinematics) and against ``pin.constraintDynamics`` (Pinocchio's own KKT solve of the
same closures, :func:`ppm_pin.models.pinocchio_constraints.pinocchio_constraints`).

Every property is one test parametrised over every mechanism: the seven examples of
ppm_pin.description.examples, the five-bar with joint springs, dampers and armature, the paper's
manipulator, the file mechanisms of tests/mechanisms in four formats (URDF+, URDF + YAML, onshape,
MJCF: axis, weld and point closures, an idle spin, a free-flyer root), and the two ball-joint
mechanisms of tests/test_spin_joints.py and tests/test_shared_spin.py (a ball rewritten as three
revolute joints; a dependent quaternion ball below another body). States are seeded, spread over
each mechanism's workspace, with nonzero velocities and forces. The last tests keep what the old
kernel's own tests checked independently of its Python twin: typed errors on bad states, every
kind of input array giving the same numbers, the actuator box on every route.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import ppm_pin
from ppm_pin import ReferenceModel
from ppm_pin.description import examples as em
from ppm_pin.description.mechanism import JointDynamics
from ppm_pin.errors import (
    ActuatorRangeError,
    AssemblyError,
    ImmutableModelError,
    InputShapeError,
    NonFiniteInputError,
    SingularConfigurationError,
)
from ppm_pin.models import ClosedChainModel
from ppm_pin.models.pinocchio_constraints import pinocchio_constraints
from ppm_pin.paper.kinematics import RANGE_TOLERANCE

from .oracle import Oracle
from .test_mechanism_files import options, path_of

CLOSURE_RTOL = 1e-12
"""phi, K, k of the core vs the oracle's, relative to the largest entry (the same Pinocchio frame
kinematics, summed in another order: measured <= 1.2e-16 for phi and K, 6e-14 for k and 3e-13 for s,
which the core solves through K_D)."""
DRIFT_FD_RTOL = 1e-7
"""k vs central differences of K v along v (step DRIFT_FD_STEP): truncation ~ step^2, round-off
~ eps / step (measured <= 9e-10)."""
DRIFT_FD_STEP = 1e-6
DYNAMICS_RTOL = 1e-10
"""M_u and C_u of the core vs the oracle's (weighted vs plain least squares for the velocity map;
exact rows, so they differ by round-off only: measured <= 2e-14)."""
FORWARD_RTOL = 1e-9
"""Forward dynamics of the core vs pin.constraintDynamics (proximal KKT, mu = 1e-10) and the oracle
(measured <= 2e-14)."""
ROUND_TRIP_RTOL = 1e-10
"""inverse_dynamics(forward_dynamics(F)) vs F, relative to the largest force or bias term (measured
<= 4e-14)."""
DERIVATIVE_RTOL = 1e-6
"""Analytical derivatives vs central differences of the oracle (step DERIVATIVE_STEP), relative
to the largest entry of the three blocks together: truncation ~ step^2, the assembly's
round-off (~1e-13) over the step (measured <= 1.6e-7)."""
DERIVATIVE_STEP = 1e-6
CONSISTENCY_RTOL = 1e-9
"""Forward derivatives vs -M_u^{-1} times the inverse ones at the same motion (one core, two methods)."""
BALANCE_RTOL = 1e-10
"""solve_constrained: K ddq + k and M ddq + h - tau_p - tau - K^T lambda, relative to the terms' size."""
VELOCITY_MAP_RTOL = 1e-12
"""K S = 0 relative to |K| |S|; S of the core vs the oracle's."""
NEAR_FOLD_RTOL = 1e-9
"""Core vs oracle near the PPM's fold: rounding grows like eps cond(K_D)^2 (measured <= 1e-13)."""
BATCH_RTOL = 1e-15
"""A batch of states vs the same states one call each: bit for bit but on the PPM, whose vectorised
assembly guess for a batch differs from the one-state guess in the last bit (measured <= 6e-16)."""
N_STATES = 3
N_DERIVATIVE_STATES = 2
SEED = 20240613

FILES = [
    ("fourbar", "urdf+"),  # axis closure
    ("fourbar", "mjcf"),  # point closure
    ("fourbar_weld", "urdf+yaml"),
    ("delta", "onshape"),  # axis closure about z
    ("delta", "mjcf"),
    ("ballrod", "urdf+"),  # idle spin of three revolute joints
    ("leg", "urdf+"),  # free-flyer root, axis closure
    ("leg", "urdf+yaml"),  # free-flyer root, point closure
]
MECHANISMS = [
    *em.EXAMPLES,
    "five_bar_springs",
    "ppm",
    *(f"{name}/{fmt}" for name, fmt in FILES),
    "ball_spin/mjcf",
    "shared_spin/mjcf",
]


def five_bar_with_springs():
    """The five-bar with a spring-damper and armature on a passive elbow and a spring-damper on an
    actuated base: ``tau_p`` and ``model.armature`` where ``pin.constraintDynamics`` applies."""
    desc = em.five_bar()
    dynamics = {
        "elbow_l": JointDynamics(stiffness=2.0, damping=0.05, springref=1.0, armature=2e-3),
        "base_r": JointDynamics(stiffness=0.5, damping=0.02, springref=-1.0),
    }
    return dataclasses.replace(desc, joint_dynamics=dynamics)


def build(name: str, folder) -> ClosedChainModel:
    if name in em.EXAMPLES:
        return ClosedChainModel.from_description(em.EXAMPLES[name]())
    if name == "five_bar_springs":
        return ClosedChainModel.from_description(five_bar_with_springs())
    if name == "ppm":
        return ReferenceModel()
    if name == "ball_spin/mjcf":
        from .test_spin_joints import ball_mjcf

        return ppm_pin.load(ball_mjcf(folder))
    if name == "shared_spin/mjcf":
        from .test_shared_spin import shared_spin_mjcf

        return ppm_pin.load(shared_spin_mjcf(folder))
    file, fmt = name.split("/")
    return ppm_pin.load(path_of(file, fmt), **options(file, fmt))


@dataclasses.dataclass
class Case:
    name: str
    chain: ClosedChainModel
    oracle: Oracle

    def states(self, n: int, seed: int):
        """``n`` seeded states ``(x, u, F)`` (rows): the PPM over its actuator box, the others around
        their reference configuration (a random tangent step of up to 0.15 in each coordinate)."""
        chain = self.chain
        rng = np.random.default_rng(seed)
        if self.name == "ppm":
            p = chain.params
            x = rng.uniform(p.actuator_lower, p.actuator_upper, (n, 2))
            return x, rng.uniform(-0.5, 0.5, (n, 2)), rng.uniform(-5.0, 5.0, (n, 2))
        x0 = chain.reference_coordinates()
        x = np.array([chain.integrate(x0, rng.uniform(-0.15, 0.15, chain.nv), 1.0) for _ in range(n)])
        return x, rng.uniform(-1.0, 1.0, (n, chain.nv)), rng.uniform(-1.0, 1.0, (n, chain.nv))


@pytest.fixture(scope="module", params=MECHANISMS)
def case(request, tmp_path_factory) -> Case:
    chain = build(request.param, tmp_path_factory.mktemp(request.param.replace("/", "_")))
    return Case(request.param, chain, Oracle(chain))


MEASURED: dict[str, float] = {}
"""Largest relative error seen per check in this session (read by whoever runs the file in-process)."""


def assert_close(got, want, rtol: float, what: str, scale: float = 0.0) -> None:
    """``max |got - want| <= rtol * max(max |want|, scale)``; records the error under ``what``."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, (what, got.shape, want.shape)
    if not want.size:
        return
    ref = max(float(np.max(np.abs(want))), scale, 1e-300)
    err = float(np.max(np.abs(got - want))) / ref
    MEASURED[what] = max(MEASURED.get(what, 0.0), err)
    np.testing.assert_allclose(got, want, rtol=0.0, atol=rtol * ref, err_msg=what)


def drift_scale(K: np.ndarray, v: np.ndarray) -> float:
    """The size of a drift ``Kdot v`` the rows could have, ``|K| |v|^2`` (k itself vanishes identically
    on some mechanisms, e.g. the floating leg's parallelogram, where a relative error means nothing)."""
    return float(np.max(np.abs(K), initial=0.0) * np.max(np.abs(v), initial=0.0) ** 2)


def bias_scale(st) -> float:
    """The size of the tree terms C_u is projected from, ``|S| max(|h|, |M s|, |tau_p|)``: C_u can be
    far smaller by cancellation (gravity on joints that cannot move against it, as the shared-spin
    crank about the vertical), and rounding is relative to these."""
    terms = max(float(np.max(np.abs(t), initial=0.0)) for t in (st.h, st.M @ st.s, st.tau_p))
    return float(np.max(np.abs(st.S))) * terms


# ---------------------------------------------------------------------------------------- (a)
def test_closure_rows_equal_the_oracle(case):
    """phi and K of the core equal the oracle's at closed and at opened configurations, with the
    point gaps of ``closure_residual``; the drift as the core uses it (``s``, and ``k = -K s``, read
    from ``solve_constrained`` at the force of zero independent acceleration) equals the oracle's."""
    chain, oracle = case.chain, case.oracle
    rng = np.random.default_rng(SEED)
    xs, us, _ = case.states(N_STATES, SEED)
    for x, u in zip(xs, us):
        q = chain.assemble(x)
        opened = pin.integrate(chain.model, q, rng.uniform(-0.05, 0.05, chain.model.nv))
        for qi, what in ((q, "closed"), (opened, "opened")):
            phi, K, _ = oracle.closure_rows(qi)
            assert_close(chain.closure_jacobian(qi), K, CLOSURE_RTOL, f"K ({what})")
            if what == "opened":
                assert_close(chain.closure_error(qi), phi, CLOSURE_RTOL, "phi (opened)")
                assert_close(chain.closure_residual(qi), oracle.point_gaps(qi), CLOSURE_RTOL, "gaps (opened)")
            else:  # the package's assembly closes the oracle's rows
                assert np.max(np.abs(phi), initial=0.0) < 1e-12
        st = oracle.at(q, u)
        sol = chain.solve_constrained(x, u, chain.inverse_dynamics(x, u, np.zeros(chain.nv)))
        s = sol.a_tree - chain.velocity_map(x) @ sol.a  # the drift part of the accelerations
        scale = drift_scale(st.K, st.v)
        assert_close(-st.K @ s, st.k, CLOSURE_RTOL, "k", scale=scale)
        assert_close(s, st.s, CLOSURE_RTOL, "s", scale=scale / max(np.max(np.abs(st.K)), 1e-300))


def test_drift_is_the_time_derivative_of_the_closure_jacobian(case):
    """``k = Kdot v``: central differences of the core's ``K(q (+) t v) v`` in ``t`` equal the oracle's
    drift for an arbitrary ``v`` and the core's own drift (``-K s``) along a closed motion ``v = S u``."""
    chain, oracle = case.chain, case.oracle
    rng = np.random.default_rng(SEED + 1)
    xs, us, _ = case.states(N_STATES, SEED + 1)
    h = DRIFT_FD_STEP
    for x, u in zip(xs, us):
        q, v_closed = chain.full_state(x, u)
        sol = chain.solve_constrained(x, u, chain.inverse_dynamics(x, u, np.zeros(chain.nv)))
        k_core = -chain.closure_jacobian(q) @ (sol.a_tree - chain.velocity_map(x) @ sol.a)
        v_any = rng.uniform(-1.0, 1.0, chain.model.nv)
        k_oracle = oracle.closure_rows(q, v_any)[2]
        for v, k, what in ((v_any, k_oracle, "oracle, any v"), (v_closed, k_core, "core, v = S u")):
            K_plus = chain.closure_jacobian(pin.integrate(chain.model, q, h * v))
            K_minus = chain.closure_jacobian(pin.integrate(chain.model, q, -h * v))
            fd = (K_plus - K_minus) @ v / (2.0 * h)
            assert_close(k, fd, DRIFT_FD_RTOL, f"k vs differences ({what})", scale=drift_scale(K_plus, v))


# ---------------------------------------------------------------------------------------- (b)
def test_reduced_dynamics_equal_the_oracle(case):
    """``(M_u, C_u)`` of ``dynamics`` and of ``dynamics_from_full_state`` equal the oracle's ``S^T M S``
    and ``S^T (M s + h - tau_p)``; ``full_state`` gives the oracle's configuration and ``v = S u``."""
    chain, oracle = case.chain, case.oracle
    xs, us, _ = case.states(N_STATES, SEED + 2)
    for x, u in zip(xs, us):
        st = oracle.state(x, u)
        q, v = chain.full_state(x, u)
        np.testing.assert_array_equal(q, st.q)
        assert_close(v, st.v, DYNAMICS_RTOL, "v")
        M, C = chain.dynamics(x, u)
        np.testing.assert_allclose(M, M.T, rtol=0.0, atol=1e-15 * np.max(np.abs(M)))
        assert np.all(np.linalg.eigvalsh(M) > 0.0)
        assert_close(M, st.Mu, DYNAMICS_RTOL, "M_u")
        assert_close(C, st.Cu, DYNAMICS_RTOL, "C_u", scale=bias_scale(st))
        Mf, Cf = chain.dynamics_from_full_state(q, v)
        assert_close(Mf, st.Mu, DYNAMICS_RTOL, "M_u (full state)")
        assert_close(Cf, st.Cu, DYNAMICS_RTOL, "C_u (full state)", scale=bias_scale(st))


# ---------------------------------------------------------------------------------------- (c)
def test_forward_dynamics_equal_constraint_dynamics_and_the_oracle(case):
    """``forward_dynamics`` (and the full accelerations of ``solve_constrained``) equal Pinocchio's KKT
    solve ``pin.constraintDynamics`` on the same tree and closures where it applies (no coupling; an
    axis closure as two points on its axis), with the springs' ``tau_p`` added to the joint forces,
    and the oracle's ``M_u^{-1} (F - C_u)`` everywhere."""
    chain, oracle = case.chain, case.oracle
    pinocchio = pinocchio_constraints(chain)
    assert (pinocchio is None) == bool(chain.couplings)
    if pinocchio is not None and chain.closures:
        cms, cds, prox, _ = pinocchio
        data = chain.model.createData()
        pin.initConstraintDynamics(chain.model, data, cms, cds)
    xs, us, Fs = case.states(N_STATES, SEED + 3)
    for x, u, F in zip(xs, us, Fs):
        st = oracle.state(x, u)
        ud = chain.forward_dynamics(x, u, F)
        assert_close(ud, oracle.forward(x, u, F), FORWARD_RTOL, "forward vs oracle")
        if pinocchio is None or not chain.closures:
            continue
        tau = np.zeros(chain.model.nv)
        tau[oracle.independent] = F
        a = pin.constraintDynamics(chain.model, data, st.q, st.v, tau + st.tau_p, cms, cds, prox)
        assert_close(ud, a[oracle.independent], FORWARD_RTOL, "forward vs constraintDynamics")
        assert_close(chain.solve_constrained(x, u, F).a_tree, a, FORWARD_RTOL, "ddq vs constraintDynamics")


# ---------------------------------------------------------------------------------------- (d)
def test_inverse_dynamics_of_the_forward_dynamics_gives_the_force_back(case):
    """``inverse_dynamics(x, u, forward_dynamics(x, u, F)) = F``, and the oracle's inverse
    dynamics ``S^T (rnea(q, v, S u' + s) - tau_p)`` of the same motion too."""
    chain, oracle = case.chain, case.oracle
    xs, us, Fs = case.states(N_STATES, SEED + 4)
    for x, u, F in zip(xs, us, Fs):
        scale = bias_scale(oracle.state(x, u))
        ud = chain.forward_dynamics(x, u, F)
        assert_close(chain.inverse_dynamics(x, u, ud), F, ROUND_TRIP_RTOL, "inverse(forward)", scale=scale)
        assert_close(oracle.inverse(x, u, ud), F, ROUND_TRIP_RTOL, "oracle inverse(forward)", scale=scale)


# ---------------------------------------------------------------------------------------- (e)
def central_differences(fun, chain, x, u, w, step=DERIVATIVE_STEP):
    """``(d/dx, d/du, d/dw)`` of ``fun(x, u, w)``, the ``x`` columns along its tangent (``integrate``)."""

    def shifted(which, e):
        if which == 0:
            return chain.integrate(x, e, 1.0), u, w
        return (x, u + e, w) if which == 1 else (x, u, w + e)

    blocks = []
    for which in range(3):
        cols = [
            (fun(*shifted(which, e)) - fun(*shifted(which, -e))) / (2.0 * step)
            for e in np.eye(chain.nv) * step
        ]
        blocks.append(np.column_stack(cols))
    return blocks


def test_derivatives_equal_central_differences(case):
    """``forward_dynamics_derivatives`` and ``inverse_dynamics_derivatives`` equal central differences
    of the oracle's forward and inverse dynamics (assembly differentiated too: the package assembles
    each shifted ``x``); the two methods are consistent with each other (``du'/dF = M_u^{-1}``,
    ``du'/dx = -M_u^{-1} dF/dx``) and ``dF/du' = M_u``. On the shared-spin mechanism this is the case
    of a ball joint below another body, where Pinocchio 4.1's world-frame derivatives are wrong."""
    chain, oracle = case.chain, case.oracle
    xs, us, Fs = case.states(N_DERIVATIVE_STATES, SEED + 5)
    for x, u, F in zip(xs, us, Fs):
        fwd = chain.forward_dynamics_derivatives(x, u, F)
        numeric = central_differences(oracle.forward, chain, x, u, F)
        scale = max(float(np.max(np.abs(b))) for b in numeric)
        for block, want, what in zip(fwd, numeric, ("dud/dx", "dud/du", "dud/dF")):
            assert_close(block, want, DERIVATIVE_RTOL, f"forward {what}", scale=scale)
        ud = chain.forward_dynamics(x, u, F)
        inv = chain.inverse_dynamics_derivatives(x, u, ud)
        numeric = central_differences(oracle.inverse, chain, x, u, ud)
        scale = max(float(np.max(np.abs(b))) for b in numeric)
        for block, want, what in zip(inv, numeric, ("dF/dx", "dF/du", "dF/dud")):
            assert_close(block, want, DERIVATIVE_RTOL, f"inverse {what}", scale=scale)
        Mu = oracle.state(x, u).Mu
        assert_close(inv[2], Mu, DYNAMICS_RTOL, "dF/dud = M_u")
        Minv = np.linalg.inv(inv[2])
        scale = max(float(np.max(np.abs(b))) for b in fwd)
        for got, want, what in zip(fwd, (-Minv @ inv[0], -Minv @ inv[1], Minv), ("x", "u", "F")):
            assert_close(got, want, CONSISTENCY_RTOL, f"forward vs inverse derivatives ({what})", scale=scale)


# ---------------------------------------------------------------------------------------- (f)
def test_solve_constrained_closes_the_accelerations_and_balances_the_tree(case):
    """``solve_constrained``: its accelerations satisfy ``K ddq + k = 0`` (its own residual says so
    too) and, with its closure forces (one per closure row), the tree's equations
    ``M ddq + h - tau_p - tau = K^T lambda`` (``M``, ``h``, ``tau_p``, ``K``, ``k`` the oracle's);
    ``qdd`` is ``forward_dynamics`` and the independent part of ``ddq``."""
    chain, oracle = case.chain, case.oracle
    xs, us, Fs = case.states(N_STATES, SEED + 6)
    for x, u, F in zip(xs, us, Fs):
        st = oracle.state(x, u)
        sol = chain.solve_constrained(x, u, F)
        assert sol.constraint_forces.shape == (oracle.m,)
        np.testing.assert_array_equal(sol.a, sol.a_tree[oracle.independent])
        assert_close(sol.a, chain.forward_dynamics(x, u, F), BATCH_RTOL, "qdd vs forward_dynamics")
        accel = st.K @ sol.a_tree
        scale = max(
            float(np.max(np.abs(st.K), initial=0.0) * np.max(np.abs(sol.a_tree))), drift_scale(st.K, st.v)
        )
        assert_close(accel + st.k, np.zeros(oracle.m), BALANCE_RTOL, "K ddq + k", scale=scale)
        assert float(sol.acceleration_residual) <= BALANCE_RTOL * max(scale, 1.0)
        tau = np.zeros(chain.model.nv)
        tau[oracle.independent] = F
        lhs = st.M @ sol.a_tree + st.h - st.tau_p - tau
        scale = max(float(np.max(np.abs(t))) for t in (st.M @ sol.a_tree, st.h, tau))
        assert_close(st.K.T @ sol.constraint_forces, lhs, BALANCE_RTOL, "tree balance", scale=scale)


# ---------------------------------------------------------------------------------------- (g)
def test_velocity_map_spans_the_closed_velocities(case):
    """``velocity_map``: ``K S = 0``, its independent rows are the identity, and it is the oracle's
    ``S`` (the closed velocities are unique once ``u`` is given)."""
    chain, oracle = case.chain, case.oracle
    xs, _, _ = case.states(N_STATES, SEED + 7)
    for x in xs:
        S = chain.velocity_map(x)
        assert S.shape == (chain.model.nv, chain.nv)
        np.testing.assert_array_equal(S[oracle.independent], np.eye(chain.nv))
        _, K, _ = oracle.closure_rows(chain.assemble(x))
        scale = float(np.max(np.abs(K), initial=0.0) * np.max(np.abs(S)))
        assert_close(K @ S, np.zeros(K.shape[:1] + S.shape[1:]), VELOCITY_MAP_RTOL, "K S", scale=scale)
        assert_close(S, oracle.velocity_map(chain.assemble(x)), VELOCITY_MAP_RTOL, "S vs oracle")


# ---------------------------------------------------------------------------------------- (h)
def _calls(chain):
    """Every batched query as a function of ``(x, u, F)`` (a tuple of arrays each)."""

    def constrained(x, u, F):
        sol = chain.solve_constrained(x, u, F)
        assert np.shape(sol.acceleration_residual) == np.shape(x)[:-1]  # a round-off size: not compared
        return sol.a, sol.a_tree, sol.constraint_forces

    return {
        "assemble": lambda x, u, F: (chain.assemble(x),),
        "velocity_map": lambda x, u, F: (chain.velocity_map(x),),
        "dynamics": lambda x, u, F: chain.dynamics(x, u),
        "forward_dynamics": lambda x, u, F: (chain.forward_dynamics(x, u, F),),
        "inverse_dynamics": lambda x, u, F: (chain.inverse_dynamics(x, u, F),),
        "solve_constrained": constrained,
        "forward_dynamics_derivatives": chain.forward_dynamics_derivatives,
        "inverse_dynamics_derivatives": chain.inverse_dynamics_derivatives,
        "kinetic_energy": lambda x, u, F: (np.asarray(chain.kinetic_energy(x, u)),),
        "potential_energy": lambda x, u, F: (np.asarray(chain.potential_energy(x)),),
    }


def test_batches_equal_single_calls(case):
    """A batch of 5 states gives what 5 one-state calls give, and leading dimensions ``(2, 3)`` come
    back as ``(2, 3, ...)`` with the same numbers (assembly restarted alike: warm start reset); the
    closure rows of a batch of (opened) configurations are those of each."""
    chain = case.chain
    xs, us, Fs = case.states(6, SEED + 8)
    rng = np.random.default_rng(SEED + 8)
    opened = [
        pin.integrate(chain.model, qi, rng.uniform(-0.05, 0.05, chain.model.nv)) for qi in chain.assemble(xs)
    ]
    q = np.array(opened)
    closure = {
        "closure_error": chain.closure_error,
        "closure_jacobian": chain.closure_jacobian,
        "closure_residual": chain.closure_residual,
    }
    for name, call in closure.items():
        batch = call(q[:5])
        assert batch.shape[0] == 5 and call(q.reshape(2, 3, -1)).shape == (2, 3) + batch.shape[1:], name
        for i in range(5):
            np.testing.assert_array_equal(batch[i], call(q[i]), err_msg=name)
    for name, call in _calls(chain).items():
        chain.reset_warm_start()
        batch = call(xs[:5], us[:5], Fs[:5])
        chain.reset_warm_start()
        singles = [call(x, u, F) for x, u, F in zip(xs[:5], us[:5], Fs[:5])]
        for i, one in enumerate(singles):
            for b, o in zip(batch, one, strict=True):
                assert b.shape == (5,) + o.shape, name
                assert_close(b[i], o, BATCH_RTOL, f"batch vs single ({name})")
        chain.reset_warm_start()
        grid = call(xs.reshape(2, 3, -1), us.reshape(2, 3, -1), Fs.reshape(2, 3, -1))
        chain.reset_warm_start()
        flat = call(xs, us, Fs)
        for g, f in zip(grid, flat, strict=True):
            assert g.shape == (2, 3) + f.shape[1:], name
            assert_close(g.reshape(f.shape), f, BATCH_RTOL, f"(2, 3) batch vs flat ({name})")
    one = chain.forward_dynamics(xs[:1], us[:1], Fs[:1])  # a batch of one keeps its axis
    assert one.shape == (1, chain.nv)
    M, C = chain.dynamics(xs[:1], us[:1])
    assert M.shape == (1, chain.nv, chain.nv) and C.shape == (1, chain.nv)
    for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives"):
        blocks = getattr(chain, method)(xs[:1], us[:1], Fs[:1])
        assert [b.shape for b in blocks] == [(1, chain.nv, chain.nv)] * 3
    assert chain.dynamics(xs[0], us[:4])[1].shape == (4, chain.nv)  # one configuration, many velocities
    chain.reset_warm_start()
    M, C = chain.dynamics(xs.reshape(2, 3, -1), us[0])  # a grid of configurations, one velocity
    assert M.shape == (2, 3, chain.nv, chain.nv) and C.shape == (2, 3, chain.nv)
    chain.reset_warm_start()
    flat = chain.dynamics(xs, np.tile(us[0], (6, 1)))[1]
    assert_close(C.reshape(6, -1), flat, BATCH_RTOL, "broadcast velocity")


def test_a_warm_started_path_gives_the_oracle_numbers(case):
    """A finely sampled path (20 states 0.005 apart along a tangent), state by state as a simulator
    calls it: each assembly starts from the previous one (predictor and one Newton step), and the
    forward dynamics stay the oracle's."""
    chain, oracle = case.chain, case.oracle
    xs, us, Fs = case.states(1, SEED + 12)
    direction = np.random.default_rng(SEED + 12).uniform(-0.1, 0.1, chain.nv)
    if case.name == "ppm":
        direction *= 0.01  # [m]: 1 mm along the path, inside the actuator box
    chain.reset_warm_start()
    for t in np.linspace(0.0, 1.0, 20):
        x = chain.integrate(xs[0], direction, t)
        assert_close(
            chain.forward_dynamics(x, us[0], Fs[0]), oracle.forward(x, us[0], Fs[0]), FORWARD_RTOL, "path"
        )
    chain.reset_warm_start()


# ------------------------------------------------------------------ errors and input kinds
@pytest.fixture(scope="module")
def loose():
    """The paper's manipulator without the actuator-range check (singular and unclosable poses)."""
    return ReferenceModel(check_range=False)


def test_singular_states_raise_on_every_route(loose):
    """The PPM folded (d3 = d1 + 1e-9): SingularConfigurationError from the dynamics and both
    derivative methods, one state or inside a batch of good states."""
    q = np.array([0.1, 0.1 + 1e-9])
    batch = np.array([[0.08, 0.14], q, [0.09, 0.15]])
    for method in (
        "dynamics",
        "forward_dynamics_derivatives",
        "inverse_dynamics_derivatives",
        "forward_dynamics",
    ):
        args = (np.zeros(2),) if method == "dynamics" else (np.zeros(2), np.zeros(2))
        with pytest.raises(SingularConfigurationError, match=r"smallest singular value .* < 0.001"):
            getattr(loose, method)(q, *args)
        with pytest.raises(SingularConfigurationError):
            getattr(loose, method)(batch, *(np.zeros((3, 2)) for _ in args))


def test_unclosable_state_raises_an_assembly_error(loose):
    """Cranks folded away from each other: the five-bar's loop cannot close, and the core says so.

    The paper's robot refuses such a state before the core (sliders 1 m apart, links of 0.07 m:
    eq. (2) has no solution), with the geometry's reason.
    """
    import ppm_pin

    five_bar = ppm_pin.load(ppm_pin.example_file("five_bar"))
    folded = five_bar.independent_coordinates(five_bar.q_reference) + np.array([-1.5, 1.5])
    with pytest.raises(AssemblyError, match="closure did not converge"):
        five_bar.assemble(folded)
    with pytest.raises(AssemblyError, match=r"cannot pass each other.*d3 - d1 = 1\.0 m"):
        loose.assemble([0.0, 1.0])


def test_bad_inputs_raise_typed_errors():
    """A NaN velocity, a coordinate short, a non-unit quaternion: the typed error, from the dynamics
    and both derivative methods (floating leg); a NaN in a full state and an infinite velocity too."""
    chain = ClosedChainModel.from_description(em.floating_leg())
    case = Case("floating_leg", chain, Oracle(chain))
    xs, us, Fs = case.states(1, SEED + 9)
    x, u, F = xs[0], us[0], Fs[0]
    nan_u = np.where(np.arange(chain.nv) == 2, np.nan, u)
    bad_quaternion = np.concatenate([x[:3], 1.1 * x[3:7], x[7:]])
    for error, args, match in (
        (NonFiniteInputError, (x, nan_u, F), "^v must be finite"),
        (InputShapeError, (x[:-1], u, F), "^q must have shape"),
        (InputShapeError, (bad_quaternion, u, F), "must be a unit quaternion"),
    ):
        for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives", "forward_dynamics"):
            with pytest.raises(error, match=match):
                getattr(chain, method)(*args)
        with pytest.raises(error, match=match):
            chain.dynamics(*args[:2])
    q, v = chain.full_state(x, u)
    v[1] = np.nan
    with pytest.raises(NonFiniteInputError, match="^v_tree must be finite"):
        chain.dynamics_from_full_state(q, v)
    with pytest.raises(NonFiniteInputError, match="^v must be finite"):
        chain.forward_dynamics(x, np.where(np.arange(chain.nv) == 0, np.inf, u), F)
    with pytest.raises(InputShapeError):
        chain.closure_residual(np.zeros(chain.model.nq + 1))


def test_near_the_fold_the_core_equals_the_oracle_or_raises(loose):
    """Towards the PPM's fold (d3 - d1 -> 2 l, K_D losing rank): wherever the core answers, it is
    the oracle's answer to the conditioning's accuracy; closer, it raises SingularConfigurationError."""
    oracle = Oracle(loose)
    two_l = 2.0 * loose.params.l
    raised = agreed = 0
    for margin in np.geomspace(1e-2, 1e-10, 17):
        x, u = np.array([0.05, 0.05 + two_l - margin]), np.array([0.01, -0.02])
        try:
            M, C = loose.dynamics(x, u)
        except SingularConfigurationError:
            raised += 1
            continue
        st = oracle.state(x, u)
        assert_close(M, st.Mu, NEAR_FOLD_RTOL, "M_u near the fold")
        assert_close(C, st.Cu, NEAR_FOLD_RTOL, "C_u near the fold", scale=bias_scale(st))
        agreed += 1
    assert raised and agreed, (raised, agreed)


def test_every_kind_of_input_array_gives_the_same_numbers(ref):
    """Lists, float32, int forces, non-contiguous views and batches of one give the numbers of the
    float64 one-state call (the front's fast route and its checked route reach the same core call)."""
    x, u, F = np.array([0.0795, 0.1395]), np.array([0.1, -0.2]), np.array([1.0, 2.0])
    want = ref.forward_dynamics(x, u, F)
    assert want.shape == (2,)
    np.testing.assert_array_equal(ref.forward_dynamics(x[None], u[None], F[None]), want[None])
    np.testing.assert_array_equal(ref.forward_dynamics(x.tolist(), u.tolist(), F.tolist()), want)
    assert_close(ref.forward_dynamics(x, u, np.array([1, 2])), want, BATCH_RTOL, "int forces")
    x32 = x.astype(np.float32)
    assert_close(
        ref.forward_dynamics(x32, u, F), ref.forward_dynamics(x32.astype(float), u, F), BATCH_RTOL, "f32"
    )
    view = np.array([[0.0795, 9.0, 0.1395]])[:, ::2]  # not contiguous
    assert_close(ref.forward_dynamics(view, u, F), want[None], BATCH_RTOL, "view")
    M, C = ref.dynamics(x, u)
    M1, C1 = ref.dynamics(x[None], u[None])
    np.testing.assert_array_equal(M1[0], M)
    np.testing.assert_array_equal(C1[0], C)
    for method in ("forward_dynamics_derivatives", "inverse_dynamics_derivatives"):
        by_array = getattr(ref, method)(x, u, F)
        by_list = getattr(ref, method)(x.tolist(), u.tolist(), F.tolist())
        for a, b in zip(by_array, by_list, strict=True):
            assert_close(b, a, 1e-13, f"{method} from lists")


def test_the_actuator_box_is_checked_on_every_route():
    """A slider outside its range: ActuatorRangeError from every query, one state or a batch of one;
    with ``check_range=False`` the state is evaluated (and equals the oracle); within the range's
    tolerance band it is evaluated either way."""
    ref = ReferenceModel()
    p = ref.params
    u, F = np.array([0.1, -0.2]), np.array([1.0, 2.0])
    outside = [np.array([p.d1_min - 1e-3, 0.1395]), np.array([0.0795, p.d3_max + 1e-3])]
    methods = (
        ("dynamics", 1),
        ("forward_dynamics", 2),
        ("inverse_dynamics", 2),
        ("forward_dynamics_derivatives", 2),
        ("inverse_dynamics_derivatives", 2),
    )
    for x in outside:
        for xs, us, Fs in ((x, u, F), (x[None], u[None], F[None])):
            for method, n_args in methods:
                with pytest.raises(ActuatorRangeError, match="outside the actuator ranges"):
                    getattr(ref, method)(xs, *(us, Fs)[:n_args])
    free = ReferenceModel(check_range=False)
    oracle = Oracle(free)
    for x in outside:
        assert_close(free.forward_dynamics(x, u, F), oracle.forward(x, u, F), FORWARD_RTOL, "outside the box")
        assert_close(free.inverse_dynamics(x, u, F), oracle.inverse(x, u, F), FORWARD_RTOL, "outside the box")
    with pytest.raises(ImmutableModelError, match="check_range=False"):
        ref.check_range = False  # the box is the model's: the shared model keeps it
    with pytest.raises(ActuatorRangeError):
        ref.forward_dynamics(outside[0], u, F)
    with pytest.raises(ActuatorRangeError):  # and so does every data of it
        ref.forward_dynamics(outside[0], u, F, data=ref.create_data(warm_start=True))
    edge = np.array([p.d1_min - 0.5 * RANGE_TOLERANCE, 0.1395])
    assert_close(
        ref.forward_dynamics(edge, u, F), oracle.forward(edge, u, F), FORWARD_RTOL, "edge of the box"
    )


def test_replacing_q_reference_keeps_the_dynamics():
    """A new q_reference on the same branch (a new model, its core built with it) gives the same
    dynamics; the shared model refuses the assignment and keeps its own."""
    ref = ReferenceModel()
    x, u, F = np.array([0.0795, 0.1395]), np.array([0.1, -0.2]), np.array([1.0, 2.0])
    before = ref.forward_dynamics(x, u, F)
    q_new = ref.initial_guess(np.array([0.07, 0.15]))
    with pytest.raises(ImmutableModelError, match="with_q_reference"):
        ref.q_reference = q_new
    other = ref.with_q_reference(q_new)
    np.testing.assert_array_equal(other.q_reference, q_new)
    assert not np.array_equal(ref.q_reference, q_new)
    np.testing.assert_array_equal(other.initial_guess(x), ReferenceModel().initial_guess(x))
    assert_close(other.forward_dynamics(x, u, F), before, 1e-13, "after a new q_reference")


def test_vectorised_initial_guesses_equal_the_scalar_one(ref):
    """The PPM's closed-form assembly guess, for a batch at once and state by state."""
    rng = np.random.default_rng(SEED + 10)
    p = ref.params
    x = rng.uniform(p.actuator_lower, p.actuator_upper, (50, 2))
    np.testing.assert_allclose(
        ref.initial_guesses(x), np.array([ref.initial_guess(xi) for xi in x]), rtol=0, atol=1e-15
    )


def test_force_derivative_columns_follow_the_given_entries_with_leading_dimensions():
    """Forces on the actuated entries only (na < nu: a free-flyer root) and leading dimensions
    ``(2, 3)``: ``du'/dF`` has the given entries' columns of the full-force derivative."""
    chain = ClosedChainModel.from_description(em.floating_leg())
    case = Case("floating_leg", chain, Oracle(chain))
    assert chain.nu < chain.nv
    xs, us, Fs = case.states(6, SEED + 11)
    Fa = Fs[:, : chain.nu]
    full = np.zeros_like(Fs)
    full[:, 6 : 6 + chain.nu] = Fa
    chain.reset_warm_start()
    got = chain.forward_dynamics_derivatives(xs.reshape(2, 3, -1), us.reshape(2, 3, -1), Fa.reshape(2, 3, -1))
    assert got[0].shape == got[1].shape == (2, 3, chain.nv, chain.nv)
    assert got[2].shape == (2, 3, chain.nv, chain.nu)
    chain.reset_warm_start()
    want = chain.forward_dynamics_derivatives(xs, us, full)
    for g, w, columns in zip(got, want, (slice(None), slice(None), slice(6, 6 + chain.nu))):
        assert_close(g.reshape((6,) + g.shape[2:]), w[..., columns], BATCH_RTOL, "actuated force columns")
