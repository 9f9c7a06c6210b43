"""Reference ``M`` and ``C`` over a sample, evaluated once and kept in memory.

The Pinocchio reference costs tens of microseconds per state (a Python loop
over states), the closed forms tens of nanoseconds. Validating several models
on the same sample (or the same model twice) must not pay for the reference
again, so its values are cached in memory, keyed by the parameters, the
sample specification and the reference's identity. Nothing is written to disk.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import time
from collections.abc import Callable

import numpy as np

from ...models.interface import DynamicsModel, model_dynamics
from ..parameters import Parameters
from .sampling import SampleSpec, StateSample, sample_states

__all__ = ["ReferenceData", "reference_data", "clear_reference_cache"]

_CACHE_SIZE = 64
"""Number of (params, sample, reference) evaluations kept in memory (least recently used dropped)."""


@dataclasses.dataclass(frozen=True)
class ReferenceData:
    """Reference dynamics over one sample.

    Attributes:
        sample: The states.
        M: ``M(q)`` [kg], shape ``(N, 2, 2)``.
        C: ``C(q, qd)`` [N], shape ``(N, 2)``.
        seconds: Wall time the reference took (of the evaluation that filled the cache) [s].
        name: Name of the reference model.
    """

    sample: StateSample
    M: np.ndarray
    C: np.ndarray
    seconds: float
    name: str


_PROGRESS_CHUNKS = 20
"""Batches the reference is evaluated in when a progress callback is given."""

_CACHE: "collections.OrderedDict[tuple, ReferenceData]" = collections.OrderedDict()


@functools.lru_cache(maxsize=_CACHE_SIZE)
def _reference_model(params: Parameters):
    """The Pinocchio :class:`~ppm_pin.ReferenceModel` of ``params`` (built once per parameter set)."""
    from ..models.reference import ReferenceModel

    return ReferenceModel(params)


def _evaluate(reference: DynamicsModel, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return model_dynamics(reference, q, qd, "reference")


def reference_data(
    params: Parameters | None = None,
    spec: SampleSpec | None = None,
    reference: DynamicsModel | None = None,
    progress: Callable[[float], None] | None = None,
) -> ReferenceData:
    """Reference ``(M, C)`` at the states of ``spec`` (cached in memory).

    Args:
        params: Physical parameters (default Table I).
        spec: Sample specification (default :class:`SampleSpec`).
        reference: The model taken as truth (default the Pinocchio
            :class:`~ppm_pin.ReferenceModel` of ``params``); any object with
            ``mass_matrix`` and ``bias`` (and optionally ``dynamics``).
        progress: Called with the fraction of the states evaluated; with it the states are
            evaluated in :data:`_PROGRESS_CHUNKS` batches (the same values, one call each).
    """
    p = Parameters.paper() if params is None else params
    spec = SampleSpec() if spec is None else spec
    ref = _reference_model(p) if reference is None else reference
    key = (p, spec, "pinocchio" if reference is None else reference)  # identity hash keeps it alive
    hit = _CACHE.get(key)
    if hit is not None:
        _CACHE.move_to_end(key)
        return hit
    sample = sample_states(p, spec)
    t0 = time.perf_counter()
    if progress is None:
        M, C = _evaluate(ref, sample.q, sample.qd)
    else:
        parts = []
        chunks = np.array_split(np.arange(len(sample.q)), min(_PROGRESS_CHUNKS, len(sample.q)))
        for k, idx in enumerate(chunks):
            parts.append(_evaluate(ref, sample.q[idx], sample.qd[idx]))
            progress((k + 1) / len(chunks))
        M, C = np.concatenate([m for m, _ in parts]), np.concatenate([c for _, c in parts])
    seconds = time.perf_counter() - t0
    for a in (M, C):
        a.setflags(write=False)
    data = ReferenceData(
        sample=sample, M=M, C=C, seconds=seconds, name=getattr(ref, "name", type(ref).__name__)
    )
    _CACHE[key] = data
    while len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return data


def clear_reference_cache() -> None:
    """Forget every cached reference evaluation."""
    _CACHE.clear()
