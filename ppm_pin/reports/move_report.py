"""Writers of a simulated move of a loaded mechanism (:class:`~ppm_pin.control.moves.MoveRun`).

``write_move_report(run, out_dir, ...)`` writes:

- ``move.md``: the mechanism, the controller model and how the gate cleared it, the move, the
  gains and settings, and the measures per coordinate and for the frame;
- ``move_tracking.png``: the tracking error of every coordinate over time (and the frame's
  distance from its desired path), the move's end and the settling bands marked;
- ``move.json``: settings, gains and :meth:`~ppm_pin.control.moves.MoveMetrics.to_dict`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["format_move_table", "write_move_report"]


def _unit(linear: bool) -> str:
    return "m" if linear else "rad"


def format_move_table(run) -> str:
    """The measures as a plain-text table (one row per coordinate, then the frame)."""
    m = run.metrics
    if m is None:
        return f"the run stopped early: {run.result.failure}"
    head = ("coordinate", "unit", "max |e|", "end-point |e|", "settling [ms]", "band", "peak force")
    rows = []
    for i, name in enumerate(m.coordinates):
        ts = m.settling_time[i]
        rows.append(
            (
                name,
                _unit(m.linear[i]),
                f"{m.max_tracking_error[i]:.3e}",
                f"{m.end_point_error[i]:.3e}",
                "not settled" if not np.isfinite(ts) else f"{1e3 * ts:.2f}",
                f"{m.bands[i]:.1e}",
                f"{m.peak_force[i]:.4g} {'N' if m.linear[i] else 'N m'}",
            )
        )
    if m.frame is not None:
        ts = m.frame_settling_time
        rows.append(
            (
                f"frame {m.frame}",
                "m",
                f"{m.frame_max_tracking_error:.3e}",
                f"{m.frame_end_point_error:.3e}",
                "not settled" if ts is None or not np.isfinite(ts) else f"{1e3 * ts:.2f}",
                f"{m.frame_band:.1e}",
                "",
            )
        )
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(head, widths))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    if m.max_closure_gap is not None:
        lines.append(f"largest loop-closure gap of the plant: {m.max_closure_gap:.2e}")
    return "\n".join(lines)


def _move_figure(run, chain=None):
    """Tracking error per coordinate (and the frame's distance) against time, one panel each kind."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, m = run.result, run.metrics
    panels = 2 if (m is not None and m.frame is not None and chain is not None) else 1
    fig, axes = plt.subplots(panels, 1, figsize=(7.5, 3.2 * panels), squeeze=False)
    ax = axes[0, 0]
    err = r.q[0] - r.q_des
    names = m.coordinates if m is not None else tuple(f"u{i}" for i in range(err.shape[1]))
    for i, name in enumerate(names):
        ax.plot(1e3 * r.t, err[:, i], label=name, lw=1.0)
    ax.axvline(1e3 * r.trajectory.duration, color="0.5", ls="--", lw=0.8, label="end of move")
    ax.set_xlabel("t [ms]")
    ax.set_ylabel("q - q_d [rad or m]")
    ax.set_title("tracking error of the independent coordinates")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if panels == 2:
        from ..models.frames import frame_positions

        ax = axes[1, 0]
        dist = np.linalg.norm(
            frame_positions(chain, r.q[0], m.frame) - frame_positions(chain, r.q_des, m.frame), axis=-1
        )
        ax.semilogy(1e3 * r.t, np.maximum(dist, 1e-12), lw=1.0, label=f"|p - p_d| of {m.frame}")
        ax.axhline(m.frame_band, color="C3", ls=":", lw=0.8, label="settling band")
        ax.axvline(1e3 * r.trajectory.duration, color="0.5", ls="--", lw=0.8)
        ax.set_xlabel("t [ms]")
        ax.set_ylabel("[m]")
        ax.set_title(f"frame {m.frame}: distance from its desired path")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig


def write_move_report(
    run, out_dir, *, chain=None, source: str = "", validation=None, command: str = ""
) -> dict[str, Path]:
    """Write ``move.md``, ``move_tracking.png`` and ``move.json`` into ``out_dir``; returns the paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig = _move_figure(run, chain)
    plot = out / "move_tracking.png"
    fig.savefig(plot, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    data = {
        "source": source,
        "command": command,
        "controller": run.controller_label,
        "completed": run.completed,
        "failure": run.result.failure or None,
        "settings": run.settings,
        "gains": run.gains.to_dict(),
        "validation_passed": None if validation is None else bool(validation.passed),
        "metrics": None if run.metrics is None else run.metrics.to_dict(),
    }
    js = out / "move.json"
    js.write_text(json.dumps(data, indent=2, default=float) + "\n")
    s = run.settings
    lines = [
        f"# Closed-loop move of {source or 'a mechanism'}",
        "",
        f"- controller model: {run.controller_label}"
        + ("" if validation is None else f" (validation {'passed' if validation.passed else 'FAILED'})"),
        f"- move: {s['start']} -> {s['goal']} in {1e3 * s['duration_s']:g} ms; {1e3 * s['horizon_s']:g} ms simulated",
        f"- control at {s['rate_hz']:g} Hz, RK4 plant at {s['plant_rate_hz']:g} Hz, actuation delay "
        f"{1e3 * s['delay_s']:g} ms, actuator lag {1e3 * s['actuator_time_constant_s']:g} ms",
        f"- force limits: {s['force_limit']}",
        f"- gains: Kp {run.gains.kp.tolist()} 1/s^2, Ki {run.gains.ki.tolist()} 1/s^3, Kd {run.gains.kd.tolist()} 1/s",
    ]
    if command:
        lines.append(f"- command: `{command}`")
    lines += ["", "```", format_move_table(run), "```", "", f"![tracking error]({plot.name})", ""]
    md = out / "move.md"
    md.write_text("\n".join(lines))
    return {"markdown": md, "json": js, "tracking": plot}
