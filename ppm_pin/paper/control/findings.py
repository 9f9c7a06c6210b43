"""What the simulated experiment shows, computed from the study's cases (pure analysis, SI units).

:func:`findings` answers the questions the experiment report states: does the
protocol case meet the +-10 um band of Section V, how much worse each other
controller model tracks than the first one at each wn, and which
non-ideality dominates settling time at each wn. The report writer
(:mod:`ppm_pin.paper.reports.experiment_report`) turns the answers into prose.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..experiment import PAPER_EXPERIMENT
from .study import CaseResult, cases_by, summarize_effects

__all__ = ["findings"]


def findings(cases: Sequence[CaseResult]) -> dict:
    """The answers the report states, computed from the cases (SI units)."""
    band = PAPER_EXPERIMENT.accuracy_band
    models = cases_by(cases, "models")
    out: dict = {"models": []}
    protocol = [c for c in models if c.effects == "quantisation"]
    for c in models:
        entry = {"model": c.model_short, "effects": c.effects, "ok": c.ok, "failure": c.failure}
        m = c.metrics
        if c.ok and m is not None:  # a case that completed has its metrics
            entry.update(
                max_tracking_error=max(m.max_tracking_error),
                settling_time=max(m.settling_time),
                accuracy=max(m.accuracy),
                meets_band=max(m.accuracy) <= band,
            )
        out["models"].append(entry)
    pm = protocol[0].metrics if protocol and protocol[0].ok else None
    if pm is not None:
        out["protocol_meets_band"] = max(pm.accuracy) <= band
        out["protocol_model"] = protocol[0].model_short
        out["protocol_accuracy"] = max(pm.accuracy)
        out["protocol_settling_time"] = max(pm.settling_time)
    ratios = []
    groups = [c for c in models if c.effects == "quantisation"] + cases_by(cases, "models-soft")
    for wn in dict.fromkeys(c.wn_hz for c in groups):
        row = [c for c in groups if c.wn_hz == wn]
        ref = row[0].metrics if row and row[0].ok else None
        if ref is None:
            continue
        for c in row[1:]:
            if c.ok and c.metrics is not None:
                ratios.append(
                    {
                        "model": c.model_short,
                        "wn_hz": wn,
                        "tracking_error_ratio": max(c.metrics.max_tracking_error)
                        / max(ref.max_tracking_error),
                        "settling_time": max(c.metrics.settling_time),
                        "reference_settling_time": max(ref.settling_time),
                    }
                )
            else:
                ratios.append({"model": c.model_short, "wn_hz": wn, "failure": c.failure})
    out["degradation_vs_first_model"] = ratios
    table = summarize_effects(cases)
    dominant = {}
    for wn in sorted({k[0] for k in table}):
        rows = {e: v for (w, e), v in table.items() if w == wn and e != "all"}
        if rows:
            ranked = sorted(rows, key=lambda e: (rows[e]["settling_time"], rows[e]["accuracy"]), reverse=True)
            dominant[f"{wn:g}"] = {"effect": ranked[0], **rows[ranked[0]], "ranking": ranked}
    out["dominant_effect_by_wn_hz"] = dominant
    return out
