"""Prototype plants: proposals for :mod:`ppm_pin.models.closed_chain` measured in the benchmarks.

Not library API. Each is specific to the manipulator of Table I (its joints
are :data:`~ppm_pin.description.urdf.JOINT_NAMES`, its geometry eq. (1)) and
replaces the generic Newton assembly / null-space velocity map of
:class:`~ppm_pin.models.ClosedChainModel` by closed forms, so the benchmark
can show what that would buy. The benchmarks check both against
:class:`~ppm_pin.ReferenceModel` before timing them
(:mod:`ppm_pin.benchmarking.reference_cases`,
:mod:`ppm_pin.benchmarking.simulation_cases`).

Geometry (Fig. 1, this toolkit's URDF): with ``u = d3 - d1``,
``theta2 = acos(u / 2l)``, ``hinge2 = theta2``, ``hinge4 = pi - theta2``, the
apex ``P = ((d1 + d3)/2, l sin theta2)`` [m], and
``theta2_dot = -(d3dot - d1dot) / (2 l sin theta2)`` [rad/s].
"""

from __future__ import annotations

import math

import numpy as np

from ..description.urdf import JOINT_NAMES

__all__ = ["DirectConstraintDynamics", "DirectReducedDynamics"]


class DirectConstraintDynamics:
    """Prototype plant: ``pin.constraintDynamics`` on the reference model's Pinocchio
    model with the full state assembled in closed form from eq. (1)'s geometry instead of by Newton.

    It measures what the Pinocchio plant could cost if the reference model assembled this
    mechanism analytically (a proposal for :mod:`ppm_pin.models.closed_chain`, not library API):
    ``theta2 = acos((d3 - d1)/2l)``, hinge4 = pi - theta2, apex ``((d1 + d3)/2, l sin theta2)``
    and their exact rates. Checked against ``ReferenceModel.forward_dynamics`` before use.
    """

    name = "pinocchio constraintDynamics, closed-form assembly (prototype)"

    def __init__(self, reference) -> None:
        import pinocchio as pin

        self._pin = pin
        self.reference = reference
        self.params = reference.params
        m = reference.model
        self._idx = [m.joints[m.getJointId(n)].idx_q for n in JOINT_NAMES]
        self._vdx = [m.joints[m.getJointId(n)].idx_v for n in JOINT_NAMES]
        self._act = reference.actuated_velocity_indices
        self._q = np.zeros(m.nq)
        self._v = np.zeros(m.nv)
        self._tau = np.zeros(m.nv)
        from .pinocchio_constraints import pinocchio_constraints

        self._constraints = pinocchio_constraints(reference)[:3]

    def _one(self, d1, d3, v1, v3, f1, f3):
        l = self.params.l
        theta = math.acos(0.5 * (d3 - d1) / l)
        s, c = math.sin(theta), math.cos(theta)
        w = -(v3 - v1) / (2.0 * l * s)
        q, v, tau = self._q, self._v, self._tau
        i, j = self._idx, self._vdx
        q[i[0]], q[i[1]], q[i[2]], q[i[3]], q[i[4]], q[i[5]] = (
            d1,
            theta,
            d3,
            math.pi - theta,
            0.5 * (d1 + d3),
            l * s,
        )
        v[j[0]], v[j[1]], v[j[2]], v[j[3]], v[j[4]], v[j[5]] = v1, w, v3, -w, 0.5 * (v1 + v3), l * c * w
        tau[self._act[0]], tau[self._act[1]] = f1, f3
        ref = self.reference
        ddq = self._pin.constraintDynamics(ref.model, ref.data, q, v, tau, *self._constraints)
        return ddq[self._act[0]], ddq[self._act[1]]

    def forward_dynamics(self, q, qd, F) -> np.ndarray:
        q, qd, F = (np.asarray(a, dtype=float).reshape(-1, 2) for a in (q, qd, F))
        out = np.empty(q.shape)
        for k in range(q.shape[0]):
            out[k] = self._one(q[k, 0], q[k, 1], qd[k, 0], qd[k, 1], F[k, 0], F[k, 1])
        return out


class DirectReducedDynamics:
    """Prototype: ``M_a = S^T M S``, ``C_a = S^T (M s + h)`` with ``S`` and ``s`` in
    closed form, so that Pinocchio is called twice per state (``crba``, ``nonLinearEffects``).

    With ``u = d3 - d1``, ``theta = acos(u / 2l)``, ``s_t = sin theta``, ``c_t = cos theta``:
    ``dtheta/dq = [1, -1] / (2 l s_t)``, ``hinge4 = pi - theta``, apex ``x = (d1 + d3)/2``,
    ``y = l s_t``; the drift (acceleration at ``qdd = 0``) is
    ``theta_dd0 = -u_dot^2 c_t / (4 l^2 s_t^3)`` and ``y_dd0 = l (c_t theta_dd0 - s_t theta_dot^2)``.
    It measures what a closed-form velocity map would buy for ``ReferenceModel.dynamics``.
    """

    def __init__(self, reference) -> None:
        import pinocchio as pin

        self._pin = pin
        self.model, self.data = reference.model, reference.data
        self._iq = [self.model.joints[self.model.getJointId(n)].idx_q for n in JOINT_NAMES]
        self._iv = [self.model.joints[self.model.getJointId(n)].idx_v for n in JOINT_NAMES]
        self._l = reference.params.l
        self._q = np.empty(self.model.nq)
        self._S = np.zeros((self.model.nv, 2))
        self._drift = np.zeros(self.model.nv)

    def dynamics(self, q_a, qd_a) -> tuple[np.ndarray, np.ndarray]:
        """``(M_a, C_a)`` at one state ``(2,)``, ``(2,)``."""
        l, iq, iv, S, drift, q = self._l, self._iq, self._iv, self._S, self._drift, self._q
        d1, d3 = float(q_a[0]), float(q_a[1])
        udot = float(qd_a[1]) - float(qd_a[0])
        theta = math.acos(0.5 * (d3 - d1) / l)
        st, ct = math.sin(theta), math.cos(theta)
        k = 1.0 / (2.0 * l * st)  # dtheta/dd1 = k, dtheta/dd3 = -k
        w = -udot * k
        theta_dd0 = -udot * udot * ct / (4.0 * l * l * st**3)
        q[iq[0]], q[iq[1]], q[iq[2]], q[iq[3]], q[iq[4]], q[iq[5]] = (
            d1,
            theta,
            d3,
            math.pi - theta,
            0.5 * (d1 + d3),
            l * st,
        )
        S[iv[0]] = (1.0, 0.0)
        S[iv[1]] = (k, -k)
        S[iv[2]] = (0.0, 1.0)
        S[iv[3]] = (-k, k)
        S[iv[4]] = (0.5, 0.5)
        S[iv[5]] = (l * ct * k, -l * ct * k)
        drift[iv[1]], drift[iv[3]] = theta_dd0, -theta_dd0
        drift[iv[5]] = l * (ct * theta_dd0 - st * w * w)
        M = self._pin.crba(self.model, self.data, q)
        h = self._pin.nonLinearEffects(self.model, self.data, q, S @ qd_a)
        MS = M @ S
        return S.T @ MS, S.T @ (M @ drift + h)
