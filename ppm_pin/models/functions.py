"""A model of two callables ``M(q)`` and ``bias(q, v)``: a user's own closed form as an engine model.

.. math:: \\tau = M(q)\\,a + b(q, v),\\qquad a = M(q)^{-1}\\,(\\tau - b(q, v)).

:func:`from_functions` wraps the two functions in a :class:`FunctionModel`, which implements the
common interface (:class:`~ppm_pin.models.interface.DynamicsModel`): the inputs checked (shape,
real, finite) and broadcast over any leading dimensions, the outputs checked (shape, finite),
``forward_dynamics`` by ``numpy.linalg.solve`` and ``inverse_dynamics`` by the
product. The functions take one state (``q`` of shape ``(nq,)``, ``v`` of ``(nv,)``) unless
``vectorized=True`` says they take batches ``(N, nq)``, ``(N, nv)`` and return ``(N, nv, nv)``,
``(N, nv)``.

Example:
    >>> import numpy as np
    >>> from ppm_pin.models import from_functions
    >>> m, k = 2.0, 0.5  # a point mass on a spring, one coordinate
    >>> model = from_functions(lambda q: [[m]], lambda q, v: [k * q[0]], coordinates=("x",))
    >>> model.forward_dynamics([0.1], [0.0], [1.0]).tolist()
    [0.475]
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .._arrays import as_real_array, as_state_array, broadcast_states, require_finite_result
from ..errors import ArgumentTypeError, ModelEvaluationError, ParameterError, ValidationError

__all__ = ["FunctionModel", "from_functions"]


def from_functions(
    mass_matrix: Callable[[np.ndarray], Any],
    bias: Callable[[np.ndarray, np.ndarray], Any],
    *,
    coordinates: Sequence[str],
    nq: int | None = None,
    nu: int | None = None,
    name: str = "user model",
    vectorized: bool = False,
) -> FunctionModel:
    """The model of ``M(q)`` and ``bias(q, v)`` (module docstring).

    Args:
        mass_matrix: ``M(q)`` [kg, kg m, kg m^2], ``(nv, nv)`` at one state.
        bias: ``b(q, v)`` (velocity products, gravity, springs) [N or N m], ``(nv,)`` at one state.
        coordinates: The names of the ``nv`` independent (velocity) coordinates, in order.
        nq: Size of ``q`` (default ``nv``; a free-flyer's quaternion makes it larger).
        nu: Number of actuated inputs (default ``nv``: fully actuated).
        name: Name in messages and reports.
        vectorized: The functions take batches ``(N, nq)``, ``(N, nv)`` (default: one state).
    """
    return FunctionModel(
        mass_matrix, bias, coordinates=coordinates, nq=nq, nu=nu, name=name, vectorized=vectorized
    )


def _size(value, what: str, default: int, upper: int | None = None) -> int:
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < (0 if upper else 1):
        raise ParameterError(f"{what} must be a positive integer, got {value!r}")
    if upper is not None and value > upper:
        raise ParameterError(f"{what} must be at most nv = {upper}, got {value!r}")
    return int(value)


class FunctionModel:
    """A :class:`~ppm_pin.models.interface.DynamicsModel` of two callables (see :func:`from_functions`).

    Immutable after construction; it keeps no per-evaluation state (threads may share it if the
    user's functions allow).
    """

    params = None
    """No parameter set (the functions hold their own numbers)."""

    def __init__(
        self,
        mass_matrix: Callable[[np.ndarray], Any],
        bias: Callable[[np.ndarray, np.ndarray], Any],
        *,
        coordinates: Sequence[str],
        nq: int | None = None,
        nu: int | None = None,
        name: str = "user model",
        vectorized: bool = False,
    ) -> None:
        for what, fn in (("mass_matrix", mass_matrix), ("bias", bias)):
            if not callable(fn):
                raise ArgumentTypeError(f"from_functions: {what} must be a callable, got {fn!r:.80}")
        if isinstance(coordinates, str) or not all(isinstance(c, str) for c in coordinates):
            raise ArgumentTypeError(
                f"from_functions: coordinates must be a sequence of names (str), got {coordinates!r:.80}"
            )
        names = tuple(coordinates)
        if not names or len(set(names)) != len(names):
            raise ParameterError(
                f"from_functions: coordinates must be distinct names, at least one, got {names}"
            )
        self._M, self._b = mass_matrix, bias
        self.coordinates = names
        self.nv = len(names)
        self.nq = _size(nq, "nq", self.nv)
        if self.nq < self.nv:
            raise ParameterError(f"nq must be at least nv = {self.nv}, got {self.nq}")
        self.nu = _size(nu, "nu", self.nv, upper=self.nv)
        self.name = str(name)
        self.vectorized = bool(vectorized)

    # ------------------------------------------------------------------ evaluation
    def _inputs(self, arrays, names):
        sizes = [self.nq] + [self.nv] * (len(arrays) - 1)
        given = [as_state_array(a, n, s) for a, n, s in zip(arrays, names, sizes)]
        checked = broadcast_states(*given, names=tuple(names))
        lead = checked[0].shape[:-1]
        return lead, [np.ascontiguousarray(a.reshape(-1, s)) for a, s in zip(checked, sizes)]

    def _call(self, fn, what: str, shape: tuple[int, ...], flat: list[np.ndarray]) -> np.ndarray:
        n = flat[0].shape[0]
        try:
            if self.vectorized:
                out = as_real_array(fn(*flat), what)
            else:
                out = np.empty((n,) + shape)
                for i in range(n):
                    value = as_real_array(fn(*(f[i] for f in flat)), what)
                    if value.shape != shape:
                        raise ValidationError(
                            f"{self.name}: {what} returned shape {value.shape} at one state; expected {shape}"
                        )
                    out[i] = value
        except (ValidationError, ModelEvaluationError):
            raise
        except Exception as exc:
            raise ModelEvaluationError(f"{self.name}: {what} raised {type(exc).__name__}: {exc}") from exc
        if out.shape != (n,) + shape:
            raise ValidationError(
                f"{self.name}: {what} returned shape {out.shape} for {n} states; expected {(n,) + shape}"
            )
        states = {k: f for k, f in zip(("q", "v"), flat)}
        return require_finite_result(out, f"{self.name}: {what}", states)

    def _mass(self, q: np.ndarray) -> np.ndarray:
        return self._call(self._M, "M(q)", (self.nv, self.nv), [q])

    def _bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self._call(self._b, "bias(q, v)", (self.nv,), [q, v])

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)``, shape ``(..., nv, nv)``."""
        lead, (qf,) = self._inputs((q,), ("q",))
        return self._mass(qf).reshape(lead + (self.nv, self.nv))

    def bias(self, q, v) -> np.ndarray:
        """``b(q, v)``, shape ``(..., nv)``."""
        lead, (qf, vf) = self._inputs((q, v), ("q", "v"))
        return self._bias(qf, vf).reshape(lead + (self.nv,))

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """``(M(q), b(q, v))``, shapes ``(..., nv, nv)`` and ``(..., nv)``."""
        lead, (qf, vf) = self._inputs((q, v), ("q", "v"))
        return self._mass(qf).reshape(lead + (self.nv, self.nv)), self._bias(qf, vf).reshape(
            lead + (self.nv,)
        )

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """``a = M^{-1}(tau - b)``, shape ``(..., nv)``; :class:`ModelEvaluationError` where ``M`` is singular."""
        lead, (qf, vf, tf) = self._inputs((q, v, tau), ("q", "v", "tau"))
        M, b = self._mass(qf), self._bias(qf, vf)
        try:
            a = np.linalg.solve(M, (tf - b)[..., None])[..., 0]
        except np.linalg.LinAlgError as exc:
            raise ModelEvaluationError(
                f"{self.name}: M(q) is singular; forward dynamics is undefined there"
            ) from exc
        return require_finite_result(
            a, f"{self.name}: forward dynamics", {"q": qf, "v": vf, "tau": tf}
        ).reshape(lead + (self.nv,))

    def inverse_dynamics(self, q, v, a) -> np.ndarray:
        """``tau = M a + b``, shape ``(..., nv)``."""
        lead, (qf, vf, af) = self._inputs((q, v, a), ("q", "v", "a"))
        tau = np.einsum("nij,nj->ni", self._mass(qf), af) + self._bias(qf, vf)
        return require_finite_result(
            tau, f"{self.name}: inverse dynamics", {"q": qf, "v": vf, "a": af}
        ).reshape(lead + (self.nv,))

    def __repr__(self) -> str:
        return f"FunctionModel(name={self.name!r}, coordinates={self.coordinates})"
