"""Writers of a Monte-Carlo of a loaded mechanism (:class:`~ppm_pin.studies.montecarlo.ChainMonteCarloResult`).

``write_chain_montecarlo_report(result, out_dir)`` writes ``montecarlo.md`` (the spec, the
percentile table per coordinate and for the frame), ``montecarlo.png`` (histograms of the
end-point error and the settling time of every coordinate, and of the frame) and
``montecarlo.json`` (:meth:`~ppm_pin.studies.montecarlo.ChainMonteCarloResult.to_dict`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["chain_montecarlo_markdown", "write_chain_montecarlo_report"]


def _cell(p, scale: float = 1.0, digits: int = 3) -> str:
    if p is None:
        return "-"
    return " / ".join(f"{scale * p[k]:.{digits}g}" for k in ("p5", "median", "p95"))


def chain_montecarlo_markdown(result, figure: str | None = "montecarlo.png") -> str:
    s = result.summary()
    spec = result.spec
    lines = [
        f"# Monte-Carlo of {result.source}",
        "",
        f"- {s['n_runs']} runs ({s['failed']} failed), {s['seconds']:.1f} s on the {s['backend']} backend "
        f"({s['runs_per_second']:.3g} runs/s)"
        if s["runs_per_second"]
        else f"- {s['n_runs']} runs",
        f"- controller model: {result.controller_label}",
        f"- plants: every body's mass, centre of mass and inertia drawn physically consistently within "
        f"+-{100 * spec.spread:g} % (bodies: {', '.join(result.bodies)})",
        f"- gains per run: wn in {spec.wn_hz} Hz, zeta in {spec.zeta}, Ki/(Kd Kp) = {spec.ki_ratio:g}; "
        f"control at {spec.rate:g} Hz; seed {spec.seed}",
        "",
        "| coordinate | unit | end-point error p5 / median / p95 | settling time [ms] p5 / median / p95 | settled |",
        "|---|---|---|---|---|",
    ]
    for name, c in s["coordinates"].items():
        lines.append(
            f"| {name} | {c['unit']} | {_cell(c['end_point_error'])} | {_cell(c['settling_time_s'], 1e3)} | "
            f"{100 * c['settled_fraction']:.1f} % |"
        )
    if "frame" in s:
        f = s["frame"]
        lines.append(
            f"| frame {f['name']} | m | {_cell(f['end_point_error_m'])} | {_cell(f['settling_time_s'], 1e3)} | "
            f"{100 * f['settled_fraction']:.1f} % |"
        )
    if s.get("max_closure_gap") is not None:
        lines += ["", f"Largest loop-closure gap of any plant: {s['max_closure_gap']:.2e}."]
    failures = [f for f in result.failures if f]
    if failures:
        lines += ["", f"Failed runs: {len(failures)}; the first: {failures[0]}"]
    if figure:
        lines += ["", f"![distributions]({figure})"]
    return "\n".join(lines) + "\n"


def _chain_montecarlo_figure(result):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(result.coordinates) + ([f"frame {result.spec.frame}"] if result.spec.frame else [])
    fig, axes = plt.subplots(2, len(names), figsize=(3.4 * len(names), 5.6), squeeze=False)
    for j, name in enumerate(names):
        if j < len(result.coordinates):
            ep, ts = result.end_point_error[:, j], result.settling_time[:, j]
            unit = "m" if result.linear[j] else "rad"
        else:
            ep, ts, unit = result.frame_end_point_error, result.frame_settling_time, "m"
        for row, (values, label) in enumerate(
            ((ep, f"end-point error [{unit}]"), (1e3 * ts, "settling time [ms]"))
        ):
            ax = axes[row, j]
            finite = values[np.isfinite(values)]
            if finite.size:
                ax.hist(finite, bins=min(40, max(5, finite.size // 5)), color="C0", alpha=0.8)
            ax.set_xlabel(label)
            ax.set_title(name, fontsize=9)
            ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def write_chain_montecarlo_report(result, out_dir, include_runs: bool = True) -> dict[str, Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig = _chain_montecarlo_figure(result)
    png = out / "montecarlo.png"
    fig.savefig(png, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    md = out / "montecarlo.md"
    md.write_text(chain_montecarlo_markdown(result, png.name))
    js = out / "montecarlo.json"
    js.write_text(json.dumps(result.to_dict(per_run=include_runs), indent=1, default=float) + "\n")
    return {"figure": png, "markdown": md, "json": js}
