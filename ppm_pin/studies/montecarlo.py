"""Monte-Carlo of a move of any loaded mechanism over its bodies' inertias and the gains.

Each run is :func:`~ppm_pin.control.moves.simulate_move`'s closed loop (eq. (18) at ``rate`` on
the nominal model, cleared by the gate; encoders; RK4 plant) on a **plant of its own**: every
body of the file with its mass, centre of mass and rotational inertia drawn physically
consistently around the file's (:mod:`ppm_pin.studies.inertia`), the kinematics untouched; and
**gains of its own**: ``wn`` and ``zeta`` drawn uniformly, ``Kp = wn^2, Kd = 2 zeta wn,
Ki = ki_ratio Kd Kp`` on every coordinate.

Every draw is seeded per run; the runs are cut into chunks, each simulated as one batch (the
controller vectorised over the chunk, every run's plant advanced a control period at a time in
one call of the compiled core) by :func:`~ppm_pin.studies.backends.map_chunks` on one of its
backends. A chunk carries the file's path, its runs' gains and how the controller model was
cleared (:class:`~ppm_pin.validation.gate.ApprovalRecord`); a worker loads the file once per
process and draws its runs' inertias from their seeds (in parallel: the draws' matrix
exponentials cost about a millisecond per run, which in the main process alone was a fifth of a
1e4-run study). The same seed gives the same result on every backend.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from collections.abc import Callable
from typing import cast

import numpy as np

from ..control.gains import DEFAULT_KI_RATIO, PIDGains
from ..control.moves import (
    DEFAULT_SETTLE_TIME,
    chain_encoder,
    effort_limits,
    move_metrics,
    plant_steps_per_period,
    require_full_actuation,
)
from ..control.plant import PerRunPlant, Plant
from ..control.simulation import simulate
from ..control.trajectory import JointTrajectory
from ..errors import ParameterError, PPMError, UnstableGainsError
from ..validation.gate import ApprovalRecord, ModelApproval
from .backends import map_chunks
from .inertia import _inertia_from_vector, _perturbed_inertias

__all__ = ["ChainMonteCarloResult", "ChainMonteCarloSpec", "DEFAULT_CHAIN_CHUNK", "run_chain_montecarlo"]

DEFAULT_CHAIN_CHUNK = 50
"""Runs simulated together in one chunk (one task of a backend)."""


@dataclasses.dataclass(frozen=True)
class ChainMonteCarloSpec:
    """What to draw and how to simulate.

    Attributes:
        n_runs: Number of runs (>= 1).
        spread: Relative spread of the inertia perturbation, in [0, 0.5] (:mod:`~ppm_pin.studies.inertia`).
        wn_hz: ``(low, high)`` natural frequency of the gains [Hz], uniform per run.
        zeta: ``(low, high)`` damping ratio [-], uniform per run.
        ki_ratio: ``Ki / (Kd Kp)`` [-], in (0, 1).
        seed: Seed of every draw.
        rate: Control rate [Hz]; ``plant_rate``: RK4 rate [Hz] (None: the engine's default on the
            nominal mechanism, :func:`~ppm_pin.control.moves.plant_steps_per_period` steps per period).
        horizon: Simulated time per run [s] (None: the move plus 0.1 s).
        exact_encoder: Exact position readings (default: 0.2 um / 20-bit encoders).
        frame: A frame to measure (the end effector), or None.
        chunk: Runs per chunk.
    """

    n_runs: int = 1000
    spread: float = 0.1
    wn_hz: tuple[float, float] = (20.0, 50.0)
    zeta: tuple[float, float] = (0.8, 1.2)
    ki_ratio: float = DEFAULT_KI_RATIO
    seed: int = 0
    rate: float = 2000.0
    plant_rate: float | None = None
    horizon: float | None = None
    exact_encoder: bool = False
    frame: str | None = None
    chunk: int = DEFAULT_CHAIN_CHUNK

    def __post_init__(self) -> None:
        for name in ("n_runs", "chunk", "seed"):
            v = getattr(self, name)
            low = 0 if name == "seed" else 1
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ParameterError(f"{name} must be an integer >= {low}, got {v!r}")
        if not (
            isinstance(self.spread, (int, float)) and math.isfinite(self.spread) and 0.0 <= self.spread <= 0.5
        ):
            raise ParameterError(f"spread must lie in [0, 0.5] (relative), got {self.spread!r}")
        for name in ("wn_hz", "zeta"):
            try:
                lo, hi = (float(x) for x in getattr(self, name))
            except (TypeError, ValueError):
                raise ParameterError(f"{name} must be (low, high), got {getattr(self, name)!r}") from None
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ParameterError(
                    f"{name} must be (low, high) with 0 < low <= high, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, (lo, hi))
        if not (isinstance(self.ki_ratio, (int, float)) and 0.0 < self.ki_ratio < 1.0):
            raise UnstableGainsError(
                f"ki_ratio = Ki/(Kd Kp) must lie in (0, 1) (eq. (19)), got {self.ki_ratio!r}"
            )
        if not (isinstance(self.rate, (int, float)) and math.isfinite(self.rate) and self.rate > 0.0):
            raise ParameterError(f"rate must be a finite number > 0 Hz, got {self.rate!r}")


@dataclasses.dataclass(frozen=True)
class _Task:
    """One chunk: everything a worker needs (picklable)."""

    path: str
    load_options: tuple
    record: ApprovalRecord
    spec: ChainMonteCarloSpec
    q0: np.ndarray
    q1: np.ndarray
    duration: float
    runs: np.ndarray  # the chunk's runs (their inertias are drawn where the chunk runs)
    wn: np.ndarray
    zeta: np.ndarray
    plant_rate: float  # [Hz]: spec.plant_rate, or the engine's default step on the nominal mechanism


@functools.lru_cache(maxsize=4)
def _loaded(path: str, load_options: tuple):
    """The file's nominal mechanism, loaded once per process (a worker's cache)."""
    from ..models.loader import load

    return load(path, **_options(load_options))


def _options(load_options: tuple) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in load_options}


@functools.lru_cache(maxsize=4)
def _controller_model(path: str, load_options: tuple):
    """A second load of the file: the nominal controller model (its own compiled core and caches)."""
    from ..models.loader import load

    model = load(path, **_options(load_options))
    model.name = f"{path} (its own Pinocchio model)"
    return model


_FIELDS = ("settling_time", "end_point_error", "max_tracking_error", "peak_force")
_FRAME_FIELDS = ("frame_settling_time", "frame_end_point_error", "frame_max_tracking_error")


def _simulate_runs(task: _Task, nominal, approval, inertias: np.ndarray, rows: np.ndarray):
    spec = task.spec
    plants = [nominal.with_inertias([_inertia_from_vector(v) for v in inertias[i]]) for i in rows]
    gains = PIDGains.per_run(task.zeta[rows], task.wn[rows], spec.ki_ratio, n=nominal.nv)
    from ..control.controller import ComputedTorqueController

    controller = ComputedTorqueController(
        approval, gains=gains, rate=spec.rate, force_limit=effort_limits(nominal)
    )
    trajectory = JointTrajectory(task.q0, task.q1, task.duration)
    horizon = task.duration + DEFAULT_SETTLE_TIME if spec.horizon is None else spec.horizon
    approval.model.reset_warm_start()  # the same start in every process: the same result on every backend
    per_run = PerRunPlant(plants, label="the file's mechanism, inertias per run")
    return simulate(
        trajectory,
        controller,
        # simulate runs a PerRunPlant (PerRunPlant's docstring); its annotation says Plant only
        cast(Plant, per_run),
        horizon=horizon,
        plant_rate=task.plant_rate,
        encoder=chain_encoder(nominal, None, None) if spec.exact_encoder else chain_encoder(nominal),
        n_runs=len(rows),
        seed=None,
        record="state",
    )


def _run_chunk(task: _Task) -> dict:
    """A worker's job: simulate the chunk's runs as one batch (a failing batch: run by run)."""
    nominal = _loaded(task.path, task.load_options)
    approval = ModelApproval.from_record(_controller_model(task.path, task.load_options), task.record)
    k = len(task.runs)
    n = nominal.nv
    # drawn here, in parallel, run by run from the run's own seed: the same numbers on every backend
    inertias = _perturbed_inertias(
        nominal.body_inertias(), task.spec.n_runs, task.spec.spread, task.spec.seed, runs=task.runs
    )
    out = {f: np.full((k, n), np.nan) for f in _FIELDS}
    out.update({f: np.full(k, np.nan) for f in _FRAME_FIELDS})
    out["closure_gap"] = np.full(k, np.nan)
    failure = [""] * k

    def measure(result, rows):
        for j, i in enumerate(rows):
            m = move_metrics(result, nominal, frame=task.spec.frame, run=j)
            for f in _FIELDS:
                out[f][i] = getattr(m, f)
            if m.frame is not None:
                for f in _FRAME_FIELDS:
                    out[f][i] = getattr(m, f)
            out["closure_gap"][i] = np.nan if m.max_closure_gap is None else m.max_closure_gap

    everything = np.arange(k)
    try:
        batch = _simulate_runs(task, nominal, approval, inertias, everything)
    except PPMError:
        for i in everything:  # find the runs that fail; the others are kept
            try:
                single = _simulate_runs(task, nominal, approval, inertias, np.array([i]))
            except PPMError as exc:
                failure[i] = f"{type(exc).__name__}: {exc}"
                continue
            measure(single, [i])
    else:
        measure(batch, everything)
    return {**out, "failure": failure, "runs": task.runs, "inertias": inertias}


@dataclasses.dataclass(frozen=True)
class ChainMonteCarloResult:
    """Per-run draws and outcomes of :func:`run_chain_montecarlo`.

    Per-coordinate arrays are ``(n_runs, n)`` in each coordinate's unit; frame arrays ``(n_runs,)``
    [m, s] (NaN without a frame); a failed run has NaN outcomes and its reason in ``failures``.
    """

    spec: ChainMonteCarloSpec
    source: str
    coordinates: tuple[str, ...]
    linear: tuple[bool, ...]
    bodies: tuple[str, ...]
    nominal_inertias: np.ndarray
    inertias: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray
    settling_time: np.ndarray
    end_point_error: np.ndarray
    max_tracking_error: np.ndarray
    peak_force: np.ndarray
    frame_settling_time: np.ndarray
    frame_end_point_error: np.ndarray
    frame_max_tracking_error: np.ndarray
    closure_gap: np.ndarray
    failures: tuple[str, ...]
    trajectory: JointTrajectory
    controller_label: str
    backend: str
    seconds: float

    @property
    def n_runs(self) -> int:
        return int(self.wn.shape[0])

    @property
    def failed(self) -> np.ndarray:
        return np.array([bool(f) for f in self.failures])

    def summary(self) -> dict:
        """Percentiles per coordinate (its unit) and for the frame, the fractions settled, timing."""

        def pct(x):
            finite = x[np.isfinite(x)]
            if finite.size == 0:
                return None
            p = np.percentile(finite, [0, 5, 50, 95, 100])
            return dict(zip(("min", "p5", "median", "p95", "max"), (float(v) for v in p)))

        out: dict = {
            "n_runs": self.n_runs,
            "failed": int(self.failed.sum()),
            "seconds": self.seconds,
            "runs_per_second": self.n_runs / self.seconds if self.seconds > 0 else None,
            "backend": self.backend,
            "coordinates": {},
        }
        for i, name in enumerate(self.coordinates):
            out["coordinates"][name] = {
                "unit": "m" if self.linear[i] else "rad",
                "settling_time_s": pct(self.settling_time[:, i]),
                "settled_fraction": float(np.mean(np.isfinite(self.settling_time[:, i]))),
                "end_point_error": pct(self.end_point_error[:, i]),
                "max_tracking_error": pct(self.max_tracking_error[:, i]),
                "peak_force": pct(self.peak_force[:, i]),
            }
        if self.spec.frame is not None:
            out["frame"] = {
                "name": self.spec.frame,
                "settling_time_s": pct(self.frame_settling_time),
                "settled_fraction": float(np.mean(np.isfinite(self.frame_settling_time))),
                "end_point_error_m": pct(self.frame_end_point_error),
                "max_tracking_error_m": pct(self.frame_max_tracking_error),
            }
        gaps = self.closure_gap[np.isfinite(self.closure_gap)]
        out["max_closure_gap"] = float(gaps.max()) if gaps.size else None
        return out

    def to_dict(self, per_run: bool = True) -> dict:
        spec = dataclasses.asdict(self.spec)
        out = {
            "source": self.source,
            "spec": spec,
            "controller": self.controller_label,
            "move": {
                "start": dict(zip(self.coordinates, map(float, self.trajectory.q0))),
                "goal": dict(zip(self.coordinates, map(float, self.trajectory.q1))),
                "duration_s": float(self.trajectory.duration),
            },
            "bodies": list(self.bodies),
            "summary": self.summary(),
        }
        if per_run:
            out["runs"] = {
                "wn_rad_s": self.wn.tolist(),
                "zeta": self.zeta.tolist(),
                "mass_kg": self.inertias[:, :, 0].tolist(),
                "settling_time_s": self.settling_time.tolist(),
                "end_point_error": self.end_point_error.tolist(),
                "frame_end_point_error_m": self.frame_end_point_error.tolist(),
                "failures": list(self.failures),
            }
        return out


def run_chain_montecarlo(
    path,
    trajectory: JointTrajectory,
    approval: ModelApproval,
    spec: ChainMonteCarloSpec | None = None,
    *,
    load_options: dict | None = None,
    backend: str = "joblib",
    n_jobs: int | None = None,
    client=None,
    address: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ChainMonteCarloResult:
    """Simulate ``spec.n_runs`` perturbed runs of ``trajectory`` of the mechanism in ``path``.

    Args:
        path: The robot file (every worker loads it with ``load_options``).
        trajectory: The move of the independent coordinates (:func:`~ppm_pin.control.moves.joint_move`,
            :func:`~ppm_pin.control.moves.frame_move`).
        approval: The nominal controller model cleared by the gate: the file's own model
            validated against it (``approve(load(path), validate(load(path), load(path)))``)
            or an override. Workers rebuild it from the file and clear it as this was.
        spec: Draws and settings (default :class:`ChainMonteCarloSpec`).
        backend: As for :func:`~ppm_pin.studies.backends.map_chunks`.
        n_jobs: As for :func:`~ppm_pin.studies.backends.map_chunks`.
        client: As for :func:`~ppm_pin.studies.backends.map_chunks`.
        address: As for :func:`~ppm_pin.studies.backends.map_chunks`.
        progress: As for :func:`~ppm_pin.studies.backends.map_chunks`.
    """
    from pathlib import Path

    spec = ChainMonteCarloSpec() if spec is None else spec
    if not isinstance(approval, ModelApproval):
        from ..errors import UnvalidatedModelError

        raise UnvalidatedModelError(
            f"run_chain_montecarlo needs a ModelApproval, got {type(approval).__name__}"
        )
    source = str(Path(path).resolve())
    options = tuple(
        sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in (load_options or {}).items())
    )
    t0 = time.perf_counter()
    nominal = _loaded(source, options)
    require_full_actuation(nominal)
    if tuple(approval.coordinates) != tuple(nominal.coordinates):
        raise ParameterError(
            f"the controller model's coordinates {list(approval.coordinates)} are not the file's {list(nominal.coordinates)}"
        )
    if trajectory.n != nominal.nv:
        raise ParameterError(f"the move has {trajectory.n} coordinates, the mechanism {nominal.nv}")
    from ..control.metrics import DEFAULT_ACCURACY_WINDOW

    shortest = float(trajectory.duration) + DEFAULT_ACCURACY_WINDOW
    if spec.horizon is not None and not spec.horizon > shortest:
        raise ParameterError(
            f"horizon must exceed the move plus the end-point window ({shortest:g} s), got {spec.horizon!r} s"
        )
    if spec.frame is not None:
        from ..models.frames import frame_id

        frame_id(nominal, spec.frame)
    from ..models.closed_chain import ClosedChainModel

    if not isinstance(approval.model, ClosedChainModel):
        raise ParameterError(
            "run_chain_montecarlo runs the file's own model as the controller model (workers rebuild it "
            f"from the file); got {type(approval.model).__name__}"
        )
    nominal_inertias = np.array([_vector(i) for i in nominal.body_inertias()])
    rng = np.random.default_rng(np.random.SeedSequence([int(spec.seed), 1]))
    wn = 2.0 * math.pi * rng.uniform(*spec.wn_hz, size=spec.n_runs)
    zeta = rng.uniform(*spec.zeta, size=spec.n_runs)
    record = approval.record()
    # one default step for every run, from the nominal mechanism's rates scaled to the draws: every
    # inertia within (1 +- spread) of the nominal, an inertia ratio within (1 + spread) / (1 - spread)
    scale = (1.0 + spec.spread) / (1.0 - spec.spread)
    plant_rate = (
        spec.rate * plant_steps_per_period(nominal, trajectory, spec.rate, rate_scale=scale)
        if spec.plant_rate is None
        else float(spec.plant_rate)
    )
    tasks = []
    for start in range(0, spec.n_runs, spec.chunk):
        rows = np.arange(start, min(spec.n_runs, start + spec.chunk))
        tasks.append(
            _Task(
                path=source,
                load_options=options,
                record=record,
                spec=spec,
                q0=np.array(trajectory.q0),
                q1=np.array(trajectory.q1),
                duration=float(trajectory.duration),
                runs=rows,
                wn=wn[rows],
                zeta=zeta[rows],
                plant_rate=plant_rate,
            )
        )
    parts = map_chunks(
        _run_chunk, tasks, backend=backend, n_jobs=n_jobs, client=client, address=address, progress=progress
    )
    n = nominal.nv
    merged = {f: np.full((spec.n_runs, n), np.nan) for f in _FIELDS}
    merged.update({f: np.full(spec.n_runs, np.nan) for f in (*_FRAME_FIELDS, "closure_gap")})
    failures = [""] * spec.n_runs
    inertias = np.full((spec.n_runs, *nominal_inertias.shape), np.nan)
    for part in parts:
        rows = part["runs"]
        inertias[rows] = part["inertias"]
        for f in merged:
            merged[f][rows] = part[f]
        for j, i in enumerate(rows):
            failures[int(i)] = part["failure"][j]
    return ChainMonteCarloResult(
        spec=spec,
        source=str(path),
        coordinates=tuple(nominal.coordinates),
        linear=tuple(nominal.linear_coordinates),
        bodies=tuple(nominal.bodies),
        nominal_inertias=nominal_inertias,
        inertias=inertias,
        wn=wn,
        zeta=zeta,
        failures=tuple(failures),
        trajectory=trajectory,
        controller_label=approval.label,
        backend=backend,
        seconds=time.perf_counter() - t0,
        **merged,
    )


def _vector(inertia) -> np.ndarray:
    from .inertia import _inertia_vector

    return _inertia_vector(inertia)
