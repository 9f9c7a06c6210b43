"""The simulated experiment of Section V, run for several controller models and non-idealities.

A *case* is one closed-loop run of a move with one controller model (a
:class:`~ppm_pin.validation.gate.ModelApproval`), one set of
:class:`~ppm_pin.paper.control.scenarios._NonIdealities` and one set of gains, on the
Pinocchio reference plant. :func:`run_case` runs one; :func:`paper_study`
runs the three comparisons the report shows:

1. **models**: every controller model on the paper's protocol (0.2 um
   encoders), and again with all non-idealities on; **models-soft**: the
   protocol again at the lower natural frequencies of the gain sweep;
2. **non-idealities**: each effect alone with the first model, default gains;
3. **gains**: the same effects at lower natural frequencies, where the loop
   is soft enough for them to show in the settling time.

No I/O here: the report writer (:mod:`ppm_pin.paper.reports.experiment_report`)
turns the results into tables and figures.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence

from ...control.controller import ComputedTorqueController
from ...control.gains import DEFAULT_WN, PIDGains
from ...control.simulation import SimulationResult, simulate
from ...control.trajectory import JointTrajectory
from ...errors import ParameterError, UnvalidatedModelError
from ...validation.gate import ModelApproval
from ..experiment import PAPER_EXPERIMENT
from ..models.reference import ReferenceModel
from ..parameters import Parameters, as_parameters
from .metrics import ExperimentMetrics, experiment_metrics
from .rig import PAPER_FORCE_LIMIT, PAPER_PLANT_RATE
from .scenarios import PRESETS, _NonIdealities
from .trajectory import paper_move

__all__ = [
    "DEFAULT_HORIZON",
    "MODEL_CHOICES",
    "STUDY_EFFECTS",
    "STUDY_WN_HZ",
    "CaseResult",
    "ClearedModel",
    "cases_by",
    "controller_models",
    "default_wn_hz",
    "paper_study",
    "run_case",
    "summarize_effects",
]

DEFAULT_HORIZON = 0.2
"""Simulated time [s]: the 70 ms move and 130 ms of settling (the paper's windows end near 110 ms)."""

STUDY_EFFECTS = (
    "quantisation",
    "noise",
    "friction",
    "mass+10%",
    "mass-10%",
    "disturbance",
    "delay",
    "delay+lag",
    "all",
)
"""Non-idealities of the sweep, one at a time then together (names of :data:`PRESETS`)."""

STUDY_WN_HZ = (20.0, 30.0)
"""Lower loop frequencies [Hz] of the gain sweep (the default is 50 Hz)."""


MODEL_CHOICES = ("derived", "reference", "paper-corrected", "paper-convention", "paper-printed")
"""Controller models the study can use (see :func:`controller_models`)."""


@dataclasses.dataclass(frozen=True)
class ClearedModel:
    """A controller model with its validation and its pass through the gate.

    Attributes:
        key: One of :data:`MODEL_CHOICES`.
        approval: What the controller gets (``approve`` when validation passed, else an override).
        report: The validation report (None when not validated).
    """

    key: str
    approval: ModelApproval
    report: object | None


def controller_models(
    keys: Sequence[str] = MODEL_CHOICES,
    params: Parameters | None = None,
    *,
    n_states: int | None = None,
    on_failure: str = "override",
    reason: str = "",
    progress: Callable[[str], None] | None = None,
) -> list[ClearedModel]:
    """Build, validate (harness) and clear the requested controller models, in order.

    - ``derived``: the Lagrangian closed form of :mod:`ppm_pin.paper.symbolic`;
    - ``reference``: the Pinocchio reference itself (the plant's own model);
    - ``paper-corrected``: the harness's corrected version of the printed model;
    - ``paper-convention``: eqs. (8)-(14) as printed, with only the detected row
      convention undone (its term errors stay; overridden);
    - ``paper-printed``: eqs. (8)-(14) exactly as printed (overridden).

    A model that passes is cleared with :func:`~ppm_pin.validation.approve`;
    one that fails goes through :func:`~ppm_pin.validation.override` with the
    validation verdict (and ``reason``) as the reason, so every report flags
    it, or raises :class:`~ppm_pin.errors.UnvalidatedModelError` when
    ``on_failure="raise"``.
    """
    from ...models.interface import DynamicsModel
    from ...validation import approve, override
    from ..models.convention import ConventionAdapted
    from ..symbolic import derived_model, paper_model
    from ..validation import validate
    from ..validation.harness import DEFAULT_N_STATES

    p = as_parameters(params)
    unknown = [k for k in keys if k not in MODEL_CHOICES]
    if unknown:
        raise ParameterError(f"unknown controller model(s) {unknown}; choose from {MODEL_CHOICES}")
    if on_failure not in ("override", "raise"):
        raise ParameterError(f"on_failure must be 'override' or 'raise', got {on_failure!r}")
    n = DEFAULT_N_STATES if n_states is None else n_states
    say = progress or (lambda _text: None)
    paper_report = None

    def printed_report():
        nonlocal paper_report
        if paper_report is None:
            say("validating the paper's printed model (eqs. (8)-(14))")
            paper_report = validate(paper_model(p), p, n_states=n)
        return paper_report

    def clear(key, model, report, why_override):
        if report.passed:
            return ClearedModel(key, approve(model, report), report)
        if on_failure == "raise":
            raise UnvalidatedModelError(
                f"controller model {key!r} failed validation ({why_override}); "
                "give a reason to override the gate (e.g. --override REASON)"
            )
        text = why_override if not reason else f"{why_override}; {reason}"
        return ClearedModel(key, override(model, text), report)

    out = []
    m: DynamicsModel
    for key in keys:
        if key == "derived":
            say("validating the derived model")
            m = derived_model(p)
            out.append(clear(key, m, validate(m, p, n_states=n), "derived model FAILED validation"))
        elif key == "reference":
            say("validating the Pinocchio reference as a controller model")
            m = ReferenceModel(p)
            out.append(
                clear(key, m, validate(m, p, diagnose=False, n_states=n), "reference FAILED validation")
            )
        elif key == "paper-printed":
            r = printed_report()
            out.append(
                clear(
                    key, r.model, r, f"eqs. (8)-(14) as printed; failed validation ({r.convention.label()})"
                )
            )
        elif key == "paper-convention":
            r = printed_report()
            m = ConventionAdapted(r.model, r.convention, name="paper-printed, convention undone")
            say("validating the printed model with its convention undone")
            r2 = validate(m, p, diagnose=False, n_states=n)
            out.append(clear(key, m, r2, "printed terms in our convention; failed validation (term errors)"))
        elif key == "paper-corrected":
            r = printed_report()
            if r.corrected is None:
                raise ParameterError("the harness found no corrected version of the printed model")
            m = r.corrected.model
            say("validating the corrected printed model")
            out.append(
                clear(key, m, validate(m, p, diagnose=False, n_states=n), "corrected model FAILED validation")
            )
    return out


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """One simulated case.

    Attributes:
        group: Which comparison it belongs to (``models``, ``models-soft``, ``effects``, ``gains``).
        model_label: The controller model and how it was cleared (flags overrides, with the reason).
        model_short: The model name and ``validated`` or ``OVERRIDE``, for table headers.
        effects: Name of the non-ideality preset.
        wn_hz: Natural frequency of the gains [Hz].
        result: The simulation (truncated at the failure when it failed).
        metrics: Table II / III metrics (None when it failed).
        failure: Why the run stopped (empty when it completed).
    """

    group: str
    model_label: str
    model_short: str
    effects: str
    effects_description: str
    wn_hz: float
    result: SimulationResult
    metrics: ExperimentMetrics | None
    failure: str = ""

    @property
    def ok(self) -> bool:
        return self.failure == ""


def run_case(
    approval: ModelApproval,
    effects: str | _NonIdealities = "quantisation",
    *,
    group: str = "models",
    trajectory: JointTrajectory | None = None,
    params: Parameters | None = None,
    gains: PIDGains | None = None,
    horizon: float = DEFAULT_HORIZON,
    plant_rate: float = PAPER_PLANT_RATE,
    force_limit: float = PAPER_FORCE_LIMIT,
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
    p = as_parameters(params)
    trajectory = paper_move(p) if trajectory is None else trajectory
    ni = PRESETS[effects] if isinstance(effects, str) else effects
    name = effects if isinstance(effects, str) else "custom"
    gains = PIDGains.from_damping(n=2) if gains is None else gains
    wn_hz = float(math.sqrt(gains.kp[0]) / (2.0 * math.pi))
    plant_params = ni.plant_params(p)
    cache = {} if plant_cache is None else plant_cache
    if plant_params not in cache:
        cache[plant_params] = ReferenceModel(plant_params)
    plant_model = cache[plant_params]
    controller = ComputedTorqueController(
        approval, gains=gains, rate=PAPER_EXPERIMENT.control_rate, force_limit=force_limit
    )
    result = simulate(
        trajectory,
        controller,
        ni.plant(plant_model, label="Pinocchio closed chain"),
        horizon=horizon,
        plant_rate=plant_rate,
        encoder=ni.encoder(),
        seed=seed,
        record_stride=record_stride,
        on_error="truncate",
        progress=progress,
        delay=ni.delay,
        actuator_time_constant=ni.actuator_time_constant,
    )
    short = (
        f"{getattr(approval.model, 'name', 'model')} ({'OVERRIDE' if approval.overridden else 'validated'})"
    )
    if not result.completed:
        return CaseResult(
            group, approval.label, short, name, ni.describe(), wn_hz, result, None, result.failure
        )
    metrics = experiment_metrics(result, plant_params, mass_model=plant_model, force_constant=force_constant)
    return CaseResult(group, approval.label, short, name, ni.describe(), wn_hz, result, metrics)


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
    p = as_parameters(params)
    trajectory = paper_move(p)
    cache: dict = {}
    plan: list[tuple[str, ModelApproval, str, PIDGains]] = []
    default = PIDGains.from_damping(n=2)
    for a in approvals:
        plan.append(("models", a, "quantisation", default))
        plan.append(("models", a, "all", default))
    for f in wn_hz:  # softer loops, where model errors are less hidden by feedback
        g = PIDGains.from_damping(wn=2.0 * math.pi * f, n=2)
        for a in approvals:
            plan.append(("models-soft", a, "quantisation", g))
    for e in effects:
        plan.append(("effects", approvals[0], e, default))
    for f in wn_hz:
        g = PIDGains.from_damping(wn=2.0 * math.pi * f, n=2)
        for e in effects:
            plan.append(("gains", approvals[0], e, g))
    out = []
    for i, (group, a, e, g) in enumerate(plan):
        if progress is not None:
            wn = math.sqrt(g.kp[0]) / (2.0 * math.pi)
            progress(f"[{i + 1}/{len(plan)}] {group}: {a.label} | {e} | wn = {wn:g} Hz")
        out.append(
            run_case(
                a,
                e,
                group=group,
                trajectory=trajectory,
                params=p,
                gains=g,
                horizon=horizon,
                force_constant=force_constant,
                plant_cache=cache,
            )
        )
    return out


def default_wn_hz() -> float:
    """The default natural frequency [Hz]."""
    return DEFAULT_WN / (2.0 * math.pi)


def cases_by(cases: Sequence[CaseResult], group: str) -> list[CaseResult]:
    """The cases of one comparison group, in run order."""
    return [c for c in cases if c.group == group]


def summarize_effects(cases: Sequence[CaseResult]) -> Mapping[tuple[float, str], dict]:
    """Per (wn, effect): the worse-axis settling time [s], accuracy [m] and largest tracking error of G [m]
    (``effects`` and ``gains`` groups)."""
    table: dict = {}
    for c in cases:
        if c.group not in ("effects", "gains"):
            continue
        key = (round(c.wn_hz, 6), c.effects)
        if c.metrics is None:
            table[key] = {
                "settling_time": math.inf,
                "accuracy": math.inf,
                "tracking_error": math.inf,
                "failure": c.failure,
            }
        else:
            table[key] = {
                "settling_time": max(c.metrics.settling_time),
                "accuracy": max(c.metrics.accuracy),
                "tracking_error": max(c.metrics.max_tracking_error),
                "failure": "",
            }
    return table
