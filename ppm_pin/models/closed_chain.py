"""Reduced dynamics of any closed chain given as an open tree plus closures.

The tree has configuration ``q`` (size ``model.nq``, on Pinocchio's Lie group: ``model.nq != model.nv``
with a free-flyer root or continuous joints) and velocity ``v`` (size ``model.nv``). The
closures and joint couplings give the stacked equations ``phi(q) = 0``, ``K(q) v = 0``,
``K vdot + k(q, v) = 0``, evaluated from Pinocchio frames at each closure placement
(frame 1 on the parent side, frame 2 on the child side; ``R_i`` their world rotations,
``p_i`` their world origins, ``J_i`` their world-aligned 6-row Jacobians with linear rows
first, ``omega_i`` their angular velocities and ``alpha_i``/``a_i`` their classical
accelerations at zero joint acceleration, all in the world frame):

``point`` (3 rows [m])
    :math:`\\phi = p_1 - p_2`, :math:`K = J_1^{lin} - J_2^{lin}`, :math:`k = a_1 - a_2`.
``weld`` (6 rows: 3 [m], 3 [rad])
    the point rows, then :math:`\\phi = \\log_3(R_1 R_2^T)`,
    :math:`K = J_1^{ang} - J_2^{ang}`, :math:`k = \\alpha_1 - \\alpha_2`.
``axis`` (5 rows: 3 [m], 2 [rad])
    the point rows, then with the hinge axis ``e`` (parent placement frame) and two
    unit vectors ``U = [u_1, u_2]`` completing it to a right-handed basis there
    (``u_1 = e x h / |e x h|``, ``u_2 = e x u_1``, ``h`` the x axis unless ``|e_x| >= 0.9``, then y),
    :math:`C = R_1 U`, :math:`e_i = R_i e`, :math:`\\omega_r = \\omega_1 - \\omega_2`:
    :math:`\\phi = C^T (e_2 \\times e_1)`, :math:`K = C^T (J_1^{ang} - J_2^{ang})`,
    :math:`k = C^T(\\alpha_1 - \\alpha_2) + C^T(\\omega_r \\times \\omega_1)` (the exact
    ``Kdot v`` of these rows for any ``v``).
``coupling`` (1 row [rad] or [m])
    :math:`\\phi = q_j - r\\,q_{ref} - o`, :math:`K = e_j - r\\,e_{ref}`, :math:`k = 0`
    (``q`` of a continuous joint is its angle ``atan2(sin, cos)``).

The velocity coordinates split into independent ones ``u = v_I`` (free-flyer root,
actuated joints, idle joints: :mod:`ppm_pin.models.mobility`) and dependent ones ``v_D``.
With ``K = [K_I  K_D]`` (``K_D`` of full column rank; its rows may be redundant, solved in
the least-squares sense, exact for consistent rows),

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

**Independent coordinates.** Pinocchio's names, for the independent coordinates (the tree's own are
``q_tree``, ``v_tree``): ``q`` (size ``nq``) is the independent configuration: for a
free-flyer root its 7 Pinocchio coordinates first (position [m], unit quaternion
``(x, y, z, w)``), then one scalar per independent 1-DoF joint (angle [rad] or position
[m]; a continuous joint's angle, not its ``(cos, sin)`` pair). ``v`` (size ``nv``) is the
independent velocity: the root's 6 (Pinocchio's LOCAL-frame linear then angular velocity),
then the joint rates. The forces ``tau`` and accelerations ``a`` have size ``nv``; ``tau`` may
also be given with the actuated entries only (size ``nu``, the number of actuated joints), the
others being zero. (Below, ``x``, ``u`` and ``u'`` are the same ``q``, ``v`` and ``a`` in the math.)

**One implementation.** Every evaluation (assembly, the velocity map, ``M_u``, ``C_u``,
forward and inverse dynamics, their derivatives, RK4) runs in the compiled core
:mod:`ppm_pin.models._chain` (C++ on Pinocchio's C++ API, ``cpp/chain`` in the source tree,
built when the package is installed). This module is its front: it checks and normalises the
inputs, runs the mobility analysis (:mod:`ppm_pin.models.mobility`), and turns a state the
core does not finish into the typed error, with the numbers the core returned (which state,
the smallest singular value, the residual). Its parts by job: the class here (the queries);
:mod:`ppm_pin.models.chain_construction` (the arguments checked, the model built from a URDF or
a description); :mod:`ppm_pin.models.chain_core` (the compiled evaluators, the states they take,
their failures as typed errors); :mod:`ppm_pin.models.chain_tree` (frames, energies and the
independent coordinates' step, on the tree in Pinocchio). Forward dynamics solves the reduced system
``u' = M_u^{-1}(F - C_u)`` by Cholesky (``aba`` on an open tree); inverse dynamics is
``F = S^T (rnea(q, v, S u' + s) - tau_p)``; its entries on idle joints and on the root are
the forces those coordinates would need (zero for a motion the forward dynamics produced with
zero force there). The test suite checks the core against an independent oracle written in
Python (``tests/oracle``) and against ``pin.constraintDynamics`` built from the same closures
(:func:`ppm_pin.models.pinocchio_constraints.pinocchio_constraints`).

**Assembly.** Given ``x``, the dependent coordinates are found by Newton on the closure
residual, started from the previous solution of the same data when the call is close to it (warm
start, :data:`WARM_START_RADIUS`; moved to first order along the closed set, ``dq_D = S_D dx``,
so a trajectory sampled finely needs one Newton step), else from
:meth:`ClosedChainModel.initial_guess` (the reference configuration with ``x`` set); a failed
Newton falls back to damped Newton (Levenberg-Marquardt) with a backtracking line search from the
same start; only when that fails too is :class:`~ppm_pin.errors.AssemblyError` raised, with the
residual reached.

**Model and data.** As in Pinocchio, the model is immutable and shared; everything an evaluation
writes lives in a :class:`ClosedChainData` (:meth:`ClosedChainModel.create_data`): the compiled
core's workspace (Pinocchio's ``Data``, the work arrays, the warm start, the last failure) and a
``pinocchio.Data`` of the tree (frames, energies). Every evaluation method takes ``data=``;
without it the model uses one data per thread (made on the thread's first call), so threads
never share one. A data serves one thread at a time. What changes the computation is not
settable: :meth:`~ClosedChainModel.with_inertias`, :meth:`~ClosedChainModel.with_q_reference`
and :meth:`~ClosedChainModel.with_closed_reference` return new models;
:attr:`~ClosedChainModel.q_reference` refuses assignment
(:class:`~ppm_pin.errors.ImmutableModelError`). The labels ``name``, ``warnings`` and
``reference_report`` change messages only. The mobility analysis and the compiled evaluators
are built once, on first use, under a lock (at load time this costs nothing: building them
eagerly would add 2.1 ms to the 2.5 ms of the paper's :class:`~ppm_pin.ReferenceModel`).

**History.** With the warm start (the default), a result depends on the data's previous calls,
but only through where Newton stops: every start ends with the closure residual below
:data:`ASSEMBLY_TOLERANCE` (1e-13 m, angle rows times the length scale), so two histories give
dependent coordinates that differ by at most that residual over the smallest scaled singular
value (at least :data:`SINGULARITY_TOLERANCE`): last digits, never the branch, as long as the
trajectory stays on the reference's branch (a warm sequence follows its branch continuously; a
fresh data starts on the branch nearest the reference). Measured along the benchmark paths of
the seven mechanisms of :mod:`ppm_pin.description.examples` (200 states, steps of 3e-3 rad):
dependent coordinates within 7e-13, ``M_u`` and ``C_u`` within 2e-12 of their largest entry.
A fresh data (:meth:`~ClosedChainModel.create_data`) gives a reproducible sequence: the same calls
in the same order give the same bits. ``create_data(warm_start=False)`` gives a history-free
data: every call starts from :meth:`~ClosedChainModel.initial_guess`, its results are those of a
fresh data's first call whatever came before (in a batch too, state by state); it cost 0.9-1.6x
per call on those paths (kept off by default for that, and because a cold start far from the
reference may land on another branch). Within one call, :meth:`~ClosedChainModel.rk4_held`
warm-starts from stage to stage either way. The paper's :class:`~ppm_pin.ReferenceModel` starts
every assembly from its exact closed-form guess: history-free by construction.

**Derivatives.** :meth:`ClosedChainModel.inverse_dynamics_derivatives` differentiates
``F = S^T (ID(q, v, a))`` (``ID = rnea - tau_p``) along the closed set. With ``E`` the
``(model.nv, m)`` matrix holding ``-K_D^+`` on the dependent rows (zero elsewhere) and the closure
velocity ``K v`` and acceleration ``c = K a + k`` differentiated (``V_q = d(Kv)/dq``,
``C_q = dc/dq``, ``C_v = dc/dv``), the implicit-function theorem on ``phi(q) = 0``,
``K v = 0``, ``c = 0`` (independent parts fixed to ``x``, ``u``, ``u'``) gives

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

``dID/dq``, ``dID/dv`` and ``M`` from one ``computeRNEADerivatives`` pass (plus the springs'
and dampers' ``k``, ``d``), ``V_q``, ``C_q``, ``C_v`` from the world-frame kinematics that pass
leaves, and ``H`` from the joint Jacobian columns (``dJ_c = V_b x J_c``, ``V_b`` the world
spatial velocity at ``v = S_l`` of the body of column ``c``: exact for motion subspaces
constant in the joint frame; a model with another joint type, e.g. ``SphericalZYX``, refuses
the derivatives of a closed chain with :class:`~ppm_pin.errors.ModelEvaluationError`).
:meth:`ClosedChainModel.forward_dynamics_derivatives` follows from the inverse ones at
``u' = forward_dynamics(x, u, F)``: ``du'/dx = -M_u^{-1} dF/dx``, ``du'/du = -M_u^{-1} dF/du``,
``du'/dF = M_u^{-1}``. Configuration derivatives are along the tangent of ``x`` (``nv``
columns; a free-flyer root's 6 in its LOCAL frame, as Pinocchio's).

**Singularities.** Where ``K_D`` loses rank the dependent velocities are not defined. The
smallest singular value ``sigma`` of the dimensionless ``W_r K_D W_c``
(:mod:`ppm_pin.models.mobility` for the scaling) is certified on every call (a QR bound, or
the exact SVD when the bound does not certify); below :data:`SINGULARITY_TOLERANCE`,
:class:`~ppm_pin.errors.SingularConfigurationError` is raised naming the state and ``sigma``.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .._arrays import as_flag, as_state_array, real_scalar
from ..description.mechanism import JointCoupling, JointDynamics, LoopClosure
from ..errors import (
    ArgumentTypeError,
    ImmutableModelError,
    InputShapeError,
    ModelEvaluationError,
    ParameterError,
    SingularConfigurationError,
)
from . import chain_construction, chain_tree
from .chain_core import (
    ASSEMBLY_TOLERANCE,
    SINGULARITY_TOLERANCE,
    WARM_START_RADIUS,
    Failure,
    _is_bad_input,
    chain_data,
    checked_states,
    compiled_chain,
    failure_error,
    full_state_failure_error,
    shaped,
)
from .mobility import Mobility, MobilityAnalysis, _joint_of_velocity

if TYPE_CHECKING:
    from ._chain import ChainData as CoreData

__all__ = [
    "ClosedChainModel",
    "ClosedChainData",
    "ConstraintSolution",
    "ASSEMBLY_TOLERANCE",
    "SINGULARITY_TOLERANCE",
    "WARM_START_RADIUS",
]

_log = logging.getLogger(__name__)

_F64 = np.dtype(np.float64)
_ND = np.ndarray
_ABSENT = object()  # an argument the fast path's operation does not take (None is a caller's value)


FLOATING_BASE_LABELS = ("vx", "vy", "vz", "wx", "wy", "wz")
"""Suffixes of a free-flyer root's six velocity coordinates (its LOCAL linear, then angular, velocity)."""


@dataclasses.dataclass(frozen=True)
class ConstraintSolution:
    """Result of the constrained forward dynamics at one or many states.

    Attributes:
        a: Independent accelerations, shape ``(..., nv)``.
        a_tree: Full tree accelerations, shape ``(..., model.nv)``.
        constraint_forces: Closure forces ``lambda`` of ``M a + h - tau_p = tau + K^T lambda``, one
            per closure row (the rows of the module docstring, world frame [N], [N m]); of the
            solutions of redundant rows, ``lambda = (K_D^+)^T r_D`` with the weighted pseudo-inverse
            of the velocity map.
        acceleration_residual: Norm of the closure acceleration ``K a + k``, shape ``(...)``.
    """

    a: np.ndarray
    a_tree: np.ndarray
    constraint_forces: np.ndarray
    acceleration_residual: np.ndarray


class ClosedChainData:
    """One evaluator's workspace of a :class:`ClosedChainModel` (Pinocchio's ``Data``): make it with
    :meth:`ClosedChainModel.create_data` and pass it to any evaluation method as ``data=``.

    It holds all an evaluation writes: the compiled core's ``ChainData`` (Pinocchio's ``Data`` of
    the tree, the work arrays, the warm start of the assembly, the details of the last failure)
    and a ``pinocchio.Data`` of the tree (frames and energies). A data serves one thread at a
    time: the core refuses a second thread that enters it while the first is inside
    (:class:`~ppm_pin.errors.ModelEvaluationError`). A copy or an unpickled data is a fresh one
    of the same (copied) model: the warm start is not carried over.

    Attributes:
        model: The model it belongs to (any other model refuses it).
        warm_start: Whether each assembly starts from this data's previous solution (module
            docstring, *History*).
        core: The compiled core's ``ChainData``.
    """

    __slots__ = ("model", "warm_start", "core", "_tree")
    model: ClosedChainModel
    warm_start: bool
    core: CoreData
    _tree: pin.Data | None

    def __init__(self, model: ClosedChainModel, warm_start: bool, core, tree: pin.Data | None = None) -> None:
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "warm_start", warm_start)
        object.__setattr__(self, "core", core)
        object.__setattr__(self, "_tree", tree)

    def __setattr__(self, name: str, value) -> None:
        raise ImmutableModelError(
            f"ClosedChainData.{name} cannot be set: a data belongs to one model (model.create_data())"
        )

    def __reduce__(self):
        return (_fresh_data, (self.model, self.warm_start))

    def __repr__(self) -> str:
        return f"<ClosedChainData of {self.model.name!r}, warm_start={self.warm_start}>"

    @property
    def tree(self) -> pin.Data:
        """The ``pinocchio.Data`` of the model's tree that frames and energies use (made on first use)."""
        if self._tree is None:
            object.__setattr__(self, "_tree", self.model.model.createData())
        return self._tree

    def reset_warm_start(self) -> None:
        """Forget the last assembled state: the next call starts from the model's ``initial_guess``.

        Raises:
            ModelEvaluationError: another thread is inside this data.
        """
        try:
            self.core.reset_warm()
        except Failure as failure:
            raise ModelEvaluationError(f"{self.model.name}: {failure.args[6]}") from None


def _fresh_data(model: ClosedChainModel, warm_start: bool) -> ClosedChainData:
    """A fresh data of ``model`` (what a copied or unpickled :class:`ClosedChainData` becomes)."""
    return model.create_data(warm_start=warm_start)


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

    Methods accept one state (``q`` of shape ``(nq,)``, ``v`` of ``(nv,)``) or a batch with
    any leading dimensions and return matching leading dimensions. With no free-flyer and
    no idle joint, ``nq = nv = nu`` and ``q`` are the actuated coordinates.

    The model is immutable and shared between threads; every evaluation method takes an
    optional ``data=`` (a :class:`ClosedChainData` of this model, :meth:`create_data`), by
    default the calling thread's own (module docstring, *Model and data* and *History*).

    Example:
        >>> import threading
        >>> import ppm_pin
        >>> from ppm_pin.description import examples
        >>> five_bar = ppm_pin.ClosedChainModel.from_description(examples.five_bar())
        >>> x = five_bar.reference_coordinates()
        >>> data = five_bar.create_data()  # one workspace: a reproducible sequence of calls
        >>> M, C = five_bar.dynamics(x, [0.1, -0.2], data=data)
        >>> worker = threading.Thread(target=five_bar.forward_dynamics, args=(x, [0.1, -0.2], [1.0, 0.0]))
        >>> worker.start(); worker.join()  # the thread evaluates with its own data
    """

    warm_start = True
    """Start assembly from the previous solution when close to it (subclasses with an exact
    :meth:`initial_guess` turn it off)."""

    name: str = "closed-chain"
    """Name used in messages and reports (subclasses set their own)."""

    params: Any = None
    """The model's parameter set of the common interface: None (a loaded mechanism's numbers are its
    bodies' inertias, :meth:`body_inertias`; the paper's reference model sets its Table I)."""

    spin_joints: tuple = ()
    """Ball joints rewritten as three revolute joints because their spin is idle: a tuple of
    :class:`~ppm_pin.models.spin_joints._SpinJoint` (the maps back to the file's ball coordinates)."""

    reference_report: str = "reference configuration as given"
    """How the reference configuration was found (set by :meth:`close_reference`)."""

    warnings: tuple[str, ...] = ()
    """What the file's reader kept although it is not quite right (e.g. an inertia no rigid
    body has), one text per finding (set by :func:`ppm_pin.load`)."""

    _q_reference: np.ndarray
    # the independent coordinates (provisional until the mobility analysis: _independent_state)
    _independent_joints: tuple[str, ...]
    _idle_joints: tuple[str, ...]
    _ind_ids: list[int]
    _ind_v: np.ndarray
    _dep_v: np.ndarray
    _nv: int
    _nq: int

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
        setup = chain_construction.chain_setup(model, closures, actuated_joints, couplings, joint_dynamics)
        self.model = setup.model
        self.closures = setup.closures
        self.couplings = setup.couplings
        self.actuated_joints = setup.actuated_joints
        self._floating = setup.floating
        self.floating_base = setup.floating_base
        self._act_v, self._pas_v = setup.act_v, setup.pas_v
        self._closure_specs = setup.closure_specs
        self._coupling_specs = setup.coupling_specs
        self._spring_specs = setup.spring_specs
        self.joint_dynamics = setup.joint_dynamics
        self.n_rows = setup.n_rows
        self._mobility: Mobility | None = None
        self._length_scale: float | None = None
        self._fresh_caches()
        self._set_q_reference(pin.neutral(self.model) if q_reference is None else q_reference)
        self._set_independent([])

    # ----------------------------------------------------- caches, copies, data
    def _fresh_caches(self) -> None:
        """No compiled evaluator yet, a new lock and no per-thread data (construction, copies, unpickling)."""
        self._lock = threading.RLock()  # guards the lazy builds: the mobility analysis, the compiled models
        self._local = threading.local()  # each thread's default data (.data, .core) and tree Data (.tree)
        self._cms: dict[bool, object] = {}  # compiled ChainModel by warm start, published whole
        self._probe: tuple | None = None  # (ChainModel, ChainData) of the mobility analysis, under the lock
        self._core_box: tuple[np.ndarray, np.ndarray] | None = None  # _input_box() when compiled

    def __getstate__(self) -> dict:
        """The model without its caches (compiled objects, lock, per-thread data): rebuilt on first use."""
        state = dict(vars(self))
        for key in ("_lock", "_local", "_cms", "_probe", "_core_box"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        vars(self).update(state)
        self._fresh_caches()

    def _derived(self, **changes) -> ClosedChainModel:
        """A new model of this class: this one's state with ``changes`` and fresh caches."""
        out = object.__new__(type(self))
        out.__setstate__({**self.__getstate__(), **changes})
        return out

    @property
    def data(self) -> pin.Data:
        """The calling thread's ``pinocchio.Data`` of :attr:`model` (the one its default
        :class:`ClosedChainData` uses for frames and energies): each thread gets its own."""
        try:
            return self._local.tree
        except AttributeError:
            tree = self._local.tree = self.model.createData()
            return tree

    def create_data(self, *, warm_start: bool | None = None) -> ClosedChainData:
        """A new workspace for this model's evaluations (Pinocchio's ``model.createData()``).

        Pass it as ``data=`` to any evaluation method; give each thread its own (without ``data=``
        the model uses the calling thread's default one).

        Args:
            warm_start: Start each assembly from this data's previous solution when the state is
                near it (default: the class's :attr:`warm_start`): fast along trajectories, with
                results that depend on the data's history in their last digits. False: every call
                starts from :meth:`initial_guess`, the same bits whatever came before (module
                docstring, *History*).

        The snake-case name follows the package's (``mass_matrix``, ``forward_dynamics``); it is
        Pinocchio's ``createData``.
        """
        warm = self.warm_start if warm_start is None else as_flag(warm_start, "warm_start")
        cm = self._compiled_model(warm)
        return ClosedChainData(self, warm, chain_data(cm, self._core_box))

    def _thread_data(self) -> ClosedChainData:
        """The calling thread's default data (made on its first call)."""
        local = self._local
        try:
            return local.data
        except AttributeError:
            warm = self.warm_start
            data = ClosedChainData(
                self, warm, chain_data(self._compiled_model(warm), self._core_box), self.data
            )
            local.data, local.core = data, data.core
            return data

    def compiled_loop_data(self):
        """The core's data that a compiled loop (:func:`~ppm_pin.models.chain_runs.closed_loop`) evaluates
        this model on: the calling thread's default data's, the one calls without ``data=`` use, so
        the loop's evaluations are the front's, in the same sequence. None when the core cannot
        evaluate the model alone: a subclass's :meth:`initial_guess` (a seed computed in Python per
        state), or a free-flyer root (coordinates not a vector space)."""
        if self._seeded or self._nq != self._nv:
            return None
        return self._core_of(None)

    def _checked_data(self, data) -> ClosedChainData:
        """``data`` when it is a :class:`ClosedChainData` of this model, else the typed error."""
        if not isinstance(data, ClosedChainData):
            raise ArgumentTypeError(
                f"data must be a ClosedChainData of this model (model.create_data()), got "
                f"{type(data).__name__} {data!r:.80}"
            )
        if data.model is not self:
            raise ArgumentTypeError(
                f"data belongs to another model ({data.model.name!r}); a data holds its own model's compiled "
                f"core: make one for {self.name!r} with its create_data()"
            )
        return data

    def _core_of(self, data):
        """The core ``ChainData`` of ``data`` (checked), or of the calling thread's default data (None)."""
        if data is None:
            try:
                return self._local.core
            except AttributeError:
                return self._thread_data().core
        return self._checked_data(data).core

    def _tree_of(self, data) -> pin.Data:
        """The ``pinocchio.Data`` of the tree of ``data`` (checked), or the calling thread's (None)."""
        return self.data if data is None else self._checked_data(data).tree

    def _compiled_model(self, warm: bool):
        """The compiled ``ChainModel`` of the current coordinates with this warm start (built once, locked)."""
        cm = self._cms.get(warm)
        if cm is None:
            with self._lock:
                cm = self._cms.get(warm)
                if cm is None:
                    self._ensure_mobility()
                    if not self._cms:
                        self._core_box = self._input_box()
                    cm = self._compiled(self._ind_ids, self._q_reference, warm)
                    self._cms = {**self._cms, warm: cm}  # published whole: readers see it built or absent
        return cm

    # ------------------------------------------------------------------ set-up
    @classmethod
    def from_urdf_string(
        cls,
        xml: str | bytes,
        actuated_joints: Sequence[str] | None = None,
        closures: Sequence[LoopClosure] | None = None,
        q_reference: np.ndarray | None = None,
    ) -> ClosedChainModel:
        """As :meth:`from_urdf`, from the URDF text itself (``str``, or ``bytes`` of an XML document).

        Raises:
            ArgumentTypeError: ``xml`` is neither ``str`` nor ``bytes``.
            DescriptionError: empty or non-XML text (the parser's line), and every fault
                :meth:`from_urdf` names.
        """
        return chain_construction.from_urdf_string(cls, xml, actuated_joints, closures, q_reference)

    @classmethod
    def from_urdf(
        cls,
        path,
        actuated_joints: Sequence[str] | None = None,
        closures: Sequence[LoopClosure] | None = None,
        q_reference: np.ndarray | None = None,
    ) -> ClosedChainModel:
        """Load a URDF; closures from its ``<loop>`` elements and actuated joints
        from its ``<transmission>`` elements unless given explicitly.

        The file is read and checked by the URDF+ reader (:mod:`ppm_pin.description.urdf_plus`:
        XML, tree, inertias, loops) before Pinocchio builds the tree; its ``<mimic>`` and
        ``<coupling>`` elements become couplings, as in :func:`ppm_pin.load`. Unlike
        :func:`ppm_pin.load` it does not apply the joints' ``<dynamics>`` (a warning names them)
        and does not search for a closed, nonsingular reference (``q_reference`` is the Newton
        start as given, default neutral).

        Raises:
            ArgumentTypeError: ``path`` is not a ``str`` or ``os.PathLike``.
            DescriptionError: a missing file, a directory, an empty, truncated or non-XML file,
                a tree or loop fault (naming the file, the element and its line), and bad
                ``actuated_joints``, ``closures`` or ``q_reference``.
        """
        return chain_construction.from_urdf(cls, path, actuated_joints, closures, q_reference)

    @classmethod
    def from_description(
        cls, desc, actuated: Sequence[str] | None = None, q_reference: np.ndarray | None = None
    ) -> ClosedChainModel:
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
        return chain_construction.from_description(cls, desc, actuated, q_reference)

    def _checked_reference(self, q) -> np.ndarray:
        from ..description.mechanism import check_configuration

        return np.array(check_configuration(self.model, q), dtype=float, copy=True)

    def _set_q_reference(self, q) -> None:
        """Set the cold Newton start while the model is being built (subclasses' constructors)."""
        self._q_reference = self._checked_reference(q)
        self._cms = {}

    @property
    def q_reference(self) -> np.ndarray:
        """The cold Newton start of assembly: a full configuration near the wanted branch, ``(model.nq,)``.

        Not settable (the model is shared): :meth:`with_q_reference` returns a model with another."""
        return self._q_reference

    @q_reference.setter
    def q_reference(self, value) -> None:
        raise ImmutableModelError(
            f"{self.name}: q_reference cannot be changed, a model is immutable (threads share it); "
            "model.with_q_reference(q) returns the model with another cold Newton start"
        )

    def with_q_reference(self, q_reference) -> ClosedChainModel:
        """The same mechanism with another cold Newton start of assembly (a full configuration
        ``(model.nq,)`` near the wanted branch); its mobility analysis is redone there, on first use.

        Raises:
            DescriptionError: ``q_reference`` is not a configuration of the tree (its shape, a
                non-finite value, a quaternion that is not of unit norm).
        """
        return self._derived(
            _q_reference=self._checked_reference(q_reference),
            _mobility=None,
            reference_report=ClosedChainModel.reference_report,
            **self._independent_state([]),
        )

    def _independent_state(self, idle: list[str]) -> dict:
        """The attributes of the independent coordinates with these idle joints (provisional without
        the mobility analysis: the root and the actuated joints)."""
        model = self.model
        root = [str(self.floating_base)] if self._floating else []
        joints = root + list(self.actuated_joints) + list(idle)
        ind_ids = [int(model.getJointId(n)) for n in joints]
        ind_v: list[int] = []
        for jid in ind_ids:
            joint = model.joints[jid]
            ind_v += range(joint.idx_v, joint.idx_v + joint.nv)
        nv = len(ind_v)
        return {
            "_independent_joints": tuple(joints),
            "_idle_joints": tuple(idle),
            "_ind_ids": ind_ids,
            "_ind_v": np.array(ind_v, dtype=int),
            "_dep_v": np.array([i for i in range(model.nv) if i not in set(ind_v)], dtype=int),
            "_nv": nv,
            "_nq": nv + (1 if self._floating else 0),
        }

    def _set_independent(self, idle: list[str]) -> None:
        vars(self).update(self._independent_state(idle))
        self._cms = {}

    @property
    def nq(self) -> int:
        """Size of the independent configuration ``q`` (a free-flyer root's 7, then one per joint)."""
        self._ensure_mobility()
        return self._nq

    @property
    def nv(self) -> int:
        """Size of the independent velocity ``v``, of the accelerations ``a`` and of the forces ``tau`` (a
        free-flyer root's 6, then one per joint)."""
        self._ensure_mobility()
        return self._nv

    @property
    def independent_joints(self) -> tuple[str, ...]:
        """The joints of the independent coordinates: a free-flyer root, the actuated, then the idle joints."""
        self._ensure_mobility()
        return self._independent_joints

    @property
    def idle_joints(self) -> tuple[str, ...]:
        """The unactuated joints that are independent coordinates (the mobility analysis finds them)."""
        self._ensure_mobility()
        return self._idle_joints

    @property
    def bodies(self) -> tuple[str, ...]:
        """The bodies' names: the joints of ``model`` (each carries its links' merged inertia)."""
        return tuple(self.model.names[1:])

    def body_inertias(self) -> list[pin.Inertia]:
        """Each body's spatial inertia (mass [kg], centre of mass [m] and rotational inertia at it
        [kg m^2], in its joint frame), in the order of :attr:`bodies` (copies)."""
        return [pin.Inertia(self.model.inertias[j]) for j in range(1, self.model.njoints)]

    def with_inertias(self, inertias, name: str | None = None) -> ClosedChainModel:
        """The same mechanism with other body inertias (e.g. a perturbed plant of a Monte-Carlo run).

        Kinematics, closures, couplings, joint dynamics, the independent coordinates and the
        reference configuration are kept (the mobility analysis is not repeated); the compiled
        evaluator is built afresh for the new inertias on first use. ``inertias``: one
        ``pinocchio.Inertia`` per body of :attr:`bodies`, each physically consistent (mass > 0 or
        a zero inertia, rotational inertia symmetric positive semi-definite at the centre of mass,
        satisfying the triangle inequalities).
        """
        inertias = chain_construction.checked_inertias(inertias, self.bodies)
        self._ensure_mobility()
        model = pin.Model(self.model)
        for j, inertia in enumerate(inertias, start=1):
            model.inertias[j] = pin.Inertia(inertia)
        # This state with the new tree and fresh caches (the compiled evaluators built again on first use).
        out = self._derived(model=model, _length_scale=self.length_scale)
        if name is not None:
            out.name = name
        return out

    def _compiled(self, independent: list[int], q_reference: np.ndarray, warm_start: bool):
        """A compiled ``ChainModel`` of this tree and closures with these independent joints."""
        return compiled_chain(
            self.model,
            self._closure_specs,
            self._coupling_specs,
            self._spring_specs,
            independent,
            q_reference,
            warm_start,
            self.name,
        )

    @property
    def length_scale(self) -> float:
        """Largest joint or closure-frame offset from its parent joint [m] (1 m if all are zero):
        the length that makes angle rows and rates comparable with length ones."""
        if self._length_scale is None:
            self._length_scale = float(self._probe_engine()[0].length_scale)
        return self._length_scale

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the independent (velocity) coordinates, in the order of ``v``.

        A free-flyer root's six first (``{root}.vx`` ... ``{root}.wz``, its LOCAL twist), then
        the independent joints by name (actuated, then idle).
        """
        return self._coordinate_kinds()[0]

    @property
    def linear_coordinates(self) -> tuple[bool, ...]:
        """Per coordinate of :attr:`coordinates`: True for a length [m], False for an angle [rad]."""
        return self._coordinate_kinds()[1]

    def _coordinate_kinds(self) -> tuple[tuple[str, ...], tuple[bool, ...]]:
        self._ensure_mobility()
        labels: list[str] = []
        linear: list[bool] = []
        for name in self.independent_joints:
            if name == self.floating_base:
                labels += [f"{name}.{s}" for s in FLOATING_BASE_LABELS]
                linear += [True] * 3 + [False] * 3
                continue
            short = self.model.joints[self.model.getJointId(name)].shortname()
            labels.append(name)
            linear.append("Prismatic" in short or short.startswith("JointModelP"))
        return tuple(labels), tuple(linear)

    @property
    def nu(self) -> int:
        """Number of actuated inputs (the actuated joints, as crocoddyl's ``nu``): ``tau`` may be given
        with these entries only (the first ones of the independent coordinates after a free-flyer root)."""
        return len(self.actuated_joints)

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
        """Indices of the independent coordinates in the tree's ``v_tree`` (root, actuated, idle; read-only copy)."""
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

    # ------------------------------------------------------------ mobility
    def _probe_engine(self):
        """The compiled evaluator of the mobility analysis (root and actuated joints independent).

        Its ``ChainData`` is the model's own: used only under :attr:`_lock` (the analysis, the
        closed reference's report)."""
        if self._probe is None:
            with self._lock:
                if self._probe is None:
                    root = [1] if self._floating else []
                    ids = root + [int(self.model.getJointId(n)) for n in self.actuated_joints]
                    cm = self._compiled(ids, self._q_reference, self.warm_start)
                    self._probe = (cm, chain_data(cm))
        return self._probe

    def _ensure_mobility(self) -> None:
        if self._mobility is not None:
            return
        with self._lock:  # one thread analyses; the others wait for its result
            if self._mobility is None:
                self._analyse_mobility()

    def _analyse_mobility(self) -> None:
        """The mobility analysis at the closed reference: the idle joints, then the analysis published
        (:attr:`_mobility` last, so a reader that sees it sees the final coordinates)."""
        cm, data = self._probe_engine()
        analysis = MobilityAnalysis(self, data, cm, lambda q: f"{self._x_name()}={self._x_of(q).tolist()}")
        mob, idle, search = analysis.run(self._q_reference)
        self._set_independent(idle)
        q = mob.configuration
        if self.n_rows and len(self._dep_v):
            sv = np.linalg.svd(analysis.weighted(q, list(self._dep_v)), compute_uv=False)
            sigma = float(sv[-1]) if len(sv) == len(self._dep_v) else 0.0
            if sigma < SINGULARITY_TOLERANCE:
                raise SingularConfigurationError(
                    f"mobility analysis: the closed reference configuration is singular (smallest singular "
                    f"value of the scaled closure Jacobian {sigma:.3e} < {SINGULARITY_TOLERANCE:g}); give "
                    "q_reference on the wanted branch"
                )
        if idle:
            _log.info("idle degrees of freedom (unactuated independent coordinates): %s", idle)
        self._reference_search = search
        self._mobility = dataclasses.replace(
            mob,
            independent_joints=self._independent_joints,
            independent_velocity_indices=tuple(int(i) for i in self._ind_v),
            dependent_joints=tuple(self._dependent_names()),
        )

    def with_closed_reference(self) -> ClosedChainModel:
        """The same model with the closed, nonsingular configuration of the mobility analysis as its
        reference (the cold Newton start of assembly; the analysis is kept, it was made there).

        :meth:`from_description` returns this; :attr:`reference_report` of the new model says how
        far the reference moved and which branch it chose.
        """
        start = self._q_reference
        mob = self.mobility
        q = mob.configuration.copy()
        search = getattr(self, "_reference_search", "the start pose closed by damped Newton")
        with self._lock:  # the probe's ChainData is the model's own
            cm, data = self._probe_engine()
            report = chain_construction.closed_reference_report(
                self.model, cm, data, start, q, self._dep_v, search
            )
        _log.info("%s", report)
        return self._derived(_q_reference=q, reference_report=report, _length_scale=self.length_scale)

    def _dependent_names(self) -> list[str]:
        names: list[str] = []
        for i in self._dep_v:
            name = self.model.names[_joint_of_velocity(self.model, int(i))]
            if name not in names:
                names.append(name)
        return names

    # ------------------------------------------------ independent configuration
    def _x_of(self, q: np.ndarray) -> np.ndarray:
        """The independent coordinates ``x`` of a full configuration ``q`` (model.nq,)."""
        out: list[float] = []
        for jid in self._ind_ids:
            joint = self.model.joints[jid]
            iq = joint.idx_q
            if self._floating and jid == 1:
                out += q[iq : iq + 7].tolist()
            elif joint.nq == 2:
                out.append(math.atan2(q[iq + 1], q[iq]))
            else:
                out.append(float(q[iq]))
        return np.array(out)

    def _x_name(self) -> str:
        return "q"

    def initial_guess(self, q: np.ndarray) -> np.ndarray:
        """Cold Newton start for assembly: ``q_reference`` (the core sets the independent coordinates ``q``).

        Subclasses that know their mechanism may return a better guess (it only selects the
        assembly branch and saves iterations; the closure is always solved and checked in the
        core).
        """
        q = as_state_array(q, "q", self.nq)
        if q.ndim != 1:
            raise InputShapeError(
                f"initial_guess takes one state q of shape ({self.nq},), got shape {q.shape}"
            )
        return self.q_reference.copy()

    def initial_guesses(self, q: np.ndarray) -> np.ndarray:
        """:meth:`initial_guess` of every row of ``q`` (n, nq): (n, model.nq); subclasses may vectorise it."""
        q = as_state_array(q, "q", self.nq)
        if q.ndim != 2:
            raise InputShapeError(
                f"initial_guesses takes states q of shape (n, {self.nq}), got shape {q.shape}"
            )
        return np.array([self.initial_guess(qi) for qi in q]).reshape(len(q), self.model.nq)

    def _seed(self, q: np.ndarray):
        """The Newton seed of one state ``q`` (nq,) for the core: :meth:`initial_guess`.

        Used only by subclasses that define :meth:`initial_guess`; they may return it as a list
        of ``model.nq`` floats (cheaper than an array)."""
        return np.ascontiguousarray(self.initial_guess(q), dtype=float)

    _seeded = False
    """True on subclasses that define :meth:`initial_guess` (set by ``__init_subclass__``)."""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        if "initial_guess" in vars(cls):
            cls._seeded = True

    def reset_warm_start(self, data: ClosedChainData | None = None) -> None:
        """Forget the last assembled state of ``data`` (default: the calling thread's): its next call
        starts from :meth:`initial_guess`, as a fresh data's first call."""
        (self._thread_data() if data is None else self._checked_data(data)).reset_warm_start()

    def reference_coordinates(self) -> np.ndarray:
        """Independent coordinates ``q`` (size ``nq``) of the closed reference configuration."""
        return self._x_of(self.mobility.configuration)

    def independent_coordinates(self, q_tree) -> np.ndarray:
        """Independent coordinates ``q`` of full tree configuration(s) ``q_tree``, shape ``(..., nq)``."""
        self._ensure_mobility()
        q_tree = as_state_array(q_tree, "q_tree", self.model.nq)
        flat = q_tree.reshape(-1, self.model.nq)
        return np.array([self._x_of(qi) for qi in flat]).reshape(q_tree.shape[:-1] + (self.nq,))

    def integrate(self, q, v, dt: float) -> np.ndarray:
        """``q`` advanced by the velocity ``v`` for ``dt`` [s] (the root on its Lie group, scalars linearly)."""
        self._ensure_mobility()
        q = as_state_array(q, "q", self.nq).copy()
        v = as_state_array(v, "v", self.nv)
        dt = real_scalar(dt, "dt", "s")
        return chain_tree.integrated(q, v, dt, bool(self._floating))

    # ------------------------------------------------------------------ input box
    def _input_box(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Hook for subclasses: the box ``(lower, upper)`` on ``x`` the core checks before it evaluates a
        state (a state outside raises :meth:`_out_of_box`), or None (the default).

        Read once, when the first evaluator is built, and handed to every data (the box is part of
        the immutable model: a subclass with another box is another model).
        """
        return None

    def _out_of_box(self, x: np.ndarray, name: str) -> Exception:
        """The error for a state ``x`` outside :meth:`_input_box` (subclasses name their own)."""
        return ParameterError(f"{self.name}: {name} = {x.tolist()} is outside the model's input box")

    # ------------------------------------------------------------------ evaluation
    def _sizes(self, names) -> list[int]:
        self._ensure_mobility()
        return [self._nq if n in ("q", "x") else self._nv for n in names]

    def _states(self, arrays, names, sizes=None):
        """The checked, broadcast states of ``arrays``: ``(lead shape, flat (n, k) float64 C-contiguous arrays)``.

        ``lead`` is None for one state (the flat arrays are then ``(k,)``)."""
        return checked_states(arrays, names, self._sizes(names) if sizes is None else sizes)

    def _guesses(self, flat_x: np.ndarray):
        if not self._seeded:
            return None
        if flat_x.ndim == 1:
            return np.ascontiguousarray(self.initial_guess(flat_x), dtype=float)
        return np.ascontiguousarray(self.initial_guesses(flat_x), dtype=float)

    def _forces_arg(self, F):
        """Forces on all independent coordinates: ``F`` of size ``nv``, or ``nu`` (the rest zero)."""
        self._ensure_mobility()
        if self.nu != self.nv:
            arr = np.asarray(F, dtype=float) if not isinstance(F, np.ndarray) else F
            if arr.ndim >= 1 and arr.shape[-1] == self.nu:
                arr = as_state_array(arr, "tau", self.nu)
                full = np.zeros(arr.shape[:-1] + (self.nv,))
                full[..., self._actuated_in_u()] = arr
                return full
        return F

    def _actuated_in_u(self) -> np.ndarray:
        start = 6 * self._floating
        return np.arange(start, start + self.nu)

    def _evaluate(self, op: str, arrays, names, *extra, data=None):
        """``op`` of the core on ``arrays`` (user inputs of any leading shape): its outputs, shaped alike."""
        core = self._core_of(data)
        lead, flat = self._states(arrays, names)
        guess = self._guesses(flat[0])
        try:
            out = getattr(core, op)(*extra, *flat, guess)
        except Failure as failure:
            raise self._error(failure, flat, names) from None
        return shaped(out, lead)

    def _fast(self, op: str, data, x, u=_ABSENT, w=_ABSENT, forward=None):
        """``op`` of the core straight on the caller's arrays ``x`` (then ``u``, ``w`` when given) when
        they are exactly one state's (or a batch's) float64 arrays; None when they are not (the
        checked route takes them). ``data``: the caller's (None: the thread's); ``forward``: the
        derivatives' direction (their first argument). No ``*args``: a call with fixed arguments
        is the interpreter's fast one (the hot single-state path)."""
        if data is None:
            try:
                core = self._local.core
            except AttributeError:
                return None  # the thread's first call: the checked route makes its data
        elif type(data) is ClosedChainData and data.model is self:
            core = data.core
        else:
            return None  # the checked route names what is wrong with it
        # exactly what the core reads: plain, native, C-contiguous float64
        if type(x) is not _ND or x.dtype is not _F64 or not x.flags.c_contiguous:
            return None
        if u is not _ABSENT and (type(u) is not _ND or u.dtype is not _F64 or not u.flags.c_contiguous):
            return None
        if w is not _ABSENT and (type(w) is not _ND or w.dtype is not _F64 or not w.flags.c_contiguous):
            return None
        seed = None
        if self._seeded:
            if x.size != self._nq:  # a batch: the checked route computes its seeds
                return None
            seed = self._seed(x if x.ndim == 1 else x.reshape(-1))
        try:
            if u is _ABSENT:
                return getattr(core, op)(x, seed)
            if w is _ABSENT:
                return getattr(core, op)(x, u, seed)
            if forward is None:
                return getattr(core, op)(x, u, w, seed)
            return core.derivatives(forward, x, u, w, seed)
        except (TypeError, ValueError):
            return None  # not exactly what the core takes: the checked route
        except Failure as failure:
            if _is_bad_input(failure):
                return None  # the checked route names the bad value
            args: list = [a for a in (x, u, w) if a is not _ABSENT]
            raise self._error(failure, args, self._op_names[op]) from None

    _op_names = {
        "dynamics": ("q", "v"),
        "forward": ("q", "v", "tau"),
        "inverse": ("q", "v", "a"),
        "inverse_derivatives": ("q", "v", "a"),
        "forward_derivatives": ("q", "v", "tau"),
        "assemble": ("q",),
    }

    def _error(self, failure, flat: list[np.ndarray], names) -> Exception:
        """The typed error of a state the core did not finish (``failure.args``: status, state index,
        coordinate index, sigma, residual, value, message, the coordinates outside the box)."""
        return failure_error(failure, flat, names, **self._failure_context())

    def _failure_context(self) -> dict:
        """What :func:`~ppm_pin.models.chain_core.failure_error` names besides the state."""
        return {
            "model_name": self.name,
            "nx": self._nq,
            "x_name": self._x_name(),
            "dependent": self._dependent_names,
            "out_of_box": self._out_of_box,
        }

    # ----------------------------------------------------------- public API
    def assemble(self, q, q_start=None, data: ClosedChainData | None = None) -> np.ndarray:
        """Full tree configuration(s) ``(..., model.nq)`` that close every loop at the independent ``q``.

        Args:
            q: Independent configuration(s) ``(..., nq)``.
            q_start: A full configuration to continue from (its independent coordinates are
                replaced by ``q``): Newton starts there and so stays on its branch. Default:
                the previous solution when ``q`` is within :data:`WARM_START_RADIUS` of it
                (state-by-state calls along a trajectory), else :meth:`initial_guess`.
            data: The workspace (:meth:`create_data`; default: the calling thread's), as for every
                evaluation method below.

        Raises :class:`AssemblyError` when the loops cannot close.
        """
        if q_start is None:
            out = self._fast("assemble", data, q)
            if out is not None:
                return out
        core = self._core_of(data)
        lead, (x,) = self._states((q,), ("q",))
        if q_start is not None:
            qs = as_state_array(q_start, "q_start", self.model.nq)
            if qs.ndim != 1:
                raise InputShapeError(f"q_start must be one configuration ({self.model.nq},), got {qs.shape}")
            guess = np.ascontiguousarray(np.broadcast_to(qs, x.shape[:-1] + qs.shape), dtype=float)
        else:
            guess = self._guesses(x)
        try:
            q_tree = core.assemble(x, guess, q_start is not None)
        except Failure as failure:
            raise self._error(failure, [x], ("q",)) from None
        return q_tree if lead is None else q_tree.reshape(lead + (self.model.nq,))

    def full_state(self, q, v, data: ClosedChainData | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Consistent full ``(q_tree, v_tree)`` for one independent state."""
        self._ensure_mobility()
        lead, _ = self._states((q, v), ("q", "v"))
        if lead is not None:
            raise InputShapeError(
                f"full_state takes one state: q of shape ({self.nq},) and v of shape ({self.nv},)"
            )
        return self._evaluate("full_state", (q, v), ("q", "v"), data=data)

    def velocity_map(self, q, data: ClosedChainData | None = None) -> np.ndarray:
        """S(q_tree) of ``v_tree = S u``, shape ``(..., model.nv, nv)``."""
        return self._evaluate("velocity_map", (q,), ("q",), data=data)

    def mass_matrix(self, q, data: ClosedChainData | None = None) -> np.ndarray:
        """Reduced mass matrix ``M_u = S^T M S`` [kg, kg m, kg m^2], shape ``(..., nv, nv)``."""
        self._ensure_mobility()
        qa = as_state_array(q, "q", self._nq)
        return self.dynamics(qa, np.zeros(qa.shape[:-1] + (self._nv,)), data=data)[0]

    def bias(self, q, v, data: ClosedChainData | None = None) -> np.ndarray:
        """Reduced velocity, gravity and spring terms ``C_u = S^T (M s + h - tau_p)`` [N, N m], ``(..., nv)``."""
        return self.dynamics(q, v, data=data)[1]

    def dynamics(self, q, v, data: ClosedChainData | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(M_u, C_u)`` in one pass, shapes ``(..., nv, nv)`` and ``(..., nv)``."""
        out = self._fast("dynamics", data, q, v)
        if out is not None:
            return out
        return self._evaluate("dynamics", (q, v), ("q", "v"), data=data)

    def dynamics_from_full_state(
        self, q_tree, v_tree, data: ClosedChainData | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(M_u, C_u)`` at one consistent full tree state ``q_tree`` (model.nq,), ``v_tree`` (model.nv,) (no assembly).

        ``q_tree`` must close the loops and ``v_tree`` satisfy ``K v_tree = 0`` (e.g. from :meth:`full_state`
        or a simulator of the full tree); only ``v_tree``'s independent entries enter.
        """
        if type(q_tree) is _ND and type(v_tree) is _ND:
            try:
                return self._core_of(data).dynamics_from_full_state(q_tree, v_tree)
            except (TypeError, ValueError, Failure):
                pass  # the checked route below
        core = self._core_of(data)
        qc = as_state_array(q_tree, "q_tree", self.model.nq)
        vc = as_state_array(v_tree, "v_tree", self.model.nv)
        if qc.ndim != 1 or vc.ndim != 1:
            raise InputShapeError(
                f"dynamics_from_full_state takes one state, got q_tree{qc.shape} and v_tree{vc.shape}"
            )
        qc, vc = np.ascontiguousarray(qc, dtype=float), np.ascontiguousarray(vc, dtype=float)
        try:
            return core.dynamics_from_full_state(qc, vc)
        except Failure as failure:
            raise full_state_failure_error(failure, qc, vc, **self._failure_context()) from None

    def forward_dynamics(self, q, v, tau, data: ClosedChainData | None = None) -> np.ndarray:
        """Independent accelerations ``u'`` under forces ``tau`` (size ``nv``, or ``nu`` with the rest zero).

        The reduced system ``M_u u' = tau - C_u`` solved by Cholesky (``aba`` on an open tree).
        """
        out = self._fast("forward", data, q, v, tau)
        if out is not None:
            return out
        return self._evaluate("forward", (q, v, self._forces_arg(tau)), ("q", "v", "tau"), data=data)

    def solve_constrained(self, q, v, tau, data: ClosedChainData | None = None) -> ConstraintSolution:
        """Forward dynamics with the full accelerations, closure forces and residual."""
        ddq, lam, res = self._evaluate(
            "solve_constrained", (q, v, self._forces_arg(tau)), ("q", "v", "tau"), data=data
        )
        return ConstraintSolution(
            a=ddq[..., self._ind_v], a_tree=ddq, constraint_forces=lam, acceleration_residual=res
        )

    def constraint_forces(self, q, v, tau, data: ClosedChainData | None = None) -> np.ndarray:
        """Closure forces ``lambda`` (see :class:`ConstraintSolution`)."""
        return self.solve_constrained(q, v, tau, data=data).constraint_forces

    def inverse_dynamics(self, q, v, a, data: ClosedChainData | None = None) -> np.ndarray:
        """Forces ``tau = S^T (rnea(q_tree, v_tree, S u' + s) - tau_p)`` on every independent coordinate.

        The entries on idle joints and the root are the forces those unactuated coordinates
        would need for the motion (zero for a motion they can follow freely).
        """
        out = self._fast("inverse", data, q, v, a)
        if out is not None:
            return out
        return self._evaluate("inverse", (q, v, a), ("q", "v", "a"), data=data)

    def inverse_dynamics_derivatives(
        self, q, v, a, data: ClosedChainData | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Analytical derivatives of :meth:`inverse_dynamics`: ``(dF_dq, dF_dqd, dF_dqdd)``, each ``(..., nv, nv)``.

        Derivatives with respect to the independent configuration are along its tangent (size
        ``nv``: a free-flyer root's 6 in its LOCAL frame, as Pinocchio's ``q`` derivatives; then
        one per scalar joint). ``dF_dqdd`` is the reduced mass matrix ``M_u``. Method: module
        docstring, *Derivatives*.
        """
        out = self._fast("inverse_derivatives", data, q, v, a, False)
        if out is not None:
            return out
        return self._evaluate("derivatives", (q, v, a), ("q", "v", "a"), False, data=data)

    def forward_dynamics_derivatives(
        self, q, v, tau, data: ClosedChainData | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Analytical derivatives of :meth:`forward_dynamics`: ``(dqdd_dq, dqdd_dqd, dqdd_dF)``.

        Shapes ``(..., nv, nv)``, ``(..., nv, nv)`` and ``(..., nv, nF)`` (``nF`` the size of ``tau``
        as given: ``nv``, or ``nu`` for the actuated entries only). From the inverse dynamics
        ``tau = G(x, u, u')`` at ``u' = forward_dynamics(x, u, tau)``: ``dqdd_dq = -M_u^{-1} dG/dx``,
        ``dqdd_dqd = -M_u^{-1} dG/du``, ``dqdd_dF = M_u^{-1}`` (columns of the given entries).
        Configuration derivatives are along the tangent, as in :meth:`inverse_dynamics_derivatives`.
        """
        out = self._fast("forward_derivatives", data, q, v, tau, True)
        if out is not None:
            return out
        tau_full = self._forces_arg(tau)
        dx, du, dF = self._evaluate("derivatives", (q, v, tau_full), ("q", "v", "tau"), True, data=data)
        if tau_full is not tau:
            dF = dF[..., self._actuated_in_u()]
        return dx, du, dF

    def rk4_held(
        self, q, v, tau, dt: float, n_steps: int, data: ClosedChainData | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``n_steps`` classical RK4 steps of ``dt`` [s] with the force ``tau`` held (a zero-order hold).

        Integrates ``x' = u``, ``u' = forward_dynamics(x, u, tau)`` from ``(q, v)``, shapes
        ``(nv,)`` or ``(n_runs, nv)`` (``tau`` of size ``nv``, or ``nu``); returns ``(q, v)``, each
        ``(..., n_steps, nv)``: the state after every step. The arithmetic is that of
        :func:`ppm_pin.models.integration.rk4_step`, in the core (assembly warm-started from stage
        to stage). The independent coordinates must be a vector space (no free-flyer root).
        """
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
        core = self._core_of(data)
        names = ("q", "v", "tau")
        args = (q, v, tau)
        if all(
            type(a) is _ND and a.dtype is _F64 and a.flags.c_contiguous and a.shape == (1, self._nv)
            for a in args
        ):
            x0, u0, Fh = args  # one run as the simulation passes it
            single = False
        else:
            lead, (x0, u0, Fh) = self._states((q, v, self._forces_arg(tau)), names)
            single = lead is None
            if not single and len(lead) > 1:
                raise InputShapeError(
                    f"rk4_held takes (nv,) or (n_runs, nv) states, got leading shape {lead}"
                )
        guess = self._seed(x0.reshape(-1)) if self._seeded and x0.size == self._nq else self._guesses(x0)
        try:
            return core.rk4_held(x0, u0, Fh, guess, dt, int(n_steps))
        except Failure as failure:
            if _is_bad_input(failure):
                self._states((q, v, self._forces_arg(tau)), names)  # raises for the non-finite value
            raise self._error(failure, [x0, u0, Fh], names) from None

    def closure_residual(self, q_tree, data: ClosedChainData | None = None) -> np.ndarray:
        """Norm of each closure's point gap [m] at full configuration(s) ``q_tree``, shape ``(..., k)``."""
        if type(q_tree) is _ND and q_tree.dtype is _F64:
            try:
                return self._core_of(data).closure_gaps(q_tree)
            except (TypeError, ValueError, Failure):
                pass  # the checked route below
        core = self._core_of(data)
        lead, (qf,) = self._states((q_tree,), ("q_tree",), [self.model.nq])
        out = core.closure_gaps(qf)
        return out if lead is None else out.reshape(lead + (len(self.closures),))

    def closure_error(self, q_tree, data: ClosedChainData | None = None) -> np.ndarray:
        """Every closure and coupling residual row at full configuration(s) ``q_tree`` (``[m]`` / ``[rad]``)."""
        core = self._core_of(data)
        lead, (qf,) = self._states((q_tree,), ("q_tree",), [self.model.nq])
        phi = core.closure_terms(qf)[0]
        return phi if lead is None else phi.reshape(lead + (self.n_rows,))

    def closure_jacobian(self, q_tree, data: ClosedChainData | None = None) -> np.ndarray:
        """The closure Jacobian ``K`` (rows of the module docstring, unweighted) at full configuration(s) ``q_tree``,
        shape ``(..., m, model.nv)``."""
        core = self._core_of(data)
        lead, (qf,) = self._states((q_tree,), ("q_tree",), [self.model.nq])
        K = core.closure_terms(qf)[1]
        return K if lead is None else K.reshape(lead + K.shape[-2:])

    def frame_position(self, q_tree, frame: str, data: ClosedChainData | None = None) -> np.ndarray:
        """World position [m] of a model frame at full configuration(s) ``q_tree``, shape ``(..., 3)``."""
        return chain_tree.frame_positions(self.model, self._tree_of(data), q_tree, frame)

    def kinetic_energy(self, q, v, data: ClosedChainData | None = None) -> np.ndarray:
        """Kinetic energy [J] of the whole tree at consistent states (Pinocchio counts the armature)."""
        q_tree, v_tree = self._evaluate("full_state", (q, v), ("q", "v"), data=data)
        return chain_tree.kinetic_energies(
            self.model, self._tree_of(data), q_tree, v_tree, f"{self.name}: kinetic energy", q, self._nq
        )

    def potential_energy(self, q, data: ClosedChainData | None = None) -> np.ndarray:
        """Gravity plus joint-spring potential energy [J] at independent configuration(s)."""
        q_tree = self.assemble(q, data=data)
        return chain_tree.potential_energies(
            self.model, self._tree_of(data), q_tree, self._spring_specs, f"{self.name}: potential energy"
        )
