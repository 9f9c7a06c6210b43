"""Writers of a :class:`~ppm_pin.validation.ValidationReport`: terminal table, Markdown + PNG, JSON.

``write_chain_report(report, out_dir)`` writes, for a model named ``<name>`` (slugified):

- ``validation_<name>.md``: verdict, the coordinates, per-entry table (``M11 ... Mnn``,
  ``C1 ... Cn``, each with its row and column coordinates and its worst state), the checks
  (symmetry, positive definiteness, skew of ``Mdot - 2C``, power balance: measured against their
  tolerances), the findings in the mechanism's names, the effect on motion, the notes;
- ``validation_<name>_entries.png``: the largest error of every entry relative to what the
  tolerance allows, as an ``n x n`` map of ``M`` beside a column for ``C``, rows and columns
  labelled with the coordinates (no assumption on ``n``);
- ``validation_<name>.json``: :meth:`ValidationReport.to_dict`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..validation.statistics import entry_names

__all__ = [
    "checks_markdown",
    "format_checks",
    "format_chain_table",
    "write_chain_report",
    "RATIO_CMAP",
    "RATIO_DECADES_ABOVE",
    "RATIO_DECADES_BELOW",
    "slug",
]

RATIO_DECADES_BELOW = 4
"""Error maps show ``log10(error / allowed)`` down to this many decades under the tolerance (then clip)."""
RATIO_DECADES_ABOVE = 4
"""... and at least this many above it (more when the error is larger)."""
RATIO_CMAP = "RdBu_r"
"""Diverging colour map centred on the tolerance: blue passes, red fails."""


def slug(name: str) -> str:
    """File-name-safe form of a model name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-").lower() or "model"


_ANNOTATE_UP_TO = 10
"""The entry map prints each entry's ratio in its cell up to this many coordinates."""


def _state(values, limit: int = 8) -> str:
    shown = ", ".join(f"{v:.4g}" for v in values[:limit])
    return shown + (f", ... ({len(values)} in all)" if len(values) > limit else "")


def format_checks(checks, notes=()) -> list[str]:
    """The checks (:class:`~ppm_pin.validation.Check`) as plain-text lines for a terminal:
    ``checks:``, then one :meth:`~ppm_pin.validation.Check.summary` per check, then ``notes``
    (remarks on the checks)."""
    lines = ["checks:", *(f"  {c.summary()}" for c in checks)] if checks else ["checks: none run"]
    return lines + [f"  note: {n}" for n in notes]


def checks_markdown(checks, notes=()) -> list[str]:
    """The ``## Checks`` section of a Markdown report: one table row per check (kind, verdict,
    measured defect, tolerance, evidence), then ``notes`` (remarks on the checks) as a list."""
    lines = ["## Checks", ""]
    if checks:
        lines += [
            "| check | passed | measured | tolerance | evidence |",
            "| --- | --- | ---: | ---: | --- |",
        ]
        for c in checks:
            evidence = c.evidence.replace("|", "\\|")
            lines.append(
                f"| {c.kind} | {'yes' if c.passed else '**no**'} | {c.measured:.3e} | {c.tolerance:.1e} "
                f"| {evidence} |"
            )
    else:
        lines.append("None run.")
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    return lines + [""]


def format_chain_table(report) -> str:
    """The per-entry table and verdict as plain text for a terminal (one line per entry)."""
    head = ("entry", "coordinates", "unit", "scale", "max |err|", "max rel", "RMS rel", "pass")
    rows = []
    for e, s in report.entries.items():
        label = report.entry_label(e)
        rows.append(
            (
                e,
                label[len(e) + 2 : -1],
                s.unit,
                f"{s.scale:.4g}",
                f"{s.max_abs:.3e}",
                f"{s.max_rel:.3e}",
                f"{s.rms_rel:.3e}",
                "yes" if s.passed else "NO",
            )
        )
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]

    def line(cells):
        return "  ".join(
            str(c).rjust(w) if i > 2 else str(c).ljust(w) for i, (c, w) in enumerate(zip(cells, widths))
        )

    out = [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]
    worst = report.worst_entry
    out += [
        "",
        f"worst entry {report.entry_label(worst.entry)} at q = [{_state(worst.worst_q)}], "
        f"v = [{_state(worst.worst_v)}]",
        "",
        *format_checks(report.checks),
        "",
        report.summary(),
    ]
    return "\n".join(out)


def _ratios(report) -> tuple[np.ndarray, np.ndarray]:
    """``log10(max |err| / (tol scale))`` per entry: ``(n, n)`` for M and ``(n,)`` for C."""
    n = report.n
    names = entry_names(n)
    with np.errstate(divide="ignore"):
        r = np.array(
            [
                np.log10(report.entries[e].max_abs / (report.tolerance * report.entries[e].scale))
                if np.isfinite(report.entries[e].max_abs)
                else np.inf
                for e in names
            ]
        )
    r = np.maximum(r, -RATIO_DECADES_BELOW)
    return r[: n * n].reshape(n, n), r[n * n :]


def _chain_entry_figure(report):
    """Every entry's largest error over what the tolerance allows, as maps of ``M`` and ``C``.

    Colour is ``log10(max |error| / (tol * scale_e))``: 0 is the pass mark ("tol" on the colour
    bar), blue passes, red fails, errors more than ``RATIO_DECADES_BELOW`` decades under the
    tolerance share the darkest blue. Rows and columns carry the coordinates' names; up to
    :data:`_ANNOTATE_UP_TO` coordinates each cell prints its ratio. Returns a matplotlib
    ``Figure`` (not attached to pyplot).
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    n = report.n
    rM, rC = _ratios(report)
    finite = np.concatenate([rM.ravel(), rC])
    top = float(np.max(finite[np.isfinite(finite)])) if np.isfinite(finite).any() else RATIO_DECADES_ABOVE
    high = max(RATIO_DECADES_ABOVE, float(np.ceil(top)))
    norm = TwoSlopeNorm(vmin=-RATIO_DECADES_BELOW, vcenter=0.0, vmax=high)
    side = min(14.0, 3.0 + 0.55 * n)
    fig = Figure(figsize=(side + 2.5, side * 0.8 + 1.0), constrained_layout=True)
    axM, axC = fig.subplots(1, 2, gridspec_kw={"width_ratios": [n, 1.4]})
    labels = list(report.coordinates)
    for ax, data, cols in ((axM, rM, labels), (axC, rC[:, None], ["C"])):
        shown = np.where(np.isfinite(data), data, high)
        im = ax.imshow(shown, cmap=RATIO_CMAP, norm=norm, aspect="equal")
        ax.set_yticks(range(n), labels, fontsize=8)
        ax.set_xticks(range(len(cols)), cols, rotation=90 if len(cols) > 1 else 0, fontsize=8)
        if n <= _ANNOTATE_UP_TO:
            for (i, j), v in np.ndenumerate(data):
                text = "inf" if not np.isfinite(v) else ("<" if v <= -RATIO_DECADES_BELOW else f"{v:+.1f}")
                ax.text(j, i, text, ha="center", va="center", fontsize=7, color="black")
    axM.set_title("M: log10(max |error| / allowed)", fontsize=10)
    axC.set_title("C", fontsize=10)
    cb = fig.colorbar(im, ax=[axM, axC], extend="min", label="|error| / allowed")
    step = 1.0 if high <= 6 else float(np.ceil(high / 4))
    ticks = sorted(
        {float(t) for t in np.arange(-RATIO_DECADES_BELOW, 0.0, 1.0)}
        | {0.0}
        | set(np.arange(step, high + 0.5 * step, step).tolist())
    )
    cb.set_ticks(ticks)
    cb.set_ticklabels(["tol" if t == 0 else f"1e{int(t):+d}" for t in ticks])
    cb.ax.axhline(0.0, color="black", linewidth=2.0)
    verdict = "PASSED" if report.passed else "FAILED"
    fig.suptitle(
        f"{report.model_name} vs {report.reference_name}: {verdict} over {len(report.sample.q)} states "
        f"(tol {report.tolerance:.0e} of each entry's scale; {len(report.failed_entries)} of "
        f"{len(report.entries)} entries fail)",
        fontsize=10,
    )
    return fig


def _write_chain_json(report, path) -> Path:
    """Write :meth:`~ppm_pin.validation.ValidationReport.to_dict` as JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report.to_dict(), indent=2, allow_nan=False) + "\n")
    return path


def _write_chain_markdown(report, out_dir, plot: Path | None = None) -> Path:
    """Write the Markdown report (the entry map linked when ``plot`` is given)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"validation_{slug(report.model_name)}.md"
    verdict = "PASSED" if report.passed else "FAILED"
    smp = report.sample
    kinds = ["m" if lin else "rad" for lin in report.linear]
    lines = [
        f"# Validation of `{report.model_name}`",
        "",
        f"**{verdict}** against `{report.reference_name}` over {len(smp.q)} states drawn around its "
        f"closed reference configuration (half-width {report.span:g} rad, or {report.span:g} length scales "
        f"for a length; seed {report.seed}; {smp.dropped} drawn states left out). Tolerance: "
        f"{report.tolerance:.1e} of each entry's scale (the RMS of the reference entry, floored by the size "
        "of its row and column).",
        "",
        f"Coordinates ({report.n}): "
        + ", ".join(f"`{c}` [{k}]" for c, k in zip(report.coordinates, kinds))
        + (f"; floating base `{report.floating_base}`" if report.floating_base else "")
        + (f"; idle: {', '.join(f'`{i}`' for i in report.idle)}" if report.idle else ""),
        "",
        "| entry | coordinates | unit | scale | max abs error | RMS abs error | max rel | RMS rel | pass |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for e, s in report.entries.items():
        label = report.entry_label(e)[len(e) + 2 : -1]
        lines.append(
            f"| {e} | {label} | {s.unit} | {s.scale:.4g} | {s.max_abs:.3e} | {s.rms_abs:.3e} | "
            f"{s.max_rel:.3e} | {s.rms_rel:.3e} | {'yes' if s.passed else '**no**'} |"
        )
    worst = report.worst_entry
    m = report.motion
    lines += [
        "",
        f"Worst entry {report.entry_label(worst.entry)}: max relative error {worst.max_rel:.3e} at "
        f"q = [{_state(worst.worst_q, 64)}], v = [{_state(worst.worst_v, 64)}].",
        "",
        "Failing entries: " + (", ".join(report.failed_entries) or "none") + ".",
        "",
        f"Effect on motion (reference forces of the typical accelerations applied to the model, each "
        "coordinate in its own unit): acceleration error max "
        f"{m.a_max_abs:.3e} (RMS {m.a_rms_abs:.3e}, {m.a_max_rel:.2e} of the RMS acceleration); "
        f"computed-torque force error max {m.tau_max_abs:.3e} (RMS {m.tau_rms_abs:.3e}).",
        "",
    ]
    if plot is not None:
        lines += [f"![Largest error of each entry]({Path(plot).name})", ""]
    lines += checks_markdown(report.checks)
    lines += ["## Findings", ""]
    if report.findings:
        lines += [f"- **{f.kind}**: {f.text}" for f in report.findings]
    else:
        lines.append("None: the model agrees with the reference." if report.passed else "None identified.")
    lines.append("")
    if report.notes:
        lines += ["## Notes", ""] + [f"- {n}" for n in report.notes] + [""]
    t = report.timing
    lines += [
        f"Timing: sampling {t.get('sample', 0):.3f} s, reference {t.get('reference', 0):.3f} s, model "
        f"{t.get('candidate', 0):.4f} s, checks {t.get('checks', 0):.3f} s, diagnosis {t.get('diagnosis', 0):.3f} s.",
        "",
    ]
    path.write_text("\n".join(lines))
    return path


def write_chain_report(report, out_dir) -> dict[str, Path]:
    """Write Markdown, the PNG entry map and JSON for ``report`` into ``out_dir``; returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = slug(report.model_name)
    fig = _chain_entry_figure(report)
    plot = out / f"validation_{name}_entries.png"
    fig.savefig(plot, dpi=110)
    return {
        "entries": plot,
        "markdown": _write_chain_markdown(report, out, plot=plot),
        "json": _write_chain_json(report, out / f"validation_{name}.json"),
    }
