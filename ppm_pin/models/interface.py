"""The common interface of every dynamics model in its independent coordinates.

Any object with these five methods (and ``name``/``params``) can be validated
and drive the controller: ``q`` the independent coordinates (``coordinates`` names them,
in order), ``qd`` their velocities, ``F`` the generalised forces on them, and

.. math:: F = M(q)\\,\\ddot q + C(q, \\dot q).

The paper's robot (``q = [d1, d3]`` [m], ``F = [F1, F3]`` [N], eq. (3)) and the base class of
its 2x2 closed forms, :class:`~ppm_pin.paper.models.closed_form.ClosedFormModel`, are in
:mod:`ppm_pin.paper.models`.
"""

from __future__ import annotations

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
    """What the harness and the controller need from a model.

    Each method takes one state (shape ``(n,)``) or a batch with leading
    dimensions (``(..., n)``) and returns matching leading dimensions.
    """

    name: str
    params: Any
    """The model's parameter set, or None (the paper's robot: its Table I ``Parameters``)."""

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """``M(q)``, shape ``(..., n, n)`` [kg, kg m or kg m^2 per pair of coordinates]."""
        ...

    def bias(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """``C(q, qd)``, shape ``(..., n)`` [N or N m]."""
        ...

    def dynamics(self, q: ArrayLike, qd: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(M(q), C(q, qd))`` in one call, shapes ``(..., n, n)`` and ``(..., n)``."""
        ...

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, F: ArrayLike) -> NDArray[np.float64]:
        """``qdd = M^{-1}(F - C)``, shape ``(..., n)`` [m/s^2 or rad/s^2]."""
        ...

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """``F = M qdd + C``, shape ``(..., n)`` [N or N m]."""
        ...


@runtime_checkable
class DifferentiableModel(DynamicsModel, Protocol):
    """A :class:`DynamicsModel` that also gives the partial derivatives of both dynamics directions.

    Shared by the closed forms (:mod:`ppm_pin.paper.symbolic`) and the Pinocchio closed-chain
    models, always in the independent (actuated) coordinates. Inputs as for the dynamics
    methods (``(n,)`` or ``(..., n)``, broadcast, checked); every output has shape
    ``(..., n, n)`` with ``[..., i, j] = d out_i / d in_j``. Where a model has no
    derivatives, :func:`ppm_pin.models.finite_differences.forward_dynamics_derivatives`
    and its inverse twin give central finite differences of the same methods.
    """

    def forward_dynamics_derivatives(
        self, q: ArrayLike, qd: ArrayLike, F: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(dqdd_dq [1/s^2], dqdd_dqd [1/s], dqdd_dF [1/kg])`` of ``qdd = M^{-1}(F - C)``."""
        ...

    def inverse_dynamics_derivatives(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(dF_dq [N/m], dF_dqd [N s/m], dF_dqdd [kg])`` of ``F = M qdd + C``."""
        ...


def coordinates_of(model) -> tuple[str, ...]:
    """The names of ``model``'s independent (velocity) coordinates, in order: ``model.coordinates``.

    Every model of the package has them (a loaded mechanism: its joints'; the paper's closed forms:
    ``("d1", "d3")``); a user's model without the attribute is taken to have as many coordinates as
    its ``nu`` says. Raises :class:`ArgumentTypeError` when it has neither.
    """
    names = getattr(model, "coordinates", None)
    if names is not None:
        return tuple(str(n) for n in names)
    nu = getattr(model, "nu", None)
    if isinstance(nu, (int, np.integer)) and not isinstance(nu, bool) and nu >= 1:
        return tuple(f"u{i}" for i in range(int(nu)))
    raise ArgumentTypeError(
        f"{getattr(model, 'name', model)!r}: a model needs coordinates (the names of its independent "
        "coordinates) or nu (their number)"
    )


def model_dynamics(
    model, q: np.ndarray, qd: np.ndarray, role: str = "model"
) -> tuple[np.ndarray, np.ndarray]:
    """``model.dynamics(q, qd)`` at ``n`` states ``(n, nu)``, as checked float64 arrays ``(n, nu, nu)``, ``(n, nu)``.

    A user's model may return anything: what is not a real numeric array (text, None, complex,
    objects) or has another shape raises :class:`~ppm_pin.errors.ValidationError` naming the
    model (``role``: "model", "reference", ...), what it returned and what was expected.
    """
    name = getattr(model, "name", type(model).__name__)
    M, C = _pair(model.dynamics(q, qd), role, name)
    try:
        M, C = as_real_array(M, "M(q)"), as_real_array(C, "C(q, qd)")
    except InputShapeError as exc:  # InputTypeError is one
        raise ValidationError(f"{role} {name!r} returned values that are not real numbers: {exc}") from None
    n, nu = q.shape[0], qd.shape[1]
    if M.shape != (n, nu, nu) or C.shape != (n, nu):
        raise ValidationError(
            f"{role} {name!r} returned M of shape {M.shape} and C of shape {C.shape} for {n} states; "
            f"expected ({n}, {nu}, {nu}) and ({n}, {nu}) (a model with {nu} independent velocity "
            "coordinates, as the states given)"
        )
    return M, C


def _pair(out, role: str, name: str):
    if not (isinstance(out, (tuple, list)) and len(out) == 2):
        shown = f"{out!r:.80}"
        raise ValidationError(f"{role} {name!r}: dynamics(q, qd) must return the pair (M, C), got {shown}")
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
        hint = "; subclass ppm_pin.paper.models.closed_form.ClosedFormModel to wrap functions of q and qd"
    raise ArgumentTypeError(
        f"{caller} needs a dynamics model with mass_matrix(q), bias(q, qd) and dynamics(q, qd) (the common "
        "interface of "
        f"ppm_pin.models.interface), got {shown} ({kind}), which lacks {missing}{hint}"
    )
