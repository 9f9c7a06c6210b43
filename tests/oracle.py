"""A test oracle: the closed-chain reduced dynamics in plain numpy on Pinocchio's Python API.

Written for clarity, not speed, and never imported by the package: every quantity of the module
docstring of :mod:`ppm_pin.models.closed_chain` (the closure rows ``phi``, ``K``, ``k`` of point,
weld, axis and coupling closures, the velocity map ``S`` and drift ``s``, ``M_u``, ``C_u``, forward
and inverse dynamics, the closure forces) recomputed here from Pinocchio's frame kinematics, so
that tests can hold the compiled core (:mod:`ppm_pin.models._chain`) against it.

From the package the oracle takes only the *description* of a :class:`ClosedChainModel` (its
Pinocchio model with the closure frames ``<closure>/parent`` and ``<closure>/child``, the closures,
couplings, joint springs and dampers, and which velocity coordinates are independent) and, through
:meth:`Oracle.state`, the assembled configuration ``chain.assemble(x)``, which it checks with its
own residual. Everything else it computes itself on its own ``pin.Data``.

The axis rows use the perpendicular basis ``U`` the module docstring names (helper x unless the axis
is near it, then y); their residual, Jacobian and drift depend on ``U`` only up to a rotation within
the plane normal to the axis, and the core's equal these entry by entry, so tests compare them as
they are.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin

__all__ = ["Oracle", "OracleState", "perpendicular_basis"]

WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
ASSEMBLY_CHECK = 1e-10
"""Largest closure residual row [m, rad] :meth:`Oracle.state` accepts from the package's assembly."""


def perpendicular_basis(axis: np.ndarray) -> np.ndarray:
    """``U = [u1, u2]`` (3, 2): with the axis ``e``, ``(u1, u2, e)`` is a right-handed orthonormal basis.

    The helper vector is x unless the axis is close to it, then y (the module docstring's choice).
    """
    axis = np.asarray(axis, dtype=float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u1 = np.cross(axis, helper)
    u1 /= np.linalg.norm(u1)
    u2 = np.cross(axis, u1)
    return np.column_stack([u1, u2])


def _scalar(model: pin.Model, q: np.ndarray, joint_id: int) -> float:
    """The scalar coordinate of a 1-DoF joint: its angle ``atan2(sin, cos)`` for a continuous joint."""
    joint = model.joints[joint_id]
    if joint.nq == 2:
        return math.atan2(q[joint.idx_q + 1], q[joint.idx_q])
    return float(q[joint.idx_q])


@dataclasses.dataclass(frozen=True)
class _Closure:
    name: str
    type: str
    parent_frame: int
    child_frame: int
    rows: slice
    axis: np.ndarray | None  # unit hinge axis, parent placement frame (axis closures)
    basis: np.ndarray | None  # U (3, 2) in the parent placement frame (axis closures)


@dataclasses.dataclass(frozen=True)
class OracleState:
    """Everything the oracle computes at one full state ``(q, v = S u)``."""

    q: np.ndarray
    v: np.ndarray
    S: np.ndarray
    s: np.ndarray
    M: np.ndarray
    h: np.ndarray
    tau_p: np.ndarray
    phi: np.ndarray
    K: np.ndarray
    k: np.ndarray
    Mu: np.ndarray
    Cu: np.ndarray


class Oracle:
    """The reduced dynamics of ``chain`` (a :class:`~ppm_pin.models.closed_chain.ClosedChainModel`)."""

    def __init__(self, chain) -> None:
        self.chain = chain
        self.model: pin.Model = chain.model
        self.data = self.model.createData()
        model = self.model
        self.closures: list[_Closure] = []
        row = 0
        for c in chain.closures:
            n = {"point": 3, "axis": 5, "weld": 6}[c.type]
            axis = basis = None
            if c.type == "axis":
                axis = np.asarray(c.axis, dtype=float)
                basis = perpendicular_basis(axis)
            self.closures.append(
                _Closure(
                    c.name,
                    c.type,
                    model.getFrameId(f"{c.name}/parent"),
                    model.getFrameId(f"{c.name}/child"),
                    slice(row, row + n),
                    axis,
                    basis,
                )
            )
            row += n
        self.couplings = [
            (row + i, model.getJointId(cp.joint), model.getJointId(cp.reference_joint), cp.ratio, cp.offset)
            for i, cp in enumerate(chain.couplings)
        ]
        self.m = row + len(self.couplings)
        self.springs = [
            (model.getJointId(name), jd.stiffness, jd.damping, jd.springref)
            for name, jd in chain.joint_dynamics.items()
            if jd.stiffness or jd.damping
        ]
        self.independent = np.array(chain.independent_velocity_indices, dtype=int)
        self.dependent = np.array([i for i in range(model.nv) if i not in set(self.independent)], dtype=int)

    # ------------------------------------------------------------------ closure rows
    def closure_rows(self, q: np.ndarray, v: np.ndarray | None = None):
        """``(phi, K, k)`` at ``q`` (any configuration, closed or not), ``k = Kdot v`` (None without ``v``)."""
        model, data = self.model, self.data
        nv = model.nv
        phi, K, k = np.zeros(self.m), np.zeros((self.m, nv)), np.zeros(self.m)
        pin.computeJointJacobians(model, data, q)
        pin.forwardKinematics(model, data, q, np.zeros(nv) if v is None else v, np.zeros(nv))
        pin.updateFramePlacements(model, data)
        for c in self.closures:
            r = c.rows.start
            f1, f2 = c.parent_frame, c.child_frame
            p1, p2 = data.oMf[f1].translation, data.oMf[f2].translation
            R1, R2 = data.oMf[f1].rotation, data.oMf[f2].rotation
            J1 = pin.getFrameJacobian(model, data, f1, WORLD)
            J2 = pin.getFrameJacobian(model, data, f2, WORLD)
            a1 = pin.getFrameClassicalAcceleration(model, data, f1, WORLD)
            a2 = pin.getFrameClassicalAcceleration(model, data, f2, WORLD)
            # the point rows of every closure
            phi[r : r + 3] = p1 - p2
            K[r : r + 3] = J1[:3] - J2[:3]
            k[r : r + 3] = a1.linear - a2.linear
            if c.type == "weld":
                phi[r + 3 : r + 6] = pin.log3(R1 @ R2.T)
                K[r + 3 : r + 6] = J1[3:] - J2[3:]
                k[r + 3 : r + 6] = a1.angular - a2.angular
            elif c.type == "axis":
                C = R1 @ c.basis
                e1, e2 = R1 @ c.axis, R2 @ c.axis
                w1 = pin.getFrameVelocity(model, data, f1, WORLD).angular
                w2 = pin.getFrameVelocity(model, data, f2, WORLD).angular
                phi[r + 3 : r + 5] = C.T @ np.cross(e2, e1)
                K[r + 3 : r + 5] = C.T @ (J1[3:] - J2[3:])
                k[r + 3 : r + 5] = C.T @ (a1.angular - a2.angular) + C.T @ np.cross(w1 - w2, w1)
        for row, joint, reference, ratio, offset in self.couplings:
            phi[row] = _scalar(model, q, joint) - ratio * _scalar(model, q, reference) - offset
            K[row, model.joints[joint].idx_v] += 1.0
            K[row, model.joints[reference].idx_v] -= ratio
        return phi, K, (None if v is None else k)

    def point_gaps(self, q: np.ndarray) -> np.ndarray:
        """Norm of each closure's point rows [m] (what ``closure_residual`` reports)."""
        phi, _, _ = self.closure_rows(q)
        return np.array([np.linalg.norm(phi[c.rows.start : c.rows.start + 3]) for c in self.closures])

    # ------------------------------------------------------------------ velocity map
    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """``S`` (nv, nu): identity on the independent rows, ``-K_D^+ K_I`` on the dependent ones."""
        _, K, _ = self.closure_rows(q)
        S = np.zeros((self.model.nv, len(self.independent)))
        S[self.independent] = np.eye(len(self.independent))
        if len(self.dependent):
            K_I, K_D = K[:, self.independent], K[:, self.dependent]
            S[self.dependent] = -np.linalg.lstsq(K_D, K_I, rcond=None)[0]
        return S

    def drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``s`` (nv,): zero on the independent rows, ``-K_D^+ k`` on the dependent ones."""
        _, K, k = self.closure_rows(q, v)
        s = np.zeros(self.model.nv)
        if len(self.dependent):
            s[self.dependent] = -np.linalg.lstsq(K[:, self.dependent], k, rcond=None)[0]
        return s

    def passive_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``tau_p = -k (q - q_ref) - d v`` of the joint springs and dampers (nv,)."""
        tau = np.zeros(self.model.nv)
        for joint, stiffness, damping, reference in self.springs:
            iv = self.model.joints[joint].idx_v
            tau[iv] = -stiffness * (_scalar(self.model, q, joint) - reference) - damping * v[iv]
        return tau

    # ------------------------------------------------------------------ dynamics
    def at(self, q: np.ndarray, u: np.ndarray) -> OracleState:
        """Everything at the closed configuration ``q`` (nq,) and independent velocity ``u`` (nu,)."""
        model, data = self.model, self.data
        q = np.asarray(q, dtype=float)
        S = self.velocity_map(q)
        v = S @ u
        s = self.drift(q, v)
        phi, K, k = self.closure_rows(q, v)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # the whole symmetric matrix (model.armature on its diagonal)
        h = pin.nonLinearEffects(model, data, q, v).copy()
        tau_p = self.passive_forces(q, v)
        Mu = S.T @ M @ S
        Cu = S.T @ (M @ s + h - tau_p)
        return OracleState(q, v, S, s, M, h, tau_p, phi, K, k, Mu, Cu)

    def state(self, x: np.ndarray, u: np.ndarray) -> OracleState:
        """:meth:`at` the package's assembly of ``x``, after checking that it closes every row."""
        q = self.chain.assemble(np.asarray(x, dtype=float))
        phi, _, _ = self.closure_rows(q)
        worst = float(np.max(np.abs(phi), initial=0.0))
        if not worst < ASSEMBLY_CHECK:
            raise AssertionError(
                f"assemble({np.asarray(x).tolist()}) does not close the loops: |phi| = {worst:.3e}"
            )
        return self.at(q, np.asarray(u, dtype=float))

    def dynamics(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """``(M_u, C_u)``."""
        st = self.state(x, u)
        return st.Mu, st.Cu

    def forward(self, x, u, F) -> np.ndarray:
        """``u' = M_u^{-1} (F - C_u)``."""
        st = self.state(x, u)
        return np.linalg.solve(st.Mu, np.asarray(F, dtype=float) - st.Cu)

    def inverse(self, x, u, ud) -> np.ndarray:
        """``F = S^T (rnea(q, v, S u' + s) - tau_p)``."""
        st = self.state(x, u)
        a = st.S @ np.asarray(ud, dtype=float) + st.s
        tau = pin.rnea(self.model, self.data, st.q, st.v, a)
        return st.S.T @ (tau - st.tau_p)

    def constrained(self, x, u, F) -> tuple[np.ndarray, np.ndarray]:
        """Full accelerations ``ddq = S u' + s`` and the closure forces ``lambda`` (least squares) of
        ``M ddq + h - tau_p - tau = K^T lambda`` (``tau`` = ``F`` on the independent coordinates)."""
        st = self.state(x, u)
        ud = np.linalg.solve(st.Mu, np.asarray(F, dtype=float) - st.Cu)
        ddq = st.S @ ud + st.s
        tau = np.zeros(self.model.nv)
        tau[self.independent] = F
        lam = np.linalg.lstsq(st.K.T, st.M @ ddq + st.h - st.tau_p - tau, rcond=None)[0]
        return ddq, lam

    def forward_dynamics(self, x, u, F) -> np.ndarray:
        """:meth:`forward` of every row of ``(n, k)`` arrays (or of one state), the model interface of
        :func:`ppm_pin.models.integration.rk4_held`."""
        x, u, F = (np.asarray(a, dtype=float) for a in (x, u, F))
        if x.ndim == 1:
            return self.forward(x, u, F)
        return np.array([self.forward(a, b, c) for a, b, c in zip(x, u, F, strict=True)])
