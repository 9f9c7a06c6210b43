"""The report of the Table II identification: Markdown, JSON and figures.

:func:`write_identification_report` takes a
:class:`~ppm_pin.control.identification.SearchResult` (and optionally the
Pinocchio-plant checks and noise replicates of its best fits, see
:func:`~ppm_pin.control.identification.check_fits`) and writes into a folder
``identification.md``, ``identification.json`` and PNG figures. Figures are
:class:`matplotlib.figure.Figure` objects (no pyplot state, no backend switch).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .._json import json_safe
from ..control.identification import (
    CATEGORICAL,
    FIG_13_14_SHAPE,
    FitCheck,
    Identifiability,
    SearchResult,
    identifiability,
    plausibility,
)
from ..control.sensing import LASER_RESOLUTION
from ..errors import ParameterError
from ..experiment import PAPER_EXPERIMENT

__all__ = [
    "fit_quality_figure",
    "shape_matches",
    "identification_markdown",
    "reproduce_section",
    "settling_figure",
    "write_identification_report",
]


def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(**kw)


def _num(x: float, digits: int = 2) -> str:
    return "not settled" if not math.isfinite(x) else f"{x:.{digits}f}"


def fit_quality_figure(result: SearchResult, names: Sequence[str], fits: Sequence[int]):
    """Ranking loss over pairs of the most influential dimensions (every sample; fits circled in red)."""
    free = [d.name for d in result.space.free]
    names = [n for n in names if n in free][:3]
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]] or [
        (free[0], free[min(1, len(free) - 1)])
    ]
    fig = _figure(figsize=(4.4 * len(pairs), 3.8))
    finite = np.isfinite(result.loss)
    score = np.log10(np.where(finite, result.loss, np.nan) + 1e-3)
    lo, hi = np.nanpercentile(score, [1, 90]) if np.any(finite) else (0.0, 1.0)
    order = np.argsort(-np.nan_to_num(score, nan=np.inf))  # best drawn last
    order = order[finite[order]]
    from matplotlib.ticker import LogFormatter

    for k, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(1, len(pairs), k + 1)
        x, y = result.evaluation.values[a], result.evaluation.values[b]
        sc = ax.scatter(x[order], y[order], c=score[order], s=4, cmap="viridis_r", vmin=lo, vmax=hi)
        if len(fits):
            ax.scatter(
                x[fits], y[fits], s=28, facecolors="none", edgecolors="r", lw=1.0, label="fits (all four)"
            )
            ax.legend(fontsize=7, loc="best")
        da, db = result.space.dimension(a), result.space.dimension(b)
        ax.set_xlabel(f"{a} [{da.unit}]")
        ax.set_ylabel(f"{b} [{db.unit}]")
        for axis, dim, setter in ((ax.xaxis, da, ax.set_xscale), (ax.yaxis, db, ax.set_yscale)):
            if dim.log:
                setter("log")
                axis.set_minor_formatter(LogFormatter(labelOnlyBase=False, minor_thresholds=(1, 0.4)))
        fig.colorbar(sc, ax=ax, label="log10 ranking loss (ms^2 + laser steps^2)")
    fig.suptitle("Fit quality over the most influential dimensions (all samples; red: fits)", fontsize=10)
    fig.tight_layout()
    return fig


def settling_figure(check: FitCheck):
    """Figs. 13-14 style: laser reading of G's X and Y over the settling interval, with the band."""
    fig = _figure(figsize=(10, 3.6))
    band = PAPER_EXPERIMENT.accuracy_band * 1e6
    T_end = PAPER_EXPERIMENT.duration * 1e3
    t = check.t * 1e3
    for i, name in enumerate("XY"):
        ax = fig.add_subplot(1, 2, i + 1)
        window = t >= T_end - 10.0
        ax.plot(t[window], check.true_error[i, window] * 1e6, lw=0.8, color="0.6", label="true G error")
        ax.step(t[window], check.laser_error[i, window] * 1e6, where="post", lw=1.0, label="laser reading")
        ax.axhspan(-band, band, color="g", alpha=0.12, label="+-10 um")
        ax.axvline(T_end, color="k", ls=":", lw=1.0, label="end of profile (70 ms)")
        ts = check.settling_ms[i]
        if math.isfinite(ts):
            ax.axvline(T_end + ts, color="k", lw=1.0, label=f"settled (+{ts:.1f} ms)")
        ax.set(
            xlabel="time [ms]",
            ylabel=f"{name} error of G [um]",
            xlim=(T_end - 10.0, min(t[-1], T_end + 60.0)),
        )
        ax.legend(fontsize=7)
    fig.suptitle("Figs. 13-14 of the best plausible fit (laser reading of G)", fontsize=10)
    fig.tight_layout()
    return fig


def _shape_target(result: SearchResult):
    """The shape the report checks: the search's own, else Section V's reading (either side)."""
    return result.target.shape or FIG_13_14_SHAPE


def shape_matches(result: SearchResult) -> np.ndarray:
    """``(n, 2)`` True where an axis' laser reading has the Figs. 13-14 shape of the report."""
    ev = result.evaluation
    return _shape_target(result).matches(ev.settling_ms, ev.shape) & (ev.failed == "")[:, None]


def _axis_shape(ev, i: int, k: int) -> str:
    sh = ev.shape
    if not math.isfinite(ev.settling_ms[i, k]):
        return "not settled"
    if sh.first_entry_ms[i, k] == 0.0 and sh.entries[i, k] == 0:
        return "inside at 70 ms"
    side = {-1: "short", 1: "beyond", 0: "-"}[int(sh.approach[i, k])]
    return f"{int(sh.entries[i, k])} entr{'y' if sh.entries[i, k] == 1 else 'ies'}, {side}"


def _row(result: SearchResult, i: int, why: list[str]) -> str:
    ev = result.evaluation
    vals = ", ".join(f"{d.name}={ev.values[d.name][i]:.3g}" for d in result.space.free)
    cats = ", ".join(f"{k}={ev.choices[k][i]}" for k in CATEGORICAL)
    ts, acc = ev.settling_ms[i], ev.accuracy_um[i]
    match = shape_matches(result)[i]
    shape = f"{'yes' if match.all() else 'no'} ({_axis_shape(ev, i, 0)} / {_axis_shape(ev, i, 1)})"
    return (
        f"| {i} | {_num(ts[0], 1)} / {_num(ts[1], 1)} | {acc[0]:.2f} / {acc[1]:.2f} | {result.fit_error[i]:.3g} | "
        f"{'yes' if not why else 'NO: ' + '; '.join(w.split(':')[0] for w in why)} | {shape} | {vals} | {cats} |"
    )


def _shape_lines(result: SearchResult, groups: dict, facts: dict) -> list[str]:
    """The Figs. 13-14 section: which fits (and best candidates) also have the shapes Section V describes."""
    shape = _shape_target(result)
    match = shape_matches(result)
    ev = result.evaluation
    used = result.target.shape is not None
    lines = [
        "## Figs. 13-14 shapes",
        "",
        "Section V describes each figure as the laser reading of G over an interval covering the end of the "
        "profile (dotted line, t = 70 ms) and the time the position accuracy falls within +-10 um (solid line). "
        "Read literally: outside the band at 70 ms, one entry into it, at the settling time. The text does "
        "not say from which side G enters (short of the goal, or beyond it after an overshoot), nor give the "
        "figures' amplitudes; the figures themselves are not in the text this toolkit works from.",
        "",
        f"Shape required here: one entry after being outside at 70 ms, approach X / Y: "
        f"{shape.approach[0]} / {shape.approach[1]}. "
        + (
            "It was part of the ranking loss of this search (secondary objective, `--shape on`)."
            if used
            else "It was not part of the ranking loss (default `--shape off`); it is only checked here."
        ),
        "",
        "| candidates | number | X has the shape | Y has the shape | both |",
        "| --- | --- | --- | --- | --- |",
    ]
    facts["shape"] = {"used_in_ranking": used, "target": shape.to_dict(), "counts": {}}
    rows_sets = dict(groups)
    rows_sets["best 10"] = result.best(10)
    for name, rows in rows_sets.items():
        rows = np.asarray(rows, dtype=int)
        c = [
            len(rows),
            int(np.sum(match[rows, 0])),
            int(np.sum(match[rows, 1])),
            int(np.sum(match[rows].all(1))),
        ]
        facts["shape"]["counts"][name] = dict(zip(("n", "x", "y", "both"), c))
        lines.append(f"| {name} | " + " | ".join(str(v) for v in c) + " |")
    done = (ev.failed == "") & np.all(np.isfinite(ev.settling_ms), axis=1)
    if np.any(done):
        sides = {
            f"{'XY'[k]} {name}": int(
                np.sum(done & (ev.shape.approach[:, k] == code) & (ev.shape.entries[:, k] >= 1))
            )
            for k in range(2)
            for name, code in (("short", -1), ("beyond", 1))
        }
        facts["shape"]["approach_among_settled"] = sides
        lines += [
            "",
            f"Among the {int(np.sum(done))} candidates that settle on both axes, the side of the last entry: "
            + ", ".join(f"{k} {v}" for k, v in sides.items())
            + ".",
        ]
    return lines + [""]


def _ident_lines(title: str, ident: Identifiability) -> list[str]:
    lines = [
        f"**{title}**: {ident.n_fits} fitting candidates, {ident.n_explanations} distinct explanation(s)."
    ]
    if ident.combos:
        lines.append(
            "Categorical combinations among the fits: " + "; ".join(f"{c} ({k})" for c, k in ident.combos)
        )
    if ident.spread:
        lines.append(
            "Fraction of the searched range spanned by the fits (5-95 %): "
            + ", ".join(f"{k} {v:.2f}" for k, v in ident.spread.items())
        )
        lines.append(
            f"Pinned (< 0.25): {', '.join(ident.pinned) or 'none'}; "
            f"not identifiable (> 0.6): {', '.join(ident.free) or 'none'}."
        )
    if ident.tradeoffs:
        lines.append(
            "Trade-offs (rank correlation among fits): "
            + ", ".join(f"{a} ~ {b} ({r:+.2f})" for a, b, r in ident.tradeoffs)
        )
    return lines + [""]


def identification_markdown(
    result: SearchResult,
    checks: Sequence[FitCheck] = (),
    figures: dict[str, str] | None = None,
    top: int = 10,
) -> tuple[str, dict]:
    """The report text and its JSON-ready facts."""
    figures = figures or {}
    ev = result.evaluation
    target = result.target
    fits = result.fits("xy")
    fits_x, fits_y = result.fits("x"), result.fits("y")
    why_all = plausibility(ev, range(len(ev)))
    plausible = np.array([not w for w in why_all])
    validated = ev.choices["model"] == "derived"
    groups = {
        "all four": fits,
        "X only": fits_x,
        "Y only": fits_y,
    }
    md = ["# Identification of the paper's unreported choices from Table II", ""]
    md.append(
        f"Target ({target.label}): settling X / Y {target.settling_ms[0]} / {target.settling_ms[1]} ms, end-point "
        f"accuracy X / Y {target.accuracy_um[0]} / {target.accuracy_um[1]} um; a candidate fits when every number is "
        f"within its printed precision (+-{target.settling_precision_ms} ms, +-{target.accuracy_precision_um} um). "
        f"Fit error = the largest difference in those units (<= 1 fits)."
    )
    md.append("")
    md.append(
        f"Search: {len(ev)} closed-loop runs ({result.settings.n_global} Latin-hypercube samples over "
        f"{len(result.space.free)} real dimensions and {len(result.space.combos())} categorical combinations, then "
        f"{result.settings.n_rounds} refinement rounds of {result.settings.n_elite} x {result.settings.n_children}), "
        f"seed {result.settings.seed}, {result.seconds:.0f} s. {int(np.sum(ev.failed != ''))} runs failed "
        "(sliders out of the actuator box)."
    )
    step = LASER_RESOLUTION * 1e6
    md += [
        "",
        f"Measurement note: the paper's accuracies are whole laser steps, 1.82 = 2 x {step:.2f} um and 2.73 = 3 x "
        f"{step:.2f} um (0.91 um/mV, Section IV), so they are read here as 2 and 3 steps of a quantised reading "
        "(the simulated accuracy is the laser reading of G minus the reading of the goal).",
        "",
        "## Summary",
        "",
        "| fits within printed precision | all candidates | plausible | validated model only | validated and plausible |",
        "| --- | --- | --- | --- | --- |",
    ]
    facts: dict = {"counts": {}}
    for name, rows in groups.items():
        rows = np.asarray(rows, dtype=int)
        c = [
            len(rows),
            int(np.sum(plausible[rows])),
            int(np.sum(validated[rows])),
            int(np.sum(plausible[rows] & validated[rows])),
        ]
        facts["counts"][name] = dict(zip(("all", "plausible", "validated", "validated_plausible"), c))
        md.append(f"| {name} | " + " | ".join(str(v) for v in c) + " |")
    near = result.fits("xy", 20.0)
    md += [
        "",
        f"Within 20x the printed precision (1 ms, 0.1 um): {len(near)} candidates.",
        "",
    ]
    needs_printed = {
        name: (len(rows) > 0 and not np.any(validated[np.asarray(rows, dtype=int)]))
        for name, rows in groups.items()
    }
    facts["printed_model_needed"] = needs_printed
    for name, rows in groups.items():
        rows = np.asarray(rows, dtype=int)
        if len(rows) == 0:
            md.append(f"- **{name}**: no candidate fits.")
        elif needs_printed[name]:
            md.append(
                f"- **{name}**: only candidates with the printed model (eqs. (8)-(14), convention undone) fit."
            )
        else:
            md.append(
                f"- **{name}**: the validated model fits too ({int(np.sum(validated[rows]))} of {len(rows)} fits): "
                "the printed model's errors are not needed."
            )
    md.append("")

    md += ["## Best candidates", ""]
    header = (
        "| # | settling X / Y (ms) | accuracy X / Y (um) | fit error | plausible | Figs. 13-14 shape (X / Y) "
        "| real values | choices |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    md.append(
        f"Paper: {target.settling_ms[0]} / {target.settling_ms[1]} ms, {target.accuracy_um[0]} / "
        f"{target.accuracy_um[1]} um. Units of the real values: "
        + ", ".join(f"{d.name} [{d.unit}]" for d in result.space.free)
        + "."
    )
    md.append("")
    md.append(header)
    best = result.best(top)
    for i in best:
        md.append(_row(result, int(i), why_all[i]))
    best_plausible = result.best(top, among=np.flatnonzero(plausible & (ev.failed == "")))
    md += ["", "Best plausible candidates:", "", header]
    for i in best_plausible:
        md.append(_row(result, int(i), why_all[i]))
    md.append("")

    md += _shape_lines(result, groups, facts)

    md += ["## Identifiability", ""]
    ident_sets = {"all four numbers": fits, "X numbers only": fits_x, "Y numbers only": fits_y}
    facts["identifiability"] = {}
    for title, rows in ident_sets.items():
        ident = identifiability(result, rows)
        facts["identifiability"][title] = ident.to_dict()
        md += _ident_lines(title, ident)
    infl = identifiability(result, fits).influence
    if infl:
        md.append(
            "Influence on the fit (share of the log-loss variance of the global samples explained by each "
            "choice alone): " + ", ".join(f"{k} {v:.2f}" for k, v in list(infl.items())[:8]) + "."
        )
        md.append("")
    if "fit_quality" in figures:
        md += [f"![fit quality]({figures['fit_quality']})", ""]

    md += ["## Implausible configurations", ""]
    reasons: dict[str, int] = {}
    for w in why_all:
        for text in w:
            key = text.split(" = ")[0].split(" (")[0] if " = " in text else text.split(" (")[0]
            reasons[key] = reasons.get(key, 0) + 1
    md.append("Rules (each with why): ")
    from ..control.identification import IMPLAUSIBLE

    for name, (limit, text) in IMPLAUSIBLE.items():
        md.append(f"- {name} > {limit:g}: {text}")
    md.append(
        "- wn above 100 Hz (1/20 of the sampling rate); saturated actuators (30 N); masses > 20 % below Table I."
    )
    md.append("")
    md.append(
        "Candidates flagged, by rule: "
        + (", ".join(f"{k}: {v}" for k, v in sorted(reasons.items())) or "none")
    )
    md.append("")
    fits_impl = [int(i) for i in fits if why_all[i]]
    if fits_impl:
        md.append(f"{len(fits_impl)} of the {len(fits)} fits are implausible.")
        md.append("")
    facts["implausible_by_rule"] = reasons

    if checks:
        md += ["## Checks of the reported fits", ""]
        md.append(
            "Each re-simulated alone, same seed, on the batched closed-form plant and on the Pinocchio plant "
            "(ReferenceModel of the scaled parameters, same friction, controller and noise draws); then on the "
            "closed-form plant with other noise seeds (the spread is what the fit owes to one noise draw)."
        )
        md.append("")
        md.append(
            "| # | max abs q difference [m] | settling X / Y closed form (ms) | Pinocchio (ms) | accuracy X / Y "
            "closed form (um) | Pinocchio (um) | replicates: settling X / Y range (ms), accuracy range (um) |"
        )
        md.append("| --- | --- | --- | --- | --- | --- | --- |")
        for c in checks:
            rep = c.replicates
            rep_text = (
                f"{_num(np.min(rep[:, 0]), 1)}-{_num(np.max(rep[:, 0]), 1)} / {_num(np.min(rep[:, 1]), 1)}-"
                f"{_num(np.max(rep[:, 1]), 1)}; {np.min(rep[:, 2]):.2f}-{np.max(rep[:, 2]):.2f} / "
                f"{np.min(rep[:, 3]):.2f}-{np.max(rep[:, 3]):.2f}"
                if rep is not None and len(rep)
                else "-"
            )
            md.append(
                f"| {c.index} | {c.max_q_difference:.2e} | {_num(c.settling_ms[0], 2)} / {_num(c.settling_ms[1], 2)} | "
                f"{_num(c.settling_ms_pinocchio[0], 2)} / {_num(c.settling_ms_pinocchio[1], 2)} | "
                f"{c.accuracy_um[0]:.2f} / {c.accuracy_um[1]:.2f} | {c.accuracy_um_pinocchio[0]:.2f} / "
                f"{c.accuracy_um_pinocchio[1]:.2f} | {rep_text} |"
            )
        md.append("")
        facts["checks"] = [c.to_dict() for c in checks]
    if "settling" in figures:
        md += [
            "## Figs. 13-14 of the best plausible fit",
            "",
            "The paper's text: the X and Y positions measured by the laser system over an interval covering the end "
            "of the profile (dotted line, 70 ms) and the time the position falls within +-10 um (solid line).",
            "",
            f"![settling]({figures['settling']})",
            "",
        ]
    return "\n".join(md) + "\n", facts


def write_identification_report(
    result: SearchResult,
    output: str | Path,
    checks: Sequence[FitCheck] = (),
    *,
    include_samples: bool = True,
    overwrite: bool = False,
) -> dict[str, Path]:
    """Write ``identification.md``, ``identification.json`` and PNG figures into ``output``.

    Raises:
        ParameterError: ``identification.md`` exists there and ``overwrite`` is False.
    """
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    md_path, json_path = out / "identification.md", out / "identification.json"
    if md_path.exists() and not overwrite:
        raise ParameterError(f"{md_path} exists; pass overwrite=True (CLI: --force) to replace it")
    paths: dict[str, Path] = {}
    figures: dict[str, str] = {}
    fits = result.fits("xy")
    infl = identifiability(result, fits).influence
    real = [k for k in infl if k in {d.name for d in result.space.free}]
    fig = fit_quality_figure(result, real[:3], fits)
    p = out / "identification_fit_quality.png"
    fig.savefig(p, dpi=110)
    paths["fit_quality"], figures["fit_quality"] = p, p.name
    best_plausible = [c for c in checks if c.plausible]
    if best_plausible:
        fig = settling_figure(best_plausible[0])
        p = out / "identification_settling.png"
        fig.savefig(p, dpi=110)
        paths["settling"], figures["settling"] = p, p.name
    text, facts = identification_markdown(result, checks, figures)
    md_path.write_text(text)
    ev = result.evaluation
    data = {
        "target": result.target.to_dict(),
        "settings": {**vars(result.settings), "seconds": result.seconds},
        "space": {
            "dimensions": [vars(d) for d in result.space.dimensions],
            "categorical": {k: list(v) for k, v in result.space.categorical.items()},
        },
        "facts": facts,
        "best": [
            {
                **ev.candidate(int(i)).to_dict(),
                "settling_ms": ev.settling_ms[i],
                "accuracy_um": ev.accuracy_um[i],
                "fit_error": result.fit_error[i],
            }
            for i in result.best(20)
        ],
    }
    if include_samples:
        data["samples"] = {
            "values": {k: v for k, v in ev.values.items()},
            "choices": {k: v.tolist() for k, v in ev.choices.items()},
            "settling_ms": ev.settling_ms,
            "accuracy_um": ev.accuracy_um,
            "fit_error": result.fit_error,
            "stage": result.stage,
            "first_entry_ms": ev.shape.first_entry_ms,
            "band_entries": ev.shape.entries,
            "approach": ev.shape.approach,
        }
    json_path.write_text(json.dumps(json_safe(data), allow_nan=False))
    paths["markdown"], paths["json"] = md_path, json_path
    return paths


def reproduce_section(result: SearchResult, checks: Sequence[FitCheck], link: str) -> str:
    """A short section for the ``ppm-pin reproduce`` report, linking the full identification report."""
    ev = result.evaluation
    fits = result.fits("xy")
    why = plausibility(ev, fits)
    lines = [
        "",
        "## Identification of the unreported choices (Table II)",
        "",
        f"{len(ev)} closed-loop runs over gains, sampling of eq. (18), delay, lag, friction, mass mismatch, sensing "
        f"and the controller model (seed {result.settings.seed}): {len(fits)} reproduce all four Table II numbers "
        f"within printed precision, {sum(1 for w in why if not w)} of them plausible; X alone "
        f"{len(result.fits('x'))}, Y alone {len(result.fits('y'))}. Full report: [{link}]({link}).",
        "",
        "| # | settling X / Y (ms) | accuracy X / Y (um) | fit error |",
        "| --- | --- | --- | --- |",
        f"| paper | {result.target.settling_ms[0]} / {result.target.settling_ms[1]} | "
        f"{result.target.accuracy_um[0]} / {result.target.accuracy_um[1]} | - |",
    ]
    for i in result.best(5):
        ts, acc = ev.settling_ms[i], ev.accuracy_um[i]
        lines.append(
            f"| {int(i)} | {_num(ts[0], 1)} / {_num(ts[1], 1)} | {acc[0]:.2f} / {acc[1]:.2f} | {result.fit_error[i]:.3g} |"
        )
    for c in checks:
        lines.append(
            f"- candidate {c.index} on the Pinocchio plant: max |q difference| {c.max_q_difference:.1e} m, settling "
            f"{_num(c.settling_ms_pinocchio[0], 2)} / {_num(c.settling_ms_pinocchio[1], 2)} ms"
        )
    return "\n".join(lines) + "\n"
