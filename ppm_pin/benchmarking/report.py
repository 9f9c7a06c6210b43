"""Markdown and JSON renderings of a :class:`~ppm_pin.benchmarking.runner.BenchResult`."""

from __future__ import annotations

import json
import math

from .._json import json_safe
from .runner import BenchResult, RowResult

__all__ = ["to_markdown", "to_json"]


def _format_time(ns: float | None) -> str:
    """``1234.5`` -> ``'1.23 us'``; picks ns, us, ms or s."""
    if ns is None or not math.isfinite(ns):
        return "-"
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("us", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.3g} {unit}"
    return f"{ns:.3g} ns"


def _ratio(r: RowResult) -> str:
    if r.ratio is None:
        return "-"
    return "1 (anchor)" if r.key == "constraint_dynamics" or r.extra.get("is_anchor") else f"{r.ratio:.3g}"


def _check(r: RowResult) -> str:
    if r.check is None:
        return "-"
    mark = "ok" if r.check.passed else "FAILED"
    return f"{mark} ({r.check.error:.1e} <= {r.check.tolerance:.0e})"


def _target(r: RowResult, judged: bool = True) -> str:
    if not r.target_text:
        return ""
    if not judged:
        return f"{r.target_text}: not judged (quick run)"
    if r.target_met is None:
        return f"{r.target_text}: not measured"
    return f"{r.target_text}: {'met' if r.target_met else 'MISSED'}"


def _note(r: RowResult) -> str:
    e = r.extra
    parts = []
    if "real_time_factor" in e:
        parts.append(f"{e['simulated_s']:g} s simulated, real-time factor {e['real_time_factor']:.3g}")
    if "acceleration_rel_error_median" in e:
        parts.append(
            f"accel. error vs reference: median {e['acceleration_rel_error_median']:.1e}, "
            f"max {e['acceleration_rel_error_max']:.1e} (MuJoCo {e['mujoco_version']})"
        )
    if "anchor" in e:
        parts.append(f"ratio to row {e['anchor']}")
    if "n_states" in e:
        parts.append(f"{e['n_states']} states")
    if "limited_by" in e:
        parts.append(f"limited by: {e['limited_by']}")
    return "; ".join(parts)


def to_markdown(result: BenchResult) -> str:
    """The table, the machine and the configuration, as Markdown."""
    m = result.machine
    v = m["versions"]
    c = result.config
    lines = [
        "| # | benchmark | median / unit | min / unit | per evaluation | ratio to constraintDynamics | check | target | notes |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, r in enumerate(result.rows, start=1):
        if r.ok:
            t = r.timing
            assert t is not None  # run_benchmarks times every row whose check passed (status ok)
            lines.append(
                f"| {i} | {r.label} | {_format_time(t.median_ns)} / {r.unit} | {_format_time(t.min_ns)} | "
                f"{_format_time(r.per_evaluation_ns)} | {_ratio(r)} | {_check(r)} | {_target(r, result.targets_judged)} | {_note(r)} |"
            )
        else:
            lines.append(
                f"| {i} | {r.label} | {r.status} | | | | {_check(r)} | {_target(r, result.targets_judged)} | {r.reason} |"
            )
    machine = (
        f"Machine: {m['cpu']}, {m['usable_cores']} usable of {m['logical_cores']} logical cores, "
        f"load average (1/5/15 min) {m['load_average_1_5_15min']} before and {result.machine_after.get('load_average_1_5_15min')} "
        f"after; {m['platform']}; Python {m['python']}, numpy {v['numpy']}, scipy {v['scipy']}, pin {v['pin']}, "
        f"mujoco {v['mujoco']}; ppm_pin {v['ppm_pin']} at commit {m['git_commit']}; {m['date_utc']}."
    )
    config = (
        f"Configuration: {c.n_states} seeded states (seed {c.seed}, |qd| <= {c.qd_max} m/s, |F| <= {c.force_max} N) "
        f"for the per-call rows, {c.n_vectorised} for the vectorised and batched rows ({c.batch_calls} back-to-back "
        f"calls per round), {c.n_harness} for the "
        f"harness; {c.rounds} interleaved timing rounds ({c.heavy_rounds} for simulations and the harness); "
        f"simulation horizon {c.horizon} s. Ratios divide the median time per dynamics evaluation by the "
        "median time of one `pin.constraintDynamics` call measured in the same run; a simulation's "
        "evaluations are its RK4 stages (4 per 20 kHz step)."
    )
    status = (
        "All checks passed." if result.all_checks_passed else "**Some checks FAILED or rows raised errors.**"
    )
    if not result.targets_judged:
        status += (
            " Speed targets not judged: a quick run's sizes (a few states and rounds, a short simulation) "
            "time start-up and caches, not the rates the targets are about; run without --quick to judge them."
        )
    text = "\n".join(lines) + "\n\n" + machine + "\n\n" + config + "\n\n" + status + "\n"
    detail = result.extra.get("closed_form_detail")
    if detail:
        text += (
            "\nClosed-form detail (`ppm_pin.benchmarking.closed_form_detail`, its own protocol: best of its rounds, "
            f"{detail['n']} states):\n\n| case | per state | x faster than ReferenceModel.dynamics |\n| --- | --- | --- |\n"
        )
        for name, ns in detail["per_state_ns"].items():
            text += f"| {name} | {_format_time(ns)} | {detail['speedup_vs_pinocchio'][name]:.3g} |\n"
    return text


def to_json(result: BenchResult) -> str:
    """The full result as JSON (times in ns)."""
    return json.dumps(json_safe(result.to_dict()), indent=2, allow_nan=False)
