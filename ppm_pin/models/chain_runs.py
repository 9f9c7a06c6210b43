"""Many closed chains in one call of the compiled core: one model per run, each with its own data.

A Monte-Carlo chunk simulates runs whose plants differ (their inertias drawn per run): each run is
its own :class:`~ppm_pin.models.closed_chain.ClosedChainModel` with its own
:class:`~ppm_pin.models.closed_chain.ClosedChainData`. :func:`held_runs` advances all of them over
one zero-order-hold control period in a single call of the core (``ppm_pin.models._chain.
held_runs``): for run ``r``, on ``datas[r]``, first (with ``gaps``) the largest loop-closure gap of
the chain assembled at ``q[r]``, then :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.rk4_held`
from ``(q[r], v[r])`` under ``tau[r]``. These are the calls the front would make run after run
(``assemble`` and ``closure_residual``, then ``rk4_held``), in that order on each data, so the
numbers are those of the loop to the bit; what the call saves is the Python between them.

A run the core does not finish is not translated here: its index comes back, its data has the
warm start it had before the call and the runs after it are left undone, so the caller repeats
that run through its model's front (the same computation: the model's own typed error) and goes
on from the next run.

The sampled loop of eq. (18) over many periods is the core's too: :class:`PidLaw` (the law, its
one implementation, ``cpp/control/pid_law.hpp``) and :func:`closed_loop` (encoder, law,
controller model and plants, period after period), which
:mod:`ppm_pin.control.compiled_loop` drives; :func:`loop_data` gives the core's data of a model
that can take part (the calling thread's, the one its front evaluates on).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import _chain

__all__ = ["PidLaw", "closed_loop", "held_runs", "loop_data"]

PidLaw = _chain.PidLaw
closed_loop = _chain.closed_loop


def loop_data(model) -> _chain.ChainData | None:
    """The core's data of ``model`` that a compiled loop evaluates it on
    (:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.compiled_loop_data`), or None for any other
    model or one the core cannot evaluate alone."""
    get = getattr(model, "compiled_loop_data", None)
    return get() if callable(get) else None


def held_runs(
    datas: Sequence, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float, n_steps: int, gaps: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, int]:
    """One held period of every run, run ``r`` on ``datas[r]`` (module docstring).

    Args:
        datas: One :class:`~ppm_pin.models.closed_chain.ClosedChainData` per run, each of a model
            whose independent coordinates are a vector space (``nq == nv``) and that has no
            ``initial_guess`` of its own (the core takes no seeds here); all of one size.
        q: Independent positions ``(n_runs, nq)``, ``v`` velocities and ``tau`` forces
            ``(n_runs, nv)``: C-contiguous float64 arrays.
        h: The RK4 step [s]; ``n_steps``: steps (>= 1).
        gaps: Also the largest closure gap [m or rad] of each run's assembled start.

    Returns:
        ``(qs, vs, gaps, failed)``: ``qs`` ``(n_runs, n_steps, nq)`` and ``vs`` ``(n_runs,
        n_steps, nv)``, the state after every step; the gaps ``(n_runs,)`` (None without
        ``gaps``); the first run the core did not finish, or -1 (rows from it on are not set).
    """
    qs, qds, g, failed = _chain.held_runs(
        [d.core for d in datas], q, v, tau, float(h), int(n_steps), bool(gaps)
    )
    return qs, qds, g, int(failed)
