"""Writers of a :class:`~ppm_pin.paper.validation.ValidationReport`: terminal table, Markdown + PNG, JSON.

``write_validation_report(report, out_dir)`` writes, for a model named ``<name>``
(slugified):

- ``validation_<name>.md``: verdict, per-entry table, convention, effect on
  accelerations, the engine's checks of ``M`` and ``C`` (symmetry, positive definiteness, skew of
  ``Mdot - 2C``, power balance: measured against their tolerances, the engine's
  :func:`~ppm_pin.reports.chain_validation_report.checks_markdown`), findings with evidence and
  corrections, the corrected model;
- ``validation_<name>_errors.png``: each entry's error over the ``(d1, d3)`` grid
  of the sample (after undoing any row convention), relative to what the
  tolerance allows, with the pass mark and each entry's verdict;
- ``validation_<name>_accel.png``: the acceleration error over the grid, on the same scale;
- ``validation_<name>.json``: :meth:`ValidationReport.to_dict` (schema in ``docs/validation.md``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ...reports.chain_validation_report import (
    RATIO_CMAP,
    RATIO_DECADES_ABOVE,
    RATIO_DECADES_BELOW,
    checks_markdown,
    format_checks,
    slug,
)
from ...validation.statistics import solve_accelerations, with_entries
from ..models.closed_form import ENTRIES

__all__ = ["format_table", "format_findings", "write_validation_report"]


def _row(cells, widths):
    return "  ".join(str(c).rjust(w) if i else str(c).ljust(w) for i, (c, w) in enumerate(zip(cells, widths)))


def format_table(report) -> str:
    """The per-entry table, the engine's checks and the verdict as plain text for a terminal."""
    head = (
        "entry",
        "unit",
        "scale",
        "max |err|",
        "RMS err",
        "max rel",
        "RMS rel",
        "worst d1, d3 [mm]",
        "pass",
    )
    rows = []
    for e in ENTRIES:
        s = report.entries[e]
        rows.append(
            (
                e,
                s.unit,
                f"{s.scale:.4g}",
                f"{s.max_abs:.3e}",
                f"{s.rms_abs:.3e}",
                f"{s.max_rel:.3e}",
                f"{s.rms_rel:.3e}",
                f"{s.worst_q[0] * 1e3:.2f}, {s.worst_q[1] * 1e3:.2f}",
                "yes" if s.passed else "NO",
            )
        )
    widths = [max(len(str(r[i])) for r in rows + [head]) for i in range(len(head))]
    lines = [
        f"validation of {report.model_name!r} against {report.reference_name} "
        f"({len(report.sample)} states: {report.sample.n_grid} on a grid, |qd| <= {report.spec.qd_max} m/s; "
        f"tolerance {report.tolerance:.1e} of each entry's RMS)",
        _row(head, widths),
        _row(["-" * w for w in widths], widths),
    ]
    lines += [_row(r, widths) for r in rows]
    m = report.motion
    lines.append(
        f"accelerations under the reference forces (|qdd| <= {report.spec.qdd_max} m/s^2): max error "
        f"{m.a_max_abs:.3e} m/s^2 ({m.a_max_rel:.2e} rel); computed-torque force error max "
        f"{m.tau_max_abs:.3e} N"
    )
    if not report.convention.is_identity:
        r = report.raw_motion
        lines.append(
            f"convention: {report.convention.label()}; errors above are after undoing it "
            f"(as given: force error max {r.tau_max_abs:.3e} N, "
            f"acceleration error {r.a_max_abs:.3e} m/s^2)"
        )
    lines += format_checks(report.checks, report.check_notes)
    lines.append(
        f"verdict: {'PASSED' if report.passed else 'FAILED'}"
        f" (reference {report.timing.get('reference', float('nan')):.2f} s, total "
        f"{report.timing.get('total', float('nan')):.2f} s)"
    )
    return "\n".join(lines)


def _first_order(mg) -> str:
    """The derivative cross-check of a finding's acceleration change (empty when not computed)."""
    if mg.qdd_first_order_max_abs != mg.qdd_first_order_max_abs:  # NaN
        return ""
    return (
        f" (first order -M^-1 (dM qdd + dC): {mg.qdd_first_order_max_abs:.3e} m/s^2, "
        f"agreement {mg.qdd_first_order_agreement:.1e})"
    )


def format_findings(report) -> str:
    """Findings as numbered plain-text lines (empty string when there are none)."""
    lines = []
    for i, f in enumerate(report.findings, 1):
        lines.append(f"{i}. {f.summary()}")
        if f.magnitude is not None:
            mg = f.magnitude
            lines.append(
                f"   magnitude: {mg.max_abs:.4g} {mg.unit} ({mg.max_rel:.2e} of scale); "
                f"accelerations {mg.qdd_max_abs:.3e} m/s^2{_first_order(mg)}, force {mg.force_max_abs:.3e} N"
            )
    if report.corrected is not None:
        c = report.corrected
        lines.append(
            f"corrected model {'VERIFIED' if c.verified else 'NOT verified'}: max rel error "
            f"{c.max_rel_error:.2e} (Table I), {c.max_rel_error_perturbed:.2e} (perturbed parameters), "
            f"tolerance {c.tolerance:.0e}"
        )
    for n in report.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)


def _write_json(report, path) -> Path:
    """Write :meth:`ValidationReport.to_dict` as JSON."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report.to_dict(), indent=2, allow_nan=False) + "\n")
    return path


def _grid(report, values: np.ndarray) -> np.ndarray:
    g1, g3 = report.sample.grid_d1.size, report.sample.grid_d3.size
    return values[: g1 * g3].reshape(g1, g3)


def _ratio_norm(top: float):
    """Colour scale of ``log10(error / allowed)``: fixed at the low end (``RATIO_DECADES_BELOW``
    decades under the tolerance, so round-off is one colour, not a stretched scale), centred on the
    tolerance (0), and reaching the largest error above it."""
    from matplotlib.colors import TwoSlopeNorm

    high = max(RATIO_DECADES_ABOVE, float(np.ceil(top)) if np.isfinite(top) else RATIO_DECADES_ABOVE)
    return TwoSlopeNorm(vmin=-RATIO_DECADES_BELOW, vcenter=0.0, vmax=high)


def _log_ratio(err: np.ndarray, allowed: float) -> np.ndarray:
    """``log10(|err| / allowed)``, clipped below at ``-RATIO_DECADES_BELOW``; +inf where not finite."""
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.log10(np.abs(err) / allowed)
    r = np.where(np.isnan(r) | (r == np.inf), np.inf, r)
    return np.maximum(r, -RATIO_DECADES_BELOW)


def _ratio_image(fig, ax, ratio: np.ndarray, extent, passed: bool, label: str):
    """One map of ``log10(error / allowed)`` with the tolerance contour and a colour bar marking it."""
    top = float(np.max(ratio[np.isfinite(ratio)])) if np.isfinite(ratio).any() else RATIO_DECADES_ABOVE
    shown = np.where(np.isfinite(ratio), ratio, max(top, RATIO_DECADES_ABOVE))
    norm = _ratio_norm(top)
    im = ax.imshow(shown, origin="lower", extent=extent, aspect="equal", cmap=RATIO_CMAP, norm=norm)
    if shown.min() < 0.0 < shown.max():
        ys = np.linspace(extent[2], extent[3], shown.shape[0])
        xs = np.linspace(extent[0], extent[1], shown.shape[1])
        ax.contour(xs, ys, shown, levels=[0.0], colors="black", linewidths=1.2)
    cb = fig.colorbar(im, ax=ax, extend="min", label=label)
    step = 1.0 if norm.vmax <= 6 else float(np.ceil(norm.vmax / 4))
    above = np.arange(step, norm.vmax + 0.5 * step, step)
    ticks = sorted(
        {float(t) for t in np.arange(-RATIO_DECADES_BELOW, 0.0, 1.0)} | {0.0} | set(above.tolist())
    )
    cb.set_ticks(ticks)
    cb.set_ticklabels(["tol" if t == 0 else f"1e{int(t):+d}" for t in ticks])
    cb.ax.axhline(0.0, color="black", linewidth=2.0)
    mark = "PASS" if passed else "FAIL"
    return im, mark


def _entry_error_figure(report):
    """Each entry's error over the grid, relative to what the tolerance allows (``tol * scale``).

    Colour is ``log10(|error| / (tol * scale_e))``: 0 (black line, "tol" on the colour bar) is the
    pass mark, blue passes, red fails; errors more than ``RATIO_DECADES_BELOW`` decades under the
    tolerance (round-off) share the darkest blue. Each title gives the entry's verdict.
    Returns a matplotlib ``Figure`` (not attached to pyplot), or ``None`` for a sample without a grid.
    """
    from matplotlib.figure import Figure

    s = report.sample
    if s.n_grid == 0:
        return None
    extent = [s.grid_d3[0] * 1e3, s.grid_d3[-1] * 1e3, s.grid_d1[0] * 1e3, s.grid_d1[-1] * 1e3]
    fig = Figure(figsize=(13, 8), constrained_layout=True)
    axes = fig.subplots(2, 3)
    for ax, e in zip(axes.ravel(), ENTRIES):
        st = report.entries[e]
        allowed = report.tolerance * st.scale
        err = _grid(report, report.candidate_values[e] - report.reference_values[e])
        _, mark = _ratio_image(fig, ax, _log_ratio(err, allowed), extent, st.passed, "|error| / allowed")
        ax.set_title(
            f"{e}: {mark}, max {st.max_rel / report.tolerance:.1e} x tol\n({st.max_abs:.2e} {st.unit})",
            fontsize=10,
            color="black" if st.passed else "firebrick",
        )
        ax.set_xlabel("d3 [mm]")
        ax.set_ylabel("d1 [mm]")
    qd = report.spec.grid_velocity
    verdict = "PASSED" if report.passed else "FAILED"
    fig.suptitle(
        f"{report.model_name} vs {report.reference_name}: {verdict} (tol {report.tolerance:.0e} of each "
        f"entry's RMS); error / allowed over the actuator box, grid velocity qd = [{qd[0]}, {qd[1]}] m/s"
    )
    return fig


def _saved(fig, path: Path) -> Path | None:
    """``fig`` written into ``path`` (None, and nothing written, when there is no figure)."""
    if fig is None:
        return None
    fig.savefig(path, dpi=110)
    return path


def _acceleration_error_figure(report):
    """The acceleration error over the grid, relative to ``tol`` times the RMS typical acceleration.

    The verdict is the entries' (the tolerance is per entry); this map shows where in the box the
    model's error matters for motion, on the same fixed scale as the entry maps.
    Returns a matplotlib ``Figure``, or ``None`` for a sample without a grid.
    """
    from matplotlib.figure import Figure

    s = report.sample
    if s.n_grid == 0:
        return None
    M_r, C_r = with_entries(report.reference_values)
    M_c, C_c = with_entries(report.candidate_values)
    F = np.einsum("nij,nj->ni", M_r, s.qdd) + C_r
    err = np.linalg.norm(solve_accelerations(M_c, C_c, F) - s.qdd, axis=-1)
    qdd_rms = float(np.sqrt(np.mean(np.sum(s.qdd**2, axis=-1)))) or 1.0
    extent = [s.grid_d3[0] * 1e3, s.grid_d3[-1] * 1e3, s.grid_d1[0] * 1e3, s.grid_d1[-1] * 1e3]
    fig = Figure(figsize=(6.4, 4.8), constrained_layout=True)
    ax = fig.subplots()
    ratio = _log_ratio(_grid(report, err), report.tolerance * qdd_rms)
    _ratio_image(fig, ax, ratio, extent, report.passed, "|dqdd| / (tol x RMS qdd)")
    ax.set_xlabel("d3 [mm]")
    ax.set_ylabel("d1 [mm]")
    verdict = "PASSED" if report.passed else "FAILED"
    ax.set_title(
        f"{report.model_name} ({verdict}): acceleration error under the reference forces\n"
        f"max {report.motion.a_max_abs:.2e} m/s^2 (RMS qdd {qdd_rms:.2f} m/s^2)",
        fontsize=10,
    )
    return fig


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def _write_markdown(report, out_dir, approval: Any = None, plots: dict | None = None) -> Path:
    """Write the Markdown report (plots are linked when given as ``{"errors": path, "accel": path}``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = slug(report.model_name)
    path = out / f"validation_{name}.md"
    lines = [f"# Validation of `{report.model_name}`", ""]
    if approval is not None and getattr(approval, "overridden", False):
        lines += [
            f"> **OVERRIDE**: this model drives the controller without passing validation: {approval.reason}",
            "",
        ]
    verdict = "PASSED" if report.passed else "FAILED"
    spec, g = report.spec, report.spec.grid_side
    lines += [
        f"**{verdict}** against `{report.reference_name}` over {len(report.sample)} states "
        f"({report.sample.n_grid} on a {g} x {g} grid of the actuator box at qd = {list(spec.grid_velocity)} "
        f"m/s, the rest random with |qd_i| <= {spec.qd_max} m/s; seed {spec.seed}). Tolerance: "
        f"{report.tolerance:.1e} of each entry's scale (the RMS of the reference entry over the sample).",
        "",
        "| entry | unit | scale | max abs error | RMS abs error | max rel | RMS rel "
        "| worst state d1, d3 [mm] | worst qd [m/s] | pass |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | --- | --- | --- |",
    ]
    for e in ENTRIES:
        s = report.entries[e]
        (q1, q3), (v1, v3) = s.worst_q, s.worst_v
        worst = f"{q1 * 1e3:.2f}, {q3 * 1e3:.2f} | {v1:.3f}, {v3:.3f}"
        lines.append(
            f"| {e} | {s.unit} | {s.scale:.4g} | {s.max_abs:.3e} | {s.rms_abs:.3e} | {s.max_rel:.3e} "
            f"| {s.rms_rel:.3e} | {worst} | {'yes' if s.passed else '**no**'} |"
        )
    m = report.motion
    lines += [
        "",
        f"Effect on motion (typical accelerations |qdd_i| <= {spec.qdd_max} m/s^2, reference forces "
        f"applied to the model): acceleration error max {m.a_max_abs:.3e} m/s^2 (RMS {m.a_rms_abs:.3e}, "
        f"{m.a_max_rel:.2e} of the RMS acceleration); computed-torque force error max "
        f"{m.tau_max_abs:.3e} N (RMS {m.tau_rms_abs:.3e}).",
        "",
        f"Row convention: {report.convention.label()}.",
        "",
    ]
    if plots:
        for key, title in (
            ("errors", "Error of each entry over the actuator box"),
            ("accel", "Acceleration error over the actuator box"),
        ):
            if plots.get(key):
                lines += [f"![{title}]({Path(plots[key]).name})", ""]
    lines += checks_markdown(report.checks, report.check_notes)
    lines += ["## Findings", ""]
    if not report.findings:
        lines += ["None: the model agrees with the reference within the tolerance.", ""]
    for i, f in enumerate(report.findings, 1):
        lines.append(f"{i}. **{f.kind}** ({f.where})" + (f": `{f.term}`" if f.term else ""))
        lines.append(f"   - evidence: {_md_escape(f.evidence)}")
        if f.magnitude is not None:
            mg = f.magnitude
            lines.append(
                f"   - magnitude: {mg.max_abs:.4g} {mg.unit} ({mg.max_rel:.2e} relative); "
                f"accelerations {mg.qdd_max_abs:.3e} m/s^2{_first_order(mg)}; force {mg.force_max_abs:.3e} N"
            )
        if f.correction:
            lines.append(
                f"   - correction: `{f.correction}`" + (" (verified)" if f.verified else " (not verified)")
            )
    if report.corrected is not None:
        c = report.corrected
        lines += [
            "",
            "## Corrected model",
            "",
            f"{'Verified' if c.verified else 'NOT verified'}: max relative error {c.max_rel_error:.2e} "
            "over the "
            f"validation sample and {c.max_rel_error_perturbed:.2e} over the perturbed parameter sets "
            f"(tolerance {c.tolerance:.0e}). Corrected terms, in the model's own convention and layout:",
            "",
        ]
        for e, ts in c.printed_terms.terms.items():
            lines.append(f"- {e} = " + " + ".join(f"`{t.text}`" for t in ts))
    if report.notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in report.notes]
    t = report.timing
    lines += [
        "",
        f"Timing: reference {t.get('reference', 0):.3f} s (first evaluation "
        f"{t.get('reference_first_evaluation', t.get('reference', 0)):.3f} s), model "
        f"{t.get('candidate', 0):.4f} s, checks {t.get('checks', 0):.3f} s, diagnosis "
        f"{t.get('diagnosis', 0):.3f} s.",
        "",
    ]
    path.write_text("\n".join(lines))
    return path


def write_validation_report(report, out_dir, approval: Any = None) -> dict[str, Path]:
    """Write Markdown, PNG plots and JSON for ``report`` into ``out_dir``; returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    name = slug(report.model_name)
    plots = {
        "errors": _saved(_entry_error_figure(report), out / f"validation_{name}_errors.png"),
        "accel": _saved(_acceleration_error_figure(report), out / f"validation_{name}_accel.png"),
    }
    paths = {k: v for k, v in plots.items() if v is not None}
    paths["markdown"] = _write_markdown(report, out, approval=approval, plots=plots)
    paths["json"] = _write_json(report, out / f"validation_{name}.json")
    return paths
