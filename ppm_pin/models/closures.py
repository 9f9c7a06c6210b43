"""Closure equations of a tree: residual ``phi(q)``, Jacobian ``K(q)`` and drift ``k(q, v)``.

Every closure and coupling contributes rows to one stacked system

.. math:: \\phi(q) = 0,\\qquad K(q)\\,v = 0,\\qquad K(q)\\,\\dot v + k(q, v) = 0,\\qquad k = \\dot K v,

evaluated from Pinocchio frames added at each closure placement (frame 1 on the
parent side, frame 2 on the child side; ``R_i`` their world rotations, ``p_i``
their world origins, ``J_i`` their world-aligned 6-row Jacobians with linear rows
first, ``\\omega_i`` their angular velocities and ``\\alpha_i``/``a_i`` their
classical accelerations at zero joint acceleration, all in the world frame):

``point`` (3 rows [m])
    :math:`\\phi = p_1 - p_2`, :math:`K = J_1^{lin} - J_2^{lin}`, :math:`k = a_1 - a_2`.
``weld`` (6 rows: 3 [m], 3 [rad])
    the point rows, then :math:`\\phi = \\log_3(R_1 R_2^T)`,
    :math:`K = J_1^{ang} - J_2^{ang}`, :math:`k = \\alpha_1 - \\alpha_2`.
``axis`` (5 rows: 3 [m], 2 [rad])
    the point rows, then with the hinge axis ``e`` (parent placement frame) and two
    unit vectors ``U = [u_1, u_2]`` completing it to a right-handed basis there,
    :math:`C = R_1 U`, :math:`e_i = R_i e`, :math:`\\omega_r = \\omega_1 - \\omega_2`:
    :math:`\\phi = C^T (e_2 \\times e_1)`, :math:`K = C^T (J_1^{ang} - J_2^{ang})`,
    :math:`k = C^T(\\alpha_1 - \\alpha_2) + C^T(\\omega_r \\times \\omega_1)`.
    On the closed set (``e_1 = e_2``) ``d\\phi/dt = C^T \\omega_r = K v``, and ``k`` is the
    exact ``\\dot K v`` of these rows for any ``v`` (``\\dot C = [\\omega_1]_\\times C``).
``coupling`` (1 row [rad] or [m])
    :math:`\\phi = q_j - r\\,q_{ref} - o`, :math:`K = e_j - r\\,e_{ref}`, :math:`k = 0`
    (``q`` of a continuous joint is its angle ``atan2(sin, cos)``).

Pinocchio's ``RigidConstraintModel`` expresses ``point`` (``CONTACT_3D``) and
``weld`` (``CONTACT_6D``); it has no row selection, so ``axis`` rows are built
here only.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..description.loops import LoopClosure
from ..description.mechanism import JointCoupling
from ..errors import DescriptionError

__all__ = ["ClosureSet", "ANGULAR", "LINEAR"]

LINEAR = 0
"""Row kind: a position row [m]."""
ANGULAR = 1
"""Row kind: an orientation or joint-angle row [rad] (or a coupling row of a prismatic joint [m])."""

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL


def _perpendicular_basis(axis: np.ndarray) -> np.ndarray:
    """``U = [u1, u2]`` (3, 2) with ``(u1, u2, axis)`` right-handed and orthonormal."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u1 = np.cross(axis, helper)
    u1 /= np.linalg.norm(u1)
    u2 = np.cross(axis, u1)
    return np.stack([u1, u2], axis=1)


@dataclasses.dataclass(frozen=True)
class _Closure:
    name: str
    type: str
    frame1: int
    frame2: int
    rows: slice
    axis: np.ndarray | None = None  # hinge axis in the parent placement frame
    basis: np.ndarray | None = None  # U (3, 2) in the parent placement frame


@dataclasses.dataclass(frozen=True)
class _Coupling:
    name: str
    row: int
    iv: int
    iq: int
    continuous: bool
    iv_ref: int
    iq_ref: int
    continuous_ref: bool
    ratio: float
    offset: float


def _one_dof(model: pin.Model, name: str, what: str) -> tuple[int, int, bool]:
    if name not in list(model.names):
        raise DescriptionError(
            f"{what} names joint {name!r}, which is not in the model; joints are {list(model.names)[1:]}"
        )
    joint = model.joints[model.getJointId(name)]
    if joint.nv != 1 or joint.nq not in (1, 2):
        raise DescriptionError(
            f"{what}: joint {name!r} ({joint.shortname()}) must have one degree of freedom"
        )
    return joint.idx_v, joint.idx_q, joint.nq == 2


def _skew(a: np.ndarray) -> np.ndarray:
    """``[a]_x`` (3, 3), ``[a]_x b = a x b`` (``np.cross`` costs ~20x more on 3-vectors)."""
    a0, a1, a2 = a.tolist()
    return np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` of two 3-vectors."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _cross_columns(a: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``a x B[:, j]`` for every column of ``B`` (3, n)."""
    return _skew(a) @ B


def _skew_stack(a: np.ndarray) -> np.ndarray:
    """``[a_i]_x`` for every row of ``a`` (k, 3): shape (k, 3, 3)."""
    out = np.zeros((a.shape[0], 9))
    out[:, _SKEW_SLOTS] = a[:, _SKEW_SOURCE] * _SKEW_SIGN
    return out.reshape(-1, 3, 3)


# [a]_x entries (row-major slots 1, 2, 3, 5, 6, 7) = (-a2, a1, a2, -a0, -a1, a0)
_SKEW_SLOTS = np.array([1, 2, 3, 5, 6, 7])
_SKEW_SOURCE = np.array([2, 1, 2, 0, 1, 0])
_SKEW_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0])


def joint_scalar(q: np.ndarray, iq: int, continuous: bool) -> float:
    """The scalar coordinate of a 1-DoF joint [rad or m] (the angle of a continuous joint)."""
    return math.atan2(q[iq + 1], q[iq]) if continuous else float(q[iq])


class ClosureSet:
    """The stacked closure and coupling rows of one Pinocchio model.

    Construction adds two frames per closure to ``model`` (named ``<closure>/parent``
    and ``<closure>/child``), so pass the model the closure set will be evaluated on.

    Attributes:
        n_rows: Number of scalar equations (before rank reduction).
        row_kind: :data:`LINEAR` or :data:`ANGULAR` for each row.
        constraint_models: ``pin.RigidConstraintModel`` for every closure Pinocchio can express
            (point, weld); ``expressible`` says whether that is all of them (no axis, no coupling).
    """

    def __init__(
        self, model: pin.Model, closures: Sequence[LoopClosure], couplings: Sequence[JointCoupling] = ()
    ) -> None:
        self.closures: list[_Closure] = []
        self.couplings: list[_Coupling] = []
        frame_names = [f.name for f in model.frames]
        kinds: list[int] = []
        self.constraint_models = pin.StdVec_RigidConstraintModel()
        for c in closures:
            ids = []
            for side, link, xyz, rpy in (
                ("parent", c.parent_link, c.parent_xyz, c.parent_rpy),
                ("child", c.child_link, c.child_xyz, c.child_rpy),
            ):
                if not model.existFrame(link):
                    raise DescriptionError(
                        f"loop {c.name!r}: {side} link {link!r} is not a frame of the model; frames are {frame_names}"
                    )
                body = model.frames[model.getFrameId(link)]
                local = pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz, dtype=float))
                frame = pin.Frame(
                    f"{c.name}/{side}", body.parentJoint, body.placement * local, pin.FrameType.OP_FRAME
                )
                ids.append(model.addFrame(frame))
            start = len(kinds)
            n = c.n_equations
            kinds += [LINEAR] * 3 + [ANGULAR] * (n - 3)
            axis = basis = None
            if c.type == "axis":
                axis = np.array(c.axis, dtype=float)
                basis = _perpendicular_basis(axis)
            self.closures.append(
                _Closure(c.name, c.type, ids[0], ids[1], slice(start, start + n), axis, basis)
            )
            if c.type in ("point", "weld"):
                f1, f2 = model.frames[ids[0]], model.frames[ids[1]]
                contact = pin.ContactType.CONTACT_3D if c.type == "point" else pin.ContactType.CONTACT_6D
                self.constraint_models.append(
                    pin.RigidConstraintModel(
                        contact,
                        model,
                        f1.parentJoint,
                        f1.placement,
                        f2.parentJoint,
                        f2.placement,
                        pin.ReferenceFrame.LOCAL,
                    )
                )
        for cp in couplings:
            what = f"coupling {cp.name!r}"
            iv, iq, cont = _one_dof(model, cp.joint, what)
            iv_r, iq_r, cont_r = _one_dof(model, cp.reference_joint, what)
            self.couplings.append(
                _Coupling(cp.name, len(kinds), iv, iq, cont, iv_r, iq_r, cont_r, cp.ratio, cp.offset)
            )
            kinds.append(ANGULAR)
        self.n_rows = len(kinds)
        self.row_kind = np.array(kinds, dtype=int)
        self.expressible = all(c.type in ("point", "weld") for c in self.closures) and not self.couplings
        self.nv = model.nv
        self._coupling_K = np.zeros((len(self.couplings), model.nv))
        for i, coupling in enumerate(self.couplings):
            self._coupling_K[i, coupling.iv] += 1.0
            self._coupling_K[i, coupling.iv_ref] -= coupling.ratio
        self.frames = sorted({f for c in self.closures for f in (c.frame1, c.frame2)})
        # Stacked evaluation: every closure frame's 6-row quantity (Jacobian, classical acceleration)
        # is read once, stacked in the order of ``_sequence``, and one selection matrix ``_G``
        # (+1 for frame 1, -1 for frame 2) gives all point and weld rows and the point rows of the
        # axis closures at once; ``_Gp`` does the same for the frame origins (residual).
        self._sequence = [f for c in self.closures for f in (c.frame1, c.frame2)]
        nf = len(self._sequence)
        self._G = np.zeros((self.n_rows, 6 * nf))
        self._Gp = np.zeros((self.n_rows, 3 * nf))
        for i, closure in enumerate(self.closures):
            r = closure.rows.start
            width = 6 if closure.type == "weld" else 3
            for end, sign in ((0, 1.0), (1, -1.0)):
                f = 2 * i + end
                self._G[r : r + width, 6 * f : 6 * f + width] = sign * np.eye(width)
                self._Gp[r : r + 3, 3 * f : 3 * f + 3] = sign * np.eye(3)
        # Work arrays the evaluation fills in place, and each frame's rows in them.
        self._Js = np.zeros((6 * nf, model.nv))
        self._pos = np.zeros(3 * nf)
        self._acc = np.zeros(6 * nf)
        self._slots = [
            (f, slice(6 * i, 6 * i + 6), slice(3 * i, 3 * i + 3)) for i, f in enumerate(self._sequence)
        ]
        self._frame_index = [(f, i) for i, f in enumerate(self._sequence)]
        self._VDQ, self._ADQ, self._ADV, self._JJ = (np.zeros((nf, 6, model.nv)) for _ in range(4))
        self._axes = [(2 * i, c) for i, c in enumerate(self.closures) if c.type == "axis"]
        self._welds = [c for c in self.closures if c.type == "weld"]
        self._coupling_rows = slice(self.n_rows - len(self.couplings), self.n_rows)
        self._gap_starts = [c.rows.start for c in self.closures]

    # ---------------------------------------------------------------- evaluation
    def residual_and_jacobian(
        self, model: pin.Model, data: pin.Data, q: np.ndarray, K: np.ndarray | None, phi: np.ndarray
    ) -> None:
        """Fill ``phi`` (n_rows,) and ``K`` (n_rows, nv) at ``q`` (``K=None``: ``phi`` only).

        Needs ``data`` after ``computeJointJacobians`` (or ``computeAllTerms``) at ``q``, or,
        for ``phi`` only, after ``forwardKinematics`` at ``q``; updates the closure frames'
        placements itself (``getFrameJacobian`` / ``updateFramePlacement``).
        """
        if self.closures:
            Js, pos, oMf = self._Js, self._pos, data.oMf
            for f, rows6, rows3 in self._slots:
                if K is None:
                    pos[rows3] = pin.updateFramePlacement(model, data, f).translation
                else:
                    Js[rows6] = pin.getFrameJacobian(model, data, f, _WORLD)
                    pos[rows3] = oMf[f].translation
            if K is not None:
                np.matmul(self._G, Js, out=K)
            np.matmul(self._Gp, pos, out=phi)
            for c in self._welds:
                r = c.rows.start
                phi[r + 3 : r + 6] = pin.log3(oMf[c.frame1].rotation @ oMf[c.frame2].rotation.T)
            for i, c in self._axes:
                r = c.rows.start
                R1 = oMf[c.frame1].rotation
                C = R1 @ c.basis
                phi[r + 3 : r + 5] = C.T @ _cross(oMf[c.frame2].rotation @ c.axis, R1 @ c.axis)
                if K is not None:
                    K[r + 3 : r + 5] = C.T @ (Js[6 * i + 3 : 6 * i + 6] - Js[6 * i + 9 : 6 * i + 12])
        if self.couplings:
            if K is not None:
                K[self._coupling_rows] = self._coupling_K
            for cp in self.couplings:
                phi[cp.row] = (
                    joint_scalar(q, cp.iq, cp.continuous)
                    - cp.ratio * joint_scalar(q, cp.iq_ref, cp.continuous_ref)
                    - cp.offset
                )

    def _stacked_jacobians(self, model: pin.Model, data: pin.Data) -> np.ndarray:
        """World-aligned 6-row Jacobians of every closure frame, stacked in place: ``(6 n_frames, nv)``."""
        Js = self._Js
        for f, rows6, _ in self._slots:
            Js[rows6] = pin.getFrameJacobian(model, data, f, _WORLD)
        return Js

    def jacobian(self, model: pin.Model, data: pin.Data, K: np.ndarray) -> None:
        """Fill ``K`` (n_rows, nv); ``data`` after ``computeJointJacobians`` or ``computeAllTerms``."""
        if self.closures:
            Js = self._stacked_jacobians(model, data)
            np.matmul(self._G, Js, out=K)
            for i, c in self._axes:
                r = c.rows.start
                C = data.oMf[c.frame1].rotation @ c.basis
                K[r + 3 : r + 5] = C.T @ (Js[6 * i + 3 : 6 * i + 6] - Js[6 * i + 9 : 6 * i + 12])
        if self.couplings:
            K[self._coupling_rows] = self._coupling_K

    def drift(self, model: pin.Model, data: pin.Data, k: np.ndarray) -> None:
        """Fill ``k = Kdot v`` (n_rows,).

        ``data`` must hold the kinematics at ``(q, v, a = 0)``: after
        ``forwardKinematics(q, v, 0)`` or ``computeAllTerms(q, v)`` (whose forward pass
        leaves the zero-acceleration drift in ``data.a``), and, for axis closures, after
        :meth:`jacobian` or :meth:`residual_and_jacobian` (frame placements).
        """
        if self.closures:
            acc = self._acc
            for f, rows6, _ in self._slots:
                acc[rows6] = pin.getFrameClassicalAcceleration(model, data, f, _WORLD).vector
            np.matmul(self._G, acc, out=k)
            for i, c in self._axes:
                r = c.rows.start
                w1 = pin.getFrameVelocity(model, data, c.frame1, _WORLD).angular
                w2 = pin.getFrameVelocity(model, data, c.frame2, _WORLD).angular
                C = data.oMf[c.frame1].rotation @ c.basis
                alpha = acc[6 * i + 3 : 6 * i + 6] - acc[6 * i + 9 : 6 * i + 12]
                k[r + 3 : r + 5] = C.T @ (alpha + _cross(w1 - w2, w1))
        if self.couplings:
            k[self._coupling_rows] = 0.0

    # ------------------------------------------------------------ derivatives
    def velocity_derivative(
        self, model: pin.Model, data: pin.Data, w: np.ndarray | None = None
    ) -> np.ndarray:
        """``d(K(q) w)/dq`` (n_rows, nv) at fixed ``w``.

        ``data`` after ``computeForwardKinematicsDerivatives(q, w, a)`` (any ``a``). Derivatives
        with respect to ``q`` are Pinocchio's: along the tangent ``q (+) dq`` (``pin.integrate``).
        Passing ``w`` itself saves reading the frames' angular velocities (``J_w w``).
        """
        out = np.zeros((self.n_rows, self.nv))
        if not self.closures:
            return out
        VDQ, JJ = self._VDQ, self._JJ
        for f, i in self._frame_index:
            VDQ[i], JJ[i] = pin.getFrameVelocityDerivatives(model, data, f, _WORLD)
        if w is None:
            W = np.array([pin.getFrameVelocity(model, data, f, _WORLD).angular for f in self._sequence])
        else:
            W = JJ[:, 3:] @ w
        # Pinocchio's world-aligned q-derivative is taken at a fixed point; the frame origin moves.
        Sk_w = _skew_stack(W)
        VDQ[:, :3] += Sk_w @ JJ[:, :3]
        np.matmul(self._G, VDQ.reshape(-1, self.nv), out=out)
        for i, c in self._axes:
            r = c.rows.start
            C = data.oMf[c.frame1].rotation @ c.basis
            w_r = W[i] - W[i + 1]
            out[r + 3 : r + 5] = C.T @ (VDQ[i, 3:] - VDQ[i + 1, 3:] + _cross_columns(w_r, JJ[i, 3:]))
        return out

    def force_derivative(
        self, model: pin.Model, data: pin.Data, q: np.ndarray, lam: np.ndarray, S: np.ndarray
    ) -> np.ndarray:
        """``H`` (n, n) with ``H_jl = lambda^T d(K S_j)/dq S_l``: the closure forces' term of the derivatives.

        One ``computeForwardKinematicsDerivatives(q, S_j, 0)`` pass per column of ``S`` (nv, n)
        and, per pass, each closure frame's ``getFrameVelocityDerivatives``; everything else
        (the moving-origin correction of :meth:`velocity_derivative`, the selection of the
        rows, the contraction with ``lam``) is done once for all columns. Leaves ``data``
        after the last pass.
        """
        n = S.shape[1]
        if not self.closures or not n:
            return np.zeros((n, n))
        nf, nv = len(self._sequence), self.nv
        VD = np.empty((n, nf, 6, nv))
        JJ = self._JJ
        zero = np.zeros(nv)
        for j in range(n):
            pin.computeForwardKinematicsDerivatives(model, data, q, S[:, j], zero)
            for f, i in self._frame_index:
                VD[j, i], JJ[i] = pin.getFrameVelocityDerivatives(model, data, f, _WORLD)
        W = (JJ[:, 3:] @ S).transpose(2, 0, 1)  # (n, nf, 3): frame angular velocities at v = S_j
        Sk_w = _skew_stack(W.reshape(-1, 3)).reshape(n, nf, 3, 3)
        VD[:, :, :3] += Sk_w @ JJ[:, :3]  # the frame origins move with q (velocity_derivative)
        rows = self._G @ VD.reshape(n, 6 * nf, nv)  # (n, m, nv): d(K S_j)/dq
        for i, c in self._axes:
            r = c.rows.start
            C = data.oMf[c.frame1].rotation @ c.basis
            w_r = W[:, i] - W[:, i + 1]  # (n, 3)
            rows[:, r + 3 : r + 5] = C.T @ (VD[:, i, 3:] - VD[:, i + 1, 3:] + _skew_stack(w_r) @ JJ[i, 3:])
        if self.couplings:
            rows[:, self._coupling_rows] = 0.0
        return (lam @ rows) @ S

    def acceleration_derivatives(
        self, model: pin.Model, data: pin.Data, v: np.ndarray | None = None, a: np.ndarray | None = None
    ) -> tuple[np.ndarray, ...]:
        """Derivatives of the closure velocity ``K v`` and acceleration ``c = K a + k``.

        ``data`` after ``computeForwardKinematicsDerivatives(q, v, a)``. Returns ``(Vq, Cq, Cv)``,
        each (n_rows, nv): ``Vq = d(K v)/dq``, ``Cq = dc/dq``, ``Cv = dc/dv`` (``dc/da = K``).
        Given ``v`` and ``a`` (those of the pass), the frames' velocities and angular
        accelerations come from the derivative blocks instead of two more calls per frame:
        ``(v_l, omega) = J v`` and, the velocity part of ``alpha`` being quadratic in ``v``
        (so ``d alpha/dv v`` is twice it), ``alpha = J_w a + (d alpha/dv) v / 2``.

        Per frame (world-aligned, ``v_l``/``omega`` its origin's velocity, ``a_l``/``alpha`` its
        spatial acceleration, from ``pin.getFrameAccelerationDerivatives``), the classical linear
        acceleration ``a_c = a_l + omega x v_l`` has
        ``da_c/dq = da_l/dq + omega x dv_l/dq - v_l x domega/dq`` (``da_l/dq`` and ``dv_l/dq`` of
        the moving origin: Pinocchio's fixed-point derivatives plus ``alpha x J_l`` and
        ``omega x J_l``) and
        ``da_c/dv = da_l/dv + omega x J_l - v_l x J_w``; the angular rows are ``alpha``'s own.
        Axis rows ``C^T y`` (``C = R_1 U``) add ``C^T (y x J_1w)`` to the derivative of ``y`` in
        ``q`` (``dC = [J_1w dq]_x C``). Coupling rows are linear: zero.
        """
        m, nv = self.n_rows, self.nv
        Vq, Cq, Cv = np.zeros((m, nv)), np.zeros((m, nv)), np.zeros((m, nv))
        if not self.closures:
            return Vq, Cq, Cv
        VDQ, ADQ, ADV, JJ = self._VDQ, self._ADQ, self._ADV, self._JJ
        nf = len(self._sequence)
        # Pinocchio's derivatives in LOCAL, rotated to world-aligned axes here: its
        # LOCAL_WORLD_ALIGNED (and WORLD) derivatives are wrong in the columns of a
        # JointModelSpherical below another body in 4.1 (docs/closures.md; LOCAL is exact). With R the frame's
        # rotation and J_w its world-aligned angular Jacobian, d(R x)/dq = R dx/dq - [R x]_x J_w
        # for every local 3-vector x (dR/dq_k = [J_w,k]_x R): the derivatives of the moving
        # origin's velocity and spatial acceleration, in world-aligned axes.
        W, VL, AL, AS = np.empty((nf, 3)), np.empty((nf, 3)), np.empty((nf, 3)), np.empty((nf, 3))
        for f, i in self._frame_index:
            vdq, adq, adv, jj = pin.getFrameAccelerationDerivatives(model, data, f, _LOCAL)
            R = data.oMf[f].rotation
            if v is not None and a is not None:
                vel = jj @ v
                acc = jj @ a + 0.5 * (adv @ v)  # the velocity part is quadratic in v
            else:
                vel = pin.getFrameVelocity(model, data, f, _LOCAL).vector
                acc = pin.getFrameAcceleration(model, data, f, _LOCAL).vector
            J_w = R @ jj[3:]
            JJ[i, :3], JJ[i, 3:] = R @ jj[:3], J_w
            ADV[i, :3], ADV[i, 3:] = R @ adv[:3], R @ adv[3:]
            VL[i], W[i] = R @ vel[:3], R @ vel[3:]
            AS[i], AL[i] = R @ acc[:3], R @ acc[3:]
            VDQ[i, :3] = R @ vdq[:3] - _skew(VL[i]) @ J_w
            VDQ[i, 3:] = R @ vdq[3:] - _skew(W[i]) @ J_w
            ADQ[i, :3] = R @ adq[:3] - _skew(AS[i]) @ J_w
            ADQ[i, 3:] = R @ adq[3:] - _skew(AL[i]) @ J_w
        # The classical linear acceleration of the origin, a_c = a_l + omega x v_l.
        Sk_w, Sk_vl = _skew_stack(np.concatenate([W, VL])).reshape(2, nf, 3, 3)
        J_l, J_w = JJ[:, :3], JJ[:, 3:]
        ADQ[:, :3] += Sk_w @ VDQ[:, :3] - Sk_vl @ VDQ[:, 3:]
        ADV[:, :3] += Sk_w @ J_l - Sk_vl @ J_w
        np.matmul(self._G, VDQ.reshape(-1, nv), out=Vq)
        np.matmul(self._G, ADQ.reshape(-1, nv), out=Cq)
        np.matmul(self._G, ADV.reshape(-1, nv), out=Cv)
        for i, c in self._axes:
            r = c.rows.start
            w1, J1, w1_q, al1_q, al1_v = W[i], J_w[i], VDQ[i, 3:], ADQ[i, 3:], ADV[i, 3:]
            w2, J2, w2_q, al2_q, al2_v = W[i + 1], J_w[i + 1], VDQ[i + 1, 3:], ADQ[i + 1, 3:], ADV[i + 1, 3:]
            C = data.oMf[c.frame1].rotation @ c.basis
            w_r = w1 - w2
            y_a = AL[i] - AL[i + 1] + _cross(w_r, w1)
            wr_q = w1_q - w2_q
            ya_q = al1_q - al2_q + _cross_columns(w_r, w1_q) - _cross_columns(w1, wr_q)
            ya_v = al1_v - al2_v + _cross_columns(w_r, J1) - _cross_columns(w1, J1 - J2)
            Vq[r + 3 : r + 5] = C.T @ (wr_q + _cross_columns(w_r, J1))
            Cq[r + 3 : r + 5] = C.T @ (ya_q + _cross_columns(y_a, J1))
            Cv[r + 3 : r + 5] = C.T @ ya_v
        return Vq, Cq, Cv

    def per_closure_gap(self, phi: np.ndarray) -> np.ndarray:
        """Norm of each closure's position gap [m] (coupling rows excluded)."""
        g = phi.tolist()
        return np.array(
            [math.sqrt(g[r] * g[r] + g[r + 1] * g[r + 1] + g[r + 2] * g[r + 2]) for r in self._gap_starts]
        )
