"""Where a study's chunks of runs are computed: in this process, on local processes, on a Dask cluster.

A study cuts its runs into chunks and calls :func:`map_chunks` with a module-level function of
one chunk; every chunk carries everything it needs (its runs' indices and draws, seeded in the
parent), so the result is the same on every backend and for any chunk size.

- ``"serial"``: here, one chunk after the other (debugging, the reference).
- ``"joblib"``: ``joblib.Parallel`` with the ``loky`` process backend on this machine
  (``n_jobs`` processes, default all cores).
- ``"dask"``: ``dask.distributed``: an existing ``Client`` (``client=``), a scheduler
  (``address="tcp://host:8786"``) or, given neither, a ``LocalCluster`` of ``n_jobs`` worker
  processes started for the call and closed after it. Workers need ``ppm_pin`` installed and the
  robot file at the same path (a chunk carries the path, not the model).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from typing import Any

from ..errors import OptionalDependencyError, ParameterError

__all__ = ["BACKENDS", "map_chunks"]

BACKENDS = ("serial", "joblib", "dask")
"""The backends :func:`map_chunks` knows."""


def _n_jobs(n_jobs) -> int:
    if n_jobs is None:
        return max(1, os.cpu_count() or 1)
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ParameterError(f"n_jobs must be None (every core) or an integer >= 1, got {n_jobs!r}")
    return n_jobs


def map_chunks(
    function: Callable[[Any], Any],
    chunks: Sequence[Any],
    *,
    backend: str = "joblib",
    n_jobs: int | None = None,
    client=None,
    address: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list:
    """``[function(c) for c in chunks]``, in order, computed on ``backend`` (module docstring).

    Args:
        function: A module-level function (picklable) of one chunk.
        chunks: The chunks (picklable).
        backend: One of :data:`BACKENDS`.
        n_jobs: Processes (``joblib``; a local Dask cluster's workers); default every core.
        client: A ``dask.distributed.Client`` (``dask`` only).
        address: A Dask scheduler address (``dask`` only, when no ``client``).
        progress: Called with ``(chunks done, chunks)`` as they complete.

    Raises:
        ParameterError: an unknown backend or bad ``n_jobs``; ``client``/``address`` given for
            another backend.
        OptionalDependencyError: ``dask`` without ``dask[distributed]`` installed.
    """
    if backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend != "dask" and (client is not None or address is not None):
        raise ParameterError(f"client and address are for the dask backend, not {backend!r}")
    n = len(chunks)
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, n)

    if backend == "serial" or n == 0:
        out = []
        for c in chunks:
            out.append(function(c))
            tick()
        return out
    if backend == "joblib":
        import joblib

        jobs = min(_n_jobs(n_jobs), n)
        results: list = []
        parallel = joblib.Parallel(n_jobs=jobs, backend="loky", return_as="generator")
        for r in parallel(joblib.delayed(function)(c) for c in chunks):
            results.append(r)
            tick()
        return results
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - the test extra installs it
        raise OptionalDependencyError(
            "the dask backend needs dask.distributed: pip install 'ppm_pin[dask]'"
        ) from exc
    own_cluster = own_client = None
    if client is None:
        if address is not None:
            client = own_client = Client(address)
        else:
            own_cluster = LocalCluster(
                n_workers=min(_n_jobs(n_jobs), n),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            client = own_client = Client(own_cluster)
    try:
        futures = client.map(function, list(chunks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results = [None] * n
        for future in as_completed(futures):
            results[index[future.key]] = future.result()
            tick()
        return results
    finally:
        if own_client is not None:
            own_client.close()
        if own_cluster is not None:
            own_cluster.close()
