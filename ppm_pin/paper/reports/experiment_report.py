"""The report of the simulated experiment (Section V): Markdown with Tables II and III, JSON, figures.

The figures are drawn by :mod:`ppm_pin.paper.reports.experiment_figures`, the
answers computed by :func:`ppm_pin.paper.control.findings.findings`; this module
writes them.

:func:`write_experiment_report` takes the cases of
:func:`ppm_pin.paper.control.study.paper_study` and writes into a folder:

- ``report.md``: setup, validation of the controller models, Table II / III
  beside the paper's columns, the model comparison, the non-ideality study,
  findings and the figures;
- ``report.json``: the same numbers (paper units: mm, um, ms, N, W, kg;
  ``null`` = not settled within the record);
- ``figures/*.png``: Figs. 6-14 equivalents of the protocol case and two
  comparison figures.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..._json import json_safe
from ...control.gains import DEFAULT_WN, PIDGains, discrete_spectral_radius
from ...control.metrics import DEFAULT_ACCURACY_WINDOW, settling_time
from ..control.findings import findings
from ..control.metrics import end_effector_path
from ..control.scenarios import PRESETS
from ..control.study import DEFAULT_HORIZON, CaseResult, cases_by, summarize_effects
from ..experiment import PAPER_EXPERIMENT, TABLE_II, TABLE_III
from ..parameters import Parameters
from .experiment_figures import (
    _effects_figure,
    _linear_loop_figure,
    _matching_loop_case,
    _models_figure,
    _protocol_figures,
    _slowest_settling_figure,
)
from .identification_report import IdentificationFindings, _no_identification_section, _reproduce_section

if TYPE_CHECKING:
    from ..control.loop_study import LoopCase

__all__ = ["settling_reading", "write_experiment_report"]

_MS, _MM, _UM = 1e3, 1e3, 1e6


def _fmt(x: float | None, scale: float = 1.0, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if math.isinf(x):
        return "not settled"
    return f"{x * scale:.{digits}f}"


def _timing_lines(effects: Sequence[str], wns: Sequence[float], cutoff: float | None) -> list[str]:
    """Spectral radius of the sampled loop with each studied delay / lag preset (eq. (19) does not cover them)."""
    period = 1.0 / PAPER_EXPERIMENT.control_rate
    lines = []
    for e in effects:
        ni = PRESETS.get(e)
        if ni is None or not (ni.delay or ni.actuator_time_constant):
            continue
        radii = []
        for wn in wns:
            g = PIDGains.from_damping(wn=2.0 * math.pi * wn, n=2)
            rho = discrete_spectral_radius(
                g, period, cutoff, delay=ni.delay, actuator_time_constant=ni.actuator_time_constant or None
            )
            rho0 = discrete_spectral_radius(g, period, cutoff)
            radii.append(f"{rho:.4f} at {wn:g} Hz (undelayed {rho0:.4f})")
        lines.append(f"- sampled-loop spectral radius with **{e}** ({ni.describe()}): " + ", ".join(radii))
    return lines + ([""] if lines else [])


_IN_BAND = "already in band"
"""How a settling time of 0 reads: inside the band at the end of the profile and after it."""


def _ms(x: float) -> str:
    if math.isinf(x):
        return "not settled"
    return f"0 ms ({_IN_BAND})" if x == 0.0 else f"{x * _MS:.1f} ms"


def _settle_cell(x: float) -> str:
    """A settling time in a table [ms]: 0 says why it is 0."""
    return f"0 ({_IN_BAND})" if x == 0.0 else _fmt(x, _MS, 1)


def settling_reading(t, error, t_start: float, band: float = PAPER_EXPERIMENT.accuracy_band) -> list[dict]:
    """Why each axis' settling time reads what it does: the numbers the definition looks at.

    Args:
        t: Sample times (K,) [s].
        error: ``(n_axes, K)`` error of G [m] (as :func:`~ppm_pin.paper.control.metrics.experiment_metrics`).
        t_start: End of the profile [s], where the settling time is measured from.
        band: Half-width of the band [m].

    Returns:
        Per axis: ``settling_time`` [s] (:func:`~ppm_pin.control.metrics.settling_time` itself),
        ``error_at_start`` (``|error|`` at ``t_start``, interpolated as the metric does),
        ``max_after`` (largest ``|error|`` from ``t_start`` to the end), ``max_during_move``
        (largest ``|error|`` up to ``t_start``) [m], and ``reading``: ``"inside"`` (0: inside the band
        at ``t_start`` and after it, whatever it did before), ``"entered"`` (outside after ``t_start``,
        inside from ``t_start + settling_time`` on) or ``"not settled"`` (outside at the last sample).
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(error, dtype=float)
    ts = np.atleast_1d(settling_time(t, e, t_start, band))
    out = []
    for k in range(e.shape[0]):
        at = abs(float(np.interp(t_start, t, e[k])))
        after = max(at, float(np.max(np.abs(e[k][t >= t_start]), initial=0.0)))
        before = max(at, float(np.max(np.abs(e[k][t < t_start]), initial=0.0)))
        x = float(ts[k])
        reading = "not settled" if math.isinf(x) else ("inside" if x == 0.0 else "entered")
        out.append(
            {
                "settling_time": x,
                "error_at_start": at,
                "max_after": after,
                "max_during_move": before,
                "reading": reading,
            }
        )
    return out


def _case_settling_reading(case: CaseResult, params: Parameters) -> list[dict]:
    """:func:`settling_reading` of a study case's run: the error of G the case's metrics were taken on."""
    r = case.result
    G = end_effector_path(r.q[0], params)
    G_d = end_effector_path(r.q_des, params)
    return settling_reading(r.t, (G - G_d).T, r.trajectory.duration)


def _why_text(d: dict, band: float, t0_ms: float) -> str:
    um = _UM
    if d["reading"] == "not settled":
        return f"outside the band at the end of the record ({d['max_after'] * um:.3g} um after {t0_ms:g} ms)"
    if d["reading"] == "entered":
        return (
            f"outside after {t0_ms:g} ms (up to {d['max_after'] * um:.3g} um), inside for good from "
            f"{t0_ms + d['settling_time'] * _MS:.1f} ms"
        )
    text = (
        f"{d['error_at_start'] * um:.3g} um <= {band * um:g} um at {t0_ms:g} ms and at most "
        f"{d['max_after'] * um:.3g} um after: 0 by definition"
    )
    if d["max_during_move"] <= band:
        return text + "; never outside the band in the whole record"
    return (
        text
        + f"; outside during the move (up to {d['max_during_move'] * um:.3g} um), back before {t0_ms:g} ms"
    )


def _settling_lines(
    cols, params, duration: float, record_ms: float, paper_move: bool = True
) -> tuple[list[str], list[dict]]:
    """The definition of Table II's settling time and, per simulated column and axis, why it reads so."""
    E = PAPER_EXPERIMENT
    band, t0 = E.accuracy_band, duration * _MS
    ppm = TABLE_II["Planar manipulator"]
    md = [
        (
            f"Settling time, as computed (`ppm_pin.control.metrics.settling_time`): the time after the end of "
            f"the profile ({t0:g} ms) from which |error of G| <= {band * _UM:g} um holds to the end of the "
            f"{record_ms:g} ms record (the entry interpolated between samples); 'not settled' when G is outside "
            "at the last sample. It is measured from the end of the profile, as Figs. 13-14 are, not from the "
            f"start of the move, so a run whose error is already inside the band at {t0:g} ms and stays there "
            f"reads 0 ('{_IN_BAND}'), whatever it did during the move. The error is the true G minus the desired "
            "G (eq. (1) of the recorded and the desired actuator positions). End-point accuracy: largest |error| "
            f"over the last {DEFAULT_ACCURACY_WINDOW * _MS:g} ms of the record."
        ),
        "",
        (
            f"| simulated column | axis | settling (ms) | abs error at {t0:g} ms (um) | largest after it (um) | "
            "largest during the move (um) | why it reads so |"
        ),
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    data = []
    for c in cols:
        if not c.ok:
            continue
        reading = _case_settling_reading(c, params)
        data.append(
            {
                "model": c.model_short,
                "effects": c.effects,
                "axes": {
                    axis: {
                        "settling_time_ms": None
                        if math.isinf(d["settling_time"])
                        else d["settling_time"] * _MS,
                        "error_at_end_of_profile_um": d["error_at_start"] * _UM,
                        "max_error_after_end_of_profile_um": d["max_after"] * _UM,
                        "max_error_during_move_um": d["max_during_move"] * _UM,
                        "reading": d["reading"],
                    }
                    for axis, d in zip("xy", reading)
                },
            }
        )
        for axis, d in zip("XY", reading):
            md.append(
                f"| {c.model_short} [{c.effects}] | {axis} | {_settle_cell(d['settling_time'])} | "
                f"{d['error_at_start'] * _UM:.3g} | {d['max_after'] * _UM:.3g} | {d['max_during_move'] * _UM:.3g} | "
                f"{_why_text(d, band, t0)} |"
            )
    md.append("")
    if data and paper_move:  # the paper's numbers are of its own move
        first = data[0]["axes"]
        if all(a["reading"] == "inside" for a in first.values()):
            md += [
                (
                    f"Why the paper reads {ppm['settling_time_x_ms']:g} / {ppm['settling_time_y_ms']:g} ms and the "
                    f"simulation 0: both clocks start at {t0:g} ms, but the paper's G (its laser reading) was "
                    f"still outside the band then, while the simulated G error is "
                    f"{first['x']['error_at_end_of_profile_um']:.3g} / {first['y']['error_at_end_of_profile_um']:.3g} um "
                    f"(X / Y) in the {data[0]['model']} [{data[0]['effects']}] run: it is not slow to settle, it is "
                    "settled before the clock starts. What would make it read the paper's numbers is the "
                    "identification's question (next section)."
                ),
                "",
            ]
    return md, data


def _findings_lines(facts: dict, protocol: CaseResult | None = None) -> list[str]:
    band_um = PAPER_EXPERIMENT.accuracy_band * _UM
    ppm = TABLE_II["Planar manipulator"]
    lines = ["## Findings", ""]
    if "protocol_accuracy" in facts:
        verdict = "meets" if facts["protocol_meets_band"] else "does NOT meet"
        lines.append(
            f"- **End-point accuracy**: the simulated protocol with {facts['protocol_model']} {verdict} the "
            f"+-{band_um:g} um requirement: {_fmt(facts['protocol_accuracy'], _UM, 3)} um (paper: {ppm['accuracy_x_um']:g} / {ppm['accuracy_y_um']:g} um)."
        )
        ts = facts["protocol_settling_time"]
        band = PAPER_EXPERIMENT.accuracy_band
        if protocol is None or protocol.metrics is None:
            how = ""
        elif ts == 0.0 and max(protocol.metrics.max_tracking_error) <= band:
            how = (
                f": the error of G never leaves the +-{band * _UM:g} um band (largest "
                f"{max(protocol.metrics.max_tracking_error) * _UM:.3g} um over the whole record), so it is "
                "inside when the settling clock starts at the end of the profile"
            )
        elif ts == 0.0:
            how = (
                f": the error of G is back inside the band by the end of the profile (largest "
                f"{max(protocol.metrics.max_tracking_error) * _UM:.3g} um during the move)"
            )
        else:
            how = ""
        lines.append(
            f"- **Settling time**: {_ms(ts)} in simulation against "
            f"{ppm['settling_time_x_ms']:g} / {ppm['settling_time_y_ms']:g} ms measured, with "
            f"{PAPER_EXPERIMENT.encoder_resolution * _UM:g} um encoders, {facts['protocol_model']} and wn = "
            f"{DEFAULT_WN / (2 * math.pi):g} Hz{how}. The paper's settling times are not explained by the dynamics "
            "model; they need effects of the real stage"
            + (" (see the non-ideality study)" if facts.get("dominant_effect_by_wn_hz") else "")
            + " or softer gains (see Table II and what the identification found)."
        )
    by_model: dict[str, list[dict]] = {}
    for d in facts.get("degradation_vs_first_model", []):
        by_model.setdefault(d["model"], []).append(d)
    for model, rows in by_model.items():
        failed = [d for d in rows if "failure" in d]
        ran = [d for d in rows if "failure" not in d]
        if failed:
            when = ", ".join(
                f"{d['failure'].split(':')[0].replace('stopped at ', '')} at wn = {d['wn_hz']:g} Hz"
                for d in failed
            )
            lines.append(f"- **{model}** cannot run the move: the sliders leave the actuator box ({when}).")
        if ran and all(abs(d["tracking_error_ratio"] - 1.0) < 1e-3 for d in ran):
            lines.append(
                f"- **{model}** tracks exactly as {facts['protocol_model']} (within 0.1 %) at every wn."
            )
        elif ran:
            parts = "; ".join(
                f"wn = {d['wn_hz']:g} Hz: tracking error x{d['tracking_error_ratio']:.3g}, settling {_ms(d['settling_time'])} "
                f"(validated: {_ms(d['reference_settling_time'])})"
                for d in ran
            )
            lines.append(f"- **{model}** against {facts['protocol_model']}: {parts}.")
    for wn, d in facts.get("dominant_effect_by_wn_hz", {}).items():
        lines.append(
            f"- **Dominant non-ideality at wn = {wn} Hz: {d['effect']}** (settling {_ms(d['settling_time'])}, "
            f"accuracy {_fmt(d['accuracy'], _UM, 3)} um); ranking: {', '.join(d['ranking'])}."
        )
    return lines + [""] if len(lines) > 2 else []


def _metrics_json(c: CaseResult) -> dict:
    d = {
        "group": c.group,
        "model": c.model_short,
        "model_label": c.model_label,
        "effects": c.effects,
        "effects_description": c.effects_description,
        "wn_hz": c.wn_hz,
        "failure": c.failure or None,
    }
    if c.metrics is not None:
        d["metrics"] = c.metrics.to_dict()
        d["saturated_fraction"] = c.result.saturated_fraction[0].tolist()
    return d


def _validation_lines(validations: Sequence[tuple[str, object]]) -> list[str]:
    lines = [
        "| controller model, as cleared by the gate | harness verdict | row convention |",
        "| --- | --- | --- |",
    ]
    for label, report in validations:
        if report is None:
            lines.append(f"| {label} | not validated | - |")
            continue
        summary_of = getattr(report, "summary", None)
        summary = summary_of() if callable(summary_of) else str(getattr(report, "passed", ""))
        conv = getattr(report, "convention", None)
        conv_text = conv.label() if conv is not None and callable(getattr(conv, "label", None)) else "-"
        lines.append(f"| {label} | {summary.splitlines()[0]} | {conv_text} |")
    return lines


def _comparison_lines(compared, facts: dict, figures: dict) -> list[str]:
    """The section comparing the controller models (only written when there are two or more)."""
    md = ["## The paper's printed model against the derived model", ""]
    md += [
        (
            f"Each controller model on the same plant; wn = {DEFAULT_WN / (2 * math.pi):g} Hz unless stated. A model that failed the "
            "harness runs only through an explicit override, flagged here."
        ),
        "",
    ]
    md += [
        (
            "| controller model | effects | wn (Hz) | max tracking error X / Y (um) | settling X / Y (ms) | "
            "end-point accuracy X / Y (um) | run |"
        ),
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for c in compared:
        if c.ok:
            m = c.metrics
            md.append(
                f"| {c.model_short} | {c.effects} | {c.wn_hz:g} | {_fmt(m.max_tracking_error[0], _UM, 3)} / "
                f"{_fmt(m.max_tracking_error[1], _UM, 3)} | {_fmt(m.settling_time[0], _MS, 1)} / "
                f"{_fmt(m.settling_time[1], _MS, 1)} | {_fmt(m.accuracy[0], _UM, 3)} / {_fmt(m.accuracy[1], _UM, 3)} | ok |"
            )
        else:
            md.append(
                f"| {c.model_short} | {c.effects} | {c.wn_hz:g} | - | - | - | {c.failure.split(': q = ')[0]} |"
            )
    md.append("")
    for d in facts.get("degradation_vs_first_model", []):
        if "failure" in d:
            md.append(f"- {d['model']} (wn = {d['wn_hz']:g} Hz) cannot run the protocol: {d['failure']}")
        else:
            md.append(
                f"- {d['model']} (wn = {d['wn_hz']:g} Hz): largest tracking error x{d['tracking_error_ratio']:.3g} "
                f"that of {facts['protocol_model']}, settling {_ms(d['settling_time'])} "
                f"(against {_ms(d['reference_settling_time'])})"
            )
    if "models_cartesian_errors" in figures:
        md += ["", "![models](figures/models_cartesian_errors.png)"]

    return md


def _effects_lines(cases, table, facts: dict, figures: dict, slowest, settings: dict) -> list[str]:
    """The non-ideality study (only written when the run has effect or gain cases)."""
    md: list[str] = []
    # effects
    md += ["", "## Which non-idealities dominate settling time", ""]
    wns = sorted({k[0] for k in table})
    effects = list(dict.fromkeys(k[1] for k in table))
    md.append(
        "| effect | description | "
        + " | ".join(f"wn = {w:g} Hz: settling (ms) / accuracy (um) / max error (um)" for w in wns)
        + " |"
    )
    md.append("|" + " --- |" * (2 + len(wns)))
    desc = {c.effects: c.effects_description for c in cases}
    for e in effects:
        cells = []
        for w in wns:
            v = table.get((w, e))
            if v is None:
                cells.append("-")
            elif v["failure"]:
                cells.append("failed")
            else:
                cells.append(
                    f"{_fmt(v['settling_time'], _MS, 1)} / {_fmt(v['accuracy'], _UM, 3)} / "
                    f"{_fmt(v['tracking_error'], _UM, 2)}"
                )
        md.append(f"| {e} | {desc.get(e, '')} | " + " | ".join(cells) + " |")
    md += [
        "",
        (
            "Friction is modelled as Coulomb + viscous with a tanh regularisation at 0.1 mm/s. After the "
            "move the sliders creep at 0.01-0.2 mm/s, the regularised band, so the friction rows at soft gains "
            "depend on that choice (true stiction would make them worse, a smoother model better). "
            "The preset magnitudes are assumptions (the paper reports none)."
        ),
        "",
    ]
    md += _timing_lines(effects, wns, settings.get("derivative_cutoff_rad_s"))
    for wn, d in facts["dominant_effect_by_wn_hz"].items():
        md.append(
            f"- at wn = {wn} Hz the dominant effect is **{d['effect']}** (settling {_ms(d['settling_time'])}, "
            f"accuracy {_fmt(d['accuracy'], _UM, 3)} um)"
        )
    if "effects_settling" in figures:
        md += ["", "![effects](figures/effects_settling.png)"]
    if slowest is not None:
        c = slowest[1]
        md += [
            "",
            (
                f"Settling windows (as Figs. 13-14) of the slowest case that settles: {c.model_short}, "
                f"{c.effects_description}, wn = {c.wn_hz:g} Hz "
                f"(X {_ms(c.metrics.settling_time[0])}, Y {_ms(c.metrics.settling_time[1])})."
            ),
            "",
            "![slowest](figures/slowest_settling.png)",
        ]

    return md


def _loop_lines(loop_cases, cases, figures: dict) -> list[str]:
    """The linearised loop along the move (:mod:`ppm_pin.control.loop_linearization`)."""
    md = ["", "## The sampled loop linearised along the move", ""]
    md.append(
        "At every 2 kHz sample the plant is linearised at the desired state (analytical derivatives, exact "
        "zero-order hold), the controller through its own model's derivatives, with the error-derivative "
        "filter, integral, delay and lag as simulated: `xi_{k+1} = Phi_k xi_k + Gamma_k w_k + h_k`, "
        "`w_k = (M - M^) qdd_d + (C - C^)` the model-error forcing. Plant: the derived closed form at the "
        "effect's plant parameters. rho = spectral radius of `Phi_k` (range along the move) beside the "
        "perfect-model loop of `gains.py`; growth = largest singular value of `Phi_{k-1}...Phi_0` (state "
        "scaled to metres of error), its peak over the record; predicted = largest joint error d1 / d3."
    )
    effects = list(dict.fromkeys(lc.effect for lc in loop_cases))
    md += [
        "",
        "| controller model | gains | rho along the move (ideal) | gains.py | peak growth | "
        + " | ".join(f"predicted d1 / d3 [um], {e}" for e in effects)
        + " |",
        "|" + " --- |" * (5 + len(effects)),
    ]
    rows: dict[tuple[str, str], dict[str, LoopCase]] = {}  # (model, gains) -> effect -> case
    for lc in loop_cases:
        rows.setdefault((lc.model_short, lc.gains), {})[lc.effect] = lc
    for (model, gains), by in rows.items():
        base = by.get("ideal") or next(iter(by.values()))
        cells = []
        for e in effects:
            lc = by.get(e)
            if lc is None:
                cells.append("-")
            elif not lc.stable:
                cells.append(f"unstable (rho {lc.rho_max:.3f})")
            else:
                cells.append(f"{lc.max_error[0] * _UM:.3g} / {lc.max_error[1] * _UM:.3g}")
        md.append(
            f"| {model} | {gains} | {base.rho_min:.5f}-{base.rho_max:.5f} | {base.lti_rho:.5f} | "
            f"{base.peak_growth:.3g} | " + " | ".join(cells) + " |"
        )
    checks = []
    for c in cases:
        lc = _matching_loop_case(c, loop_cases)
        if lc is None or not lc.stable or c.group not in ("effects", "models"):
            continue
        sim = float(abs(c.result.error[0]).max())
        pred = max(lc.max_error)
        checks.append(
            f"- {c.model_short}, {c.effects_description}, wn = {c.wn_hz:g} Hz: predicted {pred * _UM:.3g} um, "
            f"simulated {sim * _UM:.3g} um"
        )
    if checks:
        md += [
            "",
            "Largest joint error, predicted against the study's simulations (Pinocchio plant, 0.2 um "
            "encoders: the quantisation adds up to ~0.2 um that a linear model does not carry):",
            "",
        ] + checks
    if "linearised_loop" in figures:
        md += ["", "![linearised loop](figures/linearised_loop.png)"]
    return md


def _move_of(cases, params) -> tuple:
    """(start of G [m], goal of G [m], duration [s]) of the report's move (the first run's trajectory)."""
    from ..kinematics import forward_kinematics

    if cases:
        tr = cases[0].result.trajectory
        g0, g1 = (forward_kinematics(q, params) for q in (tr.q0, tr.q1))
        return (float(g0[0]), float(g0[1])), (float(g1[0]), float(g1[1])), float(tr.duration)
    E = PAPER_EXPERIMENT
    return tuple(E.start_xy), tuple(E.goal_xy), E.duration


def _same_move(a, b, tol: float = 1e-9) -> bool:
    return (
        all(abs(x - y) <= tol for u, v in zip(a[:2], b[:2]) for x, y in zip(u, v)) and abs(a[2] - b[2]) <= tol
    )


def write_experiment_report(
    cases: Sequence[CaseResult],
    output: str | Path,
    *,
    params: Parameters | None = None,
    gains: PIDGains | None = None,
    validations: Sequence[tuple[str, object]] = (),
    settings: dict | None = None,
    loop_cases: Sequence = (),
    identification: IdentificationFindings | str | None = None,
) -> dict[str, Path]:
    """Write ``report.md``, ``report.json`` and ``figures/`` into ``output``; returns the paths.

    Args:
        cases: From :func:`ppm_pin.paper.control.study.paper_study` (its first
            ``models`` case is the protocol case of Figs. 6-14).
        output: Folder (created if missing).
        params: Parameters of the manipulator.
        gains: The default gains (for the setup section).
        validations: ``(model label, validation report or None)`` per controller model.
        settings: Extra setup facts for the report (plain values).
        loop_cases: From :func:`ppm_pin.paper.control.loop_study.loop_study` (a section and a
            figure when given).
        identification: What identification found, given beside Table II: findings
            (:func:`~ppm_pin.paper.reports.identification_report.read_identification`), or a text saying why
            there are none (the section then says how to get them); None: no such section.
    """
    p = Parameters.paper() if params is None else params
    gains = PIDGains.from_damping(n=2) if gains is None else gains
    out = Path(output)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    settings = dict(settings or {})
    models = cases_by(cases, "models")
    protocol = next((c for c in models if c.ok and c.effects == "quantisation"), None)
    if protocol is None:
        protocol = next((c for c in models if c.ok), None)
    figures: dict[str, Path] = {}
    if protocol is not None:
        figures.update(_protocol_figures(protocol, p, fig_dir))
    f = _models_figure(models, p, fig_dir)
    if f is not None:
        figures["models_cartesian_errors"] = f
    f = _effects_figure(cases, fig_dir)
    if f is not None:
        figures["effects_settling"] = f
    slowest = _slowest_settling_figure(cases, p, fig_dir)
    if slowest is not None:
        figures["slowest_settling"] = slowest[0]
    f = _linear_loop_figure(loop_cases, cases, fig_dir)
    if f is not None:
        figures["linearised_loop"] = f
    facts = findings(cases)

    md: list[str] = ["# Simulated experiment of Cheung & Hung (2005), Section V", ""]
    E = PAPER_EXPERIMENT
    record_ms = cases[0].result.t[-1] * _MS if cases else DEFAULT_HORIZON * _MS
    move = _move_of(cases, p)
    (x0, y0), (x1, y1), duration = move
    paper_move = _same_move(move, ((E.start_xy[0], E.start_xy[1]), (E.goal_xy[0], E.goal_xy[1]), E.duration))
    who = "The paper's protocol" if paper_move else "A move of the user's (not the paper's)"
    (x0, y0), (x1, y1) = ((x0 * _MM, y0 * _MM), (x1 * _MM, y1 * _MM))
    md += [
        (
            f"{who}: G from ({x0:g}, {y0:g}) mm to ({x1:g}, {y1:g}) mm along 5th-order joint "
            f"profiles in {duration * _MS:g} ms, PID computed-torque control (eq. (18)) at "
            f"{E.control_rate / 1e3:g} kHz, {E.encoder_resolution * _UM:g} um/count encoders, required end-point "
            f"accuracy +-{E.accuracy_band * _UM:g} um. The plant is the Pinocchio closed-chain reference model (RK4, zero-order hold on "
            "the forces, passive joints re-assembled from the actuated coordinates at every evaluation)."
        ),
        "",
        *_findings_lines(facts, protocol),
        "## Setup",
        "",
        (
            f"- gains: Kp = {gains.kp[0]:.6g} 1/s^2, Kd = {gains.kd[0]:.6g} 1/s, Ki = {gains.ki[0]:.6g} 1/s^3 "
            f"(wn = {math.sqrt(gains.kp[0]) / (2 * math.pi):.3g} Hz, zeta = {gains.kd[0] / (2 * math.sqrt(gains.kp[0])):.3g}, "
            f"Ki/(Kd Kp) = {gains.ki[0] / (gains.kd[0] * gains.kp[0]):.3g}); eq. (19) poles "
            f"{', '.join(f'{z.real:.1f}{z.imag:+.1f}j' for z in gains.closed_loop_poles()[0])} 1/s"
        ),
    ]
    period = 1.0 / PAPER_EXPERIMENT.control_rate
    cutoff = settings.get("derivative_cutoff_rad_s")
    md.append(
        f"- sampled loop at {PAPER_EXPERIMENT.control_rate:g} Hz: spectral radius "
        f"{discrete_spectral_radius(gains, period, cutoff):.4f} (< 1: stable)"
    )
    for k, v in settings.items():
        if k == "derivative_cutoff_rad_s":
            continue
        md.append(f"- {k}: {v}")
    # a case that ran to the end (ok), as the protocol case, has its metrics
    if protocol is not None and protocol.metrics is not None and protocol.metrics.max_closure_gap is not None:
        gap = max(
            c.metrics.max_closure_gap
            for c in cases
            if c.ok and c.metrics is not None and c.metrics.max_closure_gap is not None
        )
        md.append(f"- largest loop-closure gap of the plant over all runs: {gap:.2e} m")
    md += ["", "## Controller models and their validation", ""]
    md += _validation_lines(validations)

    # Table II
    md += ["", "## Table II: settling time and end-point accuracy", ""]
    first = models[0].model_short if models else None
    cols = [c for c in models if c.model_short == first]  # the first model: protocol, then all effects
    header = (
        "| | XY motion stage (paper) | planar manipulator (paper) | "
        + " | ".join(f"sim: {c.model_short} [{c.effects}]" for c in cols)
        + " |"
    )
    md += [header, "|" + " --- |" * (3 + len(cols))]
    rows = (
        (
            "Settling time in X-direction (ms)",
            "settling_time_x_ms",
            lambda m: _settle_cell(m.settling_time[0]),
        ),
        (
            "Settling time in Y-direction (ms)",
            "settling_time_y_ms",
            lambda m: _settle_cell(m.settling_time[1]),
        ),
        ("End-point accuracy in X-dir. (um)", "accuracy_x_um", lambda m: _fmt(m.accuracy[0], _UM, 3)),
        ("End-point accuracy in Y-dir. (um)", "accuracy_y_um", lambda m: _fmt(m.accuracy[1], _UM, 3)),
        (
            "Max tracking error X / Y during the move (um)",
            None,
            lambda m: f"{_fmt(m.max_tracking_error[0], _UM, 2)} / {_fmt(m.max_tracking_error[1], _UM, 2)}",
        ),
    )
    for title, key, fn in rows:
        paper = [str(TABLE_II[s][key]) if key else "-" for s in ("XY motion stage", "Planar manipulator")]
        sims = [fn(c.metrics) if c.ok else "failed" for c in cols]
        md.append(f"| {title} | " + " | ".join(paper + sims) + " |")
    md.append("")
    settling_md, settling_data = _settling_lines(cols, p, duration, record_ms, paper_move)
    md += settling_md
    ident_data: dict | None = None
    if identification is not None:
        if isinstance(identification, str):
            md += _no_identification_section(identification)
            ident_data = {"available": False, "why": identification}
        else:
            report = identification.report.resolve()
            try:
                link = report.relative_to(out.resolve()).as_posix()
            except ValueError:
                link = str(report)
            md += _reproduce_section(identification, link)
            ident_data = {"available": True, **identification.to_dict()}

    # Table III
    md += ["## Table III: moving mass and actuator effort", ""]
    md += [header.replace("| |", "| |", 1), "|" + " --- |" * (3 + len(cols))]
    t3 = (
        (
            "Moving mass in X-direction (kg)",
            "moving_mass_x_kg",
            lambda m: f"{m.moving_mass:.3f} total; {m.apparent_mass[0]:.3f} at G",
        ),
        (
            "Moving mass in Y-direction (kg)",
            "moving_mass_y_kg",
            lambda m: f"{m.moving_mass:.3f} total; {m.apparent_mass[1]:.3f} at G",
        ),
        (
            "Required motor peak current (A)",
            "peak_current_A",
            lambda m: "-" if m.peak_current is None else f"{m.peak_current[0]:.2f} / {m.peak_current[1]:.2f}",
        ),
        ("Peak actuator force F1 / F3 (N)", None, lambda m: f"{m.peak_force[0]:.2f} / {m.peak_force[1]:.2f}"),
        (
            "Required actuator power (W): peak mechanical F1 / F3",
            "actuator_power_W",
            lambda m: f"{m.peak_power[0]:.2f} / {m.peak_power[1]:.2f}",
        ),
    )
    for title, key, fn in t3:
        paper = [str(TABLE_III[s][key]) if key else "-" for s in ("XY motion stage", "Planar manipulator")]
        sims = [fn(c.metrics) if c.ok else "failed" for c in cols]
        md.append(f"| {title} | " + " | ".join(paper + sims) + " |")
    md += [
        "",
        (
            "'at G': the Cartesian inertia J^-T M J^-1 at the goal (the mass felt pushing G along X or Y); "
            "'total': m1 + m2 + m3 + m4 + mp of Table I. The paper's "
            f"{TABLE_III['Planar manipulator']['moving_mass_x_kg']:g} kg is not reproduced by either from "
            "Table I. The paper gives no motor force constant, so currents are shown only when one is given "
            f"(`--force-constant`). The paper's {TABLE_III['Planar manipulator']['actuator_power_W']:g} W is a "
            "rated motor power, the simulation's is the peak "
            "mechanical power |F qd| of the move."
        ),
        "",
    ]

    # model comparison: only when there are models to compare
    compared = models + cases_by(cases, "models-soft")
    if len({c.model_short for c in compared}) > 1:
        md += _comparison_lines(compared, facts, figures)
    table = summarize_effects(cases)
    if table:
        md += _effects_lines(cases, table, facts, figures, slowest, settings)
    if loop_cases:
        md += _loop_lines(loop_cases, cases, figures)
    md += ["", "## Figures 6-14 (protocol case)", ""]
    if protocol is not None:
        md.append(f"Controller model: {protocol.model_short}; {protocol.effects_description}.")
        md.append("")
        for name, path in figures.items():
            if name.startswith("fig"):
                md.append(f"![{name}](figures/{path.name})")
    md_path = out / "report.md"
    md_path.write_text("\n".join(md) + "\n")

    data = {
        "paper": {"table_II": TABLE_II, "table_III": TABLE_III},
        "gains": gains.to_dict(),
        "settings": settings,
        "validation": [{"model": lbl, "passed": getattr(rep, "passed", None)} for lbl, rep in validations],
        "cases": [_metrics_json(c) for c in cases],
        "findings": facts,
        "linearised_loop": [lc.to_dict() for lc in loop_cases],
        "table_ii_settling": settling_data,
        **({} if ident_data is None else {"identification": ident_data}),
        "figures": {k: str(v.relative_to(out)) for k, v in figures.items()},
    }
    json_path = out / "report.json"
    json_path.write_text(json.dumps(json_safe(data), indent=2, allow_nan=False))
    return {"markdown": md_path, "json": json_path, **figures}
