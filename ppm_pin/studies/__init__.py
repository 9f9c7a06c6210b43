"""Studies of any loaded mechanism that scale past one process: Monte-Carlo over inertias and gains.

- :mod:`.inertia`: physically consistent perturbations of the bodies' inertias.
- :mod:`.backends`: where chunks of runs are computed (serial, joblib/loky, Dask distributed).
- :mod:`.montecarlo`: the Monte-Carlo of a move (:func:`run_chain_montecarlo`).
"""

from .backends import BACKENDS, map_chunks
from .montecarlo import ChainMonteCarloResult, ChainMonteCarloSpec, run_chain_montecarlo

__all__ = ["BACKENDS", "ChainMonteCarloResult", "ChainMonteCarloSpec", "map_chunks", "run_chain_montecarlo"]
