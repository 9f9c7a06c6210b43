"""The simulated mechanism: forward dynamics of a model plus optional non-idealities.

The truth is a Pinocchio closed chain (a loaded file, :func:`ppm_pin.load`, or the paper's
:class:`~ppm_pin.ReferenceModel`); a vectorised closed-form model (e.g. the derived model of
:mod:`ppm_pin.paper.symbolic`) can stand in for fast batched (Monte-Carlo) runs. The state is the
independent ``(q, v)`` only, shape ``(n_runs, n)`` each: the dependent joints are re-assembled
from ``q`` at every evaluation, so the loop closure cannot drift (:meth:`Plant.closure_gap`
reports it).

The generalised forces on the independent coordinates (the paper's sliders: N) are

.. math:: \\tau_{plant} = \\tau + \\tau_{friction}(v) + \\tau_{disturbance}(t),

and :func:`rk4_step` integrates ``a = M^{-1}(q) (tau_plant - C(q, v))``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._arrays import as_flag
from ..errors import ArgumentTypeError, ParameterError
from ..models.chain_runs import held_runs
from ..models.closed_chain import ClosedChainData, ClosedChainModel
from ..models.integration import rk4_step
from ..models.interface import DynamicsModel, coordinates_of

__all__ = [
    "Friction",
    "PerRunPlant",
    "Plant",
    "StepDisturbance",
    "StribeckFriction",
    "rk4_step",
]


def _coefficients(value, name: str, nonnegative: bool = True) -> np.ndarray:
    """One value for every coordinate ``(1,)`` or one per coordinate ``(n,)``, finite (and >= 0)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(f"{name} must be a number or one per coordinate, got {value!r}") from exc
    arr = arr.reshape(1) if arr.ndim == 0 else arr
    if arr.ndim != 1 or arr.size == 0:
        raise ParameterError(f"{name} must be a number or one per coordinate (n,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (nonnegative and np.any(arr < 0.0)):
        raise ParameterError(f"{name} must be finite{' and >= 0' if nonnegative else ''}, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True)
class Friction:
    """Coulomb + viscous friction on each independent coordinate (the paper's two sliders).

    .. math:: \\tau_f = -F_c \\tanh(v / v_s) - b\\,v

    The ``tanh`` regularisation (``v_s`` small) stands in for the sign
    function so the fixed-step integrator stays accurate through velocity
    reversals; with ``v_s = 0.1 mm/s`` and 20 kHz steps the slope
    ``F_c / (v_s m)`` times the step stays well below RK4's stability limit.
    The paper reports no friction values; the defaults of
    :data:`ppm_pin.paper.control.scenarios` are assumptions for a study.

    Attributes:
        coulomb: ``F_c`` [N or N m], one for every coordinate ``(1,)`` or one per coordinate.
        viscous: ``b`` [N s/m or N m s/rad], likewise.
        smoothing_velocity: ``v_s`` [m/s or rad/s].
    """

    coulomb: NDArray[np.float64]
    viscous: NDArray[np.float64]
    smoothing_velocity: float

    def __init__(
        self, coulomb: ArrayLike = 0.0, viscous: ArrayLike = 0.0, smoothing_velocity: float = 1e-4
    ) -> None:
        # Written out (not generated) so the arguments take a scalar or one per coordinate while
        # the fields are arrays.
        object.__setattr__(self, "coulomb", _coefficients(coulomb, "coulomb friction"))
        object.__setattr__(self, "viscous", _coefficients(viscous, "viscous friction"))
        object.__setattr__(self, "smoothing_velocity", smoothing_velocity)
        if isinstance(smoothing_velocity, bool) or not (
            isinstance(smoothing_velocity, (int, float))
            and math.isfinite(smoothing_velocity)
            and smoothing_velocity > 0.0
        ):
            raise ParameterError(f"smoothing_velocity must be > 0 m/s, got {self.smoothing_velocity!r}")

    @property
    def n_axes(self) -> int:
        """Number of coordinates the coefficients are given for (1: the same for every coordinate)."""
        return max(self.coulomb.size, self.viscous.size)

    def force(self, v: np.ndarray) -> np.ndarray:
        """Friction force [N or N m], same shape as ``v`` ``(..., n)``."""
        return -self.coulomb * np.tanh(v / self.smoothing_velocity) - self.viscous * v


def _per_run(value, name: str) -> np.ndarray:
    """A friction coefficient as ``(2,)`` or ``(n_runs, 2)``, finite and >= 0."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim <= 1:
        arr = np.broadcast_to(arr, (2,)).copy()
    elif arr.ndim != 2 or arr.shape[1] != 2:
        raise ParameterError(f"{name} must be a scalar, (2,) or (n_runs, 2), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ParameterError(f"{name} must be finite and >= 0, got {arr.tolist()}")
    return arr


@dataclasses.dataclass(frozen=True)
class StribeckFriction:
    """Stribeck friction with true stiction: a slider at rest stays at rest (no creep).

    Sliding (``|v_i| > v_stick``):

    .. math:: \\tau_{f,i} = -\\operatorname{sign}(v_i)\\,[F_c + (F_s - F_c)
              e^{-(v_i / v_S)^2}] - b\\,v_i

    Sticking (``|v_i| <= v_stick``): the friction is the force that holds the
    slider, i.e. gives ``a_i = -v_i / tau_stick`` (the residual velocity
    decays in a fraction of a millisecond, so a held slider moves by at most
    ``v_stick tau_stick`` = 0.01 um), clipped to ``+-F_s``. When the holding
    force would exceed ``F_s`` the slider breaks away under ``F_s``. Both
    sliders are held together when both are slow (the 2x2 model couples
    them). This is the Karnopp stick-slip model with a velocity pull-in; unlike
    :class:`Friction`'s ``tanh`` (a steep viscous law near rest) it does not let
    a slider creep under a force below ``F_s``, which is what integral action
    against stiction (hunting) depends on.

    Coefficients are ``(2,)`` (both runs alike) or ``(n_runs, 2)`` (one per run).

    Attributes:
        coulomb: ``F_c`` [N], >= 0.
        static: ``F_s`` [N], >= ``F_c`` (breakaway force).
        stribeck_velocity: ``v_S`` [m/s], > 0.
        viscous: ``b`` [N s/m], >= 0.
        stick_velocity: ``v_stick`` [m/s], > 0 (larger than one plant step's velocity change).
        stick_time: ``tau_stick`` [s], > 0 (a few plant steps).
    """

    coulomb: NDArray[np.float64]
    static: NDArray[np.float64]
    stribeck_velocity: float
    viscous: NDArray[np.float64]
    stick_velocity: float
    stick_time: float

    def __init__(
        self,
        coulomb: ArrayLike = 0.0,
        static: ArrayLike = 0.0,
        stribeck_velocity: float = 1e-3,
        viscous: ArrayLike = 0.0,
        stick_velocity: float = 1e-4,
        stick_time: float = 1e-4,
    ) -> None:
        # Written out (not generated) so the coefficients take a scalar, a pair or per-run rows
        # while the fields are arrays.
        object.__setattr__(self, "stribeck_velocity", stribeck_velocity)
        object.__setattr__(self, "stick_velocity", stick_velocity)
        object.__setattr__(self, "stick_time", stick_time)
        fc = _per_run(coulomb, "coulomb friction [N]")
        fs = _per_run(static, "static friction [N]")
        b = _per_run(viscous, "viscous friction [N s/m]")
        try:
            below = np.any(fs < fc)
        except ValueError as exc:
            raise ParameterError(f"friction coefficients do not broadcast: {fs.shape}, {fc.shape}") from exc
        if below:
            raise ParameterError(
                f"static friction F_s must be >= Coulomb friction F_c, got F_s = {fs.tolist()}, F_c = {fc.tolist()}"
            )
        object.__setattr__(self, "coulomb", fc)
        object.__setattr__(self, "static", fs)
        object.__setattr__(self, "viscous", b)
        for name in ("stribeck_velocity", "stick_velocity", "stick_time"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ParameterError(f"{name} must be a finite number > 0, got {v!r}")

    def sliding_force(self, v: np.ndarray) -> np.ndarray:
        """The sliding law [N] (used where ``|v| > v_stick``), same shape as ``v``."""
        level = self.coulomb + (self.static - self.coulomb) * np.exp(-((v / self.stribeck_velocity) ** 2))
        return -np.sign(v) * level - self.viscous * v

    def force(self, v: np.ndarray, M: np.ndarray, r: np.ndarray) -> np.ndarray:
        """Friction [N] ``(n_runs, 2)`` at velocities ``v``, given ``M`` (n, 2, 2) and ``r = tau - C`` (n, 2).

        ``r`` is every other generalised force on the sliders minus the bias of
        eq. (3), so that ``a = M^{-1} (r + tau_f)``.

        The holding forces are computed on the runs with a slow slider only
        (the others slide: one pass of the sliding law), element by element
        the same arithmetic as over the whole batch.
        """
        f = self.sliding_force(v)
        slow = np.abs(v) <= self.stick_velocity
        rows = np.flatnonzero(slow[:, 0] | slow[:, 1])
        if rows.size == 0:
            return f
        every = rows.size == v.shape[0]
        sub = (lambda x: x) if every else (lambda x: x[rows])
        slow_s, M_s, r_s = sub(slow), sub(M), sub(r)
        fs = self.static if self.static.shape == v.shape else np.broadcast_to(self.static, v.shape)
        fs = fs if every else fs[rows]
        f_s = np.where(slow_s, 0.0, sub(f))
        a = -sub(v) / self.stick_time  # wanted acceleration of a held slider
        m11, m12, m21, m22 = M_s[:, 0, 0], M_s[:, 0, 1], M_s[:, 1, 0], M_s[:, 1, 1]
        det = m11 * m22 - m12 * m21

        def hold_one(i: int, f_other: np.ndarray) -> np.ndarray:
            # the slider's acceleration (M_jj r_i - M_ij r_j) / det = a_i, with r_j = r_j + f_j known
            j = 1 - i
            mjj, mij = (m22, m12) if i == 0 else (m11, m21)
            ri = (a[:, i] * det + mij * (r_s[:, j] + f_other)) / mjj
            return np.minimum(np.maximum(ri - r_s[:, i], -fs[:, i]), fs[:, i])  # = np.clip, cheaper

        both = slow_s[:, 0] & slow_s[:, 1]
        if both.any():
            hold = np.empty_like(a)
            hold[:, 0] = m11 * a[:, 0] + m12 * a[:, 1]
            hold[:, 1] = m21 * a[:, 0] + m22 * a[:, 1]
            hold -= r_s
            clipped = np.minimum(np.maximum(hold, -fs), fs)
            # where only one saturates, re-hold the other against the clipped (breakaway) force
            over = np.abs(hold) > fs
            for i in range(2):
                redo = both & over[:, 1 - i] & ~over[:, i]
                if redo.any():
                    clipped[:, i] = np.where(redo, hold_one(i, clipped[:, 1 - i]), clipped[:, i])
            f_s = np.where(both[:, None], clipped, f_s)
        for i in range(2):
            only = slow_s[:, i] & ~both
            if only.any():
                f_s[:, i] = np.where(only, hold_one(i, f_s[:, 1 - i]), f_s[:, i])
        if every:
            return f_s
        f[rows] = f_s
        return f


@dataclasses.dataclass(frozen=True)
class StepDisturbance:
    """A constant generalised force between ``start`` and ``stop`` [s] (e.g. cable drag, a bump).

    Attributes:
        force: One per coordinate ``(n,)`` (the paper's robot: ``[F1, F3]`` [N]) or one for all ``(1,)``.
        start: Switch-on time [s].
        stop: Switch-off time [s] (``inf`` = stays on).
    """

    force: NDArray[np.float64]
    start: float
    stop: float

    def __init__(self, force: ArrayLike, start: float = 0.0, stop: float = math.inf) -> None:
        # Written out (not generated) so ``force`` takes a scalar or a sequence while the field is an array.
        object.__setattr__(self, "force", _coefficients(force, "disturbance force", nonnegative=False))
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "stop", stop)
        if not self.stop > self.start:
            raise ParameterError(
                f"disturbance needs stop > start, got start={self.start!r}, stop={self.stop!r}"
            )

    def __call__(self, t: float) -> np.ndarray:
        return self.force if self.start <= t < self.stop else np.zeros(self.force.shape)


@runtime_checkable
class _Assembling(Protocol):
    """A model that re-assembles its closed chain (e.g. :class:`~ppm_pin.models.ClosedChainModel`)."""

    def assemble(self, q_a: Any) -> Any: ...

    def closure_residual(self, solution: Any) -> Any: ...


class Plant:
    """Forward dynamics of a model with optional friction and disturbance.

    Args:
        model: Any :class:`~ppm_pin.models.interface.DynamicsModel`; its
            ``forward_dynamics`` is called on ``(n_runs, n)`` batches (a
            Pinocchio model loops over runs in its compiled core, a closed-form model is
            vectorised).
        friction: Friction on the independent coordinates (:class:`Friction`; the paper's two
            sliders also :class:`StribeckFriction`), or None.
        disturbance: ``t -> (n,)`` generalised force, or None.
        label: Text for reports (default: the model name).
        held_periods: Integrate each zero-order-hold period in one call of the model's
            ``rk4_held`` where it has one and nothing here depends on time or velocity (default
            True: the compiled kernel's step); False: stage by stage with :func:`rk4_step`
            (the same RK4 steps, for comparison).
        data: The workspace the plant evaluates the model with (a
            :class:`~ppm_pin.models.closed_chain.ClosedChainData` of ``model``:
            ``model.create_data()``), or None: the model's default (the calling thread's, shared
            with whatever else evaluates the model there, e.g. a controller holding the same
            model). With a data of its own and a closed chain that the core can step alone (no
            ``initial_guess`` of its own, independent coordinates a vector space),
            :meth:`held_period` takes a control period's closure gap and RK4 steps in one call.
    """

    def __init__(
        self,
        model: DynamicsModel,
        friction: Friction | StribeckFriction | None = None,
        disturbance: Callable[[float], np.ndarray] | None = None,
        label: str | None = None,
        held_periods: bool = True,
        data: ClosedChainData | None = None,
    ) -> None:
        if not callable(getattr(model, "forward_dynamics", None)) or not callable(
            getattr(model, "dynamics", None)
        ):
            raise ArgumentTypeError(
                "Plant needs a dynamics model with forward_dynamics(q, v, tau) and dynamics(q, v) (e.g. "
                f"ppm_pin.load(path) or ReferenceModel()), got {model!r} ({type(model).__name__})"
            )
        if friction is not None and not isinstance(friction, (Friction, StribeckFriction)):
            raise ArgumentTypeError(
                f"friction must be None, a Friction or a StribeckFriction, got {friction!r}"
            )
        if disturbance is not None and not callable(disturbance):
            raise ArgumentTypeError(
                f"disturbance must be None or a callable t -> generalised force (n,), got {disturbance!r}"
            )
        try:
            names: tuple[str, ...] | None = coordinates_of(model)
        except ArgumentTypeError:  # a user's model that does not say: its arrays will
            names = None
        self.coordinates = names
        """The names of the model's independent coordinates, in order (the state's columns), if it says."""
        n = 2 if names is None else len(names)
        names = names or ("?", "?")
        if isinstance(friction, StribeckFriction) and n != 2:
            raise ParameterError(
                f"StribeckFriction holds two coupled sliders (the paper's robot); this model has {n} "
                f"coordinates {list(names)}: use Friction"
            )
        sizes = [("friction", friction.n_axes)] if isinstance(friction, Friction) else []
        if isinstance(disturbance, StepDisturbance):
            sizes.append(("disturbance", disturbance.force.size))
        for what, size in sizes:
            if self.coordinates is not None and size not in (1, n):
                raise ParameterError(
                    f"the {what} is given for {size} coordinates; the model has {n} {list(names)}: "
                    "give one value for all or one per coordinate"
                )
        self.held_periods = as_flag(held_periods, "held_periods")
        self.model = model
        self.friction = friction
        self.disturbance = disturbance
        self.label: str = label or str(getattr(model, "name", type(model).__name__))
        # a closed form (the paper's ClosedFormModel) says so: its 2x2 systems are solved here
        self._closed_form = getattr(model, "closed_form", False) is True
        self._assembling = isinstance(model, _Assembling)  # a runtime Protocol check costs ~50 us: once
        if data is not None and not (isinstance(data, ClosedChainData) and data.model is model):
            raise ArgumentTypeError(
                f"data must be None or a ClosedChainData of this plant's model (model.create_data()), got {data!r}"
            )
        self.data = data
        """The model's workspace of this plant's evaluations (None: the model's default)."""
        self._with = {} if data is None else {"data": data}
        # the core steps a period alone: no seed of the model's own to hand it, x in a vector space
        self._one_call = (
            data is not None
            and isinstance(model, ClosedChainModel)
            and type(model).initial_guess is ClosedChainModel.initial_guess
            and model.nq == model.nv
        )

    @property
    def params(self) -> Any:
        """The model's parameter set, where it has one (the paper's robot: Table I), else None."""
        return getattr(self.model, "params", None)

    def generalized_force(self, t: float, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``tau + tau_friction(v) + tau_disturbance(t)``, ``(n_runs, n)`` (:class:`Friction` only)."""
        if isinstance(self.friction, StribeckFriction):
            raise ParameterError("StribeckFriction depends on M and C: use Plant.acceleration")
        total = tau
        if self.friction is not None:
            total = total + self.friction.force(v)
        if self.disturbance is not None:
            total = total + np.asarray(self.disturbance(t), dtype=float)
        return total

    def _stick_slip_acceleration(self, t: float, q, v, tau, friction: StribeckFriction) -> np.ndarray:
        tau_total = tau
        if self.disturbance is not None:
            tau_total = tau_total + np.asarray(self.disturbance(t), dtype=float)
        M, C = self.model.dynamics(q, v, **self._with)
        r = tau_total - C
        r = r + friction.force(v, M, r)
        det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
        a = np.empty_like(r)
        a[..., 0] = (M[..., 1, 1] * r[..., 0] - M[..., 0, 1] * r[..., 1]) / det
        a[..., 1] = (M[..., 0, 0] * r[..., 1] - M[..., 1, 0] * r[..., 0]) / det
        return a

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``a`` at ``(n_runs, n)`` states under actuator forces ``tau``.

        A closed-form model is solved here in closed form (2x2 Cramer's rule
        on its ``M``, ``C``; batched ``numpy.linalg.solve`` costs ~40x the
        model itself); any other model (the Pinocchio reference) through its
        own ``forward_dynamics``.
        """
        if isinstance(self.friction, StribeckFriction):
            # stiction needs M and C (the holding force); a Pinocchio model gives its reduced M, C
            return self._stick_slip_acceleration(t, q, v, tau, self.friction)
        tau_total = self.generalized_force(t, v, tau)
        if not self._closed_form:
            return self.model.forward_dynamics(q, v, tau_total, **self._with)
        M, C = self.model.dynamics(q, v)
        r = tau_total - C
        det = M[..., 0, 0] * M[..., 1, 1] - M[..., 0, 1] * M[..., 1, 0]
        a = np.empty_like(r)
        a[..., 0] = (M[..., 1, 1] * r[..., 0] - M[..., 0, 1] * r[..., 1]) / det
        a[..., 1] = (M[..., 0, 0] * r[..., 1] - M[..., 1, 0] * r[..., 0]) / det
        return a

    def rk4_held(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int):
        """``n`` RK4 steps of ``h`` [s] under the held force ``tau`` in one call, or None.

        Where the model integrates a held force itself
        (:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.rk4_held`: the compiled kernel) and
        the plant adds nothing that depends on time or velocity (no friction, no disturbance),
        the zero-order-hold control period is one call: the same RK4 steps as :func:`rk4_step` on
        :meth:`acceleration`. Returns ``(q, v)``, each ``(n_runs, n_steps, n)``; None: step with
        :func:`rk4_step`.
        """
        if not self.held_periods or self.friction is not None or self.disturbance is not None:
            return None
        step = getattr(self.model, "rk4_held", None)
        if step is None:
            return None
        return step(q, v, tau, h, n, **self._with)

    def held_period(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int, gaps: bool):
        """:meth:`closure_gap` (with ``gaps``) then :meth:`rk4_held`, in one call of the core, or None.

        The same numbers as the two calls (:func:`~ppm_pin.models.chain_runs.held_runs`), for a
        plant with a data of its own (``data=``) on a closed chain the core can step alone, and
        whatever :meth:`rk4_held` takes. Returns ``(q, v, gaps)``: ``(n_runs, n_steps, n)`` each
        and ``(n_runs,)`` (None without ``gaps``).
        """
        if not self.one_call or len(q) != 1:  # runs of one data: the front's batch order (all gaps first)
            return None
        return _held_periods([self], q, v, tau, h, n, gaps)

    @property
    def one_call(self) -> bool:
        """Whether :meth:`held_period` takes this plant's periods (a run at a time)."""
        return self._one_call and self.held_periods and self.friction is None and self.disturbance is None

    @property
    def has_closure(self) -> bool:
        """True when the model re-assembles a closed chain (it can report a closure gap)."""
        return self._assembling

    def closure_gap(self, q: np.ndarray) -> np.ndarray | None:
        """Largest loop-closure gap of the assembled chain per run, ``(n_runs,)``; None without closures.

        The closure residual's largest entry: metres for a position row, radians for an
        orientation row."""
        if not self._assembling:
            return None
        model = cast(_Assembling, self.model)
        gaps = model.closure_residual(model.assemble(q, **self._with), **self._with)
        gaps = gaps if gaps.ndim > 1 else gaps[None]
        if gaps.shape[-1] == 0:  # no loop closure (joint couplings only): nothing open
            return np.zeros(gaps.shape[:-1])
        # np.max(np.atleast_2d(gaps), axis=-1) without the wrappers (a third of the cost)
        return np.maximum.reduce(gaps, axis=-1)


def _own_data(model):
    """A new workspace of ``model`` (``model.create_data()``), or None for a model without one."""
    make = getattr(model, "create_data", None)
    return make() if callable(make) else None


def _held_periods(plants, q, v, tau, h: float, n: int, gaps: bool):
    """Run ``r`` of ``plants[r]`` (each with its data): the gap and the held period in one core call
    (:func:`~ppm_pin.models.chain_runs.held_runs`); a run the core does not finish is repeated
    through its plant (the same computation: the model's typed error), and the rest go on."""
    q0 = np.ascontiguousarray(q, dtype=float)
    v0 = np.ascontiguousarray(v, dtype=float)
    tau = np.asarray(tau)
    # np.broadcast_to (a few us of Python) only where the forces are not one row per run already
    tau_h = np.ascontiguousarray(
        tau if tau.shape == q0.shape else np.broadcast_to(tau, q0.shape), dtype=float
    )
    datas = [p.data for p in plants]
    qs, vs, g, failed = held_runs(datas, q0, v0, tau_h, h, n, gaps)
    while failed >= 0:
        r, row = failed, slice(failed, failed + 1)
        plant = plants[r]
        if g is not None:
            g[r] = cast(np.ndarray, plant.closure_gap(q0[row]))[0]
        out = plant.rk4_held(q0[row], v0[row], tau_h[row], h, n)
        qs[r], vs[r] = out[0][0], out[1][0]
        rest = slice(r + 1, None)
        if r + 1 == len(plants):
            break
        more = held_runs(datas[rest], q0[rest], v0[rest], tau_h[rest], h, n, gaps)
        qs[rest], vs[rest] = more[0], more[1]
        if g is not None:
            g[rest] = more[2]
        failed = -1 if more[3] < 0 else r + 1 + more[3]
    return qs, vs, g


class PerRunPlant:
    """A batch of plants, one model per run (e.g. the perturbed mechanisms of a Monte-Carlo chunk).

    Each run ``i`` of a ``(n_runs, n)`` batch is evaluated by ``models[i]`` with a data of its
    own (``create_data()``, for a model that has one); with ``friction`` or ``disturbance`` the
    same on every run. It has the interface :func:`~ppm_pin.control.simulation.simulate` needs of
    a :class:`Plant`; a control period of all runs is one call of the compiled core where every
    run's plant allows it (:meth:`held_period`), else one call per run.
    """

    def __init__(
        self,
        models,
        friction: Friction | None = None,
        disturbance: Callable[[float], np.ndarray] | None = None,
        label: str = "one model per run",
    ) -> None:
        # each run's model with a data of its own: its evaluations are that run's alone
        self.plants = [
            Plant(m, friction=friction, disturbance=disturbance, data=_own_data(m)) for m in models
        ]
        if not self.plants:
            raise ParameterError("PerRunPlant needs at least one model")
        names = {p.coordinates for p in self.plants}
        if len(names) != 1:
            raise ParameterError(
                f"the models of a PerRunPlant must have one set of coordinates, got {sorted(map(str, names))}"
            )
        self.coordinates = self.plants[0].coordinates
        self.label = label
        self.friction = friction
        self.disturbance = disturbance

    def _runs(self, q) -> int:
        if q.shape[0] != len(self.plants):
            raise ParameterError(f"this PerRunPlant has {len(self.plants)} runs, the state {q.shape[0]}")
        return q.shape[0]

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``a`` of every run, each by its own model."""
        self._runs(q)
        tau = np.broadcast_to(tau, q.shape)
        return np.stack(
            [
                p.acceleration(t, q[i : i + 1], v[i : i + 1], tau[i : i + 1])[0]
                for i, p in enumerate(self.plants)
            ]
        )

    def rk4_held(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int):
        """Every run's held period in its model's compiled core, or None where any cannot."""
        self._runs(q)
        tau = np.broadcast_to(tau, q.shape)
        qs, vs = [], []
        for i, p in enumerate(self.plants):
            # each run as a (1, n) batch: the model's fast route (the same core call as for (n,))
            out = p.rk4_held(q[i : i + 1], v[i : i + 1], tau[i : i + 1], h, n)
            if out is None:
                return None
            qs.append(out[0][0])
            vs.append(out[1][0])
        return np.stack(qs), np.stack(vs)

    def held_period(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n: int, gaps: bool):
        """Every run's :meth:`Plant.held_period` in one call of the core, or None where any cannot."""
        self._runs(q)
        if not all(p.one_call for p in self.plants):
            return None
        return _held_periods(self.plants, q, v, tau, h, n, gaps)

    @property
    def has_closure(self) -> bool:
        return self.plants[0].has_closure

    def closure_gap(self, q: np.ndarray) -> np.ndarray | None:
        if not self.has_closure:
            return None
        gaps = [p.closure_gap(q[i : i + 1]) for i, p in enumerate(self.plants)]
        return np.array([float(np.max(g)) if g is not None else 0.0 for g in gaps])
