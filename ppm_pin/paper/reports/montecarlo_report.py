"""The Monte-Carlo report: histogram PNG, JSON and a Markdown summary.

:func:`write_montecarlo_report` takes a :class:`~ppm_pin.paper.control.montecarlo.MonteCarloResult`
and writes into a folder:

- ``montecarlo.png``: histograms of the settling time and the end-point
  accuracy of G in X and Y, and the settling time against the loop frequency;
- ``montecarlo.json``: the specification, the summary (paper units: ms, um),
  the validation against the Pinocchio plant and the per-run arrays;
- ``montecarlo.md``: the summary tables.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..._json import json_safe
from ..control.montecarlo import MonteCarloResult
from ..experiment import PAPER_EXPERIMENT, TABLE_II
from ..symbolic.perturbed import PERTURBED_PARAMETERS

ZETA_CMAP = "viridis"
"""Colour map of the damping ratio in the settling-time scatter."""

__all__ = ["write_montecarlo_report", "montecarlo_markdown", "montecarlo_dict"]


def _montecarlo_plot(result: MonteCarloResult) -> Figure:
    """Histograms of settling time [ms] and accuracy [um] in X and Y, and settling time vs wn coloured
    by the damping ratio (with its colour bar over the spec's zeta range); a matplotlib ``Figure``."""
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    fig = Figure(figsize=(14, 7.5))
    axes = fig.subplots(2, 3)
    wn_hz = result.wn / (2.0 * math.pi)
    band_um = PAPER_EXPERIMENT.accuracy_band * 1e6
    for a, axis in enumerate("XY"):
        ts = result.settling_time[:, a] * 1e3
        finite = ts[np.isfinite(ts)]
        ax = axes[a, 0]
        ax.hist(finite, bins=60, color="tab:blue")
        ax.axvline(
            TABLE_II["Planar manipulator"][f"settling_time_{axis.lower()}_ms"],
            color="k",
            ls="--",
            label="paper, Table II",
        )
        ax.set_xlabel(f"settling time in {axis} [ms] (after the 70 ms move)")
        ax.set_ylabel("runs")
        ax.set_yscale("log")
        n_inf = int(np.sum(~np.isfinite(ts)))
        ax.set_title(f"{axis}: settling into +-{band_um:g} um" + (f" ({n_inf} not settled)" if n_inf else ""))
        ax.legend()
        ax = axes[a, 1]
        ax.hist(result.accuracy[:, a] * 1e6, bins=60, color="tab:orange")
        ax.axvline(
            TABLE_II["Planar manipulator"][f"accuracy_{axis.lower()}_um"],
            color="k",
            ls="--",
            label="paper, Table II",
        )
        ax.set_xlabel(f"end-point accuracy in {axis} [um] (max |error|, last 20 ms)")
        ax.set_ylabel("runs")
        ax.set_yscale("log")
        ax.legend()
        ax = axes[a, 2]
        ok = np.isfinite(ts)
        zeta_range = Normalize(vmin=min(result.spec.zeta), vmax=max(result.spec.zeta))
        ax.scatter(wn_hz[ok], ts[ok], s=4, alpha=0.4, c=result.zeta[ok], cmap=ZETA_CMAP, norm=zeta_range)
        ax.set_xlabel("loop natural frequency wn [Hz]")
        ax.set_ylabel(f"settling time in {axis} [ms]")
        ax.set_title(f"{axis}: settling time vs wn, colour: damping ratio")
        # The bar from an opaque mappable: the points' alpha would wash it out.
        fig.colorbar(ScalarMappable(norm=zeta_range, cmap=ZETA_CMAP), ax=ax, label="damping ratio zeta")
    s = result.spec
    fig.suptitle(
        f"Monte-Carlo of the paper's move: {result.n_runs} runs, plant {', '.join(PERTURBED_PARAMETERS)} "
        f"x (1 +- U({s.spread:g})), wn {s.wn_hz[0]:g}-{s.wn_hz[1]:g} Hz, zeta {s.zeta[0]:g}-{s.zeta[1]:g}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def _montecarlo_figure(result: MonteCarloResult, path: Path) -> Path:
    """:func:`_montecarlo_plot` written to ``path`` (PNG)."""
    path = Path(path)
    fig = _montecarlo_plot(result)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def montecarlo_dict(result: MonteCarloResult, include_runs: bool = True) -> dict:
    """JSON-ready content (``null`` = not settled within the record, via :func:`ppm_pin._json.json_safe`)."""
    s = result.spec
    out = {
        "spec": {
            "n_runs": s.n_runs,
            "spread": s.spread,
            "perturbed_parameters": list(PERTURBED_PARAMETERS),
            "wn_hz": list(s.wn_hz),
            "zeta": list(s.zeta),
            "ki_ratio": s.ki_ratio,
            "seed": s.seed,
            "horizon_s": s.horizon,
            "plant_rate_hz": s.plant_rate,
            "force_limit_N": s.force_limit,
            "encoder_resolution_m": s.encoder.resolution,
            "encoder_noise_m": s.encoder.noise_std,
            "chunk": s.chunk,
        },
        "controller": result.controller_label,
        "summary": result.summary(),
        "validation_against_pinocchio_plant": [
            {
                "run": c.run,
                "max_q_difference_m": c.max_q_difference,
                "settling_time_ms": {
                    "batched": json_safe([1e3 * x for x in c.settling_time_batch]),
                    "pinocchio": json_safe([1e3 * x for x in c.settling_time_pinocchio]),
                },
                "accuracy_um": {
                    "batched": [1e6 * x for x in c.accuracy_batch],
                    "pinocchio": [1e6 * x for x in c.accuracy_pinocchio],
                },
            }
            for c in result.validation
        ],
    }
    if include_runs:
        out["runs"] = {
            "factors": result.factors.tolist(),
            "wn_hz": (result.wn / (2 * math.pi)).tolist(),
            "zeta": result.zeta.tolist(),
            "settling_time_ms": [json_safe(r) for r in (result.settling_time * 1e3).tolist()],
            "accuracy_um": (result.accuracy * 1e6).tolist(),
            "max_tracking_error_um": (result.max_tracking_error * 1e6).tolist(),
            "peak_force_N": result.peak_force.tolist(),
        }
    return out


def _row(name, d, digits=2):
    if d is None:
        return f"| {name} | - | - | - | - | - |"
    return (
        "| "
        + name
        + " | "
        + " | ".join(f"{d[k]:.{digits}f}" for k in ("min", "p5", "median", "p95", "max"))
        + " |"
    )


def montecarlo_markdown(result: MonteCarloResult, figure: str | None = "montecarlo.png") -> str:
    """The summary as Markdown."""
    s, sm = result.spec, result.summary()
    lines = [
        f"**{result.n_runs} runs** of the paper's move in **{sm['seconds']:.1f} s** "
        f"({sm['runs_per_second']:.0f} runs/s; {s.horizon:g} s each, RK4 at {s.plant_rate / 1e3:g} kHz, "
        f"eq. (18) at 2 kHz, {'0.2 um encoders' if s.encoder.resolution else 'exact encoders'}"
        f"{f', read noise {s.encoder.noise_std * 1e6:g} um' if s.encoder.noise_std else ''}). "
        f"Plant {', '.join(PERTURBED_PARAMETERS)} each x (1 + U(-{s.spread:g}, {s.spread:g})); gains "
        f"wn ~ U({s.wn_hz[0]:g}, {s.wn_hz[1]:g}) Hz, zeta ~ U({s.zeta[0]:g}, {s.zeta[1]:g}), "
        f"Ki = {s.ki_ratio:g} Kd Kp; seed {s.seed}. Controller: {result.controller_label}.",
        "",
        "| quantity | min | p5 | median | p95 | max |",
        "| --- | --- | --- | --- | --- | --- |",
        _row("settling time X [ms]", sm["settling_time_x_ms"]),
        _row("settling time Y [ms]", sm["settling_time_y_ms"]),
        _row("end-point accuracy X [um]", sm["accuracy_x_um"], 3),
        _row("end-point accuracy Y [um]", sm["accuracy_y_um"], 3),
        _row("peak force [N]", sm["peak_force_N"]),
        "",
        f"Settled within the record: X {100 * sm['settled_fraction_x']:.2f} %, Y {100 * sm['settled_fraction_y']:.2f} %; "
        f"end-point error inside +-{PAPER_EXPERIMENT.accuracy_band * 1e6:g} um: X "
        f"{100 * sm['within_band_fraction_x']:.2f} %, Y {100 * sm['within_band_fraction_y']:.2f} %. "
        "A settling time of 0 means the error never left the band after the move ended.",
    ]
    if result.validation:
        worst = max(c.max_q_difference for c in result.validation)
        lines += [
            "",
            f"Validation: {len(result.validation)} runs re-simulated alone on the Pinocchio plant of their own "
            f"parameters; largest |q_batched - q_pinocchio| over the record: {worst:.2e} m.",
            "",
            "| run | max abs q difference [m] | settling X/Y batched [ms] | settling X/Y Pinocchio [ms] | accuracy X/Y batched [um] | accuracy X/Y Pinocchio [um] |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for c in result.validation:

            def ms(v):
                return "/".join("inf" if not math.isfinite(x) else f"{1e3 * x:.3f}" for x in v)

            def um(v):
                return "/".join(f"{1e6 * x:.4f}" for x in v)

            lines.append(
                f"| {c.run} | {c.max_q_difference:.2e} | {ms(c.settling_time_batch)} | "
                f"{ms(c.settling_time_pinocchio)} | {um(c.accuracy_batch)} | {um(c.accuracy_pinocchio)} |"
            )
    if figure:
        lines += ["", f"![Monte-Carlo distributions]({figure})"]
    return "\n".join(lines) + "\n"


def write_montecarlo_report(result: MonteCarloResult, folder, include_runs: bool = True) -> dict[str, Path]:
    """Write ``montecarlo.png``, ``montecarlo.json`` and ``montecarlo.md`` into ``folder``.

    ``include_runs=False`` leaves the per-run arrays out of the JSON (about 200 bytes per run).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    png = _montecarlo_figure(result, folder / "montecarlo.png")
    js = folder / "montecarlo.json"
    js.write_text(
        json.dumps(json_safe(montecarlo_dict(result, include_runs)), indent=1, allow_nan=False) + "\n",
        encoding="utf-8",
    )
    md = folder / "montecarlo.md"
    md.write_text("# Monte-Carlo robustness study\n\n" + montecarlo_markdown(result), encoding="utf-8")
    return {"figure": png, "json": js, "markdown": md}
