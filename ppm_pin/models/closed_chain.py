"""Reduced dynamics of any closed chain given as an open tree plus closures.

The tree has configuration ``q`` (size ``nq``, on Pinocchio's Lie group: ``nq != nv``
with a free-flyer root or continuous joints) and velocity ``v`` (size ``nv``). The
closures (point, axis, weld) and joint couplings give the stacked equations
``phi(q) = 0``, ``K(q) v = 0``, ``K vdot + k(q, v) = 0`` of
:mod:`ppm_pin.models.closures`. The velocity coordinates split into independent ones
``u = v_I`` (free-flyer root, actuated joints, idle joints: :mod:`ppm_pin.models.mobility`)
and dependent ones ``v_D``. With ``K = [K_I  K_D]`` (``K_D`` of full column rank; its
rows may be redundant, solved in the least-squares sense, exact for consistent rows),

.. math::

    v = S(q)\\,u,\\qquad S = P\\begin{bmatrix} I \\\\ -K_D^{+} K_I \\end{bmatrix},\\qquad
    \\dot v = S\\,\\dot u + s,\\qquad s = P\\begin{bmatrix} 0 \\\\ -K_D^{+} k \\end{bmatrix},

with ``P`` the permutation back to tree order. The reduced equations are

.. math:: M_u \\dot u + C_u = F,\\qquad M_u = S^T M S,\\qquad C_u = S^T (M s + h(q, v) - \\tau_p(q, v)),

``M`` the tree mass matrix (with Pinocchio's ``model.armature`` on its diagonal), ``h``
Pinocchio's nonlinear effects (Coriolis, centrifugal, gravity), ``tau_p`` the joint springs
and dampers ``-k (q - q_ref) - d v`` (so a spring *adds* ``k (q - q_ref)`` to ``C_u``), and
``F`` the generalised forces on the independent coordinates (actuators; zero on idle joints
and on the root unless given).

**Independent coordinates.** ``x`` (size ``nx``) is the independent configuration: for a
free-flyer root its 7 Pinocchio coordinates first (position [m], unit quaternion
``(x, y, z, w)``), then one scalar per independent 1-DoF joint (angle [rad] or position
[m]; a continuous joint's angle, not its ``(cos, sin)`` pair). ``u`` (size ``nu``) is the
independent velocity: the root's 6 (Pinocchio's LOCAL-frame linear then angular velocity),
then the joint rates. ``F`` and ``qdd`` have size ``nu``; ``F`` may also be given with the
actuated entries only (size ``na``), the others being zero.

**Routes.** ``forward_dynamics`` goes through ``pin.constraintDynamics`` (an independent
route: Pinocchio's own constraint Jacobian, drift and KKT solve) whenever Pinocchio can
express every closure (point ``CONTACT_3D``, weld ``CONTACT_6D``; no axis closure, no
coupling). Otherwise it solves the reduced system ``u' = M_u^{-1}(F - C_u)`` here (LAPACK
Cholesky). ``inverse_dynamics`` is ``F = S^T (rnea(q, v, S u' + s) - tau_p)``; its entries
on idle joints and on the root are the forces those coordinates would need (zero for a
motion the forward dynamics produced with zero force there).

**Assembly.** Given ``x``, the dependent coordinates are found by Newton on the closure
residual, started from the previous solution when the call is close to it (warm start,
:data:`WARM_START_RADIUS`; moved to first order along the closed set, ``dq_D = S_D dx``, so a
trajectory sampled finely needs one Newton step), else from :meth:`ClosedChainModel.initial_guess` (the reference
configuration with ``x`` set); a failed Newton falls back to damped Newton
(Levenberg-Marquardt) with a backtracking line search from the same start. See
:meth:`ClosedChainModel.assemble`.

**Derivatives.** :meth:`ClosedChainModel.inverse_dynamics_derivatives` differentiates
``F = S^T (ID(q, v, a))`` (``ID = rnea - tau_p``) along the closed set. With ``E`` the
``(nv, m)`` matrix holding ``-K_D^+`` on the dependent rows (zero elsewhere) and the closure
velocity ``K v`` and acceleration ``c = K a + k`` differentiated by
:meth:`~ppm_pin.models.closures.ClosureSet.acceleration_derivatives`
(``V_q = d(Kv)/dq``, ``C_q = dc/dq``, ``C_v = dc/dv``), the implicit-function theorem on
``phi(q) = 0``, ``K v = 0``, ``c = 0`` (independent parts fixed to ``x``, ``u``, ``u'``) gives

.. math::

    \\frac{dq}{dx} = S,\\quad \\frac{dv}{dx} = E V_q S,\\quad \\frac{dv}{du} = S,\\quad
    \\frac{da}{dx} = E (C_q S + C_v \\tfrac{dv}{dx}),\\quad \\frac{da}{du} = E C_v S,\\quad
    \\frac{da}{du'} = S,

and, with ``ID = T F + K^T lambda`` (``lambda`` the closure forces, ``S^T K^T = 0``),

.. math::

    \\frac{dF}{dx} = S^T\\Big(\\frac{\\partial ID}{\\partial q} S + \\frac{\\partial ID}{\\partial v}
    \\frac{dv}{dx} + M \\frac{da}{dx}\\Big) - H,\\qquad H_{jl} = \\lambda^T
    \\frac{\\partial (K S_j)}{\\partial q} S_l,\\qquad
    \\frac{dF}{du} = S^T\\Big(\\frac{\\partial ID}{\\partial v} S + M \\frac{da}{du}\\Big),\\qquad
    \\frac{dF}{du'} = M_u,

``dID/dq``, ``dID/dv`` and ``M`` from ``pin.computeRNEADerivatives`` (plus the springs' and
dampers' ``k``, ``d``), ``V_q``, ``C_q``, ``C_v`` from ``pin.computeForwardKinematicsDerivatives``
and ``pin.getFrameAccelerationDerivatives`` at ``(q, v, a)``, and each row of ``H`` from the
same velocity derivative at ``v = S_j`` (one more kinematics-derivative pass per independent
coordinate). :meth:`ClosedChainModel.forward_dynamics_derivatives` follows from the inverse
ones at ``u' = forward_dynamics(x, u, F)``: ``du'/dx = -M_u^{-1} dF/dx``,
``du'/du = -M_u^{-1} dF/du``, ``du'/dF = M_u^{-1}``. Configuration derivatives are along the
tangent of ``x`` (``nu`` columns; a free-flyer root's 6 in its LOCAL frame, as Pinocchio's).
The compiled kernel (:mod:`ppm_pin.models.kernel`) computes the same, except that it takes
``H`` without the extra passes: ``H_jl = lambda^T Kdot(v = S_l) S_j``, ``K``'s time variation
from the joint Jacobian columns (``dJ_c = V_b x J_c``, ``V_b`` the world spatial velocity at
``v = S_l`` of the body of column ``c``; exact for motion subspaces constant in the joint frame,
every joint type but ``SphericalZYX``, whose models keep the Python path for this).

**Singularities.** Where ``K_D`` loses rank the dependent velocities are not defined. The
smallest singular value ``sigma`` of the dimensionless ``W_r K_D W_c``
(:mod:`ppm_pin.models.mobility` for the scaling) is computed exactly on every call, from the
one SVD-based least-squares solve (LAPACK ``dgelsd``) that also gives the velocity map and the
Newton steps; below :data:`SINGULARITY_TOLERANCE`,
:class:`~ppm_pin.errors.SingularConfigurationError` is raised naming the state and ``sigma``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import cast

import numpy as np
import pinocchio as pin

from .._arrays import as_state_array, broadcast_states, real_scalar, require_finite_result, sum_is_finite
from .._lazy import LazyModule
from ..description.loops import LoopClosure, read_actuated_joints, read_loop_closures
from ..description.mechanism import JointCoupling, JointDynamics
from ..errors import (
    AssemblyError,
    DescriptionError,
    DimensionError,
    IdleSpinError,
    InputShapeError,
    ParameterError,
    SingularConfigurationError,
)
from .closures import LINEAR, ClosureSet, joint_scalar
from .mobility import RANK_RTOL, Mobility, numerical_rank, select_idle

_lapack = LazyModule("scipy.linalg.lapack")  # imported at the first factorisation, not at start-up

__all__ = [
    "ClosedChainModel",
    "ConstraintSolution",
    "ASSEMBLY_TOLERANCE",
    "SINGULARITY_TOLERANCE",
    "WARM_START_RADIUS",
]

_log = logging.getLogger(__name__)

ASSEMBLY_TOLERANCE = 1e-13
"""Closure residual [m] at which assembly stops: 2-norm over all rows, angle rows times the length scale."""
SINGULARITY_TOLERANCE = 1e-3
"""Smallest allowed singular value of the dimensionless dependent closure Jacobian ``W_r K_D W_c``.

The drift ``s`` (and so ``C_u``) is solved through ``K_D`` twice (velocities, then
accelerations), so its round-off grows like ``eps / sigma^2`` relative to the velocity
scale: measured on the paper's manipulator near its folded pose (``d3 - d1 -> 0``), ``C``
was off by 1e-5 relative at ``sigma = 7e-4`` and by 280 % at ``7e-5``. At ``1e-3`` the bound
is ``~2e-10``; the paper's actuator box stays above 0.14."""
WARM_START_RADIUS = 0.2
"""Largest change of the independent coordinates (angles [rad], lengths divided by the length
scale) for which assembly starts from the previous solution instead of the reference."""
_MAX_NEWTON_STEPS = 30
_MAX_LM_STEPS = 200
_PROXIMAL = (1e-12, 1e-10, 20)  # accuracy, mu, max_iter: mu = 0 gives NaN on redundant closure rows
_QUATERNION_ATOL = 1e-6
_REFERENCE_PROBES = 4  # perturbed closed configurations tried when the reference pose is singular
_SEED = 20240611
_SEARCH_AMPLITUDES = (0.1, 0.3, 1.0)  # probe steps of the reference search [rad, or length scales]
_SEARCH_PROBES_PER_DOF = 2 * len(_SEARCH_AMPLITUDES)
_SPIN_AXIS_TOLERANCE = 1e-6  # |a1 x a2| of a ball's free axis at two closed poses: a constant axis


_F64 = np.dtype(np.float64)


def _absmax(a: np.ndarray) -> float:
    """Largest absolute entry (two ufunc calls, no Python-level reduction wrapper)."""
    return float(np.maximum.reduce(np.abs(a)))


@dataclasses.dataclass(frozen=True)
class ConstraintSolution:
    """Result of the constrained forward dynamics at one or many states.

    Attributes:
        qdd: Independent accelerations, shape ``(..., nu)``.
        ddq: Full tree accelerations, shape ``(..., nv)``.
        constraint_forces: Closure forces ``lambda`` of ``M a + h = tau + K_c^T lambda``. On the
            ``pin.constraintDynamics`` route: 3 per point and 6 per weld closure in the parent
            placement's LOCAL frame [N, N m] (``K_c`` Pinocchio's constraint Jacobian); on the
            reduced route: one per closure row in this module's row convention (world frame; the
            minimum-norm solution when rows are redundant).
        acceleration_residual: Norm of the closure acceleration ``K a + k``, shape ``(...)``.
    """

    qdd: np.ndarray
    ddq: np.ndarray
    constraint_forces: np.ndarray
    acceleration_residual: np.ndarray


def _velocity_is_linear(joint) -> list[bool]:
    """Which velocity coordinates of a joint are linear [m/s] (else angular [rad/s])."""
    name = joint.shortname()
    if "FreeFlyer" in name:
        return [True] * 3 + [False] * 3
    if "Planar" in name:
        return [True, True, False]
    if "Prismatic" in name or "Translation" in name:
        return [True] * joint.nv
    return [False] * joint.nv


def _rewrite_spin(chain_model: pin.Model, model: pin.Model, spin) -> tuple[pin.Model, np.ndarray]:
    """``model`` with ball ``spin.joint`` as three revolute joints, and the closed configuration of ``spin`` in it."""
    from .spin_joints import ball_to_revolutes, spin_joint_names, zyx_from_ball

    new = ball_to_revolutes(model, spin.joint, spin.axis, spin.rotation)
    q_old = spin.configuration
    q_new = np.zeros(new.nq)
    z_name = spin_joint_names(spin.joint)[0]
    for j in range(1, chain_model.njoints):
        a = chain_model.joints[j]
        if chain_model.names[j] == spin.joint:
            b = new.joints[new.getJointId(z_name)]  # z, y, x follow each other in q
            q_new[b.idx_q : b.idx_q + 3] = zyx_from_ball(
                q_old[a.idx_q : a.idx_q + 4], spin.axis, spin.rotation
            )
        else:
            b = new.joints[new.getJointId(chain_model.names[j])]
            q_new[b.idx_q : b.idx_q + b.nq] = q_old[a.idx_q : a.idx_q + a.nq]
    return new, q_new


class ClosedChainModel:
    """Pinocchio open tree + loop closures and couplings, reduced to independent coordinates.

    Args:
        model: The open-tree Pinocchio model (copied; closure frames are added). Its root may
            be a free-flyer.
        closures: Loop closures (point, axis, weld; links must exist in ``model``).
        actuated_joints: Names of the actuated joints (1-DoF each).
        q_reference: A full configuration near the wanted assembly branch, the Newton start
            of cold assembly (default: ``pin.neutral``).
        couplings: Joint couplings ``v_joint = ratio v_reference``.
        joint_dynamics: Springs, dampers and armature by joint name (Coulomb friction is refused).

    Methods accept one state (``x`` of shape ``(nx,)``, ``u`` of ``(nu,)``) or a batch with
    any leading dimensions and return matching leading dimensions. With no free-flyer and
    no idle joint, ``nx = nu = na`` and ``x`` are the actuated coordinates.
    """

    warm_start = True
    """Start assembly from the previous solution when close to it (subclasses with an exact
    :meth:`initial_guess` turn it off)."""

    name: str = "closed-chain"
    """Name used in messages and reports (subclasses set their own)."""

    use_kernel = True
    """Evaluate through the compiled kernel (:mod:`ppm_pin.models.kernel`) when it is available
    (same numbers as the Python path to rounding; ``PPM_PIN_KERNEL=0`` turns it off for the
    process). Set False on a class or an instance for the Python path only."""

    def __init__(
        self,
        model: pin.Model,
        closures: Sequence[LoopClosure],
        actuated_joints: Sequence[str],
        q_reference: np.ndarray | None = None,
        *,
        couplings: Sequence[JointCoupling] = (),
        joint_dynamics: Mapping[str, JointDynamics] | None = None,
    ) -> None:
        self.model = pin.Model(model)
        self.closures = tuple(closures)
        self.couplings = tuple(couplings)
        self.actuated_joints = tuple(actuated_joints)
        self._setup_root()
        self._setup_actuation()
        self.closure_set = ClosureSet(self.model, self.closures, self.couplings)
        self._setup_joint_dynamics(joint_dynamics or {})
        if not self.closure_set.n_rows and len(self._pas_v) > 6 * self._floating:
            passive = [n for n in self.model.names[1 + self._floating :] if n not in self.actuated_joints]
            raise DescriptionError(
                f"without loop closures every joint must be actuated; passive joints {passive} "
                "would be undetermined"
            )
        self.data = self.model.createData()
        self.q_reference = pin.neutral(self.model) if q_reference is None else np.array(q_reference, float)
        if self.q_reference.shape != (self.model.nq,):
            raise DescriptionError(
                f"q_reference must have shape ({self.model.nq},), got {self.q_reference.shape}"
            )
        self.constraint_models = self.closure_set.constraint_models
        self.constraint_datas = pin.StdVec_RigidConstraintData()
        for cm in self.constraint_models:
            self.constraint_datas.append(cm.createData())
        self._prox = pin.ProximalSettings(*_PROXIMAL)
        self._zero_v = np.zeros(self.model.nv)
        self.length_scale = self._length_scale()
        self._row_w = np.where(self.closure_set.row_kind == LINEAR, 1.0, self.length_scale)
        self._col_w = np.where(self._linear_v, 1.0, 1.0 / self.length_scale)
        m = self.closure_set.n_rows
        nv = self.model.nv
        # One work array [K | phi | k] (m, nv + 2): the dependent solve reads its columns in place.
        self._KB = np.zeros((m, nv + 2))
        self._K = self._KB[:, :nv]
        self._phi = self._KB[:, nv]
        self._k = self._KB[:, nv + 1]
        self._P: np.ndarray | None = None  # -K_D^+ at the current K (valid while self._P_fresh)
        self._sigma = 0.0
        self._P_fresh = False
        self._vector_space = all(
            self.model.joints[j].nq == self.model.joints[j].nv for j in range(1, self.model.njoints)
        )
        self._mobility: Mobility | None = None
        # (x, q, P or None, K) of the last assembly, for the warm start
        self._warm: tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray] | None = None
        if len(self.constraint_models):
            pin.initConstraintDynamics(self.model, self.data, self.constraint_models, self.constraint_datas)
        self._setup_work()

    # ------------------------------------------------------------------ set-up
    @classmethod
    def from_urdf_string(
        cls,
        xml: str,
        actuated_joints: Sequence[str] | None = None,
        closures: Sequence[LoopClosure] | None = None,
        q_reference: np.ndarray | None = None,
    ) -> "ClosedChainModel":
        """As :meth:`from_urdf`, from the URDF text itself."""
        model = pin.buildModelFromXML(xml)
        closures = read_loop_closures(xml) if closures is None else closures
        actuated_joints = read_actuated_joints(xml) if actuated_joints is None else actuated_joints
        return cls(model, closures, actuated_joints, q_reference=q_reference)

    @classmethod
    def from_urdf(
        cls,
        path,
        actuated_joints: Sequence[str] | None = None,
        closures: Sequence[LoopClosure] | None = None,
        q_reference: np.ndarray | None = None,
    ) -> "ClosedChainModel":
        """Load a URDF; closures from its ``<loop>`` elements and actuated joints
        from its ``<transmission>`` elements unless given explicitly."""
        path = Path(path)
        if not path.is_file():
            raise DescriptionError(f"URDF file {str(path)!r} does not exist")
        model = pin.buildModelFromUrdf(str(path))
        if closures is None:
            closures = read_loop_closures(path)
        if actuated_joints is None:
            actuated_joints = read_actuated_joints(path)
        return cls(model, closures, actuated_joints, q_reference=q_reference)

    @classmethod
    def from_description(
        cls, desc, actuated: Sequence[str] | None = None, q_reference: np.ndarray | None = None
    ) -> "ClosedChainModel":
        """Build the model of a :class:`~ppm_pin.description.mechanism.MechanismDescription`.

        Args:
            desc: What a reader produced (tree, closures, couplings, actuation, joint dynamics).
            actuated: Actuated joints; default: the file's (``desc.actuated_joints``, else its
                ``independent_joints``). One of them must name at least one joint.
            q_reference: A full configuration near the wanted branch; default the file's, else
                the neutral pose.

        The start pose is often unclosed or singular (a file's zero pose): the model closes
        it by minimising the residual over every joint but the root (damped Newton,
        minimum-norm steps, so the closed pose stays near the file's), checks the closure
        Jacobian there and, if that pose is singular, at closed poses near seeded
        perturbations of it, and keeps the nearest nonsingular one as its reference
        (:meth:`reference_coordinates`; :attr:`reference_report` says which and how far).
        """
        if actuated is None:
            actuated = desc.actuated_joints if desc.actuated_joints is not None else desc.independent_joints
        if not actuated:
            raise DescriptionError(
                f"{desc.source or 'the description'} declares no actuated joints; give them with "
                f"actuated=[...] (joints: {list(desc.model.names)[1:]})"
            )
        from .spin_joints import SpinJoint

        q0 = q_reference if q_reference is not None else desc.q_reference
        model = desc.model
        rewritten: list[SpinJoint] = []
        dynamics = dict(desc.joint_dynamics)
        while True:
            chain = cls(
                model,
                desc.closures,
                actuated,
                q_reference=q0,
                couplings=desc.couplings,
                joint_dynamics=dynamics,
            )
            try:
                chain.close_reference()
            except IdleSpinError as spin:
                if spin.joint in [r.name for r in rewritten]:  # pragma: no cover - it has no ball left
                    raise
                model, q0 = _rewrite_spin(chain.model, model, spin)
                rewritten.append(SpinJoint(spin.joint, spin.axis, spin.rotation))
                dynamics = {
                    **{k: v for k, v in dynamics.items() if k != spin.joint},
                    **(
                        {n: dynamics[spin.joint] for n in rewritten[-1].joints}
                        if spin.joint in dynamics
                        else {}
                    ),
                }
                _log.info(
                    "ball joint %r: idle spin about %s, rewritten as three revolute joints",
                    spin.joint,
                    spin.axis,
                )
                continue
            chain.spin_joints = tuple(rewritten)
            return chain

    def _setup_root(self) -> None:
        model = self.model
        self._floating = int(model.njoints > 1 and "FreeFlyer" in model.joints[1].shortname())
        self.floating_base = model.names[1] if self._floating else None
        for j in range(1 + self._floating, model.njoints):
            if "FreeFlyer" in model.joints[j].shortname():
                raise DescriptionError(
                    f"joint {model.names[j]!r} is a free-flyer below the root; only the root may float"
                )
        self._linear_v = np.zeros(model.nv, dtype=bool)
        for j in range(1, model.njoints):
            joint = model.joints[j]
            self._linear_v[joint.idx_v : joint.idx_v + joint.nv] = _velocity_is_linear(joint)

    def _setup_actuation(self) -> None:
        names = list(self.model.names)
        if not self.actuated_joints:
            raise DescriptionError("at least one actuated joint is needed")
        act_v: list[int] = []
        self._act_q: list[int] = []
        self._act_kind: list[str] = []
        for name in self.actuated_joints:
            if name not in names:
                raise DescriptionError(f"actuated joint {name!r} is not in the model; joints are {names[1:]}")
            if name == self.floating_base:
                raise DescriptionError(
                    f"actuated joint {name!r} is the free-flyer root; it cannot be actuated"
                )
            joint = self.model.joints[self.model.getJointId(name)]
            if joint.nv != 1 or joint.nq not in (1, 2):
                raise DescriptionError(
                    f"actuated joint {name!r} ({joint.shortname()}) must have one degree of freedom"
                )
            act_v.append(joint.idx_v)
            self._act_q.append(joint.idx_q)
            self._act_kind.append("unbounded" if joint.nq == 2 else "scalar")
        if len(set(self.actuated_joints)) != len(self.actuated_joints):
            raise DescriptionError(f"actuated joints {list(self.actuated_joints)} name a joint twice")
        self._act_v = np.array(act_v, dtype=int)
        self._pas_v = np.array([i for i in range(self.model.nv) if i not in set(self._act_v)], dtype=int)
        # Until the mobility analysis runs, the independent coordinates are root + actuated.
        self._set_independent([], mobility_known=False)

    def _set_independent(self, idle: list[str], mobility_known: bool = True) -> None:
        model = self.model
        root = [str(self.floating_base)] if self._floating else []  # set whenever the base floats
        joints: list[str] = root + list(self.actuated_joints) + idle
        self.independent_joints = tuple(joints)
        self.idle_joints = tuple(idle)
        ind_v: list[int] = []
        kinds: list[str] = []
        iq: list[int] = []
        for name in joints:
            joint = model.joints[model.getJointId(name)]
            ind_v += range(joint.idx_v, joint.idx_v + joint.nv)
            kinds.append(
                "free" if name == self.floating_base else ("unbounded" if joint.nq == 2 else "scalar")
            )
            iq.append(joint.idx_q)
        self._ind_v = np.array(ind_v, dtype=int)
        self._ind_kind = kinds
        self._ind_q = iq
        self._dep_v = np.array([i for i in range(model.nv) if i not in set(ind_v)], dtype=int)
        self.nu = len(ind_v)
        self.nx = self.nu + (1 if self._floating else 0)
        # Scale of a change of x for the warm start: angles as they are, lengths over L.
        scale = []
        for name, kind in zip(joints, kinds):
            joint = model.joints[model.getJointId(name)]
            if kind == "free":
                scale += [1.0] * 7
            else:
                scale.append(
                    1.0 if not _velocity_is_linear(joint)[0] else 1.0 / getattr(self, "length_scale", 1.0)
                )
        self._x_scale = np.array(scale)
        self._v_scale = np.where(self._linear_v, 1.0 / getattr(self, "length_scale", 1.0), 1.0)
        self._mobility_known = mobility_known
        # x entries of the scalar independent joints and their velocity indices (warm-start predictor).
        xi, vi, k = [], [], 0
        for name, kind in zip(joints, kinds):
            if kind == "free":
                k += 7
                continue
            xi.append(k)
            vi.append(model.joints[model.getJointId(name)].idx_v)
            k += 1
        self._x_scalar = np.array(xi, dtype=int)
        self._v_scalar = np.array(vi, dtype=int)
        if hasattr(self, "_KB"):
            self._setup_work()

    def _setup_work(self) -> None:
        """Preallocated work arrays and maps of the per-state hot path (for the current ``u``)."""
        nv, m, nu = self.model.nv, self.closure_set.n_rows, self.nu
        dep = self._dep_v
        nd = len(dep)
        # A~ = W_r K_D W_c and the map of A~^+ back to -K_D^+ (the weighted least-squares solution).
        self._Pw = -(self._col_w[dep][:, None] * self._row_w[None, :])
        self._eye_m = np.eye(m, order="F")
        # A = W_r K_D W_c of the dependent solve, filled in place by one product K @ sel_w.
        self._A = np.zeros((m, nd), order="F")
        self._sel_w = np.zeros((nv, nd))
        self._sel_w[dep, np.arange(nd)] = self._col_w[dep]
        self._row_scaled = not bool(np.all(self._row_w == 1.0))
        self._lwork: tuple[int, int] | None = None  # dgelsd's work sizes, at the first solve (scipy is lazy)
        self._Ss = np.zeros((nv, nu + 1))  # [S | s]: identity rows at u, S_D and s_D filled per state
        self._Ss[self._ind_v, np.arange(nu)] = 1.0
        self._S_view = self._Ss[:, :nu]
        self._s_view = self._Ss[:, nu]
        self._dv = np.zeros(nv)
        self._dv_predict = np.zeros(nv)
        self._E = np.zeros((nv, m))  # E of the derivatives: rows of P at the dependent coordinates
        self._tau_work = np.zeros(nv)  # tree forces of the forward dynamics: F on the u entries, 0 elsewhere
        self._triu_nv = np.triu(np.ones((nv, nv)))  # masks that symmetrise Pinocchio's upper-triangular M
        self._striu_nv = np.triu(np.ones((nv, nv)), 1)
        self._sel_i = np.zeros((nv, nu))  # K_I = K @ sel_i (one product, no fancy-index copy)
        self._sel_i[self._ind_v, np.arange(nu)] = 1.0
        self._P_fresh = False

    def _setup_joint_dynamics(self, dynamics: Mapping[str, JointDynamics]) -> None:
        model = self.model
        self._springs: list[tuple[int, int, bool, float, float, float]] = []
        self.joint_dynamics = dict(dynamics)
        for name, jd in dynamics.items():
            if name not in list(model.names):
                raise DescriptionError(
                    f"joint dynamics given for joint {name!r}, which is not in the model; joints are "
                    f"{list(model.names)[1:]}"
                )
            joint = model.joints[model.getJointId(name)]
            if jd.friction:
                raise DescriptionError(
                    f"joint {name!r}: Coulomb friction {jd.friction!r} is not supported (a set-valued force "
                    "that the smooth reduced dynamics cannot carry); set it to 0 or model it in the controller"
                )
            if (jd.stiffness or jd.damping) and (joint.nv != 1 or joint.nq not in (1, 2)):
                raise DescriptionError(
                    f"joint {name!r} ({joint.shortname()}): springs and dampers are supported on 1-DoF joints only"
                )
            if jd.armature:
                model.armature[joint.idx_v : joint.idx_v + joint.nv] = jd.armature
            if jd.stiffness or jd.damping:
                self._springs.append(
                    (joint.idx_v, joint.idx_q, joint.nq == 2, jd.stiffness, jd.damping, jd.springref)
                )

    def _length_scale(self) -> float:
        """Largest joint or closure-frame offset from its parent joint [m] (1 m if all are zero)."""
        model = self.model
        lengths = [np.linalg.norm(model.jointPlacements[j].translation) for j in range(1, model.njoints)]
        lengths += [np.linalg.norm(model.frames[f].placement.translation) for f in self.closure_set.frames]
        scale = max(lengths, default=0.0)
        return float(scale) if scale > 1e-9 else 1.0

    # ------------------------------------------------------------- properties
    @property
    def na(self) -> int:
        """Number of actuated coordinates."""
        return len(self.actuated_joints)

    @property
    def proximal_settings(self) -> pin.ProximalSettings:
        """The ``pin.ProximalSettings`` every ``constraintDynamics`` call of this model uses."""
        return self._prox

    @property
    def uses_constraint_dynamics(self) -> bool:
        """True when forward dynamics goes through ``pin.constraintDynamics`` (no axis closure, no coupling)."""
        return self.closure_set.expressible

    @property
    def actuated_velocity_indices(self) -> np.ndarray:
        """Indices of the actuated coordinates in the tree velocity vector ``v`` (read-only copy)."""
        out = self._act_v.copy()
        out.flags.writeable = False
        return out

    @property
    def passive_velocity_indices(self) -> np.ndarray:
        """Indices of the non-actuated coordinates in the tree velocity ``v`` (read-only copy)."""
        out = self._pas_v.copy()
        out.flags.writeable = False
        return out

    @property
    def independent_velocity_indices(self) -> np.ndarray:
        """Indices of the independent coordinates ``u`` in ``v`` (root, actuated, idle; read-only copy)."""
        self._ensure_mobility()
        out = self._ind_v.copy()
        out.flags.writeable = False
        return out

    @property
    def mobility(self) -> Mobility:
        """The mobility analysis (computed once, at the closed reference configuration)."""
        self._ensure_mobility()
        assert self._mobility is not None
        return self._mobility

    # ------------------------------------------------------- kinematics core
    def _closure(self, q: np.ndarray) -> float:
        """Fill ``self._phi``, ``self._K`` at ``q``; return the scaled residual norm [m]."""
        pin.computeJointJacobians(self.model, self.data, q)
        self.closure_set.residual_and_jacobian(self.model, self.data, q, self._K, self._phi)
        self._P_fresh = False
        w = self._phi * self._row_w
        return math.sqrt(float(w @ w))

    def _closure_terms(self, q: np.ndarray, v: np.ndarray | None = None):
        """Copies of residual ``phi``, Jacobian ``K`` and, with ``v``, drift ``k`` at ``q``."""
        self._closure(q)
        if v is None:
            return self._phi.copy(), self._K.copy(), None
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        self.closure_set.drift(self.model, self.data, self._k)
        return self._phi.copy(), self._K.copy(), self._k.copy()

    def _weighted(self, cols: np.ndarray) -> np.ndarray:
        return (self._K[:, cols] * self._row_w[:, None]) * self._col_w[cols]

    def _dependent_solve(self) -> None:
        """``self._P = -K_D^+`` (nd, m) and ``self._sigma`` at the current ``K``, from one LAPACK call.

        ``K_D^+ = W_c A^+ W_r`` is the weighted least-squares solution operator of ``K_D y = b``
        (exact for consistent rows, redundant rows allowed), ``A = W_r K_D W_c`` the dimensionless
        block (:mod:`ppm_pin.models.mobility`); ``dgelsd`` (SVD-based least squares, right-hand side
        the identity) returns ``A^+`` together with the singular values of ``A``, so ``self._sigma``
        is the exact smallest singular value, not an estimate. ``self._P`` is ``None`` when ``A``
        has lost rank. The same ``P`` gives the Newton step ``P phi``, the velocity map ``S_D = P K_I``
        and the drift ``s_D = P k``.
        """
        nd = len(self._dep_v)
        self._P_fresh = True
        if not nd:
            self._P, self._sigma = np.zeros((0, self.closure_set.n_rows)), math.inf
            return
        A = self._A
        np.matmul(self._K, self._sel_w, out=A)  # K_D W_c, in place, Fortran order for LAPACK
        if self._row_scaled:
            A *= self._row_w[:, None]
        if self._lwork is None:
            lwork, liwork, _ = _lapack.dgelsd_lwork(*A.shape, A.shape[0])
            self._lwork = (int(lwork), int(liwork))
        x, sv, rank, info = _lapack.dgelsd(A, self._eye_m, *self._lwork, overwrite_a=1)
        sigma = float(sv[nd - 1])
        if info != 0 or rank < nd or not sigma > 0.0:
            self._P, self._sigma = None, sigma if math.isfinite(sigma) else 0.0
            return
        self._P, self._sigma = x[:nd] * self._Pw, sigma

    def _exact_sigma(self, cols: np.ndarray) -> float:
        if not len(cols):
            return math.inf
        sv = np.linalg.svd(self._weighted(cols), compute_uv=False)
        return float(sv[-1]) if len(sv) == len(cols) else 0.0

    def _dependent_map(self, where) -> np.ndarray:
        """``P`` for the dependent columns at the current ``self._K``; raises at singularities."""
        if not self._P_fresh:
            self._dependent_solve()
        P = self._P
        if P is None or self._sigma < SINGULARITY_TOLERANCE:
            raise SingularConfigurationError(
                f"{where()}: singular configuration, the closures do not determine the dependent joints "
                f"{self._dependent_names()} (smallest singular value of the scaled closure Jacobian "
                f"{self._sigma:.3e} < {SINGULARITY_TOLERANCE:g})"
            )
        return P

    def _dependent_names(self) -> list[str]:
        names = []
        for i in self._dep_v:
            name = self.model.names[self._joint_of_v(int(i))]
            if name not in names:
                names.append(name)
        return names

    def _joint_of_v(self, i: int) -> int:
        for j in range(1, self.model.njoints):
            joint = self.model.joints[j]
            if joint.idx_v <= i < joint.idx_v + joint.nv:
                return j
        raise IndexError(i)  # pragma: no cover

    # ------------------------------------------------ independent configuration
    def _set_x(self, q: np.ndarray, x: np.ndarray) -> None:
        """Write the independent configuration ``x`` into the tree configuration ``q``."""
        k = 0
        for kind, iq in zip(self._ind_kind, self._ind_q):
            if kind == "free":
                quat = x[k + 3 : k + 7]
                norm = math.sqrt(float(quat @ quat))
                if abs(norm - 1.0) > _QUATERNION_ATOL:
                    raise InputShapeError(
                        f"the root orientation x[3:7] = {quat.tolist()} must be a unit quaternion (x, y, z, w); "
                        f"its norm is {norm:.9g}"
                    )
                q[iq : iq + 3] = x[k : k + 3]
                q[iq + 3 : iq + 7] = quat / norm
                k += 7
            elif kind == "scalar":
                q[iq] = x[k]
                k += 1
            else:
                q[iq], q[iq + 1] = math.cos(x[k]), math.sin(x[k])
                k += 1

    def _set_actuated(self, q: np.ndarray, qa: np.ndarray) -> None:
        """Write the actuated coordinates (legacy hook; :meth:`_set_x` writes all independent ones)."""
        for i, (iq, kind) in enumerate(zip(self._act_q, self._act_kind)):
            if kind == "scalar":
                q[iq] = qa[i]
            else:
                q[iq], q[iq + 1] = np.cos(qa[i]), np.sin(qa[i])

    def _x_of(self, q: np.ndarray) -> np.ndarray:
        x = np.empty(self.nx)
        k = 0
        for kind, iq in zip(self._ind_kind, self._ind_q):
            if kind == "free":
                x[k : k + 7] = q[iq : iq + 7]
                k += 7
            else:
                x[k] = joint_scalar(q, iq, kind == "unbounded")
                k += 1
        return x

    def initial_guess(self, x: np.ndarray) -> np.ndarray:
        """Cold Newton start for assembly: ``q_reference`` with the independent coordinates ``x`` set.

        Subclasses that know their mechanism may return a better guess (it only
        selects the assembly branch and saves iterations; the closure is always
        solved and checked here).
        """
        q = self.q_reference.copy()
        self._set_x(q, x)
        return q

    # ------------------------------------------------------------ assembly
    def _integrate_q(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """``q`` moved by the tangent step ``dv`` (a plain sum when every joint is a vector space)."""
        return q + dv if self._vector_space else pin.integrate(self.model, q, dv)

    def _newton(self, q: np.ndarray) -> tuple[np.ndarray, bool]:
        """Newton on the dependent coordinates with backtracking.

        Leaves ``self._K`` at the returned ``q`` and, on success, ``self._P``/``self._sigma`` of
        that ``K`` (the factorisation of the last iterate serves the velocity map too).
        """
        dv = self._dv
        dep = self._dep_v
        r = self._closure(q)
        for _ in range(_MAX_NEWTON_STEPS):
            self._dependent_solve()
            if r < ASSEMBLY_TOLERANCE:
                return q, True
            if self._P is None:
                return q, False
            dv[dep] = self._P @ self._phi
            step = 1.0
            for _ in range(8):
                trial = self._integrate_q(q, dv if step == 1.0 else step * dv)
                r_trial = self._closure(trial)
                if r_trial < r or r_trial < ASSEMBLY_TOLERANCE:
                    break
                step *= 0.5
            else:
                self._closure(q)
                return q, False
            q, r = trial, r_trial
        return q, r < 10 * ASSEMBLY_TOLERANCE

    def _levenberg_marquardt(self, q: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, float]:
        """Damped Newton on ``cols``, minimum-norm steps (for underdetermined or redundant rows)."""
        dv = np.zeros(self.model.nv)
        r = self._closure(q)
        lam = 1e-3
        for _ in range(_MAX_LM_STEPS):
            if r < ASSEMBLY_TOLERANCE:
                break
            A = self._weighted(cols)
            U, sv, Vt = np.linalg.svd(A, full_matrices=False)
            b = U.T @ (self._phi * self._row_w)
            accepted = False
            for _ in range(12):
                damp = lam * (sv[0] ** 2 if sv.size else 1.0)
                step = -(Vt.T @ (sv / (sv**2 + damp) * b))
                dv[cols] = step * self._col_w[cols]
                trial = pin.integrate(self.model, q, dv)
                r_trial = self._closure(trial)
                if r_trial < r:
                    accepted = True
                    break
                lam *= 10.0
            if not accepted:
                self._closure(q)
                break
            q, r = trial, r_trial
            lam = max(lam / 10.0, 1e-15)
        return q, r

    def _start(self, x: np.ndarray, q_start: np.ndarray | None, predict: bool = True) -> np.ndarray:
        """Newton start: ``q_start``, else the warm start (with the first-order predictor when
        ``predict`` and the predicted step stays within :data:`WARM_START_RADIUS`), else
        :meth:`initial_guess`. ``self._predicted`` says whether the predictor moved it."""
        self._predicted = False
        if q_start is not None:
            q = np.array(q_start, dtype=float)
            self._set_x(q, x)
            return q
        if self.warm_start and self._warm is not None:
            x_prev, q_prev, P_prev, K_prev = self._warm
            dx = x - x_prev
            if _absmax(dx * self._x_scale) <= WARM_START_RADIUS:
                q = q_prev.copy()
                self._set_x(q, x)
                if predict and P_prev is not None and len(self._x_scalar):
                    # First-order predictor along the closed set: dq_D = S_D dx = P K_I dx. Near a
                    # singularity S_D is large and the prediction is not trusted.
                    dv = self._dv_predict  # zero outside the dependent entries
                    dv[self._dep_v] = P_prev @ (K_prev[:, self._v_scalar] @ dx[self._x_scalar])
                    if _absmax(dv * self._v_scale) <= WARM_START_RADIUS:
                        q = self._integrate_q(q, dv)
                        self._predicted = True
                return q
        return self.initial_guess(x)

    def _assemble_core(self, x: np.ndarray, q_start: np.ndarray | None = None) -> np.ndarray:
        """Closed tree configuration at ``x``; ``self._K`` holds its closure Jacobian on return."""
        self._ensure_mobility()
        if self._warm_in_kernel:
            self._kernel_pull_warm()
        q = self._start(x, q_start)
        if not self.closure_set.n_rows:
            self._closure(q)
            return q
        q, ok = self._newton(q)
        if not ok and self._predicted:  # retry from the previous solution itself
            q, ok = self._newton(self._start(x, q_start, predict=False))
        if not ok:
            q, r = self._levenberg_marquardt(self._start(x, q_start, predict=False), self._dep_v)
            if r >= 10 * ASSEMBLY_TOLERANCE:
                raise AssemblyError(
                    f"assemble({self._x_name()}={x.tolist()}): closure did not converge (residual {r:.3e} m after "
                    f"{_MAX_NEWTON_STEPS} Newton and {_MAX_LM_STEPS} damped Newton steps); the loop cannot close "
                    "at this state"
                )
        if self.warm_start:
            self._warm = (x.copy(), q.copy(), self._P if self._P_fresh else None, self._K.copy())
        return q

    def _x_name(self) -> str:
        return "q_a" if self.nx == self.na else "x"

    def reset_warm_start(self) -> None:
        """Forget the last assembled state: the next call starts from :meth:`initial_guess`."""
        self._warm = None
        self._warm_in_kernel = False
        handle = self.__dict__.get("_kernel")
        if handle:
            handle.reset_warm()

    # ------------------------------------------------------------ mobility
    def _ensure_mobility(self) -> None:
        if self._mobility is None:
            self._mobility = self._analyse(self.q_reference)

    def _close_all(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        cols = np.arange(6 * self._floating, self.model.nv)
        return self._levenberg_marquardt(q.copy(), cols)

    def _analyse(self, q0: np.ndarray, probes: bool = True) -> Mobility:
        """Mobility at a closed configuration near ``q0`` (generic rank over nearby closed poses).

        ``q0`` is closed by damped Newton on every joint but the root (:meth:`_close_all`). If
        that pose is nonsingular and of the generic rank it is kept (the usual case); else a
        deterministic search (:meth:`_search_reference`) starts from probes along each tree DoF
        and keeps the nearest closed nonsingular pose. This covers a start pose that is singular
        in a way minimisation cannot leave: a straight five-bar or four-bar, whose residual
        gradient ``K^T phi`` is zero (every joint moves the gap perpendicular to it).
        """
        model = self.model
        where = "mobility analysis"
        self._reference_search = "the start pose closed by damped Newton"
        if not self.closure_set.n_rows:
            return self._finish_mobility(q0, 0, np.zeros(0))
        q, r = self._close_all(q0)
        closed = r < 10 * ASSEMBLY_TOLERANCE
        candidates = [q] if closed else []
        ranks = [numerical_rank(self._weighted(np.arange(model.nv)))[0]] if closed else []
        if probes and closed:
            rng = np.random.default_rng(_SEED)
            for _ in range(_REFERENCE_PROBES):
                dv = rng.uniform(-0.05, 0.05, model.nv) * np.where(self._linear_v, self.length_scale, 1.0)
                dv[: 6 * self._floating] = 0.0
                qp, rp = self._close_all(pin.integrate(model, q, dv))
                if rp < 10 * ASSEMBLY_TOLERANCE:
                    candidates.append(qp)
                    ranks.append(numerical_rank(self._weighted(np.arange(model.nv)))[0])
        generic = max(ranks, default=0)
        if closed and ranks[0] == generic and self._passive_sigma(q, generic) >= SINGULARITY_TOLERANCE:
            rank, sv = numerical_rank(self._weighted(np.arange(model.nv)))
            return self._finish_mobility(q, rank, sv)
        found = self._search_reference(q0, generic) if probes else None
        if found is None:
            if not closed:
                raise AssemblyError(
                    f"{where}: the loops cannot close near the reference configuration (residual {r:.3e} m "
                    f"after {_MAX_LM_STEPS} damped Newton steps, nor from {_SEARCH_PROBES_PER_DOF} probes "
                    "along each joint); check the closure placements, or give q_reference near a closed pose"
                )
            q = candidates[ranks.index(generic)]  # singular everywhere tried: _finish_mobility says so
        else:
            q = found
        self._closure(q)
        rank, sv = numerical_rank(self._weighted(np.arange(model.nv)))
        return self._finish_mobility(q, rank, sv)

    def _passive_sigma(self, q: np.ndarray, rank: int) -> float:
        """The ``rank``-th singular value of the scaled closure Jacobian's passive columns at ``q``.

        Zero when the closures do not determine the passive joints to that rank: the test of a
        nonsingular closed pose used by the reference search (with no idle joint it is exactly the
        smallest singular value :data:`SINGULARITY_TOLERANCE` bounds)."""
        if rank == 0:
            return math.inf
        self._closure(q)
        passive = np.array([i for i in self._pas_v if i >= 6 * self._floating], dtype=int)
        sv = np.linalg.svd(self._weighted(passive), compute_uv=False) if len(passive) else np.zeros(0)
        return float(sv[rank - 1]) if len(sv) >= rank else 0.0

    def _search_reference(self, q0: np.ndarray, generic: int) -> np.ndarray | None:
        """The nearest closed, nonsingular configuration to ``q0`` among deterministic probes.

        Probes: ``q0`` moved along one tree DoF (not the root's) by ``+-a`` for each amplitude
        ``a`` of :data:`_SEARCH_AMPLITUDES` [rad; times the length scale for a length], smallest
        first, each closed by damped Newton (:meth:`_close_all`). At the first amplitude that
        gives any closed pose whose passive closure Jacobian has the generic rank (the largest
        seen, at least ``generic``) with its singular value above :data:`SINGULARITY_TOLERANCE`,
        the pose nearest to ``q0`` (tangent-space norm, lengths over the length scale) is kept; of
        poses equally near (mirror images, e.g. a five-bar's apex up or down) the first probe's.
        Sets ``self._reference_search`` to what was chosen. ``None`` if no probe qualifies.
        """
        model = self.model
        tree = [i for i in range(6 * self._floating, model.nv)]
        scale = np.where(self._linear_v, self.length_scale, 1.0)
        tried = closed = 0
        for amplitude in _SEARCH_AMPLITUDES:
            found: list[tuple[float, str, np.ndarray, int]] = []
            for i in tree:
                for sign in (1.0, -1.0):
                    dv = np.zeros(model.nv)
                    dv[i] = sign * amplitude * scale[i]
                    tried += 1
                    qp, rp = self._close_all(pin.integrate(model, q0, dv))
                    if rp >= 10 * ASSEMBLY_TOLERANCE:
                        continue
                    closed += 1
                    rank = numerical_rank(self._weighted(np.arange(model.nv)))[0]
                    name = (
                        f"{model.names[self._joint_of_v(i)]}[{i - model.joints[self._joint_of_v(i)].idx_v}]"
                    )
                    probe = f"{name} {sign * amplitude:+g}"
                    found.append(
                        (float(np.linalg.norm(pin.difference(model, q0, qp) / scale)), probe, qp, rank)
                    )
            best = max((f[3] for f in found), default=0)
            good = [
                f
                for f in found
                if f[3] >= max(best, generic) and self._passive_sigma(f[2], f[3]) >= SINGULARITY_TOLERANCE
            ]
            if good:
                distance, probe, q, _ = min(
                    good, key=lambda f: round(f[0], 6)
                )  # ties: first probe (mirror poses)
                self._reference_search = (
                    f"the start pose is unclosed or singular; nearest closed nonsingular pose of {len(good)} "
                    f"found from probes along each joint at {amplitude:g} rad (or {amplitude:g} length scales), "
                    f"{closed} of {tried} probes closed: from probe {probe}, {distance:.3g} away"
                )
                _log.debug("reference search: %s", self._reference_search)
                return q
        return None

    def _finish_mobility(self, q: np.ndarray, rank: int, sv: np.ndarray) -> Mobility:
        model = self.model
        nv = model.nv
        root = list(range(6)) if self._floating else []
        act = [int(i) for i in self._act_v]
        passive = [i for i in range(nv) if i not in set(root) | set(act)]
        m = self.closure_set.n_rows
        if m:
            self._closure(q)
            Kt = self._weighted(np.arange(nv))
            rank_p = numerical_rank(Kt[:, passive])[0] if passive else 0
            if rank_p < rank:
                raise AssemblyError(
                    f"velocity map at {self._x_name()}={self._x_of(q).tolist()}: the closures do not determine "
                    f"the passive joints (rank {rank_p} < {len(passive)} passive DoF) and constrain the "
                    f"actuated joints {list(self.actuated_joints)} (closure rank {rank}): the actuated joints "
                    "are not independent coordinates; choose others"
                )
            multi: list[int] = []
            single: list[int] = []
            for i in passive:
                joint = model.joints[self._joint_of_v(i)]
                (single if joint.nv == 1 and joint.nq in (1, 2) else multi).append(i)
            if multi and numerical_rank(Kt[:, multi])[0] < len(multi):
                self._refuse_free_multi(q, Kt, multi)
            n_idle = len(passive) - rank
            idle_cols = select_idle(Kt, multi, single, n_idle)
        else:
            idle_cols = []
        idle = []
        for i in idle_cols:
            name = model.names[self._joint_of_v(i)]
            idle.append(name)
        self._set_independent(idle)
        if m:
            self._closure(q)
            sigma = self._exact_sigma(self._dep_v)
            if sigma < SINGULARITY_TOLERANCE:
                raise SingularConfigurationError(
                    f"mobility analysis: the closed reference configuration is singular (smallest singular "
                    f"value of the scaled closure Jacobian {sigma:.3e} < {SINGULARITY_TOLERANCE:g}); give "
                    "q_reference on the wanted branch"
                )
        if idle:
            _log.info("idle degrees of freedom (unactuated independent coordinates): %s", idle)
        dependent = []
        for i in self._dep_v:
            name = model.names[self._joint_of_v(int(i))]
            if name not in dependent:
                dependent.append(name)
        return Mobility(
            tree_dof=nv,
            closure_equations=m,
            rank=rank,
            redundant_equations=m - rank,
            mobility=nv - rank,
            independent_joints=self.independent_joints,
            independent_velocity_indices=tuple(int(i) for i in self._ind_v),
            actuated_joints=self.actuated_joints,
            idle_joints=self.idle_joints,
            floating_base=self.floating_base,
            dependent_joints=tuple(dependent),
            singular_values=sv,
            configuration=q.copy(),
        )

    def _refuse_free_multi(self, q: np.ndarray, Kt: np.ndarray, multi: list[int]) -> None:
        """The closures leave a motion inside multi-DoF joints free: an idle ball spin, or refused.

        A ball joint (``JointModelSpherical``) whose own columns of the scaled closure Jacobian
        have a one-dimensional null space ``w`` spins freely about ``a = w / |w|`` (its velocity is
        the angular velocity in the child frame). If ``a`` is the same at a second closed pose
        nearby (a rod's own axis is), :class:`~ppm_pin.errors.IdleSpinError` is raised for
        :meth:`from_description` to rewrite the joint.

        **Shared by several balls.** A rod whose ball joints at both ends are tree joints (its far
        end's child held by a closure) spins about its axis only if the far ball turns back by the
        same angle: the free motion ``w`` is one null vector of the balls' columns together, and no
        ball is free alone. Then the first ball (in tree order) whose part ``w_j`` of ``w`` points
        along the same child-frame axis at both closed poses carries the spin: it is raised as an
        :class:`~ppm_pin.errors.IdleSpinError` and rewritten with that axis last. Its last revolute
        joint then moves along the free motion with the other balls absorbing it, so the mobility
        analysis makes it the idle coordinate and the other balls' motion dependent (their columns
        alone have full rank). If no involved ball turns about an axis constant in its own child
        frame, no rewriting of one ball makes the spin a tree coordinate, and the motion is refused,
        saying so. Any other free motion is refused.
        """
        model = self.model
        joints = sorted({self._joint_of_v(i) for i in multi})
        names = [model.names[j] for j in joints]
        deficit = len(multi) - numerical_rank(Kt[:, multi])[0]
        spins = []
        for j in joints:
            joint = model.joints[j]
            cols = np.arange(joint.idx_v, joint.idx_v + joint.nv)
            _, sv, Vt = np.linalg.svd(Kt[:, cols])
            n_free = joint.nv - int(np.sum(sv > RANK_RTOL * max(sv[0], 1e-300)))
            if n_free:
                spins.append((j, n_free, Vt[-1]))
        fits = (
            len(spins) == 1
            and spins[0][1] == 1
            and deficit == 1
            and model.joints[spins[0][0]].shortname() == "JointModelSpherical"
        )
        if fits:
            j, _, w = spins[0]
            joint = model.joints[j]
            cols = np.arange(joint.idx_v, joint.idx_v + joint.nv)
            K2 = self._second_closed_jacobian(q)
            constant = K2 is not None and self._same_axis(w, np.linalg.svd(K2[:, cols])[2][-1])
            if constant:
                self._raise_spin(q, j, w, "")
        if not spins and deficit == 1:
            self._shared_spin(q, Kt, multi, joints)
        raise DescriptionError(
            f"the closures leave a motion inside the multi-DoF joint(s) {names} free (closure rank "
            f"{len(multi) - deficit} < {len(multi)} of their coordinates) that is not the spin of one ball "
            "joint about a constant axis of its child body; split the joint into 1-DoF joints"
        )

    def _second_closed_jacobian(self, q: np.ndarray) -> np.ndarray | None:
        """The scaled closure Jacobian at a second closed pose near ``q`` (seeded), or None if it does not close.

        Leaves the closure terms at ``q``."""
        model = self.model
        rng = np.random.default_rng(_SEED + 1)
        dv = rng.uniform(-0.1, 0.1, model.nv) * np.where(self._linear_v, self.length_scale, 1.0)
        dv[: 6 * self._floating] = 0.0
        _, r2 = self._close_all(pin.integrate(model, q, dv))
        K2 = self._weighted(np.arange(model.nv)) if r2 < 10 * ASSEMBLY_TOLERANCE else None
        self._closure(q)
        return K2

    @staticmethod
    def _same_axis(w1: np.ndarray, w2: np.ndarray) -> bool:
        a1, a2 = w1 / np.linalg.norm(w1), w2 / np.linalg.norm(w2)
        return float(np.linalg.norm(np.cross(a1, a2))) < _SPIN_AXIS_TOLERANCE

    def _raise_spin(self, q: np.ndarray, j: int, w: np.ndarray, shared: str) -> None:
        model = self.model
        joint = model.joints[j]
        name = model.names[j]
        axis = w / np.linalg.norm(w)
        axis = axis if axis[int(np.argmax(np.abs(axis)))] > 0 else -axis
        quat = q[joint.idx_q : joint.idx_q + 4]
        rotation = pin.Quaternion(quat).normalized().toRotationMatrix()
        raise IdleSpinError(
            f"the closures leave ball joint {name!r} free to spin about its child-frame axis "
            f"{np.round(axis, 9).tolist()}{shared}: an idle degree of freedom inside a 3-DoF joint; "
            "ClosedChainModel.from_description (ppm_pin.load) rewrites it as three revolute joints, the last "
            "of which is that spin (ppm_pin.models.spin_joints)",
            name,
            axis,
            rotation,
            q.copy(),
        )

    def _shared_spin(self, q: np.ndarray, Kt: np.ndarray, multi: list[int], joints: list[int]) -> None:
        """Raise :class:`IdleSpinError` for the ball carrying a spin shared by several balls, if one does.

        Returns (for the caller's refusal) when the free motion involves a joint that is not a ball;
        raises :class:`DescriptionError` saying why when no involved ball turns about a constant
        axis of its child frame (see :meth:`_refuse_free_multi`).
        """
        model = self.model
        cols = {
            j: np.arange(model.joints[j].idx_v, model.joints[j].idx_v + model.joints[j].nv) for j in joints
        }
        position = {int(c): k for k, c in enumerate(multi)}

        def parts(K: np.ndarray) -> dict[int, np.ndarray]:
            w = np.linalg.svd(K[:, multi])[2][-1]
            out = {j: w[[position[int(c)] for c in cols[j]]] for j in joints}
            return {j: v for j, v in out.items() if np.linalg.norm(v) > 1e-6}

        w1 = parts(Kt)
        if len(w1) < 2 or any(model.joints[j].shortname() != "JointModelSpherical" for j in w1):
            return
        balls = [model.names[j] for j in w1]
        K2 = self._second_closed_jacobian(q)
        w2 = parts(K2) if K2 is not None else {}
        for j, w in w1.items():
            if j in w2 and self._same_axis(w, w2[j]):
                others = [n for n in balls if n != model.names[j]]
                self._raise_spin(
                    q,
                    j,
                    w,
                    f", the other ball joint(s) {others} turning with it (a spin shared by {balls}; once "
                    f"{model.names[j]!r} is rewritten, their motion is dependent)",
                )
        raise DescriptionError(
            f"the closures leave one motion shared by the ball joints {balls} free (closure rank "
            f"{len(multi) - 1} < {len(multi)} of their coordinates), but none of them turns about an axis "
            "constant in its own child frame (compared at two closed poses), so rewriting one ball as "
            "three revolute joints with the spin last cannot make it a coordinate of the tree; give the "
            "spin a joint of its own (e.g. a revolute joint about the rod's axis between a ball and the rod)"
            if K2 is not None
            else f"the closures leave one motion shared by the ball joints {balls} free, and no second closed "
            "pose near the reference was found to tell which ball carries it as a constant axis; give "
            "q_reference nearer a closed pose"
        )

    def close_reference(self) -> None:
        """Make the closed, nonsingular configuration of the mobility analysis the reference.

        It becomes the cold Newton start of assembly; :meth:`from_description` calls it, and
        :attr:`reference_report` says how far it moved and which branch it chose.
        """
        start = self.q_reference.copy()
        mob = self.mobility
        self.q_reference = mob.configuration.copy()
        moved = float(np.linalg.norm(pin.difference(self.model, start, self.q_reference)))
        self._closure(self.q_reference)  # nonsingular: _finish_mobility raised otherwise
        Kd = self._K[:, self._dep_v]
        sign = float(np.sign(np.prod(np.diag(np.linalg.qr(Kd)[1])))) if Kd.size else 1.0
        self.reference_report = (
            f"{getattr(self, '_reference_search', 'the start pose closed by damped Newton')}; "
            f"closed reference configuration {moved:.3g} (velocity-space norm) from the start pose; "
            f"branch: sign of det of the dependent closure Jacobian's triangular factor {sign:+.0f}, "
            f"smallest scaled singular value {self._exact_sigma(self._dep_v):.3g}"
        )
        _log.info("%s", self.reference_report)

    spin_joints: tuple = ()
    """Ball joints rewritten as three revolute joints because their spin is idle: a tuple of
    :class:`~ppm_pin.models.spin_joints.SpinJoint` (the maps back to the file's ball coordinates)."""

    reference_report: str = "reference configuration as given"
    """How the reference configuration was found (set by :meth:`from_description`)."""

    def reference_coordinates(self) -> np.ndarray:
        """Independent coordinates ``x`` (size ``nx``) of the closed reference configuration."""
        return self._x_of(self.mobility.configuration)

    def independent_coordinates(self, q) -> np.ndarray:
        """Independent coordinates ``x`` of full tree configuration(s) ``q``, shape ``(..., nx)``."""
        self._ensure_mobility()
        q = as_state_array(q, "q", self.model.nq)
        flat = q.reshape(-1, self.model.nq)
        return np.array([self._x_of(qi) for qi in flat]).reshape(q.shape[:-1] + (self.nx,))

    def integrate(self, x, u, dt: float) -> np.ndarray:
        """``x`` advanced by the velocity ``u`` for ``dt`` [s] (the root on its Lie group, scalars linearly)."""
        self._ensure_mobility()
        x = as_state_array(x, "x", self.nx).copy()
        u = as_state_array(u, "u", self.nu)
        if not self._floating:
            return x + dt * u
        out = np.empty(np.broadcast_shapes(x.shape[:-1], u.shape[:-1]) + (self.nx,))
        xf, uf = (
            np.broadcast_to(x, out.shape).reshape(-1, self.nx),
            np.broadcast_to(u, out.shape[:-1] + (self.nu,)).reshape(-1, self.nu),
        )
        free = pin.liegroups.SE3()
        for i, (xi, ui) in enumerate(zip(xf, uf)):
            out.reshape(-1, self.nx)[i, :7] = free.integrate(xi[:7], dt * ui[:6])
            out.reshape(-1, self.nx)[i, 7:] = xi[7:] + dt * ui[6:]
        return out

    def _kernel_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Hook for subclasses: the box ``(lower, upper)`` on ``x`` that :meth:`_check_inputs` enforces.

        The compiled kernel checks one state from Python and every stage of :meth:`rk4_held`
        against it (a state outside goes to the Python path, which raises the subclass's error).
        It is read when the kernel is built; a subclass whose box changes calls
        :meth:`_kernel_box_changed`. None: no box (the default).
        """
        return None

    _kernel_box_is_check = False
    """True when :meth:`_check_inputs` checks nothing but :meth:`_kernel_box` on ``x`` (the kernel's
    short route then leaves it to the kernel)."""

    _own_input_checks = False
    """True on subclasses that define :meth:`_check_inputs` (set by ``__init_subclass__``)."""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "_check_inputs" in vars(cls):
            cls._own_input_checks = True

    def _kernel_seed(self, x: np.ndarray):
        """The compiled kernel's Newton seed at one state ``x`` (nx,): :meth:`initial_guess`.

        Subclasses may return it as a list of ``nq`` floats (the kernel reads either; a list
        avoids building an array per call)."""
        return self.initial_guess(x)

    def rk4_held(self, q_a, qd_a, F, dt: float, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
        """``n_steps`` classical RK4 steps of ``dt`` [s] with the force ``F`` held (a zero-order hold).

        Integrates ``x' = u``, ``u' = forward_dynamics(x, u, F)`` from ``(q_a, qd_a)``, shapes
        ``(nu,)`` or ``(n_runs, nu)`` (``F`` of size ``nu``, or ``na``); returns ``(q, qd)``, each
        ``(..., n_steps, nu)``: the state after every step. The arithmetic is that of
        :func:`ppm_pin.models.integration.rk4_step`; with the compiled kernel the whole interval is
        one C call (assembly warm-started from stage to stage), else, and for any run the kernel
        cannot finish, :meth:`forward_dynamics` per stage (which raises the typed errors). The
        independent coordinates must be a vector space (no free-flyer root).
        """
        from .integration import rk4_held

        self._ensure_mobility()
        if self._floating:
            raise ParameterError(
                f"{self.name}: rk4_held integrates x' = u in a vector space; a free-flyer root's "
                "configuration lives on SE(3) (integrate with ClosedChainModel.integrate)"
            )
        dt = real_scalar(dt, "dt", "s")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"dt must be a finite step > 0 s, got {dt!r}")
        if isinstance(n_steps, (bool, np.bool_)) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise ParameterError(f"n_steps must be an integer >= 1, got {n_steps!r}")
        n_steps = int(n_steps)
        F = self._forces_arg(F)
        names = ("q_a", "qd_a", "F")
        shape = (1, self.nu)
        if all(
            type(a) is np.ndarray and a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous
            for a in (q_a, qd_a, F)
        ):  # one run as the simulation passes it (finite: checked below)
            single = False
            x0, u0, Fh = q_a, qd_a, F
            if not (sum_is_finite(x0) and sum_is_finite(u0) and sum_is_finite(Fh)):
                x0, u0, Fh = (as_state_array(a, n, self.nu) for a, n in zip((x0, u0, Fh), names))
        else:
            arrays = [as_state_array(a, n, k) for a, n, k in zip((q_a, qd_a, F), names, self._sizes(names))]
            single = all(a.ndim == 1 for a in arrays)
            states = broadcast_states(*arrays, names=names)
            if any(a.ndim > 2 for a in states):
                raise DimensionError(
                    f"rk4_held takes (nu,) or (n_runs, nu) states, got shapes {[a.shape for a in states]}"
                )
            x0, u0, Fh = (np.ascontiguousarray(np.atleast_2d(a), dtype=float) for a in states)
        self._check_inputs([x0, u0, Fh], names)
        n_runs = x0.shape[0]
        qs = np.empty((n_runs, n_steps, self.nu))
        qds = np.empty_like(qs)
        handle = self._kernel_ready()
        r = 0
        if handle is not None and n_runs == 1 and handle.ext_rk4 is not None:
            # one run (the simulation's control period): the CPython entry, no ctypes
            seed = self._kernel_seed(x0[0]) if self.__dict__["_kernel_guess"] else None
            res = handle.ext_rk4(handle.address, x0, u0, Fh, seed, dt, n_steps)
            if res is not None and res[0] == 0:
                return (res[1], res[2]) if single else (res[1][None], res[2][None])
        if handle is not None:  # (the kernel holds the model's box: _kernel_ready, _kernel_box_changed)
            guess = self.initial_guesses(x0) if self.__dict__["_kernel_guess"] else None
            while r < n_runs:
                g = None if guess is None else guess[r:]
                done, status = handle.rk4_held(x0[r:], u0[r:], Fh[r:], g, dt, n_steps, qs[r:], qds[r:])
                r += done
                if r < n_runs:  # this run on the Python path: its typed error, or it finishes there
                    _log.debug("%s: rk4_held kernel status %d in run %d; Python path", self.name, status, r)
                    self._kernel_pull_warm()
                    self._kernel_off = True
                    try:
                        qs[r : r + 1], qds[r : r + 1] = rk4_held(
                            self, x0[r : r + 1], u0[r : r + 1], Fh[r : r + 1], dt, n_steps
                        )
                    finally:
                        self._kernel_off = False
                    handle.set_warm(self._warm)
                    self._warm_in_kernel = True
                    r += 1
        else:
            qs[:], qds[:] = rk4_held(self, x0, u0, Fh, dt, n_steps)
        if single:
            return qs[0], qds[0]
        return qs, qds

    # ------------------------------------------------------ single-state core
    def _passive_forces(self, q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        """``tau_p = -k (q - q_ref) - d v`` of the joint springs and dampers, or None."""
        if not self._springs:
            return None
        tau = np.zeros(self.model.nv)
        for iv, iq, cont, k, d, ref in self._springs:
            tau[iv] = -k * (joint_scalar(q, iq, cont) - ref) - d * v[iv]
        return tau

    def _state_one(self, x: np.ndarray, u: np.ndarray | None, with_drift="terms", q_start=None):
        """Assembled q, S (nv, nu) and, with u, full v and s (nv,), the drift part of vdot.

        ``S`` and ``s`` are views of the work array ``self._Ss`` (valid until the next call).
        ``with_drift``: ``"terms"`` leaves ``self.data`` after ``computeAllTerms(q, v)`` (M, h and
        the zero-acceleration kinematics), ``"kinematics"`` after ``forwardKinematics(q, v, 0)``
        only, a false value skips ``s`` (None) where only ``v`` is needed.
        """
        q = self._assemble_core(x, q_start)
        if not self.closure_set.n_rows:
            S = self._S_view
            if u is None:
                return q, S, None, None
            v = S @ u
            if with_drift == "terms":
                pin.computeAllTerms(self.model, self.data, q, v)
            elif with_drift:
                pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
            return q, S, v, self._zero_v
        return self._velocity_terms(q, u, with_drift, lambda: f"{self._x_name()}={x.tolist()}")

    def _velocity_terms(self, q, u, with_drift, where):
        P = self._dependent_map(where)
        self._Ss[self._dep_v, : self.nu] = P @ (self._K @ self._sel_i)
        S = self._S_view
        if u is None:
            return q, S, None, None
        v = S @ u
        if not with_drift:
            return q, S, v, None
        if with_drift == "terms":
            pin.computeAllTerms(self.model, self.data, q, v)
        else:
            pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        self.closure_set.drift(self.model, self.data, self._k)
        self._s_view[self._dep_v] = P @ self._k
        return q, S, v, self._s_view

    def _reduced_from_data(self, q, v):
        """``(M_u, C_u)`` with ``self.data`` after ``computeAllTerms(q, v)`` and ``self._Ss = [S | s]``.

        One product ``T = M [S | s]``, ``h - tau_p`` added to its last column, and one product
        ``[S | s]^T T`` whose leading block is ``M_u = S^T M S`` and last column ``C_u``.
        """
        h = self.data.nle
        tau_p = self._passive_forces(q, v)
        if tau_p is not None:
            h = h - tau_p
        Ss = self._Ss
        T = self.data.M @ Ss
        T[:, -1] += h
        MC = Ss.T @ T
        n = self.nu
        return MC[:n, :n], MC[:n, n]

    def _reduced_one(self, x, u):
        q, _, v, _ = self._state_one(x, u)
        return self._reduced_from_data(q, v)

    # ------------------------------------------------------------- batching
    def _check_inputs(self, arrays: list[np.ndarray], names: tuple[str, ...]) -> None:
        """Hook for subclasses: extra checks on the (already finite, well-shaped) inputs."""

    def _sizes(self, names) -> list[int]:
        return [self.nx if n in ("q_a", "x") else self.nu for n in names]

    def _map(self, fn, arrays, names, out_shape):
        self._ensure_mobility()
        arrays = [as_state_array(a, n, size) for a, n, size in zip(arrays, names, self._sizes(names))]
        self._check_inputs(arrays, names)
        if all(a.ndim == 1 for a in arrays):  # one state: no batching overhead
            out = np.asarray(fn(*arrays), dtype=float).reshape(out_shape)
        elif all(a.ndim == 2 and a.shape[0] == 1 for a in arrays):  # a batch of one (e.g. one simulated run)
            out = np.asarray(fn(*(a[0] for a in arrays)), dtype=float).reshape((1,) + out_shape)
        else:
            arrays = broadcast_states(*arrays, names=names)
            lead = arrays[0].shape[:-1]
            flat = [a.reshape(-1, a.shape[-1]) for a in arrays]
            n = flat[0].shape[0]
            out = np.empty((n,) + out_shape)
            for i in range(n):
                out[i] = fn(*(f[i] for f in flat))
            out = out.reshape(lead + out_shape)
        if not sum_is_finite(out) and not np.isfinite(out).all():
            self._not_finite(out, arrays, names, len(out_shape))
        return out

    def _not_finite(self, out: np.ndarray, arrays, names, n_out_axes: int) -> None:
        """Raise :class:`ModelEvaluationError` naming the first state whose result is not finite.

        Finite inputs can still overflow float64 (e.g. |qd| = 1e200): never return NaN or inf.
        """
        sizes = self._sizes(names)
        states = broadcast_states(
            *(as_state_array(a, n, k) for a, n, k in zip(arrays, names, sizes)), names=names
        )
        flat = {n: a.reshape(-1, k) for n, a, k in zip(names, states, sizes)}
        lead = out.shape[: out.ndim - n_out_axes]
        require_finite_result(
            out.reshape((int(np.prod(lead)),) + out.shape[len(lead) :]), f"{self.name}: result", flat
        )

    def _forces_arg(self, F):
        """Forces on all independent coordinates: ``F`` of size ``nu``, or ``na`` (the rest zero)."""
        self._ensure_mobility()
        if self.na != self.nu:
            arr = np.asarray(F, dtype=float) if not isinstance(F, np.ndarray) else F
            if arr.ndim >= 1 and arr.shape[-1] == self.na:
                arr = as_state_array(arr, "F", self.na)
                full = np.zeros(arr.shape[:-1] + (self.nu,))
                full[..., self._actuated_in_u()] = arr
                return full
        return F

    def _actuated_in_u(self) -> np.ndarray:
        start = 6 * self._floating
        return np.arange(start, start + self.na)

    # ----------------------------------------------------------- public API
    def assemble(self, q_a, q_start=None) -> np.ndarray:
        """Full tree configuration(s) ``(..., nq)`` that close every loop at independent ``q_a`` (``x``).

        Args:
            q_a: Independent configuration(s) ``(..., nx)``.
            q_start: A full configuration to continue from (its independent coordinates are
                replaced by ``q_a``): Newton starts there and so stays on its branch. Default:
                the previous solution when ``q_a`` is within :data:`WARM_START_RADIUS` of it
                (state-by-state calls along a trajectory), else :meth:`initial_guess`.

        Raises :class:`AssemblyError` when the loops cannot close.
        """
        if q_start is not None:
            q_start = as_state_array(q_start, "q_start", self.model.nq)
            if q_start.ndim != 1:
                raise InputShapeError(
                    f"q_start must be one configuration ({self.model.nq},), got {q_start.shape}"
                )
        elif self._kernel_ready():
            return self._kernel_eval("assemble", (q_a,), ("q_a",))[0]
        return self._map(lambda x: self._assemble_core(x, q_start), (q_a,), ("q_a",), (self.model.nq,))

    def full_state(self, q_a, qd_a) -> tuple[np.ndarray, np.ndarray]:
        """Consistent full ``(q, v)`` for one independent state."""
        self._ensure_mobility()
        qa = as_state_array(q_a, "q_a", self.nx)
        qda = as_state_array(qd_a, "qd_a", self.nu)
        if qa.shape != (self.nx,) or qda.shape != (self.nu,):
            raise InputShapeError(
                f"full_state takes one state: q_a of shape ({self.nx},) and qd_a of shape ({self.nu},), "
                f"got {qa.shape} and {qda.shape}"
            )
        self._check_inputs([qa, qda], ("q_a", "qd_a"))
        q, _, v, _ = self._state_one(qa, qda, with_drift=False)
        return q, v

    def velocity_map(self, q_a) -> np.ndarray:
        """S(q) of ``v = S u``, shape ``(..., nv, nu)``."""
        return self._map(
            lambda x: self._state_one(x, None)[1].copy(), (q_a,), ("q_a",), (self.model.nv, self.nu)
        )

    def mass_matrix(self, q_a) -> np.ndarray:
        """Reduced mass matrix ``M_u = S^T M S`` [kg, kg m, kg m^2], shape ``(..., nu, nu)``."""

        if self._kernel_ready():
            qa = as_state_array(q_a, "q_a", self.nx)
            return self._kernel_eval("dynamics", (qa, np.zeros(qa.shape[:-1] + (self.nu,))), ("q_a", "qd_a"))[
                0
            ]

        def one(x):
            q, S, _, _ = self._state_one(x, None)
            return S.T @ pin.crba(self.model, self.data, q) @ S

        return self._map(one, (q_a,), ("q_a",), (self.nu, self.nu))

    def bias(self, q_a, qd_a) -> np.ndarray:
        """Reduced velocity, gravity and spring terms ``C_u = S^T (M s + h - tau_p)`` [N, N m], ``(..., nu)``."""
        if self._kernel_ready():
            return self._kernel_eval("dynamics", (q_a, qd_a), ("q_a", "qd_a"))[1]
        return self._map(lambda x, u: self._reduced_one(x, u)[1], (q_a, qd_a), ("q_a", "qd_a"), (self.nu,))

    def dynamics(self, q_a, qd_a) -> tuple[np.ndarray, np.ndarray]:
        """``(M_u, C_u)`` in one pass, shapes ``(..., nu, nu)`` and ``(..., nu)``."""
        res = self._kernel_one(1, q_a, qd_a, None)
        if res is not None:
            return res[1], res[2]
        if self._kernel_ready():
            M, C = self._kernel_eval("dynamics", (q_a, qd_a), ("q_a", "qd_a"))
            return M, C
        self._ensure_mobility()
        qa = as_state_array(q_a, "q_a", self.nx)
        qda = as_state_array(qd_a, "qd_a", self.nu)
        if qa.ndim == 1 and qda.ndim == 1:
            self._check_inputs([qa, qda], ("q_a", "qd_a"))
            M, C = self._reduced_one(qa, qda)
            if not (sum_is_finite(M) and sum_is_finite(C)) and not (
                np.isfinite(M).all() and np.isfinite(C).all()
            ):
                self._not_finite(
                    C if np.isfinite(M).all() else M,
                    (qa, qda),
                    ("q_a", "qd_a"),
                    1 if np.isfinite(M).all() else 2,
                )
            return M, C
        n = self.nu
        packed = self._map(
            lambda x, u: np.concatenate([a.ravel() for a in self._reduced_one(x, u)]),
            (q_a, qd_a),
            ("q_a", "qd_a"),
            (n * n + n,),
        )
        lead = packed.shape[:-1]
        return packed[..., : n * n].reshape(lead + (n, n)), packed[..., n * n :]

    def dynamics_from_full_state(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(M_u, C_u)`` at one consistent full tree state ``q`` (nq,), ``v`` (nv,) (no assembly).

        ``q`` must close the loops and ``v`` satisfy ``K v = 0`` (e.g. from :meth:`full_state`
        or a simulator of the full tree); only ``v``'s independent entries enter.
        """
        handle = self._kernel_ready()
        if handle and handle.ext is not None:  # None unless q, v are exactly (nq,), (nv,) float64
            res = handle.ext(handle.address, 4, q, v, None, None)
            if res is not None and res[0] == 0:
                return res[1], res[2]
        if handle and handle.load_one("full", (q, v)) == 1:  # exactly (nq,), (nv,) float64: through ctypes
            status, (M, C) = handle.run_one("full", None)
            if status == 0:  # else (a non-finite input among them) the checks below raise
                return M, C
        self._ensure_mobility()
        q = as_state_array(q, "q", self.model.nq)
        v = as_state_array(v, "v", self.model.nv)
        if q.ndim != 1 or v.ndim != 1:
            raise InputShapeError(f"dynamics_from_full_state takes one state, got q{q.shape} and v{v.shape}")
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, v)
        if self.closure_set.n_rows:
            self.closure_set.jacobian(model, data, self._K)
            self._P_fresh = False
            P = self._dependent_map(lambda: f"q={q.tolist()}")
            self._Ss[self._dep_v, : self.nu] = P @ self._K[:, self._ind_v]
            self.closure_set.drift(model, data, self._k)
            self._s_view[self._dep_v] = P @ self._k
        return self._reduced_from_data(q, v)

    def _tau(self, F: np.ndarray) -> np.ndarray:
        tau = np.zeros(self.model.nv)
        tau[self._ind_v] = F
        return tau

    def _constrained_one(self, x, u, F, with_residual=False):
        """Full accelerations, closure forces and (optionally) the closure acceleration residual."""
        model, data = self.model, self.data
        if not self.closure_set.expressible:
            q, S, v, s = self._state_one(x, u)
            Mu, Cu = self._reduced_from_data(q, v)
            factor, info = _lapack.dpotrf(Mu)
            if info != 0:
                raise SingularConfigurationError(
                    f"{self._x_name()}={x.tolist()}: the reduced mass matrix is not positive definite"
                )
            qdd = _lapack.dpotrs(factor, F - Cu)[0]
            ddq = S @ qdd + s
            if not with_residual:
                return ddq, np.zeros(0), np.nan
            tau = self._tau(F)
            tau_p = self._passive_forces(q, v)
            rhs = data.M @ ddq + data.nle - tau - (0.0 if tau_p is None else tau_p)
            lam = np.linalg.lstsq(self._K.T, rhs, rcond=None)[0]
            return ddq, lam, float(np.linalg.norm(self._K @ ddq + self._k))
        q, _, v, _ = self._state_one(x, u, with_drift=False)
        tau = self._tau(F)
        tau_p = self._passive_forces(q, v)
        if tau_p is not None:
            tau = tau + tau_p
        if not self.closure_set.n_rows:
            return pin.aba(model, data, q, v, tau).copy(), np.zeros(0), 0.0
        ddq = pin.constraintDynamics(
            model, data, q, v, tau, self.constraint_models, self.constraint_datas, self._prox
        ).copy()
        lam = np.array(data.lambda_c).copy()
        if not with_residual:
            return ddq, lam, np.nan
        pin.forwardKinematics(model, data, q, v, self._zero_v)
        pin.computeJointJacobians(model, data)
        self.closure_set.jacobian(model, data, self._K)
        self.closure_set.drift(model, data, self._k)
        return ddq, lam, float(np.linalg.norm(self._K @ ddq + self._k))

    def forward_dynamics(self, q_a, qd_a, F) -> np.ndarray:
        """Independent accelerations ``u'`` under forces ``F`` (size ``nu``, or ``na`` with the rest zero).

        Through ``pin.constraintDynamics`` when every closure is a point or a weld, else by the
        reduced system ``M_u^{-1} (F - C_u)`` (module docstring).
        """
        res = self._kernel_one(2, q_a, qd_a, F)
        if res is not None:
            return res[1]
        F = self._forces_arg(F)
        if self._kernel_ready():
            return self._kernel_eval("forward", (q_a, qd_a, F), ("q_a", "qd_a", "F"))[0]
        return self._map(self._forward_one, (q_a, qd_a, F), ("q_a", "qd_a", "F"), (self.nu,))

    def _forward_one(self, x, u, F):
        """Independent accelerations at one state (no closure forces, no residual)."""
        if not (self.closure_set.expressible and self.closure_set.n_rows):
            return self._constrained_one(x, u, F)[0][self._ind_v]
        q, _, v, _ = self._state_one(x, u, with_drift=False)
        tau = self._tau_work
        tau[self._ind_v] = F
        tau_p = self._passive_forces(q, v)
        if tau_p is not None:
            tau = tau + tau_p
        ddq = pin.constraintDynamics(
            self.model, self.data, q, v, tau, self.constraint_models, self.constraint_datas, self._prox
        )
        return ddq[self._ind_v]

    def solve_constrained(self, q_a, qd_a, F) -> ConstraintSolution:
        """Forward dynamics with the full accelerations, closure forces and residual."""
        F = self._forces_arg(F)
        nv = self.model.nv
        nl = (
            sum(3 if c.type == "point" else 6 for c in self.closures)
            if self.closure_set.expressible
            else self.closure_set.n_rows
        )

        def one(x, u, f):
            ddq, lam, res = self._constrained_one(x, u, f, with_residual=True)
            return np.concatenate([ddq, lam, [res]])

        packed = self._map(one, (q_a, qd_a, F), ("q_a", "qd_a", "F"), (nv + nl + 1,))
        ddq = packed[..., :nv]
        return ConstraintSolution(
            qdd=ddq[..., self._ind_v],
            ddq=ddq,
            constraint_forces=packed[..., nv : nv + nl],
            acceleration_residual=packed[..., -1],
        )

    def constraint_forces(self, q_a, qd_a, F) -> np.ndarray:
        """Closure forces ``lambda`` (see :class:`ConstraintSolution`)."""
        return self.solve_constrained(q_a, qd_a, F).constraint_forces

    def inverse_dynamics(self, q_a, qd_a, qdd_a) -> np.ndarray:
        """Forces ``F = S^T (rnea(q, v, S u' + s) - tau_p)`` on every independent coordinate.

        The entries on idle joints and the root are the forces those unactuated coordinates
        would need for the motion (zero for a motion they can follow freely).
        """
        res = self._kernel_one(3, q_a, qd_a, qdd_a)
        if res is not None:
            return res[1]
        if self._kernel_ready():
            return self._kernel_eval("inverse", (q_a, qd_a, qdd_a), ("q_a", "qd_a", "qdd_a"))[0]

        def one(x, u, ud):
            q, S, v, s = self._state_one(x, u, with_drift="kinematics")
            tau = pin.rnea(self.model, self.data, q, v, S @ ud + s)
            tau_p = self._passive_forces(q, v)
            return S.T @ (tau if tau_p is None else tau - tau_p)

        return self._map(one, (q_a, qd_a, qdd_a), ("q_a", "qd_a", "qdd_a"), (self.nu,))

    # ---------------------------------------------------------- derivatives
    def _inverse_derivatives_one(self, x, u, ud, state=None):
        """``(dF_dx, dF_du, dF_dud)``, each (nu, nu), at one state (module docstring, Derivatives).

        Pinocchio passes: one ``computeRNEADerivatives`` (which also leaves ``ID`` in
        ``data.tau``), one ``computeForwardKinematicsDerivatives`` at ``(q, v, a)`` and one per
        independent coordinate for ``H``; the velocity map's factorisation ``P`` is the one of
        the assembly. ``state``: ``(q, S, v, s)`` already assembled at ``(x, u)`` (copies, with
        ``self._P`` still that state's), else assembled here.
        """
        model, data = self.model, self.data
        if state is None:
            q, S, v, s = self._state_one(x, u, with_drift="kinematics")
            S, s = S.copy(), s.copy()
        else:
            q, S, v, s = state
        a = S @ ud + s
        dtau_dq, dtau_dv, Mt = pin.computeRNEADerivatives(model, data, q, v, a)
        tau = data.tau.copy()
        upper = Mt * self._triu_nv  # Pinocchio fills the upper triangle of M only
        M = upper + (upper * self._striu_nv).T
        tau_p = self._passive_forces(q, v)
        if tau_p is not None:
            dtau_dq, dtau_dv = np.array(dtau_dq), np.array(dtau_dv)
            tau -= tau_p
            for iv, _, _, k, d, _ in self._springs:
                dtau_dq[iv, iv] += k
                dtau_dv[iv, iv] += d
        St = S.T
        dF_dx = St @ (dtau_dq @ S)
        dF_du = St @ (dtau_dv @ S)
        if self.closure_set.n_rows:
            cs = self.closure_set
            dep = self._dep_v
            P = cast(np.ndarray, self._P)  # _state_one left P fresh
            pin.computeForwardKinematicsDerivatives(model, data, q, v, a)
            Vq, Cq, Cv = cs.acceleration_derivatives(model, data, v, a)
            E = self._E  # P on the dependent rows, zero on the independent ones (module docstring)
            E[dep] = P
            Vx = E @ (Vq @ S)  # dv/dx
            Ax = E @ (Cq @ S + Cv @ Vx)  # da/dx at fixed u, u'
            Au = E @ (Cv @ S)  # da/du
            # Closure forces of tau = T F + K^T lambda: lambda = (K_D^+)^T tau_D = -P^T tau_D.
            lam = -(tau[dep] @ P)
            H = cs.force_derivative(model, data, q, lam, S)  # S^T d(K^T lambda)/dq S
            dF_dx += St @ (dtau_dv @ Vx + M @ Ax) - H
            dF_du += St @ (M @ Au)
        return dF_dx, dF_du, St @ M @ S

    def inverse_dynamics_derivatives(self, q_a, qd_a, qdd_a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Analytical derivatives of :meth:`inverse_dynamics`: ``(dF_dq, dF_dqd, dF_dqdd)``, each ``(..., nu, nu)``.

        Derivatives with respect to the independent configuration are along its tangent (size
        ``nu``: a free-flyer root's 6 in its LOCAL frame, as Pinocchio's ``q`` derivatives; then
        one per scalar joint). ``dF_dqdd`` is the reduced mass matrix ``M_u``. Method: module
        docstring, *Derivatives*.
        """
        res = self._kernel_one(6, q_a, qd_a, qdd_a)
        if res is not None:
            return res[1:]
        if self._kernel_ready():
            names = ("q_a", "qd_a", "qdd_a")
            return cast(tuple, self._kernel_eval("inverse_derivatives", (q_a, qd_a, qdd_a), names))
        n = self.nu

        def one(x, u, ud):
            return np.concatenate([d.ravel() for d in self._inverse_derivatives_one(x, u, ud)])

        packed = self._map(one, (q_a, qd_a, qdd_a), ("q_a", "qd_a", "qdd_a"), (3 * n * n,))
        lead = packed.shape[:-1]
        return tuple(packed[..., i * n * n : (i + 1) * n * n].reshape(lead + (n, n)) for i in range(3))

    def forward_dynamics_derivatives(self, q_a, qd_a, F) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Analytical derivatives of :meth:`forward_dynamics`: ``(dqdd_dq, dqdd_dqd, dqdd_dF)``.

        Shapes ``(..., nu, nu)``, ``(..., nu, nu)`` and ``(..., nu, nF)`` (``nF`` the size of ``F``
        as given: ``nu``, or ``na`` for the actuated entries only). From the inverse dynamics
        ``F = G(x, u, u')`` at ``u' = forward_dynamics(x, u, F)``: ``dqdd_dq = -M_u^{-1} dG/dx``,
        ``dqdd_dqd = -M_u^{-1} dG/du``, ``dqdd_dF = M_u^{-1}`` (columns of the given entries).
        Configuration derivatives are along the tangent, as in :meth:`inverse_dynamics_derivatives`.
        """
        res = self._kernel_one(5, q_a, qd_a, F)
        if res is not None:
            return res[1:]
        F_full = self._forces_arg(F)
        n = self.nu
        nF = self.na if F_full is not F else n
        if self._kernel_ready():
            dx, du, dF = self._kernel_eval("forward_derivatives", (q_a, qd_a, F_full), ("q_a", "qd_a", "F"))
            return dx, du, (dF[..., self._actuated_in_u()] if nF != n else dF)

        reuse = self.closure_set.expressible and self.closure_set.n_rows

        def one(x, u, f):
            if reuse:  # one assembly serves the accelerations and their derivatives
                q, S, v, s = self._state_one(x, u, with_drift="kinematics")
                state = (q, S.copy(), v, s.copy())
                tau = self._tau_work
                tau[self._ind_v] = f
                tau_p = self._passive_forces(q, v)
                ddq = pin.constraintDynamics(
                    self.model,
                    self.data,
                    q,
                    v,
                    tau if tau_p is None else tau + tau_p,
                    self.constraint_models,
                    self.constraint_datas,
                    self._prox,
                )
                qdd = ddq[self._ind_v]
            else:
                qdd, state = self._forward_one(x, u, f), None
            dG_dx, dG_du, Mu = self._inverse_derivatives_one(x, u, qdd, state)
            factor, info = _lapack.dpotrf(Mu)
            if info != 0:
                raise SingularConfigurationError(
                    f"{self._x_name()}={x.tolist()}: the reduced mass matrix is not positive definite"
                )
            X = _lapack.dpotrs(factor, np.hstack([dG_dx, dG_du, np.eye(n)]))[0]
            return np.concatenate([-X[:, :n].ravel(), -X[:, n : 2 * n].ravel(), X[:, 2 * n :].ravel()])

        packed = self._map(one, (q_a, qd_a, F_full), ("q_a", "qd_a", "F"), (3 * n * n,))
        lead = packed.shape[:-1]
        dx = packed[..., : n * n].reshape(lead + (n, n))
        du = packed[..., n * n : 2 * n * n].reshape(lead + (n, n))
        dF = packed[..., 2 * n * n :].reshape(lead + (n, n))
        if nF != n:
            dF = dF[..., self._actuated_in_u()]
        return dx, du, dF

    def closure_residual(self, q) -> np.ndarray:
        """Norm of each closure's point gap [m] at full configuration(s) ``q``, shape ``(..., k)``."""
        if type(q) is np.ndarray and q.dtype is _F64 and q.size == self.model.nq and self._kernel_ready():
            gaps = self.__dict__["_kernel"].ext_gaps  # one configuration: the compiled kernel
            out = None if gaps is None else gaps(self.__dict__["_kernel"].address, q)
            if out is not None:
                return out
        q = as_state_array(q, "q", self.model.nq)
        lead = q.shape[:-1]
        flat = q.reshape(-1, self.model.nq)
        out = np.empty((flat.shape[0], len(self.closures)))
        phi = np.empty(self.closure_set.n_rows)
        for i, qi in enumerate(flat):
            pin.forwardKinematics(self.model, self.data, qi)
            self.closure_set.residual_and_jacobian(self.model, self.data, qi, None, phi)
            out[i] = self.closure_set.per_closure_gap(phi)
        return out.reshape(lead + (len(self.closures),))

    def closure_error(self, q) -> np.ndarray:
        """Every closure and coupling residual row at full configuration(s) ``q`` (``[m]`` / ``[rad]``)."""
        q = as_state_array(q, "q", self.model.nq)
        flat = q.reshape(-1, self.model.nq)
        out = np.empty((flat.shape[0], self.closure_set.n_rows))
        for i, qi in enumerate(flat):
            self._closure(qi)
            out[i] = self._phi
        return out.reshape(q.shape[:-1] + (self.closure_set.n_rows,))

    def frame_position(self, q, frame: str) -> np.ndarray:
        """World position [m] of a model frame at full configuration(s) ``q``, shape ``(..., 3)``."""
        if not self.model.existFrame(frame):
            raise DescriptionError(
                f"frame {frame!r} is not in the model; frames are {[f.name for f in self.model.frames]}"
            )
        fid = self.model.getFrameId(frame)
        q = as_state_array(q, "q", self.model.nq)
        lead = q.shape[:-1]
        flat = q.reshape(-1, self.model.nq)
        out = np.empty((flat.shape[0], 3))
        for i, qi in enumerate(flat):
            pin.framesForwardKinematics(self.model, self.data, qi)
            out[i] = self.data.oMf[fid].translation
        return out.reshape(lead + (3,))

    def kinetic_energy(self, q_a, qd_a) -> np.ndarray:
        """Kinetic energy [J] of the whole tree at consistent states (Pinocchio counts the armature)."""

        def one(x, u):
            q, _, v, _ = self._state_one(x, u, with_drift=False)
            return [pin.computeKineticEnergy(self.model, self.data, q, v)]

        return self._map(one, (q_a, qd_a), ("q_a", "qd_a"), (1,))[..., 0]

    def potential_energy(self, q_a) -> np.ndarray:
        """Gravity plus joint-spring potential energy [J] at independent configuration(s)."""

        def one(x):
            q = self._assemble_core(x)
            V = pin.computePotentialEnergy(self.model, self.data, q)
            for _, iq, cont, k, _, ref in self._springs:
                V += 0.5 * k * (joint_scalar(q, iq, cont) - ref) ** 2
            return [V]

        return self._map(one, (q_a,), ("q_a",), (1,))[..., 0]

    # ------------------------------------------------------- compiled kernel
    # Dispatch to ppm_pin.models.kernel: the kernel owns the warm start while it is used
    # (``_warm_in_kernel``); a state it cannot finish is re-run here on the Python path (which
    # raises the typed errors), with the warm start handed over both ways.
    _warm_in_kernel = False
    _kernel_off = False  # set while a state is re-run on the Python path

    def _kernel_ready(self):
        """The compiled kernel of this model (created once after the mobility analysis), or None."""
        if not self.use_kernel or self._kernel_off:
            return None
        cached = self.__dict__.get("_kernel_key")
        if cached is None or cached[0] is not self._mobility or cached[1] is not self.q_reference:
            self._ensure_mobility()
            from . import kernel

            spec = self.kernel_spec() if kernel.enabled() and kernel.library() is not None else None
            handle = kernel.create(self, *spec) if spec is not None else None
            self.__dict__["_kernel"] = handle
            self.__dict__["_kernel_key"] = (self._mobility, self.q_reference)
            self._warm_in_kernel = False
            guess = type(self).initial_guess is not ClosedChainModel.initial_guess
            self.__dict__["_kernel_guess"] = guess
            # the checks of _check_inputs the kernel's box does not make (the short route runs them)
            self.__dict__["_kernel_py_check"] = self._own_input_checks and not self._kernel_box_is_check
            fast = None
            if handle is not None:
                handle.set_box(self._kernel_box())
                if not self.__dict__["_kernel_py_check"]:
                    seed = self._kernel_seed if guess else None
                    fast = (self._mobility, self.q_reference, handle, self.nx, seed)
            self.__dict__["_kernel_fast"] = fast
        handle = self.__dict__["_kernel"]
        if handle is not None and not self._warm_in_kernel:
            handle.set_warm(self._warm)
            self._warm_in_kernel = True
        return handle

    def _kernel_box_changed(self) -> None:
        """Hand the kernel :meth:`_kernel_box` again (subclasses call it when their box changes)."""
        handle = self.__dict__.get("_kernel")
        if handle is not None:
            handle.set_box(self._kernel_box())

    def _kernel_one(self, op: int, a, b, c):
        """One state straight to the kernel's CPython entry: its outputs, or None (take the general route).

        ``op`` is the entry's code (1 dynamics, 2 forward, 3 inverse, 5/6 the derivatives). Only
        the exact case: ``a`` a float64 array of ``nx`` entries, ``b``, ``c`` whatever the entry
        accepts (it declines anything that is not exactly one state: lists, other dtypes or
        sizes). The entry checks finiteness and the model's input box (:meth:`_kernel_box`) in
        C++; a state it does not finish (status not 0) also goes to the general route, which
        re-runs it and raises the typed error or finishes it on the Python path.
        """
        if type(a) is not np.ndarray or a.dtype is not _F64:
            return None
        # (mobility, q_reference, handle, nx, seed hook), valid while the kernel was built for this
        # mobility and q_reference and holds the warm start
        fast = self.__dict__.get("_kernel_fast")
        if (
            fast is None
            or fast[0] is not self._mobility
            or fast[1] is not self.q_reference
            or not self._warm_in_kernel
            or not self.use_kernel
            or self._kernel_off
        ):
            if self._kernel_ready() is None:
                return None
            fast = self.__dict__["_kernel_fast"]
            if fast is None:  # a subclass check beyond the box: the general route
                return None
        handle = fast[2]
        ext = handle.ext
        if ext is None or a.size != fast[3]:  # no CPython entry (a ctypes-only build), or not one state
            return None
        seed = fast[4]
        res = ext(
            handle.address, op, a, b, c, None if seed is None else seed(a if a.ndim == 1 else a.reshape(-1))
        )
        if res is None or res[0]:
            return None
        return res

    def _kernel_pull_warm(self) -> None:
        handle = self.__dict__.get("_kernel")
        self._warm = handle.get_warm() if handle is not None else self._warm
        self._warm_in_kernel = False

    _KERNEL_OPS = {
        "assemble": ("assemble", lambda self: ((self.model.nq,),)),
        "dynamics": ("dynamics", lambda self: ((self.nu, self.nu), (self.nu,))),
        "forward": ("forward", lambda self: ((self.nu,),)),
        "inverse": ("inverse", lambda self: ((self.nu,),)),
        "forward_derivatives": ("forward_derivatives", lambda self: ((self.nu, self.nu),) * 3),
        "inverse_derivatives": ("inverse_derivatives", lambda self: ((self.nu, self.nu),) * 3),
    }

    def _kernel_eval(self, op: str, arrays, names) -> tuple[np.ndarray, ...]:
        """Evaluate ``op`` over (batches of) states in the kernel; Python path for states it returns.

        One state given as 1-D float64 arrays of the right sizes takes the short route (buffers
        of the handle; the kernel checks finiteness, a non-finite input goes to the Python path,
        which raises). Anything else goes through :func:`as_state_array` and broadcasting as
        :meth:`_map` does.
        """
        handle = self.__dict__["_kernel"]
        ext = handle.ext
        a0 = arrays[0]
        if (
            ext is not None
            and type(a0) is np.ndarray
            and a0.dtype is _F64
            and (a0.shape == (self.nx,) or a0.shape == (1, self.nx))
        ):
            # the CPython entry: the arrays themselves (it returns None unless each is exactly one
            # state, (k,) or (1, k), float64 and contiguous; finiteness is checked in C++)
            one0 = a0 if a0.ndim == 1 else a0[0]
            self._check_inputs(list(arrays), names)
            guess = self._kernel_seed(one0) if self.__dict__["_kernel_guess"] else None
            padded = (*arrays, None, None)[:3]
            res = ext(handle.address, handle.op_codes[op], *padded, guess)
            if res is not None:
                status = res[0]
                if status == 0:
                    return res[1:]
                if status != 6:  # NOT_FINITE (6): the general route below raises as _map does
                    one = list(arrays) if a0.ndim == 1 else [a[0] for a in arrays]
                    back = self._kernel_python(op, one)
                    return back if a0.ndim == 1 else tuple(o[None] for o in back)
        nd = handle.load_one(op, arrays)
        if nd:  # one state, or a batch of one (a simulated run): the short route
            # (the kernel checks finiteness: a non-finite input goes to the Python path, which raises)
            one = arrays if nd == 1 else [a[0] for a in arrays]
            self._check_inputs(list(arrays), names)
            guess = self.initial_guess(one[0]) if self.__dict__["_kernel_guess"] else None
            status, outs = handle.run_one(op, guess)
            if status != 0 and status != 6:  # NOT_FINITE (6): written; raised below as _map does
                outs = self._kernel_python(op, list(one))
                status = 0
            if status == 0:
                return outs if nd == 1 else tuple(o[None] for o in outs)
        sizes = self._sizes(names)
        arrays = [as_state_array(a, n, size) for a, n, size in zip(arrays, names, sizes)]
        self._check_inputs(arrays, names)
        if all(a.ndim == 1 for a in arrays):
            lead: tuple[int, ...] = ()
            flat = [np.ascontiguousarray(a).reshape(1, -1) for a in arrays]
        else:
            states = broadcast_states(*arrays, names=names)
            lead = states[0].shape[:-1]
            flat = [np.ascontiguousarray(a.reshape(-1, a.shape[-1])) for a in states]
        n = flat[0].shape[0]
        shapes = self._KERNEL_OPS[op][1](self)
        outs = [np.empty((n,) + s) for s in shapes]
        guess = self.initial_guesses(flat[0]) if self.__dict__["_kernel_guess"] else None
        call = getattr(handle, op)
        i = 0
        not_finite = False
        while i < n:
            part = [f[i:] for f in flat]
            g = None if guess is None else guess[i:]
            done, status = call(*part, g, *(o[i:] for o in outs))
            i += done
            if i < n and status == 6:  # written, not finite: raised below with the batch's context
                not_finite = True
                i += 1
            elif i < n:  # this state needs the Python path (raises its typed error, or finishes it)
                _log.debug("%s: kernel status %d at state %d; Python path", self.name, status, i)
                redone = self._kernel_python(op, [f[i] for f in flat])
                for o, r in zip(outs, redone):
                    o[i] = r
                i += 1
        if not_finite:
            for o in outs:
                if not np.isfinite(o).all():
                    self._not_finite(o.reshape(lead + o.shape[1:]), arrays, names, o.ndim - 1)
        return tuple(o.reshape(lead + o.shape[1:]) for o in outs)

    def initial_guesses(self, x: np.ndarray) -> np.ndarray:
        """:meth:`initial_guess` of every row of ``x`` (n, nx): (n, nq); subclasses may vectorise it."""
        return np.array([self.initial_guess(xi) for xi in x])

    def _kernel_python(self, op: str, state: list[np.ndarray]) -> tuple[np.ndarray, ...]:
        """One state on the Python path, the warm start handed over from and back to the kernel."""
        self._kernel_pull_warm()
        self._kernel_off = True
        try:
            if op == "assemble":
                out: tuple = (self.assemble(state[0]),)
            elif op == "dynamics":
                out = self.dynamics(state[0], state[1])
            elif op == "forward":
                out = (self.forward_dynamics(*state),)
            elif op == "inverse":
                out = (self.inverse_dynamics(*state),)
            elif op == "forward_derivatives":
                out = self.forward_dynamics_derivatives(*state)
            else:
                out = self.inverse_dynamics_derivatives(*state)
        finally:
            self._kernel_off = False
        self.__dict__["_kernel"].set_warm(self._warm)
        self._warm_in_kernel = True
        return out

    def kernel_spec(self) -> tuple[list[int], list[float]] | None:
        """This model packed for the compiled kernel (:mod:`ppm_pin.models.kernel`), or None.

        Two flat lists (ints, floats) in the order the kernel's ``read_spec`` reads them: the tree
        (joint types, parents, placements, axes, inertias, armature, gravity), the closure rows
        (type, first row, both frames' parent joints and placements, hinge axis and basis), the
        couplings, springs and dampers, the independent/dependent index sets, the row and column
        weights, warm-start scales, ``q_reference`` and this module's tolerances. None when a
        joint type is not in the kernel.
        """
        from . import kernel

        self._ensure_mobility()
        model, cs = self.model, self.closure_set
        ints: list[int] = [model.njoints - 1]
        reals: list[float] = list(np.asarray(model.gravity.linear, dtype=float))

        def se3(M: pin.SE3) -> None:
            reals.extend(M.rotation.ravel().tolist() + M.translation.tolist())

        for j in range(1, model.njoints):
            joint = model.joints[j]
            code = kernel.joint_code(joint)
            if code is None:
                _log.info("%s: joint type %s is not in the compiled kernel", self.name, joint.shortname())
                return None
            ints += [code, int(model.parents[j])]
            se3(model.jointPlacements[j])
            reals.extend(kernel.joint_axis(joint).tolist())
            inertia = model.inertias[j]
            reals.append(float(inertia.mass))
            reals.extend(np.asarray(inertia.lever).tolist() + np.asarray(inertia.inertia).ravel().tolist())
        reals.extend(np.asarray(model.armature, dtype=float).tolist())
        ints += [cs.n_rows, len(cs.closures)]
        for c in cs.closures:
            f1, f2 = model.frames[c.frame1], model.frames[c.frame2]
            ints += [kernel.CLOSURE_CODES[c.type], c.rows.start, int(f1.parentJoint)]
            se3(f1.placement)
            ints.append(int(f2.parentJoint))
            se3(f2.placement)
            reals.extend((c.axis if c.axis is not None else np.zeros(3)).tolist())
            reals.extend((c.basis if c.basis is not None else np.zeros((3, 2))).ravel().tolist())
        ints.append(len(cs.couplings))
        for cp in cs.couplings:
            ints += [cp.row, cp.iv, cp.iq, int(cp.continuous), cp.iv_ref, cp.iq_ref, int(cp.continuous_ref)]
            reals += [float(cp.ratio), float(cp.offset)]
        ints.append(len(self._springs))
        for iv, iq, cont, k, d, ref in self._springs:
            ints += [iv, iq, int(cont)]
            reals += [float(k), float(d), float(ref)]
        ints += [self.nu, *map(int, self._ind_v), len(self._dep_v), *map(int, self._dep_v)]
        kind_code = {"free": 0, "scalar": 1, "unbounded": 2}
        ints.append(len(self._ind_kind))
        for kind, iq in zip(self._ind_kind, self._ind_q):
            ints += [kind_code[kind], int(iq)]
        ints += [self.nx, len(self._x_scalar)]
        for xi, vi in zip(self._x_scalar, self._v_scalar):
            ints += [int(xi), int(vi)]
        prox = self._prox
        ints += [int(self._vector_space), int(bool(self.warm_start)), int(cs.expressible)]
        ints += [_MAX_NEWTON_STEPS, int(prox.max_iter)]
        for arr in (self._row_w, self._col_w, self._x_scale, self._v_scale, self.q_reference):
            reals.extend(np.asarray(arr, dtype=float).tolist())
        reals += [ASSEMBLY_TOLERANCE, WARM_START_RADIUS, SINGULARITY_TOLERANCE, _QUATERNION_ATOL]
        reals += [float(prox.absolute_accuracy), float(prox.relative_accuracy), float(prox.mu)]
        return ints, reals
