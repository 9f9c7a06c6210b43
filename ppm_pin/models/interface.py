"""The common interface of every dynamics model in its independent coordinates, in Pinocchio's names.

Any object with these attributes and five methods can be validated and drive the controller:

- ``q`` the independent configuration, shape ``(..., nq)``; ``v`` its velocity and ``a`` its
  acceleration, ``(..., nv)``; ``tau`` the generalised forces on the independent coordinates,
  ``(..., nv)``;
- ``nq``, ``nv`` their sizes (equal unless a free-flyer root's quaternion makes ``nq = nv + 1``),
  ``nu`` the number of actuated inputs (as crocoddyl's ``nu``: ``nu <= nv``), ``coordinates`` the
  names of the ``nv`` velocity coordinates, in order;
- units per coordinate kind: a length [m] has velocity [m/s], acceleration [m/s^2] and force
  [N]; an angle [rad] has [rad/s], [rad/s^2] and torque [N m]; ``M``'s entry ``(i, j)`` is [kg],
  [kg m] or [kg m^2] by the kinds of ``i`` and ``j``, ``bias`` has the force's unit of its row;

.. math:: \\tau = M(q)\\,a + b(q, v).

Every method takes one state or a batch with any leading dimensions (broadcast against each
other) and returns the same leading dimensions. :func:`ppm_pin.models.from_functions` makes a
model of two callables ``M(q)`` and ``bias(q, v)``. The paper's robot (``q = [d1, d3]`` [m],
``tau = [F1, F3]`` [N], eq. (3)) and the base class of its 2x2 closed forms,
:class:`~ppm_pin.paper.models.closed_form.ClosedFormModel`, are in :mod:`ppm_pin.paper.models`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._arrays import as_real_array
from ..errors import ArgumentTypeError, InputShapeError, ValidationError

__all__ = [
    "DynamicsModel",
    "DifferentiableModel",
    "check_model",
    "coordinates_of",
    "model_dynamics",
]


@runtime_checkable
class DynamicsModel(Protocol):
    """What validation, the gate and the controller need from a model (module docstring: names, units).

    Each method takes one state (``q`` of shape ``(nq,)``, ``v``, ``a``, ``tau`` of ``(nv,)``) or a
    batch with leading dimensions (``(..., nq)``, ``(..., nv)``) and returns matching leading
    dimensions.
    """

    name: str
    params: Any
    """The model's parameter set, or None (the paper's robot: its Table I ``Parameters``)."""

    @property
    def nq(self) -> int:
        """Size of the independent configuration ``q``."""
        ...

    @property
    def nv(self) -> int:
        """Size of the independent velocity ``v``, of the accelerations ``a`` and of the forces ``tau``."""
        ...

    @property
    def nu(self) -> int:
        """Number of actuated inputs (``nu <= nv``; equal for a fully actuated mechanism)."""
        ...

    @property
    def coordinates(self) -> Sequence[str]:
        """Names of the ``nv`` independent (velocity) coordinates, in order."""
        ...

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """``M(q)``, shape ``(..., nv, nv)`` [kg, kg m or kg m^2 per pair of coordinates]."""
        ...

    def bias(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """``b(q, v)`` (velocity products, gravity, springs), shape ``(..., nv)`` [N or N m]."""
        ...

    def dynamics(self, q: ArrayLike, v: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(M(q), b(q, v))`` in one call, shapes ``(..., nv, nv)`` and ``(..., nv)``."""
        ...

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, tau: ArrayLike) -> NDArray[np.float64]:
        """``a = M^{-1}(tau - b)``, shape ``(..., nv)`` [m/s^2 or rad/s^2]."""
        ...

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> NDArray[np.float64]:
        """``tau = M a + b``, shape ``(..., nv)`` [N or N m]."""
        ...


@runtime_checkable
class DifferentiableModel(DynamicsModel, Protocol):
    """A :class:`DynamicsModel` that also gives the partial derivatives of both dynamics directions.

    Shared by the closed forms (:mod:`ppm_pin.paper.symbolic`) and the Pinocchio closed-chain
    models, always in the independent coordinates. Inputs as for the dynamics methods (``(n,)``
    or ``(..., n)``, broadcast, checked); every output has shape ``(..., nv, nv)`` with
    ``[..., i, j] = d out_i / d in_j`` (derivatives in ``q`` along its tangent, size ``nv``).
    Where a model has no derivatives,
    :func:`ppm_pin.models.finite_differences.forward_dynamics_derivatives` and its inverse twin
    give central finite differences of the same methods.
    """

    def forward_dynamics_derivatives(
        self, q: ArrayLike, v: ArrayLike, tau: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(da_dq [1/s^2], da_dv [1/s], da_dtau [1/kg])`` of ``a = M^{-1}(tau - b)`` (units of lengths)."""
        ...

    def inverse_dynamics_derivatives(
        self, q: ArrayLike, v: ArrayLike, a: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(dtau_dq [N/m], dtau_dv [N s/m], dtau_da [kg])`` of ``tau = M a + b`` (units of lengths)."""
        ...


def coordinates_of(model) -> tuple[str, ...]:
    """The names of ``model``'s independent (velocity) coordinates, in order: ``model.coordinates``.

    Every model of the package has them (a loaded mechanism: its joints'; the paper's closed forms:
    ``("d1", "d3")``); a user's model without the attribute is taken to have as many coordinates as
    its ``nv`` says (named ``v0``, ``v1``, ...). Raises :class:`ArgumentTypeError` when it has neither.
    """
    names = getattr(model, "coordinates", None)
    if names is not None:
        return tuple(str(n) for n in names)
    nv = getattr(model, "nv", None)
    if isinstance(nv, (int, np.integer)) and not isinstance(nv, bool) and nv >= 1:
        return tuple(f"v{i}" for i in range(int(nv)))
    raise ArgumentTypeError(
        f"{getattr(model, 'name', model)!r}: a model needs coordinates (the names of its independent "
        "coordinates) or nv (their number)"
    )


def model_dynamics(model, q: np.ndarray, v: np.ndarray, role: str = "model") -> tuple[np.ndarray, np.ndarray]:
    """``model.dynamics(q, v)`` at ``n`` states ``(n, nv)``, as checked float64 arrays ``(n, nv, nv)``, ``(n, nv)``.

    A user's model may return anything: what is not a real numeric array (text, None, complex,
    objects) or has another shape raises :class:`~ppm_pin.errors.ValidationError` naming the
    model (``role``: "model", "reference", ...), what it returned and what was expected.
    """
    name = getattr(model, "name", type(model).__name__)
    M, C = _pair(model.dynamics(q, v), role, name)
    try:
        M, C = as_real_array(M, "M(q)"), as_real_array(C, "bias(q, v)")
    except InputShapeError as exc:  # InputTypeError is one
        raise ValidationError(f"{role} {name!r} returned values that are not real numbers: {exc}") from None
    n, nv = q.shape[0], v.shape[1]
    if M.shape != (n, nv, nv) or C.shape != (n, nv):
        raise ValidationError(
            f"{role} {name!r} returned M of shape {M.shape} and C of shape {C.shape} for {n} states; "
            f"expected ({n}, {nv}, {nv}) and ({n}, {nv}) (a model with {nv} independent velocity "
            "coordinates, as the states given)"
        )
    return M, C


def _pair(out, role: str, name: str):
    if not (isinstance(out, (tuple, list)) and len(out) == 2):
        shown = f"{out!r:.80}"
        raise ValidationError(f"{role} {name!r}: dynamics(q, v) must return the pair (M, bias), got {shown}")
    return out


MODEL_METHODS = ("mass_matrix", "bias", "dynamics")
"""The methods every consumer of a model calls (the harness, the gate, the controller)."""


def check_model(model, caller: str) -> None:
    """Raise :class:`ArgumentTypeError` unless ``model`` has the methods of :data:`MODEL_METHODS`.

    The message names what was given and, for the usual slips (a term set, a dict,
    a function), how to make a model of it.
    """
    missing = [n for n in MODEL_METHODS if not callable(getattr(model, n, None))]
    if not missing:
        return
    kind = type(model).__name__
    shown = f"{model!r:.120}"
    hint = ""
    if kind == "TermSet":
        shown = f"the term set {getattr(model, 'name', '')!r}"
        hint = "; wrap a TermSet in ppm_pin.paper.symbolic.TermModel(terms) to make it a model"
    elif isinstance(model, dict):
        hint = "; entries as terms go through TermModel(TermSet.from_terms({...}))"
    elif callable(model):
        hint = "; ppm_pin.models.from_functions(M, bias, coordinates=...) makes a model of two functions M(q), bias(q, v)"
    raise ArgumentTypeError(
        f"{caller} needs a dynamics model with mass_matrix(q), bias(q, v) and dynamics(q, v) (the common "
        "interface of "
        f"ppm_pin.models.interface), got {shown} ({kind}), which lacks {missing}{hint}"
    )
