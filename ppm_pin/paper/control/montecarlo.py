"""Batched Monte-Carlo of the paper's move over parameter uncertainty and gains.

Each run is the closed loop of Section V (eq. (18) at 2 kHz on the nominal,
validated derived model; 0.2 um encoders; RK4 plant at 20 kHz, as in
:func:`~ppm_pin.control.simulation.simulate`) with its own **plant**
parameters and its own **gains**:

- every mass, link inertia and COM offset of the plant (``m1 m2 m3 m4 mp I2
  I4 r2 r4``) is the Table I value times ``1 + U(-spread, spread)``, seeded;
  the link length ``l`` and ``dy`` (the kinematics the controller and the
  encoders rely on) stay nominal;
- the gains follow the paper's design ``Kp = wn^2, Kd = 2 zeta wn,
  Ki = ki_ratio Kd Kp`` with ``wn`` and ``zeta`` drawn uniformly per run.

The runs advance together: the plant is
:class:`~ppm_pin.paper.symbolic.perturbed.PerturbedPlantModel`, the derived closed
form evaluated with one parameter set per run (exact; see that module); the
controller is :class:`~ppm_pin.control.controller.
ComputedTorqueController` with per-run gains (:meth:`PIDGains.per_run`).
:func:`validate_runs` re-simulates a sample of runs one by one on the
Pinocchio plant (:class:`~ppm_pin.ReferenceModel` of each run's parameters)
and reports how far the batched runs are from them.

Outputs per run (Table II's quantities, of the end-effector G through eq. (1)):
settling time from the end of the profile into the +-10 um band and the
end-point accuracy over the last 20 ms, in X and Y.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from ...control.controller import ComputedTorqueController
from ...control.gains import DEFAULT_KI_RATIO, PIDGains
from ...control.metrics import DEFAULT_ACCURACY_WINDOW, end_point_accuracy, settling_time
from ...control.plant import Plant
from ...control.sensing import Encoder
from ...control.simulation import SimulationResult, simulate
from ...control.trajectory import JointTrajectory
from ...errors import ParameterError, UnstableGainsError
from ..experiment import PAPER_EXPERIMENT
from ..parameters import Parameters, as_parameters
from ..symbolic.perturbed import PERTURBED_PARAMETERS, PerturbedPlantModel, run_parameters
from .metrics import _axis_pair, end_effector_path
from .rig import PAPER_ENCODER, PAPER_FORCE_LIMIT, PAPER_PLANT_RATE
from .study import DEFAULT_HORIZON
from .trajectory import paper_move

__all__ = [
    "MonteCarloSpec",
    "MonteCarloResult",
    "RunComparison",
    "run_montecarlo",
    "validate_runs",
    "DEFAULT_CHUNK",
]

DEFAULT_CHUNK = 2500
"""Runs advanced together per :func:`simulate` call (memory: ~20 kB of state records per run)."""


@dataclasses.dataclass(frozen=True)
class MonteCarloSpec:
    """What to draw and how to simulate.

    Attributes:
        n_runs: Number of runs (>= 1).
        spread: Relative half-width of the uniform parameter perturbation (0.1 = +-10 %), in [0, 0.5].
        wn_hz: ``(low, high)`` natural frequency of the gains [Hz], drawn uniformly per run.
        zeta: ``(low, high)`` damping ratio [-], drawn uniformly per run.
        ki_ratio: ``Ki / (Kd Kp)`` [-], in (0, 1) (Routh-Hurwitz of eq. (19)).
        seed: Seed of ``numpy.random.default_rng``.
        horizon: Simulated time per run [s].
        plant_rate: RK4 rate [Hz].
        force_limit: Actuator saturation [N].
        encoder: Position sensing (default: the paper's 0.2 um encoders, no noise; with read noise each
            chunk draws from its own generator, and :func:`validate_runs` is not possible).
        chunk: Runs per batched :func:`simulate` call.
    """

    n_runs: int = 10_000
    spread: float = 0.10
    wn_hz: tuple[float, float] = (10.0, 50.0)
    zeta: tuple[float, float] = (0.8, 1.2)
    ki_ratio: float = DEFAULT_KI_RATIO
    seed: int = 0
    horizon: float = DEFAULT_HORIZON
    plant_rate: float = PAPER_PLANT_RATE
    force_limit: float = PAPER_FORCE_LIMIT
    encoder: Encoder = PAPER_ENCODER
    chunk: int = DEFAULT_CHUNK

    def __post_init__(self) -> None:
        if isinstance(self.n_runs, bool) or not isinstance(self.n_runs, (int, np.integer)) or self.n_runs < 1:
            raise ParameterError(f"n_runs must be an integer >= 1, got {self.n_runs!r}")
        if not (math.isfinite(self.spread) and 0.0 <= self.spread <= 0.5):
            raise ParameterError(f"spread must lie in [0, 0.5] (relative), got {self.spread!r}")
        for name, lo_min in (("wn_hz", 0.0), ("zeta", 0.0)):
            lo, hi = (float(x) for x in getattr(self, name))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo_min < lo <= hi):
                raise ParameterError(
                    f"{name} must be (low, high) with 0 < low <= high, got {getattr(self, name)!r}"
                )
            object.__setattr__(self, name, (lo, hi))
        if not (0.0 < self.ki_ratio < 1.0):
            raise UnstableGainsError(
                f"ki_ratio = Ki/(Kd Kp) must lie in (0, 1) (eq. (19)), got {self.ki_ratio!r}"
            )
        if not (
            math.isfinite(self.horizon) and self.horizon > PAPER_EXPERIMENT.duration + DEFAULT_ACCURACY_WINDOW
        ):
            raise ParameterError(
                f"horizon must exceed the move plus the accuracy window "
                f"({PAPER_EXPERIMENT.duration + DEFAULT_ACCURACY_WINDOW!r} s), got {self.horizon!r}"
            )
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, (int, np.integer)) or self.chunk < 1:
            raise ParameterError(f"chunk must be an integer >= 1, got {self.chunk!r}")


def _sample_runs(spec: MonteCarloSpec) -> tuple[np.ndarray, PIDGains, np.ndarray, np.ndarray]:
    """Seeded draws: ``(factors (n, 9), gains, wn [rad/s] (n,), zeta (n,))``."""
    rng = np.random.default_rng(spec.seed)
    n = spec.n_runs
    factors = 1.0 + rng.uniform(-spec.spread, spec.spread, size=(n, len(PERTURBED_PARAMETERS)))
    wn = 2.0 * math.pi * rng.uniform(*spec.wn_hz, size=n)
    zeta = rng.uniform(*spec.zeta, size=n)
    return factors, PIDGains.per_run(zeta, wn, spec.ki_ratio, n=2), wn, zeta


@dataclasses.dataclass(frozen=True)
class RunComparison:
    """One run simulated batched (closed-form plant) and alone on the Pinocchio plant.

    Attributes:
        run: Index of the run.
        max_q_difference: ``max |q_batch - q_pinocchio|`` over the record [m].
        settling_time_batch, settling_time_pinocchio: ``(x, y)`` [s].
        accuracy_batch, accuracy_pinocchio: ``(x, y)`` [m].
    """

    run: int
    max_q_difference: float
    settling_time_batch: tuple[float, float]
    settling_time_pinocchio: tuple[float, float]
    accuracy_batch: tuple[float, float]
    accuracy_pinocchio: tuple[float, float]


@dataclasses.dataclass(frozen=True)
class MonteCarloResult:
    """Per-run inputs and outcomes of :func:`run_montecarlo`.

    Attributes:
        spec: What was run.
        factors: ``(n, 9)`` multipliers of :data:`PERTURBED_PARAMETERS`.
        wn: Natural frequency per run [rad/s]; ``zeta``: damping ratio per run [-].
        settling_time: ``(n, 2)`` settling time of G in X and Y [s] (``inf`` = not settled).
        accuracy: ``(n, 2)`` end-point accuracy of G in X and Y [m].
        max_tracking_error: ``(n, 2)`` largest ``|G - G_d|`` over the record [m].
        peak_force: ``(n, 2)`` largest ``|F1|``, ``|F3|`` [N].
        seconds: Wall time of the simulations [s] (drawing and metrics included).
        controller_label: The controller model and how it was cleared.
        validation: Batched runs compared with Pinocchio-plant runs (:func:`validate_runs`).
    """

    spec: MonteCarloSpec
    factors: np.ndarray
    wn: np.ndarray
    zeta: np.ndarray
    settling_time: np.ndarray
    accuracy: np.ndarray
    max_tracking_error: np.ndarray
    peak_force: np.ndarray
    seconds: float
    controller_label: str
    validation: tuple[RunComparison, ...] = ()

    @property
    def n_runs(self) -> int:
        return self.factors.shape[0]

    def with_validation(self, comparisons: Sequence[RunComparison]) -> "MonteCarloResult":
        return dataclasses.replace(self, validation=tuple(comparisons))

    def summary(self) -> dict:
        """Percentiles (paper units: ms, um), the fraction settled and inside the band, timing."""
        band = PAPER_EXPERIMENT.accuracy_band

        def pct(x, scale):
            finite = x[np.isfinite(x)]
            if finite.size == 0:
                return None
            p = np.percentile(finite, [0, 5, 50, 95, 100]) * scale
            return dict(zip(("min", "p5", "median", "p95", "max"), (float(v) for v in p)))

        out = {"n_runs": self.n_runs, "seconds": self.seconds, "runs_per_second": self.n_runs / self.seconds}
        for a, axis in enumerate("xy"):
            out[f"settling_time_{axis}_ms"] = pct(self.settling_time[:, a], 1e3)
            out[f"accuracy_{axis}_um"] = pct(self.accuracy[:, a], 1e6)
            out[f"settled_fraction_{axis}"] = float(np.mean(np.isfinite(self.settling_time[:, a])))
            out[f"within_band_fraction_{axis}"] = float(np.mean(self.accuracy[:, a] <= band))
        out["peak_force_N"] = pct(self.peak_force.max(axis=1), 1.0)
        return out


def _chunk_metrics(result: SimulationResult, params: Parameters, t_start: float):
    G = end_effector_path(result.q, params)  # (n, K, 2)
    G_d = end_effector_path(result.q_des, params)  # (K, 2)
    err = np.moveaxis(G - G_d, -1, -2)  # (n, 2, K)
    ts = np.asarray(settling_time(result.t, err, t_start, PAPER_EXPERIMENT.accuracy_band)).reshape(-1, 2)
    acc = np.asarray(end_point_accuracy(result.t, err)).reshape(-1, 2)
    track = np.max(np.abs(err), axis=-1)
    force = np.max(np.abs(result.tau_applied), axis=1)
    return ts, acc, track, force


def _simulate_chunk(spec, trajectory, approval, params, factors, gains, progress, seed):
    plant = Plant(PerturbedPlantModel(params, factors), label="derived closed form, per-run parameters")
    controller = ComputedTorqueController(
        approval, gains=gains, rate=PAPER_EXPERIMENT.control_rate, force_limit=spec.force_limit
    )
    return simulate(
        trajectory,
        controller,
        plant,
        horizon=spec.horizon,
        plant_rate=spec.plant_rate,
        encoder=spec.encoder,
        n_runs=len(factors),
        seed=seed,
        progress=progress,
        record="state",
    )


def run_montecarlo(
    approval,
    spec: MonteCarloSpec | None = None,
    params: Parameters | None = None,
    trajectory: JointTrajectory | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MonteCarloResult:
    """Simulate ``spec.n_runs`` perturbed runs of the paper's move, ``spec.chunk`` at a time.

    Args:
        approval: The controller model cleared by the validation gate
            (:func:`~ppm_pin.validation.approve`); the nominal derived model is the natural choice.
        spec: Draws and simulation settings (default :class:`MonteCarloSpec`).
        params: Nominal parameters (default Table I).
        trajectory: The move (default :func:`paper_move`).
        progress: Called with ``(runs done, n_runs)`` now and then.
    """
    spec = MonteCarloSpec() if spec is None else spec
    p = as_parameters(params)
    trajectory = paper_move(p) if trajectory is None else trajectory
    t0 = time.perf_counter()
    factors, gains, wn, zeta = _sample_runs(spec)
    n = spec.n_runs
    out = {k: np.empty((n, 2)) for k in ("ts", "acc", "track", "force")}
    label = ""
    for start in range(0, n, spec.chunk):
        stop = min(n, start + spec.chunk)
        report = None
        if progress is not None:

            def report(fraction, start=start, stop=stop):
                progress(start + int(round(fraction * (stop - start))), n)

        result = _simulate_chunk(
            spec,
            trajectory,
            approval,
            p,
            factors[start:stop],
            gains.take(slice(start, stop)),
            report,
            seed=spec.seed
            + 1
            + start // spec.chunk,  # encoder-noise draws of each chunk (if any) independent
        )
        label = result.controller_label
        for key, value in zip(
            ("ts", "acc", "track", "force"), _chunk_metrics(result, p, trajectory.duration)
        ):
            out[key][start:stop] = value
        del result
        if progress is not None:
            progress(stop, n)
    return MonteCarloResult(
        spec=spec,
        factors=factors,
        wn=wn,
        zeta=zeta,
        settling_time=out["ts"],
        accuracy=out["acc"],
        max_tracking_error=out["track"],
        peak_force=out["force"],
        seconds=time.perf_counter() - t0,
        controller_label=label,
    )


def validate_runs(
    approval,
    result: MonteCarloResult,
    runs: Sequence[int],
    params: Parameters | None = None,
    trajectory: JointTrajectory | None = None,
) -> list[RunComparison]:
    """Re-simulate ``runs`` alone, batched and on the Pinocchio plant of each run's parameters; compare.

    The batched run is simulated again here (as a batch of the selected runs)
    so its full record can be compared sample by sample with the Pinocchio run.
    """
    from ..models.reference import ReferenceModel

    spec = result.spec
    if spec.encoder.noise_std > 0.0:
        raise ParameterError(
            "validate_runs needs noise-free encoders (a batch and a single run draw different noise); "
            f"the Monte-Carlo used noise_std = {spec.encoder.noise_std!r} m"
        )
    p = as_parameters(params)
    trajectory = paper_move(p) if trajectory is None else trajectory
    runs = [int(i) for i in runs]
    idx = np.array(runs, dtype=int)
    gains = _gains_of(result).take(idx)
    batch = _simulate_chunk(spec, trajectory, approval, p, result.factors[idx], gains, None, seed=spec.seed)
    ts_b, acc_b, _, _ = _chunk_metrics(batch, p, trajectory.duration)
    comparisons = []
    for j, (i, run_params) in enumerate(zip(runs, run_parameters(p, result.factors[idx]))):
        controller = ComputedTorqueController(
            approval, gains=gains.run(j), rate=PAPER_EXPERIMENT.control_rate, force_limit=spec.force_limit
        )
        single = simulate(
            trajectory,
            controller,
            Plant(ReferenceModel(run_params), label="Pinocchio closed chain"),
            horizon=spec.horizon,
            plant_rate=spec.plant_rate,
            encoder=spec.encoder,
            seed=spec.seed,
            record="state",
        )
        ts_p, acc_p, _, _ = _chunk_metrics(single, p, trajectory.duration)
        comparisons.append(
            RunComparison(
                run=i,
                max_q_difference=float(np.max(np.abs(batch.q[j] - single.q[0]))),
                settling_time_batch=_axis_pair(ts_b[j]),
                settling_time_pinocchio=_axis_pair(ts_p[0]),
                accuracy_batch=_axis_pair(acc_b[j]),
                accuracy_pinocchio=_axis_pair(acc_p[0]),
            )
        )
    return comparisons


def _gains_of(result: MonteCarloResult) -> PIDGains:
    return PIDGains.per_run(result.zeta, result.wn, result.spec.ki_ratio, n=2)
