"""An independent derivation with sympy.physics.mechanics (Kane, dependent coordinate theta2).

The derived model eliminates the passive coordinates by hand; here Kane's method keeps
theta2 as a dependent coordinate with the closure ``d3 - d1 - 2 l cos(theta2) = 0`` and
its velocity constraint, places the apex at the tip of link 2 (not from the closed form
of eq. (1)), and must give the same reduced M and C.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose
from sympy.physics.mechanics import (
    KanesMethod,
    Particle,
    Point,
    ReferenceFrame,
    RigidBody,
    dynamicsymbols,
    inertia,
)

from ppm_pin.paper.symbolic import derived_model
from ppm_pin.paper.symbolic import symbols as S

from .states import box_states

KANE_RTOL = 1e-12  # two exact derivations, both evaluated in double precision


@pytest.fixture(scope="module")
def kane_functions():
    """Full (3 speeds) mass matrix and forcing of Kane's equations, compiled for Table I."""
    q1, q3, th = dynamicsymbols("q1 q3 th")
    u1, u3, w = dynamicsymbols("u1 u3 w")
    F1, F3 = sp.symbols("F1 F3")
    N = ReferenceFrame("N")
    O = Point("O")
    O.set_vel(N, 0)
    A = O.locatenew("A", q1 * N.x)
    A.set_vel(N, u1 * N.x)
    B = O.locatenew("B", q3 * N.x)
    B.set_vel(N, u3 * N.x)
    L2 = N.orientnew("L2", "Axis", [th, N.z])
    L2.set_ang_vel(N, w * N.z)
    L4 = N.orientnew("L4", "Axis", [sp.pi - th, N.z])  # theta4 = theta2 by the closure's symmetry
    L4.set_ang_vel(N, -w * N.z)
    G2 = A.locatenew("G2", S.r2 * L2.x)
    G2.v2pt_theory(A, N, L2)
    G4 = B.locatenew("G4", S.r4 * L4.x)
    G4.v2pt_theory(B, N, L4)
    P = A.locatenew("P", S.l * L2.x)  # apex at the tip of link 2; the platform only translates
    P.v2pt_theory(A, N, L2)
    bodies = [
        Particle("slider1", A, S.m1),
        Particle("slider3", B, S.m3),
        RigidBody("link2", G2, L2, S.m2, (inertia(L2, 0, 0, S.I2), G2)),
        RigidBody("link4", G4, L4, S.m4, (inertia(L4, 0, 0, S.I4), G4)),
        Particle("platform", P, S.mp),
    ]
    loads = [(A, F1 * N.x), (B, F3 * N.x)]  # both actuator forces along +X
    kane = KanesMethod(
        N,
        q_ind=[q1, q3],
        u_ind=[u1, u3],
        kd_eqs=[q1.diff() - u1, q3.diff() - u3, th.diff() - w],
        q_dependent=[th],
        configuration_constraints=[q3 - q1 - 2 * S.l * sp.cos(th)],
        u_dependent=[w],
        velocity_constraints=[u3 - u1 + 2 * S.l * sp.sin(th) * w],
    )
    kane.kanes_equations(bodies, loads)
    values = S._parameter_values()
    args = (q1, q3, th, u1, u3, w, F1, F3)
    mass = sp.lambdify(args, kane.mass_matrix.subs(values), "numpy", cse=True)
    forcing = sp.lambdify(args, kane.forcing.subs(values), "numpy", cse=True)
    return mass, forcing


def _reduced(kane_functions, q, qd):
    """M and C in [d1, d3] from Kane's full equations: M^-1 from unit forces, C = -M qdd(F = 0)."""
    mass, forcing = kane_functions
    (a, b), (da, db) = q, qd
    th = np.arccos((b - a) / (2 * S._parameter_values()[S.l]))
    w = (da - db) / (2 * S._parameter_values()[S.l] * np.sin(th))  # velocity constraint

    def qdd(f1, f3):
        args = (a, b, th, da, db, w, f1, f3)
        return np.linalg.solve(np.array(mass(*args), float), np.array(forcing(*args), float).ravel())[:2]

    q0 = qdd(0.0, 0.0)
    M = np.linalg.inv(np.column_stack([qdd(1.0, 0.0) - q0, qdd(0.0, 1.0) - q0]))
    return M, -M @ q0


def test_kane_with_dependent_coordinate_equals_derived(kane_functions):
    q, qd = box_states(25, seed=1234)
    M, C = derived_model().dynamics(q, qd)
    for i in range(len(q)):
        M_k, C_k = _reduced(kane_functions, q[i], qd[i])
        assert_allclose(M_k, M[i], rtol=KANE_RTOL, atol=KANE_RTOL * np.abs(M[i]).max())
        assert_allclose(C_k, C[i], rtol=KANE_RTOL, atol=KANE_RTOL * np.abs(C[i]).max())
