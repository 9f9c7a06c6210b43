"""The report of the Table II identification: Markdown, JSON and figures.

:func:`write_identification_report` takes a
:class:`~ppm_pin.paper.control.identification.SearchResult` (and optionally the
Pinocchio-plant checks and noise replicates of its best fits, see
:func:`~ppm_pin.paper.control.identification.check_fits`) and writes into a folder
``identification.md``, ``identification.json`` and PNG figures. Figures are
:class:`matplotlib.figure.Figure` objects (no pyplot state, no backend switch).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..._json import json_safe
from ...errors import ParameterError, StoredReportError
from ..control.identification import (
    CATEGORICAL,
    FIG_13_14_SHAPE,
    BandShape,
    Candidate,
    FitCheck,
    Identifiability,
    SearchResult,
    SearchSettings,
    identifiability,
    plausibility,
)
from ..control.rig import LASER_RESOLUTION
from ..experiment import PAPER_EXPERIMENT

__all__ = [
    "STORED_SEARCH",
    "CandidateFit",
    "IdentificationFindings",
    "conclusion",
    "read_identification",
    "write_identification_report",
]


def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(**kw)


def _num(x: float, digits: int = 2) -> str:
    return "not settled" if not math.isfinite(x) else f"{x:.{digits}f}"


def _fit_quality_figure(result: SearchResult, names: Sequence[str], fits: Sequence[int] | np.ndarray):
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


def _settling_figure(check: FitCheck):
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


def _shape_matches(result: SearchResult) -> np.ndarray:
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
    match = _shape_matches(result)[i]
    shape = f"{'yes' if match.all() else 'no'} ({_axis_shape(ev, i, 0)} / {_axis_shape(ev, i, 1)})"
    return (
        f"| {i} | {_num(ts[0], 1)} / {_num(ts[1], 1)} | {acc[0]:.2f} / {acc[1]:.2f} | {result.fit_error[i]:.3g} | "
        f"{'yes' if not why else 'NO: ' + '; '.join(w.split(':')[0] for w in why)} | {shape} | {vals} | {cats} |"
    )


def _shape_lines(result: SearchResult, groups: dict, facts: dict) -> list[str]:
    """The Figs. 13-14 section: which fits (and best candidates) also have the shapes Section V describes."""
    shape = _shape_target(result)
    match = _shape_matches(result)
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


def _identification_markdown(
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
        counts = [
            len(rows),
            int(np.sum(plausible[rows])),
            int(np.sum(validated[rows])),
            int(np.sum(plausible[rows] & validated[rows])),
        ]
        facts["counts"][name] = dict(zip(("all", "plausible", "validated", "validated_plausible"), counts))
        md.append(f"| {name} | " + " | ".join(str(v) for v in counts) + " |")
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
    fig = _fit_quality_figure(result, real[:3], fits)
    p = out / "identification_fit_quality.png"
    fig.savefig(p, dpi=110)
    paths["fit_quality"], figures["fit_quality"] = p, p.name
    best_plausible = [c for c in checks if c.plausible]
    if best_plausible:
        fig = _settling_figure(best_plausible[0])
        p = out / "identification_settling.png"
        fig.savefig(p, dpi=110)
        paths["settling"], figures["settling"] = p, p.name
    text, facts = _identification_markdown(result, checks, figures)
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
                "index": int(i),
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
            # what read_identification needs to rebuild the SearchResult exactly
            "unit": result.unit,
            "peak_force_n": ev.peak_force_n,
            "saturated": ev.saturated,
            "failed": ev.failed.tolist(),
        }
    json_path.write_text(json.dumps(json_safe(data), allow_nan=False))
    paths["markdown"], paths["json"] = md_path, json_path
    return paths


STORED_SEARCH = Path(__file__).resolve().parents[3] / "benchmarks" / "identification"
"""The project's committed default search (``ppm-pin identify -o benchmarks/identification``, seed 0).

It lives in the source tree, not in the package: a wheel install has no stored search, and
``ppm-pin reproduce`` then says how to run one."""

_PER_NUMBER = (
    ("Settling time in X-direction", "settling time X", "ms", 1),
    ("Settling time in Y-direction", "settling time Y", "ms", 1),
    ("End-point accuracy in X-dir.", "accuracy X", "um", 2),
    ("End-point accuracy in Y-dir.", "accuracy Y", "um", 2),
)
"""The four Table II numbers: row title, short name, unit, digits."""


@dataclasses.dataclass(frozen=True)
class CandidateFit:
    """One searched configuration and how it fits each of the four Table II numbers.

    Attributes:
        index: Row in the search.
        candidate: Its configuration (real values in paper units, categorical choices).
        numbers: Settling X, Y [ms] (inf = not settled), accuracy X, Y [um] of its laser reading.
        residuals: Each number's difference from the paper's in printed-precision units
            (:meth:`~ppm_pin.paper.control.identification.Target.residuals`; <= 1 in size: within precision).
        implausible: Why :func:`~ppm_pin.paper.control.identification.plausibility` calls it implausible
            (empty: plausible).
        saturation_known: False when the file did not record whether the run saturated the actuators
            (files written before it did); ``implausible`` then judges the values alone.
        check: Its re-run on the Pinocchio plant (:meth:`FitCheck.to_dict`), when the report made one.
    """

    index: int
    candidate: Candidate
    numbers: tuple[float, float, float, float]
    residuals: tuple[float, float, float, float]
    implausible: tuple[str, ...]
    saturation_known: bool
    check: dict | None

    @property
    def fit_error(self) -> float:
        """The largest ``|residual|`` (<= 1: all four numbers within printed precision)."""
        return float(max(abs(r) for r in self.residuals))

    def to_dict(self) -> dict:
        """JSON-ready (paper units; a settling time that is not finite becomes ``null``)."""
        return {
            "index": self.index,
            "configuration": self.candidate.to_dict(),
            "settling_ms": list(self.numbers[:2]),
            "accuracy_um": list(self.numbers[2:]),
            "residuals_units": list(self.residuals),
            "fit_error_units": self.fit_error,
            "implausible": list(self.implausible),
            "saturation_known": self.saturation_known,
            "pinocchio_check": self.check,
        }


@dataclasses.dataclass(frozen=True)
class IdentificationFindings:
    """What a ``ppm-pin identify`` report found, as the ``ppm-pin reproduce`` report gives it.

    Attributes:
        origin: Where the search comes from, in words (a stored file, this command's own search).
        source: The ``identification.json`` read.
        fresh: True when the caller has just run the search (no caveat about a stored result).
        written_by: The ``ppm-pin`` version that wrote it (its folder's manifest), or None.
        result: The search, rebuilt from the file's samples (no run repeated).
        facts: The facts the identification report computed (its JSON ``facts``: fit counts,
            :func:`~ppm_pin.paper.control.identification.identifiability` of each set of fits, checks).
        identifiability: ``title -> Identifiability`` of those facts.
        closest: The candidate with the smallest fit error (None: every run failed).
        closest_plausible: The plausible candidate with the smallest fit error, or None.
    """

    origin: str
    source: Path
    fresh: bool
    written_by: str | None
    result: SearchResult
    facts: dict
    identifiability: dict[str, Identifiability]
    closest: CandidateFit | None
    closest_plausible: CandidateFit | None

    @property
    def report(self) -> Path:
        """The full identification report beside the JSON."""
        return self.source.with_name("identification.md")

    def to_dict(self) -> dict:
        """JSON-ready summary: provenance, fit counts, the closest candidates, identifiability, conclusion."""
        r = self.result
        return {
            "origin": self.origin,
            "source": str(self.source),
            "fresh": self.fresh,
            "written_by": self.written_by,
            "seed": r.settings.seed,
            "runs": len(r.loss),
            "search_seconds": r.seconds,
            "target": r.target.to_dict(),
            "counts": self.facts["counts"],
            "within_20x_precision": len(r.fits("xy", 20.0)),
            "closest": None if self.closest is None else self.closest.to_dict(),
            "closest_plausible": None if self.closest_plausible is None else self.closest_plausible.to_dict(),
            "identifiability": {k: v.to_dict() for k, v in self.identifiability.items()},
            "conclusion": conclusion(self),
        }


def _floats(x, none: float) -> np.ndarray:
    """A JSON list (of lists) back to floats; ``null`` (a non-finite value, :func:`json_safe`) -> ``none``."""

    def conv(v):
        return [conv(u) for u in v] if isinstance(v, list) else (none if v is None else v)

    return np.array(conv(x), dtype=float)


def _search_from(data: dict, path: Path) -> SearchResult:
    """The :class:`SearchResult` of an ``identification.json`` with its samples."""
    from ..control.identification import Dimension, Evaluation, SearchSettings, SearchSpace, Target

    sm = data["samples"]
    space = SearchSpace(
        tuple(Dimension(**d) for d in data["space"]["dimensions"]),
        {k: tuple(v) for k, v in data["space"]["categorical"].items()},
    )
    t = dict(data["target"])
    shape = t.pop("shape", None)
    if shape is not None:
        from ..control.identification import ShapeTarget

        shape = ShapeTarget(approach=tuple(shape["approach"]), side_penalty_ms=shape["side_penalty_ms"])
    target = Target(
        settling_ms=tuple(t["settling_ms"]),
        accuracy_um=tuple(t["accuracy_um"]),
        settling_precision_ms=t["settling_precision_ms"],
        accuracy_precision_um=t["accuracy_precision_um"],
        label=t["label"],
        shape=shape,
    )
    fields = {f.name for f in dataclasses.fields(SearchSettings)}
    settings = SearchSettings(**{k: v for k, v in data["settings"].items() if k in fields})
    values = {k: np.asarray(v, dtype=float) for k, v in sm["values"].items()}
    n = len(sm["settling_ms"])
    choices = {k: np.array(v, dtype=object) for k, v in sm["choices"].items()}
    settling = _floats(sm["settling_ms"], math.inf)  # null: not settled
    accuracy = _floats(sm["accuracy_um"], math.nan)  # null: a run that failed (no accuracy)
    failed = np.array(sm.get("failed", [""] * n), dtype=object)
    saturated = np.asarray(sm.get("saturated", [False] * n), dtype=bool)
    peak = _floats(sm["peak_force_n"], math.nan) if "peak_force_n" in sm else np.full(n, np.nan)
    band = BandShape(
        _floats(sm["first_entry_ms"], math.inf),
        np.asarray(sm["band_entries"], dtype=int),
        np.asarray(sm["approach"], dtype=int),
    )
    ev = Evaluation(values, choices, settling, accuracy, peak, saturated, failed, band)
    if "unit" in sm:
        unit = np.asarray(sm["unit"], dtype=float).reshape(n, len(space.free))
    else:  # files written before the unit coordinates were stored (exact but for snapped dimensions)
        unit = np.stack([d.to_unit(values[d.name]) for d in space.free], axis=1)
    loss = target.loss(settling, accuracy, LASER_RESOLUTION * 1e6, band)
    return SearchResult(
        space=space,
        target=target,
        settings=settings,
        evaluation=ev,
        unit=unit,
        residuals=target.residuals(settling, accuracy),
        loss=np.where(failed == "", loss, np.inf),
        stage=np.asarray(sm["stage"], dtype=int),
        seconds=float(data["settings"].get("seconds", math.nan)),
    )


def _identifiability_of(d: dict) -> Identifiability:
    return Identifiability(
        n_fits=int(d["n_fits"]),
        tolerance=float(d["tolerance"]),
        n_explanations=int(d["n_explanations"]),
        combos=tuple((str(c), int(k)) for c, k in d["combos"]),
        spread=dict(d["spread"]),
        pinned=tuple(d["pinned"]),
        free=tuple(d["free"]),
        tradeoffs=tuple((str(a), str(b), float(r)) for a, b, r in d["tradeoffs"]),
        influence=dict(d["influence"]),
    )


def _candidate_fit(
    result: SearchResult, i: int, checks: Sequence[dict], saturation_known: bool
) -> CandidateFit:
    ev = result.evaluation
    (tx, ty), (ax, ay) = (float(v) for v in ev.settling_ms[i]), (float(v) for v in ev.accuracy_um[i])
    r0, r1, r2, r3 = (float(r) for r in result.residuals[i])
    return CandidateFit(
        index=int(i),
        candidate=ev.candidate(int(i)),
        numbers=(tx, ty, ax, ay),
        residuals=(r0, r1, r2, r3),
        implausible=tuple(plausibility(ev, [int(i)])[0]),
        saturation_known=saturation_known,
        check=next((c for c in checks if int(c["index"]) == int(i)), None),
    )


def _written_by(src: Path) -> str | None:
    """The version that wrote ``src`` from the manifest of the folder ``ppm-pin`` wrote it into, or None.

    The manifest records each file's SHA-256; a file changed since is said to be.
    """
    import hashlib

    for folder in (src.parent, src.parent.parent):
        manifest = folder / ".ppm-pin-manifest.json"
        if not manifest.is_file():
            continue
        with contextlib.suppress(OSError, ValueError, AttributeError, TypeError):
            m = json.loads(manifest.read_text(encoding="utf-8"))
            digest = m.get("files", {}).get(src.relative_to(folder).as_posix())
            if digest is None:
                continue
            same = hashlib.sha256(src.read_bytes()).hexdigest() == digest
            return str(m.get("written_by")) + (
                "" if same else " (changed since: not the SHA-256 it recorded)"
            )
    return None


def read_identification(
    path: str | Path, *, origin: str | None = None, fresh: bool = False
) -> IdentificationFindings:
    """What the ``ppm-pin identify`` report at ``path`` (its folder or its ``identification.json``) found.

    Nothing is re-simulated: the search is rebuilt from the file's samples, the identifiability and
    the checks are the facts the identification report computed.

    Raises:
        StoredReportError: No such file, not JSON, or not an identification report with its samples
            (``write_identification_report(..., include_samples=False)`` leaves them out).
    """
    p = Path(path)
    src = p / "identification.json" if p.is_dir() else p
    what = "the identification.json of `ppm-pin identify -o DIR` (DIR or the file)"
    if not src.is_file():
        raise StoredReportError(f"identification report {str(p)!r}: no such file; expected {what}")
    try:
        data = json.loads(src.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise StoredReportError(
            f"identification report {str(src)!r} cannot be read as JSON ({exc}); expected {what}"
        ) from None
    need = ("target", "settings", "space", "facts", "samples")
    missing = [k for k in need if not isinstance(data, dict) or k not in data]
    if missing:
        raise StoredReportError(
            f"identification report {str(src)!r} has no {', '.join(missing)}; expected {what}, written with its samples"
        )
    try:
        result = _search_from(data, src)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise StoredReportError(
            f"identification report {str(src)!r} is malformed ({type(exc).__name__}: {exc}); expected {what}"
        ) from None
    facts = data["facts"]
    checks = list(facts.get("checks", []))
    known = "saturated" in data["samples"]
    ev = result.evaluation
    done = np.flatnonzero(ev.failed == "")
    closest = plausible = None
    if len(done):
        order = done[np.argsort(result.fit_error[done], kind="stable")]
        closest = _candidate_fit(result, int(order[0]), checks, known)
        why = plausibility(ev, [int(j) for j in order])
        k = next((j for j, w in zip(order, why) if not w), None)
        plausible = None if k is None else _candidate_fit(result, int(k), checks, known)
    written_by = _written_by(src)
    if origin is None:
        stored = src.resolve() == (STORED_SEARCH / "identification.json").resolve()
        origin = (
            "the project's stored default search (benchmarks/identification/identification.json of the "
            "source tree)"
            if stored
            else f"the stored search {src}"
        )
    return IdentificationFindings(
        origin=origin,
        source=src,
        fresh=fresh,
        written_by=written_by,
        result=result,
        facts=facts,
        identifiability={k: _identifiability_of(v) for k, v in facts.get("identifiability", {}).items()},
        closest=closest,
        closest_plausible=plausible,
    )


def _number(x: float, digits: int) -> str:
    return "not settled" if not math.isfinite(x) else f"{x:.{digits}f}"


def _fit_cell(c: CandidateFit, k: int, target_value: float) -> str:
    unit, digits = _PER_NUMBER[k][2], _PER_NUMBER[k][3]
    x, r = c.numbers[k], c.residuals[k]
    if not math.isfinite(x):
        return "not settled (misses)"
    verdict = "fits" if abs(r) <= 1.0 else "misses"
    diff = round(x - target_value, digits) + 0.0  # no "-0.00"
    return f"{x:.{digits}f} ({diff:+.{digits}f} {unit}; {abs(r):.1f} units: {verdict})"


def _check_cell(check: dict | None) -> str:
    if check is None:
        return "not re-run"
    ts = [math.inf if v is None else float(v) for v in check["settling_ms_pinocchio"]]
    acc = check["accuracy_um_pinocchio"]
    return f"{_number(ts[0], 1)} / {_number(ts[1], 1)} ms, {acc[0]:.2f} / {acc[1]:.2f} um"


def _configuration(result: SearchResult, c: CandidateFit) -> str:
    units = {d.name: d.unit for d in result.space.dimensions}
    vals = ", ".join(
        f"{k} {v:.3g}{'' if units.get(k, '-') == '-' else ' ' + units[k]}"
        for k, v in c.candidate.values.items()
        if not result.space.dimension(k).fixed
    )
    cats = ", ".join(f"{k} {v}" for k, v in c.candidate.choices.items())
    return f"{vals}; {cats}"


def _verdict(c: CandidateFit) -> str:
    if c.implausible:
        return "implausible: " + "; ".join(w.split(":")[0] for w in c.implausible)
    return "plausible" + (
        "" if c.saturation_known else " by its values (saturation not recorded in this file)"
    )


def _largest_miss(f: IdentificationFindings, c: CandidateFit) -> str:
    t = f.result.target
    paper = (*t.settling_ms, *t.accuracy_um)
    k = int(np.argmax(np.abs(c.residuals)))
    _, name, unit, digits = _PER_NUMBER[k]
    if not math.isfinite(c.numbers[k]):
        return f"{name} (not settled against {paper[k]:g} {unit})"
    return f"{name} ({_number(c.numbers[k], digits)} against {paper[k]:g} {unit})"


def conclusion(f: IdentificationFindings) -> str:
    """The identification's outcome in a sentence or two, from its counts and closest candidates."""
    counts = f.facts["counts"]
    n_runs = len(f.result.loss)
    all4 = counts["all four"]
    if all4["all"]:
        ident = f.identifiability.get("all four numbers")
        expl = "" if ident is None else f" in {ident.n_explanations} distinct explanation(s)"
        pinned = "" if ident is None or not ident.pinned else f"; pinned: {', '.join(ident.pinned)}"
        return (
            f"{all4['all']} of the {n_runs} searched configurations reproduce all four Table II numbers within "
            f"printed precision{expl} ({all4['plausible']} plausible{pinned}): Table II is consistent with "
            "these unreported choices, and the identifiability above says how far it pins them."
        )
    text = f"No configuration of the {n_runs} searched reproduces all four Table II numbers within printed precision"
    c, p = f.closest, f.closest_plausible
    if c is not None:
        text += (
            f"; the closest (#{c.index}) misses by {c.fit_error:.3g} units, most in the "
            f"{_largest_miss(f, c)}, and is {'implausible' if c.implausible else 'plausible'}"
        )
    if p is not None and (c is None or p.index != c.index):
        text += f"; the closest plausible (#{p.index}) misses by {p.fit_error:.3g} units, most in the {_largest_miss(f, p)}"
    return (
        text
        + ". The paper's settling times are not explained by any single combination of the choices searched "
        "here, at this search's budget."
    )


def _reproduce_section(f: IdentificationFindings, link: str) -> list[str]:
    """The ``ppm-pin reproduce`` report's section on what identification found (Markdown lines).

    Every number is read from ``f`` (the search rebuilt from its report, and the facts that report
    computed); ``link`` is the full identification report relative to the reproduce report.
    """
    r = f.result
    t = r.target
    s = r.settings
    paper = (*t.settling_ms, *t.accuracy_um)
    counts = f.facts["counts"]
    lines = ["## What the identification found (Table II)", ""]
    made = f"written by {f.written_by}, " if f.written_by else ""
    lines += [
        (
            f"Source: {f.origin}; {made}seed {s.seed}, {len(r.loss)} closed-loop runs ({s.n_global} "
            f"Latin-hypercube samples, then {s.n_rounds} refinement rounds of {s.n_elite} x {s.n_children}); "
            f"the search took {r.seconds:.0f} s."
            + (
                ""
                if f.fresh
                else " Read from its file, not re-run: the present code with the same seed draws the same "
                "samples only if the search has not changed since the file was written (docs/identification.md, "
                "Result of the default search, says what changed)."
            )
        ),
        "",
        (
            "Each candidate is a configuration of what the paper leaves unreported (gains, sampling of eq. (18), "
            "delay, lag, friction, mass mismatch, sensing, controller model) run on this move, and its four "
            "numbers are taken on the laser reading of G (0.91 um steps, Section IV), not on the true G error "
            f"of Table II above. A number fits when within printed precision (+-{t.settling_precision_ms:g} ms, "
            f"+-{t.accuracy_precision_um:g} um: one 'unit'); fit error = the largest of the four, in units."
        ),
        "",
    ]
    shown: list[tuple[str, CandidateFit]] = [] if f.closest is None else [("closest", f.closest)]
    if f.closest_plausible is not None and (
        f.closest is None or f.closest_plausible.index != f.closest.index
    ):
        shown.append(("closest plausible", f.closest_plausible))
    if shown:
        lines += [
            "| | planar manipulator (paper) | "
            + " | ".join(f"{name}: #{c.index}" for name, c in shown)
            + " |",
            "|" + " --- |" * (2 + len(shown)),
        ]
        for k, (title, _, unit, _) in enumerate(_PER_NUMBER):
            cells = [_fit_cell(c, k, paper[k]) for _, c in shown]
            lines.append(f"| {title} ({unit}) | {paper[k]:g} | " + " | ".join(cells) + " |")
        lines.append(
            "| fit error (units; <= 1 fits) | - | "
            + " | ".join(f"{c.fit_error:.3g}" for _, c in shown)
            + " |"
        )
        lines.append("| plausibility | - | " + " | ".join(_verdict(c) for _, c in shown) + " |")
        pin = [_check_cell(c.check) for _, c in shown]
        lines.append("| re-run on the Pinocchio plant | - | " + " | ".join(pin) + " |")
        lines.append("")
        for name, c in shown:
            lines.append(f"- configuration of the {name} (#{c.index}): {_configuration(r, c)}.")
        lines.append("")
    ranked = [int(i) for i in r.best(1)]
    checked = [int(c["index"]) for c in f.facts.get("checks", [])]
    if ranked:
        lines += [
            (
                "Closest = smallest fit error. The identification report ranks by its smooth loss (settling in ms, "
                f"accuracy in laser steps, squared and summed): its first is #{ranked[0]}"
                + (
                    f"; it re-ran #{', #'.join(str(i) for i in checked)} on the Pinocchio plant"
                    if checked
                    else ""
                )
                + "."
            ),
            "",
        ]
    near = r.fits("xy", 20.0)
    lines += [
        (
            f"Fits within printed precision: all four numbers {counts['all four']['all']} "
            f"({counts['all four']['plausible']} plausible), X numbers only {counts['X only']['all']}, "
            f"Y numbers only {counts['Y only']['all']}; within 20x the printed precision: {len(near)}."
        ),
        "",
        "Identifiability, as the identification report computes it:",
        "",
    ]
    for title, ident in f.identifiability.items():
        lines += _ident_lines(title, ident)
    infl = next(iter(f.identifiability.values())).influence if f.identifiability else {}
    if infl:
        lines += [
            "Influence on the fit (share of the log-loss variance of the global samples explained by each choice "
            "alone): " + ", ".join(f"{k} {v:.2f}" for k, v in list(infl.items())[:5]) + ".",
            "",
        ]
    lines += [
        f"**Conclusion**: {conclusion(f)}",
        "",
        (
            f"Full identification report: [{link}]({link}); `ppm-pin identify -o identification` runs the default "
            f"search ({SearchSettings().n_runs} runs, minutes; docs/identification.md), and "
            "`ppm-pin reproduce --identification DIR` gives its findings here."
        ),
        "",
    ]
    return lines


def _no_identification_section(why: str) -> list[str]:
    """The section when no identification report is at hand (``why``: e.g. none given, none stored)."""
    return [
        "## What the identification found (Table II)",
        "",
        (
            f"{why[:1].upper()}{why[1:]}, so this report cannot say which unreported choices would reproduce "
            "Table II. `ppm-pin identify -o identification` "
            f"runs the default search ({SearchSettings().n_runs} closed-loop runs, minutes; docs/identification.md), "
            "then `ppm-pin reproduce --identification identification` gives its findings here "
            "(`--identify SAMPLES` runs a small search inside this command)."
        ),
        "",
    ]
