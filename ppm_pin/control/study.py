"""The simulated experiment of Section V, run for several controller models and non-idealities.

A *case* is one closed-loop run of a move with one controller model (a
:class:`~ppm_pin.validation.gate.ModelApproval`), one set of
:class:`~ppm_pin.control.scenarios.NonIdealities` and one set of gains, on the
Pinocchio reference plant. :func:`run_case` runs one; :func:`paper_study`
runs the three comparisons the report shows:

1. **models**: every controller model on the paper's protocol (0.2 um
   encoders), and again with all non-idealities on;
2. **non-idealities**: each effect alone with the first model, default gains;
3. **gains**: the same effects at lower natural frequencies, where the loop
   is soft enough for them to show in the settling time.

No I/O here: the report writer (:mod:`ppm_pin.reports.experiment_report`)
turns the results into tables and figures.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

from ..models.reference import ReferenceModel
from ..parameters import Parameters
from ..validation.gate import ModelApproval
from .controller import DEFAULT_FORCE_LIMIT, ComputedTorqueController
from .gains import DEFAULT_WN, PIDGains
from .metrics import ExperimentMetrics, experiment_metrics
from .scenarios import PRESETS, NonIdealities
from .simulation import DEFAULT_PLANT_RATE, SimulationResult, simulate
from .trajectory import JointTrajectory, paper_move

__all__ = [
    "CaseResult",
    "run_case",
    "paper_study",
    "cases_by",
    "summarize_effects",
    "default_wn_hz",
    "DEFAULT_HORIZON",
    "STUDY_EFFECTS",
    "STUDY_WN_HZ",
]

DEFAULT_HORIZON = 0.2
"""Simulated time [s]: the 70 ms move and 130 ms of settling (the paper's windows end near 110 ms)."""

STUDY_EFFECTS = ("quantisation", "noise", "friction", "mass+10%", "mass-10%", "disturbance", "all")
"""Non-idealities of the sweep, one at a time then together (names of :data:`PRESETS`)."""

STUDY_WN_HZ = (20.0, 30.0)
"""Lower loop frequencies [Hz] of the gain sweep (the default is 50 Hz)."""


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """One simulated case.

    Attributes:
        group: Which comparison it belongs to (``models``, ``effects``, ``gains``).
        model_label: The controller model and how it was cleared (flags overrides).
        effects: Name of the non-ideality preset.
        wn_hz: Natural frequency of the gains [Hz].
        result: The simulation (truncated at the failure when it failed).
        metrics: Table II / III metrics (None when it failed).
        failure: Why the run stopped (empty when it completed).
    """

    group: str
    model_label: str
    effects: str
    effects_description: str
    wn_hz: float
    result: SimulationResult | None
    metrics: ExperimentMetrics | None
    failure: str = ""

    @property
    def ok(self) -> bool:
        return self.failure == ""


def run_case(
    approval: ModelApproval,
    effects: str | NonIdealities = "quantisation",
    *,
    group: str = "models",
    trajectory: JointTrajectory | None = None,
    params: Parameters | None = None,
    gains: PIDGains | None = None,
    horizon: float = DEFAULT_HORIZON,
    plant_rate: float = DEFAULT_PLANT_RATE,
    force_limit: float = DEFAULT_FORCE_LIMIT,
    force_constant: float | None = None,
    record_stride: int = 2,
    seed: int = 0,
    plant_cache: dict | None = None,
    progress: Callable[[float], None] | None = None,
) -> CaseResult:
    """Simulate one case on the Pinocchio plant.

    A run that fails (e.g. the sliders leave the actuator box) is kept up to
    the failure, with ``failure`` set and no metrics, rather than raised.
    """
    p = Parameters.paper() if params is None else params
    trajectory = paper_move(p) if trajectory is None else trajectory
    ni = PRESETS[effects] if isinstance(effects, str) else effects
    name = effects if isinstance(effects, str) else "custom"
    gains = PIDGains.from_damping() if gains is None else gains
    wn_hz = float(math.sqrt(gains.kp[0]) / (2.0 * math.pi))
    plant_params = ni.plant_params(p)
    cache = {} if plant_cache is None else plant_cache
    if plant_params not in cache:
        cache[plant_params] = ReferenceModel(plant_params)
    plant_model = cache[plant_params]
    controller = ComputedTorqueController(approval, gains=gains, force_limit=force_limit)
    result = simulate(
        trajectory, controller, ni.plant(plant_model, label="Pinocchio closed chain"),
        horizon=horizon, plant_rate=plant_rate, encoder=ni.encoder(), seed=seed,
        record_stride=record_stride, on_error="truncate", progress=progress,
    )
    if not result.completed:
        return CaseResult(group, approval.label, name, ni.describe(), wn_hz, result, None, result.failure)
    metrics = experiment_metrics(result, plant_params, mass_model=plant_model, force_constant=force_constant)
    return CaseResult(group, approval.label, name, ni.describe(), wn_hz, result, metrics)


def paper_study(
    approvals: Sequence[ModelApproval],
    *,
    params: Parameters | None = None,
    effects: Sequence[str] = STUDY_EFFECTS,
    wn_hz: Sequence[float] = STUDY_WN_HZ,
    horizon: float = DEFAULT_HORIZON,
    force_constant: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[CaseResult]:
    """The report's three comparisons (see module docstring); ``approvals[0]`` drives the sweeps.

    Args:
        approvals: Controller models cleared by the gate, best first.
        params: Parameters of the manipulator (Table I).
        effects: Non-idealities of the sweeps.
        wn_hz: Extra natural frequencies [Hz] of the gain sweep.
        horizon: Simulated time per case [s].
        force_constant: Motor force constant [N/A] for currents (None: none).
        progress: Called with a short text before each case.
    """
    p = Parameters.paper() if params is None else params
    trajectory = paper_move(p)
    cache: dict = {}
    plan: list[tuple[str, ModelApproval, str, PIDGains]] = []
    default = PIDGains.from_damping()
    for a in approvals:
        plan.append(("models", a, "quantisation", default))
        plan.append(("models", a, "all", default))
    for e in effects:
        plan.append(("effects", approvals[0], e, default))
    for f in wn_hz:
        g = PIDGains.from_damping(wn=2.0 * math.pi * f)
        for e in effects:
            plan.append(("gains", approvals[0], e, g))
    out = []
    for i, (group, a, e, g) in enumerate(plan):
        if progress is not None:
            wn = math.sqrt(g.kp[0]) / (2.0 * math.pi)
            progress(f"[{i + 1}/{len(plan)}] {group}: {a.label} | {e} | wn = {wn:g} Hz")
        out.append(
            run_case(a, e, group=group, trajectory=trajectory, params=p, gains=g, horizon=horizon,
                     force_constant=force_constant, plant_cache=cache)
        )
    return out


def default_wn_hz() -> float:
    """The default natural frequency [Hz]."""
    return DEFAULT_WN / (2.0 * math.pi)


def cases_by(cases: Sequence[CaseResult], group: str) -> list[CaseResult]:
    """The cases of one comparison group, in run order."""
    return [c for c in cases if c.group == group]


def summarize_effects(cases: Sequence[CaseResult]) -> Mapping[str, dict]:
    """Per (wn, effect): the worse-axis settling time [s] and accuracy [m] (``effects`` and ``gains`` groups)."""
    table: dict = {}
    for c in cases:
        if c.group not in ("effects", "gains"):
            continue
        key = (round(c.wn_hz, 6), c.effects)
        if c.metrics is None:
            table[key] = {"settling_time": math.inf, "accuracy": math.inf, "failure": c.failure}
        else:
            table[key] = {
                "settling_time": max(c.metrics.settling_time),
                "accuracy": max(c.metrics.accuracy),
                "failure": "",
            }
    return table
