"""The base class of the paper's 2x2 closed forms, and the names of their entries.

:class:`ClosedFormModel` provides the batching, input checks (shape, finiteness, the actuator
box of Table I) and the two dynamics directions of a closed form that only supplies ``M(q)``
and ``C(q, v)``: the printed and derived models of :mod:`ppm_pin.paper.symbolic`, a user's
own closed form of this robot. It implements the engine's common model interface
(:class:`~ppm_pin.models.interface.DynamicsModel`).

Conventions for this robot, in the engine's names: ``q = [d1, d3]`` [m], ``v = [d1dot, d3dot]``
[m/s], ``a`` [m/s^2], ``tau = [F1, F3]`` [N], both forces along +X, and

.. math:: \\tau = M(q)\\,a + C(q, v) \\qquad \\text{(eq. (3), } F = M \\ddot q + C\\text{)}.
"""

from __future__ import annotations

import numpy as np

from ..._arrays import as_flag, as_state_array, broadcast_states, require_finite_result
from ...errors import ModelEvaluationError
from ..kinematics import check_actuator_range
from ..parameters import Parameters, as_parameters

__all__ = ["ClosedFormModel", "MASS_ENTRIES", "BIAS_ENTRIES", "ENTRIES", "ENTRY_UNITS", "ENTRY_ROWS"]

MASS_ENTRIES = ("M11", "M12", "M21", "M22")
"""Names of the entries of M(q), row-major."""
BIAS_ENTRIES = ("C1", "C2")
"""Names of the entries of C(q, qd)."""
ENTRIES = MASS_ENTRIES + BIAS_ENTRIES
"""Every entry of a model in actuated coordinates, as the harness reports them."""
ENTRY_UNITS = {"M11": "kg", "M12": "kg", "M21": "kg", "M22": "kg", "C1": "N", "C2": "N"}
"""Unit of each entry (both coordinates are lengths [m], both forces [N])."""
ENTRY_ROWS = {"M11": 0, "M12": 0, "M21": 1, "M22": 1, "C1": 0, "C2": 1}
"""Row of eq. (3) (0: the F1 equation, 1: the F3 equation) each entry belongs to."""


class ClosedFormModel:
    """Base class of closed-form models: subclasses implement two array kernels.

    ``_mass_matrix_kernel(d1, d3)`` returns the four entries
    ``(M11, M12, M21, M22)`` and ``_bias_kernel(d1, d3, d1dot, d3dot)`` the
    two entries ``(C1, C2)``; each argument is a 1-D float array of states.
    The base class checks inputs (shape, finiteness, actuator ranges),
    broadcasts batches and derives forward and inverse dynamics.
    """

    name: str = "closed-form"
    closed_form: bool = True
    """``dynamics`` is cheap and vectorised and ``forward_dynamics`` is ``M^{-1}(F - C)`` of it:
    :class:`~ppm_pin.control.plant.Plant` solves the 2x2 systems itself (Cramer's rule)."""
    coordinates: tuple[str, ...] = ("d1", "d3")
    """The independent coordinates: the paper's actuator positions [m] (eq. (5))."""
    nq: int = 2
    """Size of the configuration ``q = [d1, d3]`` [m]."""
    nv: int = 2
    """Size of the velocity ``v = [d1dot, d3dot]`` [m/s], of ``a`` [m/s^2] and of ``tau = [F1, F3]`` [N]."""
    nu: int = 2
    """Number of actuated inputs (both actuators: ``tau`` is ``[F1, F3]``)."""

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

    def _C(self, q, v):
        c1, c2 = (
            np.broadcast_to(x, q.shape[:1]) for x in self._bias_kernel(q[:, 0], q[:, 1], v[:, 0], v[:, 1])
        )
        return np.stack([c1, c2], -1)

    def _finite(self, result: np.ndarray, what: str, states: dict[str, np.ndarray]) -> np.ndarray:
        return require_finite_result(result, f"{self.name}: {what}", states)

    def mass_matrix(self, q) -> np.ndarray:
        lead, (q,) = self._inputs((q,), ("q",))
        return self._finite(self._M(q), "M(q)", {"q": q}).reshape(lead + (2, 2))

    def bias(self, q, v) -> np.ndarray:
        lead, (q, v) = self._inputs((q, v), ("q", "v"))
        return self._finite(self._C(q, v), "C(q, v)", {"q": q, "v": v}).reshape(lead + (2,))

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(M, C)`` in one call."""
        lead, (q, v) = self._inputs((q, v), ("q", "v"))
        M = self._finite(self._M(q), "M(q)", {"q": q})
        C = self._finite(self._C(q, v), "C(q, v)", {"q": q, "v": v})
        return M.reshape(lead + (2, 2)), C.reshape(lead + (2,))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        lead, (q, v, tau) = self._inputs((q, v, tau), ("q", "v", "tau"))
        states = {"q": q, "v": v, "tau": tau}
        M = self._finite(self._M(q), "M(q)", states)
        r = self._finite(tau - self._C(q, v), "tau - C(q, v)", states)
        # 2x2 Cramer's rule: batched numpy.linalg.solve costs ~40x the model itself.
        det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
        if not np.all(np.isfinite(det) & (det != 0.0)):
            bad = int(np.argmax(~(np.isfinite(det) & (det != 0.0))))
            raise ModelEvaluationError(
                f"{self.name}: M(q) is singular at q = {q[bad].tolist()} (det = {float(det[bad])!r}); "
                "forward dynamics is undefined there"
            )
        a = np.empty_like(r)
        a[:, 0] = (M[:, 1, 1] * r[:, 0] - M[:, 0, 1] * r[:, 1]) / det
        a[:, 1] = (M[:, 0, 0] * r[:, 1] - M[:, 1, 0] * r[:, 0]) / det
        return self._finite(a, "forward dynamics a", states).reshape(lead + (2,))

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        lead, (q, v, a) = self._inputs((q, v, a), ("q", "v", "a"))
        M, C = self._M(q), self._C(q, v)
        tau = np.einsum("nij,nj->ni", M, a) + C
        return self._finite(tau, "inverse dynamics tau", {"q": q, "v": v, "a": a}).reshape(lead + (2,))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
