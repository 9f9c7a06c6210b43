"""The comparison harness: :func:`validate` a model against the Pinocchio reference and diagnose it.

Steps (all vectorised except the reference, which is evaluated once per
``(params, sample)`` and cached in memory):

1. sample states over the actuator box (:mod:`~ppm_pin.validation.sampling`);
2. evaluate the reference and the candidate (``M``, ``C``);
3. detect a row convention (a force along -X, swapped rows) and undo it
   (:mod:`~ppm_pin.paper.validation.conventions`);
4. per-entry errors and the effect on accelerations (:mod:`~ppm_pin.validation.statistics`);
5. the properties every correct model has, from the engine
   (:func:`ppm_pin.validation.validate` at these states, its own diagnosis off): ``M`` symmetric
   and positive definite, ``Mdot - 2C`` skew, the power balance (``report.checks``; the verdict
   needs them too);
6. if asked (default), diagnosis (:class:`~ppm_pin.paper.validation.diagnosis.Diagnosis`):
   dimensional analysis of every printed term, attribution of each failing
   entry's residual to printed terms (:mod:`~ppm_pin.paper.validation.attribution`),
   and a corrected model verified against the reference.

Example:
    >>> from ppm_pin.paper.validation import validate
    >>> from ppm_pin.validation import approve
    >>> from ppm_pin.paper.symbolic.terms import TermModel, derived_term_set
    >>> model = TermModel(derived_term_set())
    >>> report = validate(model, n_states=500)
    >>> report.passed, report.findings
    (True, ())
    >>> approval = approve(model, report)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..._arrays import as_flag, whole_number
from ...errors import ArgumentTypeError, ParameterError
from ...models.interface import DynamicsModel, check_model, model_dynamics
from ...validation.sampling import DEFAULT_A_MAX, DEFAULT_N_STATES, DEFAULT_V_MAX, check_half_width
from ...validation.statistics import entry_statistics, entry_values, motion_statistics, with_entries
from ..models.closed_form import ENTRIES, ENTRY_UNITS
from ..parameters import Parameters, as_parameters
from ..symbolic.terms import TermSet
from .attribution import _EntryAttribution
from .conventions import _detect_convention
from .diagnosis import Diagnosis
from .findings import FINDING_KINDS, Finding
from .library import AttributionLibrary
from .reference_data import _reference_model, reference_data
from .report import ValidationReport
from .sampling import SampleSpec

__all__ = ["validate", "DEFAULT_TOLERANCE"]

_REFERENCE_SHARE = 0.3  # of a progress bar: the reference's evaluation, before the diagnosis

DEFAULT_TOLERANCE = 1e-8
"""Default relative tolerance per entry (the derived closed form agrees with Pinocchio to ~1e-15)."""


def _model_values(model: DynamicsModel, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return model_dynamics(model, q, qd, "model")


def validate(
    model: DynamicsModel,
    params: Parameters | None = None,
    n_states: int = DEFAULT_N_STATES,
    tol: float = DEFAULT_TOLERANCE,
    seed: int = 0,
    *,
    v_max: float = DEFAULT_V_MAX,
    a_max: float = DEFAULT_A_MAX,
    grid: int | None = None,
    diagnose: bool = True,
    terms: TermSet | None = None,
    library: AttributionLibrary | None = None,
    reference: DynamicsModel | None = None,
    reference_factory: Callable[[Parameters], DynamicsModel] | None = None,
    n_parameter_sets: int = 24,
    n_fit_states: int = 48,
    progress: Callable[[float], None] | None = None,
) -> ValidationReport:
    """Validate ``model`` against the reference over the actuator box; diagnose any disagreement.

    Args:
        model: Any :class:`~ppm_pin.models.interface.DynamicsModel` (``mass_matrix(q)``,
            ``bias(q, qd)``, ``dynamics(q, qd)``, batched over ``(N, 2)``); ``dynamics`` is evaluated.
        params: Parameters of the validation (default ``model.params``, else Table I).
        n_states: States sampled (grid + random); see :class:`SampleSpec`.
        tol: Relative tolerance per entry, against the RMS of the reference entry.
        seed: Seed of the sample (and of the perturbed parameter sets).
        v_max: Largest actuator speed sampled [m/s] (:attr:`SampleSpec.qd_max`).
        a_max: Largest typical acceleration [m/s^2] (effect on motion; :attr:`SampleSpec.qdd_max`).
        grid: Grid points per axis (default: a quarter of the states on the grid).
        diagnose: Run the diagnosis (dimensions, attribution, corrected model).
        terms: The model's additive terms, a :class:`~ppm_pin.paper.symbolic.TermSet` or a mapping
            ``{entry: [sympy expressions]}`` (default: ``model.terms``, or the paper's terms
            for the models of :mod:`ppm_pin.paper.symbolic`); without terms a model is a black box
            and only the shape of its error can be reported.
        library: Term shapes and variants to attribute errors to (default
            :func:`~ppm_pin.paper.validation.library.default_library`).
        reference: The truth (default the Pinocchio :class:`~ppm_pin.ReferenceModel`).
        reference_factory: ``params -> reference model`` for the perturbed parameter sets
            (default the Pinocchio reference; ``None`` with a custom ``reference`` means
            attribution at the nominal parameters only).
        n_parameter_sets: Perturbed parameter sets used by the attribution.
        n_fit_states: States per parameter set used by the attribution.
        progress: Called with the fraction done (0 to 1) as the run goes: the reference's
            evaluation (the first 30 %), then the diagnosis (e.g. a progress bar's update).

    Returns:
        A :class:`ValidationReport`; ``approve(model, report)`` accepts it when ``report.passed``.

    Raises:
        ArgumentTypeError: a ``model`` or ``reference`` without ``mass_matrix``/``bias``/``dynamics``; a bad
            ``terms``, ``library``, ``reference_factory``, ``params``, ``seed``, ``diagnose`` or ``progress``.
        ParameterError: a bad ``tol``, ``n_states``, ``v_max`` or ``a_max``.
        ValidationError: a model whose outputs have the wrong shape.
    """
    t_start = time.perf_counter()
    check_model(model, "validate()")
    if isinstance(tol, bool) or not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a finite number > 0, got {tol!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ArgumentTypeError(f"seed must be an integer >= 0, got {seed!r}")
    diagnose = as_flag(diagnose, "diagnose")
    n_parameter_sets = whole_number(
        n_parameter_sets, "n_parameter_sets", 1, "perturbed parameter sets of the attribution"
    )
    n_fit_states = whole_number(
        n_fit_states, "n_fit_states", 1, "states per parameter set of the attribution"
    )
    terms = _as_terms(terms)
    if library is not None and not isinstance(library, AttributionLibrary):
        raise ArgumentTypeError(
            f"library must be None (the default library) or an AttributionLibrary "
            f"(ppm_pin.paper.validation.default_library(...)), got {type(library).__name__} {library!r:.80}"
        )
    if reference is not None:
        check_model(reference, "validate(reference=...)")
    if reference_factory is not None and not callable(reference_factory):
        raise ArgumentTypeError(
            f"reference_factory must be None or a function params -> reference model, got {reference_factory!r}"
        )
    if progress is not None and not callable(progress):
        raise ArgumentTypeError(f"progress must be None or a function of the fraction done, got {progress!r}")
    say = progress or (lambda _fraction: None)
    if params is not None:
        p = as_parameters(params)
    else:
        own = getattr(model, "params", None)
        p = own if isinstance(own, Parameters) else Parameters.paper()
    for name, value in (("v_max", v_max), ("a_max", a_max)):
        check_half_width(name, value)
    spec = SampleSpec(n_states=n_states, grid=grid, qd_max=v_max, qdd_max=a_max, seed=seed)
    t0 = time.perf_counter()
    data = reference_data(p, spec, reference, progress=lambda f: say(_REFERENCE_SHARE * f))
    t_ref = time.perf_counter() - t0
    sample = data.sample
    t0 = time.perf_counter()
    M_c, C_c = _model_values(model, sample.q, sample.qd)
    t_cand = time.perf_counter() - t0

    ref = entry_values(data.M, data.C)
    raw = entry_values(M_c, C_c)
    scales = {e: float(np.sqrt(np.mean(ref[e] ** 2))) or 1.0 for e in ENTRIES}
    convention, conv_evidence = _detect_convention(ref, raw, scales)
    cand = convention.apply(raw)
    entries = entry_statistics(ref, cand, sample.q, sample.qd, tol, raw=raw, units=ENTRY_UNITS)
    M_cc, C_cc = with_entries(cand)
    motion = motion_statistics(data.M, data.C, M_cc, C_cc, sample.q, sample.qdd)
    raw_motion = (
        motion
        if convention.is_identity
        else motion_statistics(data.M, data.C, M_c, C_c, sample.q, sample.qdd)
    )
    t0 = time.perf_counter()
    checks, check_notes = _engine_checks(model, reference, p, data, convention, tol)
    t_checks = time.perf_counter() - t0
    passed = (
        convention.is_identity and all(s.passed for s in entries.values()) and all(c.passed for c in checks)
    )

    findings: list[Finding] = []
    notes: list[str] = []
    corrected = None
    attributions: dict[str, _EntryAttribution] = {}
    t1 = time.perf_counter()
    if diagnose:
        diag = Diagnosis(
            model=model,
            params=p,
            spec=spec,
            sample=sample,
            data=data,
            ref=ref,
            raw=raw,
            cand=cand,
            scales=scales,
            convention=convention,
            conv_evidence=conv_evidence,
            entries=entries,
            terms=terms,
            library=library,
            reference=reference,
            reference_factory=reference_factory,
            n_parameter_sets=n_parameter_sets,
            n_fit_states=n_fit_states,
            seed=seed,
            qd_max=v_max,
            progress=lambda f: say(_REFERENCE_SHARE + (1.0 - _REFERENCE_SHARE) * f),
        )
        findings, corrected, attributions, notes = diag.run()
    say(1.0)
    t_diag = time.perf_counter() - t1
    return ValidationReport(
        model=model,
        model_name=str(getattr(model, "name", type(model).__name__)),
        params=p,
        tolerance=float(tol),
        passed=bool(passed),
        spec=spec,
        sample=sample,
        reference_name=data.name,
        convention=convention,
        convention_evidence=conv_evidence,
        entries=entries,
        motion=motion,
        raw_motion=raw_motion,
        findings=tuple(sorted(findings, key=_finding_order)),
        corrected=corrected,
        attributions=attributions,
        reference_values=ref,
        candidate_values=cand,
        timing={
            "reference": t_ref,
            "reference_first_evaluation": data.seconds,
            "candidate": t_cand,
            "checks": t_checks,
            "diagnosis": t_diag,
            "total": time.perf_counter() - t_start,
        },
        notes=tuple(notes),
        checks=checks,
        check_notes=check_notes,
    )


class _PaperStates:
    """The reference of the harness as the engine's validation sees it: the sliders ``d1, d3`` [m]
    (lengths), at the states the harness gives (the reference is not evaluated again)."""

    coordinates = ("d1", "d3")
    nq = nv = nu = 2
    linear_coordinates = (True, True)
    floating_base = None

    def __init__(self, reference: DynamicsModel) -> None:
        self.reference = reference
        self.name = str(getattr(reference, "name", type(reference).__name__))
        self.length_scale = float(getattr(reference, "length_scale", 1.0))

    def dynamics(self, q, v):
        return self.reference.dynamics(q, v)

    def mass_matrix(self, q):
        return self.reference.mass_matrix(q)

    def bias(self, q, v):
        return self.reference.bias(q, v)


class _RowsUndone:
    """The candidate with its row convention of eq. (3) undone (as its entries are judged)."""

    def __init__(self, model: DynamicsModel, convention) -> None:
        self.model, self.convention = model, convention
        self.name = str(getattr(model, "name", type(model).__name__))

    def dynamics(self, q, v):
        M, C = model_dynamics(self.model, np.asarray(q, dtype=float), np.asarray(v, dtype=float), "model")
        signs, order = np.asarray(self.convention.signs, dtype=float), list(self.convention.order)
        return M[:, order, :] * signs[None, :, None], C[:, order] * signs[None, :]

    def mass_matrix(self, q):
        return self.dynamics(q, np.zeros_like(np.asarray(q, dtype=float)))[0]

    def bias(self, q, v):
        return self.dynamics(q, v)[1]


def _engine_checks(model, reference, params: Parameters, data, convention, tol: float):
    """The engine's properties of ``M`` and ``C`` (:mod:`ppm_pin.validation.checks`: symmetry, positive
    definiteness, skew of ``Mdot - 2C``, the power balance), on the candidate with its row convention
    undone, at the harness's states: :func:`ppm_pin.validation.validate` without its own diagnosis
    (the paper's is in its symbols). Returns ``(checks, notes)``."""
    from ...validation.validator import validate as validate_mechanism

    truth = _reference_model(params) if reference is None else reference
    sample = data.sample
    report = validate_mechanism(
        _RowsUndone(model, convention),
        _PaperStates(truth),
        states=(sample.q, sample.qd, sample.qdd),
        reference_values=(data.M, data.C),
        tol=tol,
        diagnose=False,
    )
    return tuple(c for c in report.checks if c.kind != "entries"), report.notes


def _as_terms(terms: Any) -> TermSet | None:
    """``terms`` as a :class:`TermSet`: a mapping ``{entry: [terms]}`` is built with the paper's
    auxiliary definitions (``theta2``, ``h1``, ``h2``), as for a model's own ``terms``."""
    if terms is None or isinstance(terms, TermSet):
        return terms
    if isinstance(terms, Mapping):
        from ..symbolic.paper import AUXILIARY

        return TermSet.from_terms(terms, AUXILIARY, name="terms")
    raise ArgumentTypeError(
        "terms must be None (the model's own), a TermSet (TermSet.from_terms({entry: [exprs]})) "
        f"or a mapping {{entry: [sympy expressions]}}, got {type(terms).__name__} {terms!r:.120}"
    )


def _finding_order(f: Finding):
    eq = f.equation or ""
    num = float(eq) if eq.replace(".", "", 1).isdigit() else math.inf
    return (
        FINDING_KINDS.index(f.kind) if f.kind == "convention" else 1,
        num,
        f.entry or "",
        f.term_index or 0,
    )
