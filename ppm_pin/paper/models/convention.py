"""A model re-expressed in this toolkit's row convention of eq. (3) (forces along +X, rows [F1, F3]).

The harness (:mod:`ppm_pin.paper.validation.conventions`) detects when a model's
rows are signed or ordered differently, e.g. the paper's printed model with
F3 along -X. To *drive* the controller such a model must be turned into our
convention: ``row_ours[i] = signs[i] * row_model[order[i]]`` for ``M`` and
``C`` together. Only the convention changes; any other error of the model
stays, which is the point of running it.
"""

from __future__ import annotations

import numpy as np

from ..._arrays import as_state_array, require_finite_result
from ...errors import ModelEvaluationError
from ...models.interface import DynamicsModel, coordinates_of

__all__ = ["ConventionAdapted"]


class ConventionAdapted:
    """``model`` seen through a row convention (anything with ``signs`` and ``order``, e.g. ``RowConvention``).

    Implements the common model interface (``mass_matrix``, ``bias``,
    ``dynamics``, ``forward_dynamics``, ``inverse_dynamics``), batched like
    the wrapped model.
    """

    def __init__(self, model: DynamicsModel, convention, name: str | None = None) -> None:
        self.model = model
        self.convention = convention
        self.params = model.params
        self._signs = np.asarray(convention.signs, dtype=float)
        self._order = np.asarray(convention.order, dtype=int)
        self.name = name or f"{model.name} (convention undone)"
        self.coordinates = coordinates_of(model)
        """The wrapped model's coordinates (the convention reorders rows, not coordinates)."""
        self.nq = self.nv = len(self.coordinates)
        self.nu = getattr(model, "nu", self.nv)

    def _rows(self, x: np.ndarray, axis: int) -> np.ndarray:
        x = np.take(np.asarray(x, dtype=float), self._order, axis=axis)
        shape = [1] * x.ndim
        shape[axis] = 2
        return x * self._signs.reshape(shape)

    def mass_matrix(self, q) -> np.ndarray:
        return self._rows(self.model.mass_matrix(q), -2)

    def bias(self, q, v) -> np.ndarray:
        return self._rows(self.model.bias(q, v), -1)

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        M, C = self.model.dynamics(q, v)
        return self._rows(M, -2), self._rows(C, -1)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        M, C = self.dynamics(q, v)
        tau = as_state_array(tau, "tau", self.nv)
        try:
            a = np.linalg.solve(M, (tau - C)[..., None])[..., 0]
        except np.linalg.LinAlgError as exc:
            raise ModelEvaluationError(
                f"{self.name}: M(q) is singular; forward dynamics is undefined there"
            ) from exc
        return self._finite(a, "forward dynamics", tau)

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        M, C = self.dynamics(q, v)
        a = as_state_array(a, "a", self.nv)
        return self._finite(np.einsum("...ij,...j->...i", M, a) + C, "inverse dynamics", a)

    def _finite(self, out: np.ndarray, what: str, given: np.ndarray) -> np.ndarray:
        flat = out.reshape(-1, self.nv)
        states = {"input": np.broadcast_to(given, out.shape).reshape(-1, self.nv)} if flat.size else {}
        return require_finite_result(flat, f"{self.name}: {what}", states).reshape(out.shape)

    def __repr__(self) -> str:
        return f"ConventionAdapted({self.model!r}, signs={tuple(self._signs.astype(int))}, order={tuple(self._order)})"
