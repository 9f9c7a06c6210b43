"""The sampled loop of eq. (18) in the compiled core: many control periods in one call.

When the controller's model and the plant are both closed chains of the compiled core, a control
period is the encoder reading, the law's sample (:class:`~ppm_pin.control.controller.
ComputedTorqueController`'s compiled :attr:`~ppm_pin.control.controller.ComputedTorqueController.pid_law`), the model's ``M, C`` at the measured state and
the plant's held RK4 steps: all of it in C++. :func:`simulate <ppm_pin.control.simulation.simulate>`
then hands the core a stretch of periods at a time (:func:`ppm_pin.models.chain_runs.closed_loop`), which
makes the calls the Python loop would make, on the same data objects and in the same order, and
writes the same records: the results are those of the Python loop to the bit (tests/
test_compiled_loop.py holds them so). What the core needs from Python is prepared per stretch: the
profile at the sample times (:meth:`~ppm_pin.control.trajectory.JointTrajectory.sample` on an
array of times: the arithmetic of its one-time route) and the encoder's noise, drawn from the
simulation's generator in the order the loop draws it.

The route is taken only where it is the same computation (:func:`compiled_route`): a
:class:`~ppm_pin.control.controller.ComputedTorqueController` whose model is a
:class:`~ppm_pin.models.closed_chain.ClosedChainModel` without an ``initial_guess`` of its own and
with vector-space coordinates, a :class:`~ppm_pin.control.plant.Plant` (one run) or
:class:`~ppm_pin.control.plant.PerRunPlant` whose periods the core steps alone (``one_call``), an
:class:`~ppm_pin.control.sensing.Encoder`, a :class:`~ppm_pin.control.trajectory.JointTrajectory`,
the sampled loop without delay or actuator lag. Anything else runs the Python loop.

A period in which the core does not end OK (a state outside the model's box, loops that do not
close, a singular configuration) is not taken: every data gets back its warm start, the law drops
the sample, the generator is put back to that period, and the Python loop repeats the period
through the fronts, which raise the typed error (or, with ``on_error="truncate"``, record it).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..models.chain_runs import closed_loop, loop_data
from .controller import ComputedTorqueController, _is
from .plant import PerRunPlant, Plant
from .sensing import Encoder
from .trajectory import JointTrajectory

__all__ = ["compiled_route"]

_STRETCH = 4096
"""Most control periods in one call of the core (about 50 ms of a five-bar's loop)."""


def compiled_route(trajectory, controller, plant, encoder, n_runs: int, n: int) -> tuple[Any, list] | None:
    """``(controller data, plant datas)`` of the core when the loop can run there, else None."""
    if type(controller) is not ComputedTorqueController or type(trajectory) is not JointTrajectory:
        return None
    if type(encoder) is not Encoder:
        return None
    ctl = loop_data(controller.model)
    if ctl is None or len(controller.coordinates) != n:
        return None
    if type(plant) is Plant:
        plants = [plant] if (plant.one_call and n_runs == 1) else None
    elif type(plant) is PerRunPlant:
        plants = plant.plants if all(p.one_call for p in plant.plants) else None
    else:
        plants = None
    if plants is None or len(plants) != n_runs:
        return None
    std = encoder.noise_std
    if isinstance(std, np.ndarray) and std.shape != (n_runs,):
        return None  # the Python loop's encoder names the mismatch
    res = encoder.resolution
    if isinstance(res, np.ndarray) and res.shape != (n,):
        return None
    if controller.pid_law.check_runs(n_runs):
        return None  # the Python loop's controller names the mismatch
    datas = [p.data.core for p in plants if p.data is not None]  # one_call: each has its data
    return ctl, datas


def _noise(
    encoder: Encoder, rng: np.random.Generator, periods: int, n_runs: int, n: int
) -> np.ndarray | None:
    """The encoder's noise of ``periods`` samples, drawn as :meth:`Encoder.measure` draws it, one sample
    after another: ``(periods * n_runs, n)`` or None (no noise)."""
    std = encoder.noise_std
    if type(std) is float and std == 0.0:
        return None
    if isinstance(std, np.ndarray) and std.ndim and np.any(std):
        draws = rng.standard_normal(size=(periods, n_runs, n)) * std[None, :, None]
    elif np.ndim(std) == 0 and std > 0.0:
        draws = rng.normal(0.0, std, size=(periods, n_runs, n))
    else:
        return None
    return np.ascontiguousarray(draws.reshape(periods * n_runs, n))


def _run_compiled_periods(
    route: tuple[Any, list],
    controller: ComputedTorqueController,
    trajectory: JointTrajectory,
    encoder: Encoder,
    rng: np.random.Generator,
    q: np.ndarray,
    v: np.ndarray,
    *,
    n_periods: int,
    h: float,
    substeps: int,
    stride: int,
    records: tuple[np.ndarray, np.ndarray, np.ndarray],
    control_records: tuple[np.ndarray, ...] | None,
    gaps: np.ndarray | None,
    progress: Callable[[float], None] | None,
    report_every: int,
) -> tuple[int, np.ndarray, np.ndarray]:
    """The periods ``0, 1, ...`` of :func:`~ppm_pin.control.simulation.simulate` in the core.

    ``records`` are the plant-rate ``(q, v, applied force)`` arrays, ``control_records`` the six
    control-rate arrays (or None), ``gaps`` the closure gaps (or None); all are written in place.
    Returns ``(periods completed, q, v)`` (the state after them); fewer than ``n_periods`` when a
    period did not end OK (see the module docstring), from which the caller goes on.
    """
    ctl, datas = route
    T = controller.period
    n_runs, n = q.shape
    x = np.array(q, dtype=float, order="C")
    u = np.array(v, dtype=float, order="C")
    res = encoder.resolution
    resolution = None if res is None else np.ascontiguousarray(np.broadcast_to(res, (n,)), dtype=float)
    mean = _is(controller.feedforward, "period-mean")
    per_period = substeps // stride
    done = 0
    while done < n_periods:
        # stretches end where the Python loop reports progress, and hold at most _STRETCH periods
        # (Ctrl-C and other threads get their turn between calls)
        stop = n_periods if progress is None else min(n_periods, (done // report_every + 1) * report_every)
        stop = min(stop, done + _STRETCH)
        K = stop - done
        t = np.arange(done, stop) * T  # k * T, as the loop's sample times
        q_d, qd_d, a_d = trajectory.sample(t)
        if mean is not False:  # ComputedTorqueController.desired: the mean over the coming period
            held = (trajectory.sample(t + controller.period)[1] - qd_d) / controller.period
            a_d = held if mean is True else np.where(mean[None], held[:, None, :], a_d[:, None, :])
        a_rows = n_runs if a_d.ndim == 3 else 1
        a_d = np.ascontiguousarray(a_d.reshape(K * a_rows, n))
        saved = rng.bit_generator.state
        noise = _noise(encoder, rng, K, n_runs, n)
        out = (*records, done * per_period, control_records, done, gaps)
        completed = closed_loop(
            controller.pid_law,
            ctl,
            datas,
            x,
            u,
            (np.ascontiguousarray(q_d), np.ascontiguousarray(qd_d), a_d, a_rows),
            (noise, resolution),
            (float(h), int(substeps), int(stride), gaps is not None),
            out,
        )
        done += completed
        if completed < K:  # the generator as after the periods taken: the loop draws the rest
            rng.bit_generator.state = saved
            if completed:
                _noise(encoder, rng, completed, n_runs, n)
            break
        if progress is not None and done % report_every == 0:
            progress(done / n_periods)
    return done, x, u
