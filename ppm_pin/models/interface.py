"""The common interface of every dynamics model in actuated coordinates.

Any object with these five methods (and ``name``/``params``) can be validated
by the harness and drive the controller; :class:`ClosedFormModel` provides
the batching, input checks and the two dynamics directions for closed forms
that only supply ``M(q)`` and ``C(q, qd)``.

Conventions for this robot: ``q = [d1, d3]`` [m], ``qd`` [m/s], ``qdd``
[m/s^2], ``F = [F1, F3]`` [N], both forces along +X, and

.. math:: F = M(q)\\,\\ddot q + C(q, \\dot q) \\qquad \\text{(eq. (3))}.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._arrays import as_flag, as_real_array, as_state_array, broadcast_states, require_finite_result
from ..errors import ArgumentTypeError, InputShapeError, ModelEvaluationError, ValidationError
from ..paper.kinematics import check_actuator_range
from ..paper.parameters import Parameters, as_parameters

__all__ = [
    "DynamicsModel",
    "DifferentiableModel",
    "ClosedFormModel",
    "check_model",
    "coordinates_of",
    "model_dynamics",
    "MASS_ENTRIES",
    "BIAS_ENTRIES",
    "ENTRIES",
]

MASS_ENTRIES = ("M11", "M12", "M21", "M22")
"""Names of the entries of M(q), row-major."""
BIAS_ENTRIES = ("C1", "C2")
"""Names of the entries of C(q, qd)."""
ENTRIES = MASS_ENTRIES + BIAS_ENTRIES
"""Every entry of a model in actuated coordinates, as the harness reports them."""


@runtime_checkable
class DynamicsModel(Protocol):
    """What the harness and the controller need from a model.

    Each method takes one state (shape ``(2,)``) or a batch with leading
    dimensions (``(..., 2)``) and returns matching leading dimensions.
    """

    name: str
    params: Parameters

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """``M(q)``, shape ``(..., 2, 2)`` [kg]."""
        ...

    def bias(self, q: ArrayLike, qd: ArrayLike) -> NDArray[np.float64]:
        """``C(q, qd)``, shape ``(..., 2)`` [N]."""
        ...

    def dynamics(self, q: ArrayLike, qd: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(M(q), C(q, qd))`` in one call, shapes ``(..., 2, 2)`` [kg] and ``(..., 2)`` [N]."""
        ...

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, F: ArrayLike) -> NDArray[np.float64]:
        """``qdd = M^{-1}(F - C)``, shape ``(..., 2)`` [m/s^2]."""
        ...

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> NDArray[np.float64]:
        """``F = M qdd + C``, shape ``(..., 2)`` [N]."""
        ...


@runtime_checkable
class DifferentiableModel(DynamicsModel, Protocol):
    """A :class:`DynamicsModel` that also gives the partial derivatives of both dynamics directions.

    Shared by the closed forms (:mod:`ppm_pin.symbolic`) and the Pinocchio closed-chain
    models, always in the independent (actuated) coordinates. Inputs as for the dynamics
    methods (``(2,)`` or ``(..., 2)``, broadcast, checked); every output has shape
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
        hint = "; wrap a TermSet in ppm_pin.symbolic.TermModel(terms) to make it a model"
    elif isinstance(model, dict):
        hint = "; entries as terms go through TermModel(TermSet.from_terms({...}))"
    elif callable(model):
        hint = "; subclass ppm_pin.models.interface.ClosedFormModel to wrap functions of q and qd"
    raise ArgumentTypeError(
        f"{caller} needs a dynamics model with mass_matrix(q), bias(q, qd) and dynamics(q, qd) (the common "
        "interface of "
        f"ppm_pin.models.interface), got {shown} ({kind}), which lacks {missing}{hint}"
    )


class ClosedFormModel:
    """Base class of closed-form models: subclasses implement two array kernels.

    ``_mass_matrix_kernel(d1, d3)`` returns the four entries
    ``(M11, M12, M21, M22)`` and ``_bias_kernel(d1, d3, d1dot, d3dot)`` the
    two entries ``(C1, C2)``; each argument is a 1-D float array of states.
    The base class checks inputs (shape, finiteness, actuator ranges),
    broadcasts batches and derives forward and inverse dynamics.
    """

    name: str = "closed-form"
    coordinates: tuple[str, ...] = ("d1", "d3")
    """The independent coordinates: the paper's actuator positions [m] (eq. (5))."""
    nu: int = 2
    """Number of independent coordinates."""

    def __init__(self, params: Parameters | None = None, check_range: bool = True) -> None:
        self.params = as_parameters(params)
        self.check_range = as_flag(check_range, "check_range")

    # Subclasses override these two.
    def _mass_matrix_kernel(self, d1, d3):  # pragma: no cover - abstract
        raise NotImplementedError

    def _bias_kernel(self, d1, d3, d1dot, d3dot):  # pragma: no cover - abstract
        raise NotImplementedError

    def _inputs(self, arrays, names):
        arrays = [as_state_array(a, n) for a, n in zip(arrays, names)]
        if self.check_range:
            check_actuator_range(arrays[0], self.params, name=names[0])
        arrays = broadcast_states(*arrays, names=tuple(names))
        lead = arrays[0].shape[:-1]
        return lead, [np.ascontiguousarray(a.reshape(-1, 2)) for a in arrays]

    def _M(self, q):
        m11, m12, m21, m22 = (
            np.broadcast_to(x, q.shape[:1]) for x in self._mass_matrix_kernel(q[:, 0], q[:, 1])
        )
        return np.stack([np.stack([m11, m12], -1), np.stack([m21, m22], -1)], -2)

    def _C(self, q, qd):
        c1, c2 = (
            np.broadcast_to(x, q.shape[:1]) for x in self._bias_kernel(q[:, 0], q[:, 1], qd[:, 0], qd[:, 1])
        )
        return np.stack([c1, c2], -1)

    def _finite(self, result: np.ndarray, what: str, states: dict[str, np.ndarray]) -> np.ndarray:
        return require_finite_result(result, f"{self.name}: {what}", states)

    def mass_matrix(self, q) -> np.ndarray:
        lead, (q,) = self._inputs((q,), ("q",))
        return self._finite(self._M(q), "M(q)", {"q": q}).reshape(lead + (2, 2))

    def bias(self, q, qd) -> np.ndarray:
        lead, (q, qd) = self._inputs((q, qd), ("q", "qd"))
        return self._finite(self._C(q, qd), "C(q, qd)", {"q": q, "qd": qd}).reshape(lead + (2,))

    def dynamics(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """``(M, C)`` in one call."""
        lead, (q, qd) = self._inputs((q, qd), ("q", "qd"))
        M = self._finite(self._M(q), "M(q)", {"q": q})
        C = self._finite(self._C(q, qd), "C(q, qd)", {"q": q, "qd": qd})
        return M.reshape(lead + (2, 2)), C.reshape(lead + (2,))

    def forward_dynamics(self, q, qd, F) -> np.ndarray:
        lead, (q, qd, F) = self._inputs((q, qd, F), ("q", "qd", "F"))
        states = {"q": q, "qd": qd, "F": F}
        M = self._finite(self._M(q), "M(q)", states)
        r = self._finite(F - self._C(q, qd), "F - C(q, qd)", states)
        # 2x2 Cramer's rule: batched numpy.linalg.solve costs ~40x the model itself.
        det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
        if not np.all(np.isfinite(det) & (det != 0.0)):
            bad = int(np.argmax(~(np.isfinite(det) & (det != 0.0))))
            raise ModelEvaluationError(
                f"{self.name}: M(q) is singular at q = {q[bad].tolist()} (det = {float(det[bad])!r}); "
                "forward dynamics is undefined there"
            )
        qdd = np.empty_like(r)
        qdd[:, 0] = (M[:, 1, 1] * r[:, 0] - M[:, 0, 1] * r[:, 1]) / det
        qdd[:, 1] = (M[:, 0, 0] * r[:, 1] - M[:, 1, 0] * r[:, 0]) / det
        return self._finite(qdd, "forward dynamics qdd", states).reshape(lead + (2,))

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        lead, (q, qd, qdd) = self._inputs((q, qd, qdd), ("q", "qd", "qdd"))
        M, C = self._M(q), self._C(q, qd)
        F = np.einsum("nij,nj->ni", M, qdd) + C
        return self._finite(F, "inverse dynamics F", {"q": q, "qd": qd, "qdd": qdd}).reshape(lead + (2,))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
