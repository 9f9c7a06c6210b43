"""The benchmark data model: configuration, states, checks, prepared cases, rows and the shared context.

Every case is prepared on the same seeded states (:class:`BenchStates`):
preparing builds the objects, computes the result once and checks it against
an independent route (:class:`Check`); only then does the runner time it. A
case whose component is missing raises :class:`Unavailable` with the reason.
The families of cases live beside this module (``*_cases.py``);
:func:`~ppm_pin.benchmarking.cases.default_cases` lists them.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import BenchmarkUnavailableError
from ..paper.control.study import DEFAULT_HORIZON
from ..paper.parameters import Parameters

__all__ = [
    "ANCHOR",
    "REFERENCE_RTOL",
    "BenchConfig",
    "BenchContext",
    "BenchStates",
    "Case",
    "Check",
    "Prepared",
    "Target",
    "Unavailable",
    "batched",
    "per_state",
    "rel_error",
]

ANCHOR = "constraint_dynamics"
"""Key of the anchor row: every ratio is a time divided by this row's time per call."""

REFERENCE_RTOL = 1e-9
"""Largest relative difference allowed between two exact routes to the same dynamics."""


Unavailable = BenchmarkUnavailableError
"""A case whose component is not installed or not there yet (a :class:`~ppm_pin.errors.PPMError`)."""


@dataclasses.dataclass(frozen=True)
class BenchConfig:
    """Sizes and rounds of a benchmark run.

    Attributes:
        n_states: States of the per-call rows (Python loops over states).
        n_vectorised: States of the vectorised and batched rows.
        n_harness: States the validation harness runs over.
        rounds: Timing rounds of the per-call and vectorised rows.
        batch_calls: Back-to-back calls per round of the vectorised and batched rows (the first
            call after other rows runs on a cold cache; a workload calls them back to back).
        heavy_rounds: Timing rounds of the simulations and the harness.
        horizon: Simulated time of the paper protocol [s] (0.2 s: the move plus settling).
        seed: Seed of the states.
        qd_max: Largest actuator speed of the states [m/s].
        force_max: Largest actuator force of the states [N].
        mujoco: Include the MuJoCo rows when ``mujoco`` is installed.
        identification: Run the Table II identification rows when they are among the cases
            (:func:`~ppm_pin.benchmarking.identification_cases.identification_cases`; minutes).
        judge_targets: Judge the speed targets (met / MISSED). Off for :meth:`tiny`: a few states
            and rounds, a 0.01 s simulation, time start-up and caches, not the rates the targets
            are about, so a quick run reports its targets as not judged.
    """

    n_states: int = 200
    n_vectorised: int = 100_000
    n_harness: int = 100_000
    rounds: int = 7
    batch_calls: int = 10
    heavy_rounds: int = 3
    horizon: float = DEFAULT_HORIZON
    seed: int = 0
    qd_max: float = 0.5
    force_max: float = 10.0
    mujoco: bool = True
    identification: bool = False
    judge_targets: bool = True

    @classmethod
    def tiny(cls) -> "BenchConfig":
        """A configuration that runs every row in a couple of seconds (for tests); targets not judged."""
        return cls(
            n_states=8,
            n_vectorised=256,
            n_harness=256,
            rounds=2,
            batch_calls=2,
            heavy_rounds=1,
            horizon=0.01,
            judge_targets=False,
        )


@dataclasses.dataclass(frozen=True)
class Check:
    """A correctness check: ``error <= tolerance`` must hold before a case is timed.

    Attributes:
        description: What was compared with what.
        error: The measured discrepancy (units in the description).
        tolerance: The allowed discrepancy.
    """

    description: str
    error: float
    tolerance: float

    @property
    def passed(self) -> bool:
        return bool(math.isfinite(self.error) and self.error <= self.tolerance)


@dataclasses.dataclass
class Prepared:
    """A case ready to time.

    Attributes:
        run: Runs one timing round.
        units: Units (calls, states or runs) done by one round.
        evaluations: Dynamics evaluations in one round (the ratio's denominator).
        check: The check that passed (or failed) before timing.
        extra: Other measured numbers for the report (e.g. simulated time, errors).
        warm_up: Run one untimed round first (caches, lazy imports); off for rows whose one
            round takes minutes and has nothing to warm.
    """

    run: Callable[[], object]
    units: int
    evaluations: int
    check: Check
    extra: dict = dataclasses.field(default_factory=dict)
    warm_up: bool = True


@dataclasses.dataclass(frozen=True)
class Target:
    """A speed target of the project: the row's time per ``unit`` must stay below ``limit_ns``.

    ``limited_by`` says what bounds the row (measured with ``benchmarks/profile_reference.py``
    and this table); the report shows it when the target is missed.
    """

    limit_ns: float
    text: str
    limited_by: str = ""
    ratio_limit: float | None = None
    """When set, the target is on the row's ratio to its anchor instead (``limit_ns`` ignored)."""


def _ratio_target(limit: float, what: str, limited_by: str = "") -> Target:
    """A target on the ratio of a row to its anchor: ``<= limit`` times ``what``."""
    return Target(0.0, f"<= {limit:g}x {what}", limited_by, ratio_limit=limit)


@dataclasses.dataclass(frozen=True)
class Case:
    """One benchmark row.

    Attributes:
        key: Identifier in the JSON.
        label: Text in the table.
        unit: What one timed unit is (``call``, ``state``, ``run``).
        prepare: Builds, checks and returns :class:`Prepared` (or raises :class:`Unavailable`).
        heavy: Use ``heavy_rounds`` instead of ``rounds``.
        target: The speed target for this row, if any.
        anchor: The row its ratio is taken to (rows of other mechanisms have their own anchor).
    """

    key: str
    label: str
    unit: str
    prepare: Callable[["BenchContext"], Prepared]
    heavy: bool = False
    target: Target | None = None
    anchor: str = ANCHOR
    """Key of the row this row's ratio divides by (default: the PPM's ``constraintDynamics``)."""


@dataclasses.dataclass
class BenchStates:
    """Seeded states over the actuator box; the first ``n_states`` of the big batch are the small set."""

    q: np.ndarray
    qd: np.ndarray
    F: np.ndarray
    q_big: np.ndarray
    qd_big: np.ndarray
    F_big: np.ndarray

    @classmethod
    def draw(cls, params: Parameters, config: BenchConfig) -> "BenchStates":
        rng = np.random.default_rng(config.seed)
        n = max(config.n_vectorised, config.n_states)
        q = rng.uniform(params.actuator_lower, params.actuator_upper, size=(n, 2))
        qd = rng.uniform(-config.qd_max, config.qd_max, size=(n, 2))
        F = rng.uniform(-config.force_max, config.force_max, size=(n, 2))
        k = config.n_states
        return cls(
            q[:k],
            qd[:k],
            F[:k],
            q[: config.n_vectorised],
            qd[: config.n_vectorised],
            F[: config.n_vectorised],
        )


class BenchContext:
    """What the cases share: parameters, states, the reference model and reference values.

    Heavy objects (the derived model, the compiled C, the simulations) are built
    on first use and kept, so a later case can check against an earlier one.
    """

    def __init__(self, config: BenchConfig, params: Parameters | None = None) -> None:
        from ..paper.models.reference import ReferenceModel

        self.config = config
        self.params = Parameters.paper() if params is None else params
        self.states = BenchStates.draw(self.params, config)
        self.reference = ReferenceModel(self.params)
        s = self.states
        # Reference values by the reduced route (M, C); forward dynamics checks use the other route.
        self.M_ref, self.C_ref = self.reference.dynamics(s.q, s.qd)
        self.qdd_ref = np.linalg.solve(self.M_ref, (s.F - self.C_ref)[..., None])[..., 0]
        self._cache: dict = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="ppm_pin_bench_")

    def close(self) -> None:
        self._tmp.cleanup()

    def cached(self, key: str, build: Callable[[], object]):
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    @property
    def tmpdir(self) -> Path:
        return Path(self._tmp.name)

    # Shared objects ---------------------------------------------------------------
    def derived(self, numpy: bool = False):
        """The derived closed form (compiled route where available); ``numpy``: that route off."""
        from ..paper.symbolic import derived_model

        if not numpy:
            return self.cached("derived", lambda: derived_model(self.params))

        def build():
            model = derived_model(self.params)
            model.use_compiled = False
            return model

        return self.cached("derived_numpy", build)

    def approval(self):
        """The derived model cleared for the controller: validated if the harness exists, else overridden."""

        def build():
            from ..validation.gate import approve, override

            model = self.derived()
            try:
                from ..paper.validation import validate
            except ImportError:
                return override(model, "benchmark timing: the validation harness is not available")
            return approve(model, validate(model))

        return self.cached("approval", build)


def per_state(fn, jobs: list) -> tuple[list, Callable[[], None]]:
    """``fn(*job)`` for every job once (results, for the check) and a runner repeating it (for the clock)."""
    results = [fn(*job) for job in jobs]

    def run() -> None:
        for job in jobs:
            fn(*job)

    return results, run


def batched(ctx: BenchContext, check: Check, fn, *args) -> Prepared:
    """A vectorised row: ``fn(*args)`` on the whole batch (the leading size of ``args[0]``),
    ``ctx.config.batch_calls`` back-to-back calls per round, each state one evaluation."""
    n, calls = len(args[0]), ctx.config.batch_calls

    def run():
        for _ in range(calls):
            fn(*args)

    return Prepared(run, calls * n, calls * n, check)


def rel_error(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b| (scale of the reference, so near-zero entries do not blow up)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = float(np.max(np.abs(b))) or 1.0
    return float(np.max(np.abs(a - b))) / scale if np.all(np.isfinite(a)) else math.inf


def _rows_rel_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-state ||a - b|| / ||b|| over the last axis."""
    return np.linalg.norm(a - b, axis=-1) / np.linalg.norm(b, axis=-1)


def _mc_error(ctx: BenchContext, M, C) -> float:
    """Largest relative error of ``(M, C)`` against the reference values of the small state set."""
    return max(rel_error(M, ctx.M_ref), rel_error(C, ctx.C_ref))
