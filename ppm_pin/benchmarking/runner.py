"""Run the benchmark rows side by side: prepare and check every case, then time them round-robin.

:func:`run_benchmarks` returns a :class:`BenchResult`; nothing is printed or
written here (:mod:`ppm_pin.benchmarking.report` renders it, the CLI writes it).
"""

from __future__ import annotations

import dataclasses
import gc
import math
import traceback
from collections.abc import Callable, Sequence

from ..errors import UnknownNameError
from ..paper.parameters import Parameters
from .cases import default_cases
from .core import ANCHOR, BenchConfig, BenchContext, Case, Check, Prepared, Unavailable
from .timing import Timing, _machine_info, _now_ns, _summarize

__all__ = ["RowResult", "BenchResult", "run_benchmarks"]


@dataclasses.dataclass
class RowResult:
    """One row of the result.

    Attributes:
        key, label, unit: As in :class:`~ppm_pin.benchmarking.core.Case`.
        status: ``ok``, ``check failed``, ``not available`` or ``error``.
        reason: Why a row is not ``ok``.
        check: The correctness check (None when the case could not be prepared).
        timing: Time per unit (None unless ``ok``).
        per_evaluation_ns: Median time per dynamics evaluation [ns].
        ratio: ``per_evaluation_ns`` over the anchor's time per call.
        target_text, target_met: The speed target for the row and whether the median meets it.
        extra: Other measured numbers.
    """

    key: str
    label: str
    unit: str
    status: str
    reason: str = ""
    check: Check | None = None
    timing: Timing | None = None
    per_evaluation_ns: float | None = None
    ratio: float | None = None
    target_text: str = ""
    target_met: bool | None = None
    extra: dict = dataclasses.field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def to_dict(self) -> dict:
        out = {
            "key": self.key,
            "label": self.label,
            "unit": self.unit,
            "status": self.status,
            "reason": self.reason,
            "check": None
            if self.check is None
            else {
                "description": self.check.description,
                "error": self.check.error if math.isfinite(self.check.error) else None,
                "tolerance": self.check.tolerance,
                "passed": self.check.passed,
            },
            "time_per_unit_ns": None
            if self.timing is None
            else {
                "median": self.timing.median_ns,
                "min": self.timing.min_ns,
                "rounds": self.timing.rounds,
                "units_per_round": self.timing.units_per_round,
            },
            "time_per_evaluation_ns": self.per_evaluation_ns,
            "ratio_to_constraint_dynamics": self.ratio,
            "target": self.target_text or None,
            "target_met": self.target_met,
        }
        out.update(self.extra)
        return out


@dataclasses.dataclass
class BenchResult:
    """All rows, the configuration and the machine they ran on."""

    rows: list[RowResult]
    config: BenchConfig
    machine: dict
    machine_after: dict
    extra: dict = dataclasses.field(default_factory=dict)
    """Other sections, e.g. ``closed_form_detail`` from :mod:`~ppm_pin.benchmarking.closed_form_detail`."""

    @property
    def targets_judged(self) -> bool:
        """Whether the speed targets were judged (not for a quick run, see :class:`BenchConfig`)."""
        return bool(self.config.judge_targets)

    @property
    def all_checks_passed(self) -> bool:
        """No row failed its check or raised (rows that are not available do not count)."""
        return all(r.status in ("ok", "not available") for r in self.rows)

    def row(self, key: str) -> RowResult:
        for r in self.rows:
            if r.key == key:
                return r
        raise UnknownNameError(f"no benchmark row {key!r}; rows are {[r.key for r in self.rows]}")

    def to_dict(self) -> dict:
        return {
            "config": dataclasses.asdict(self.config),
            "machine": self.machine,
            "load_average_after": self.machine_after.get("load_average_1_5_15min"),
            "anchor": ANCHOR,
            "rows": [r.to_dict() for r in self.rows],
            "all_checks_passed": self.all_checks_passed,
            "targets_judged": self.targets_judged,
            **self.extra,
        }


def run_benchmarks(
    config: BenchConfig | None = None,
    cases: Sequence[Case] | None = None,
    params: Parameters | None = None,
    progress: Callable[[str], None] | None = None,
) -> BenchResult:
    """Prepare (and check) every case, then time the ones that passed, interleaved.

    Args:
        config: Sizes and rounds (default :class:`BenchConfig`).
        cases: Rows to run (default :func:`~ppm_pin.benchmarking.cases.default_cases`).
        params: Physical parameters (default Table I).
        progress: Called with a short text as the run goes, ``"[i/n] what"`` (step i of n: each
            case's check, then each timing round).
    """
    config = BenchConfig() if config is None else config
    cases = default_cases() if cases is None else list(cases)
    say = progress or (lambda text: None)
    machine = _machine_info()
    ctx = BenchContext(config, params)
    try:
        rows, prepared = _prepare_all(ctx, cases, say, config)
        _time_all(config, cases, rows, prepared, say)
    finally:
        ctx.close()
    _ratios_and_targets(cases, rows, judge=config.judge_targets)
    return BenchResult(list(rows.values()), config, machine, _machine_info())


def _steps(config, cases) -> int:
    """Steps of the progress texts: one check per case, the warm-up, then one per timing round."""
    rounds = max((config.heavy_rounds if c.heavy else config.rounds for c in cases), default=0)
    return len(cases) + 1 + rounds


def _prepare_all(ctx, cases, say, config):
    rows: dict[str, RowResult] = {}
    prepared: dict[str, Prepared] = {}
    n = _steps(config, cases)
    for k, case in enumerate(cases):
        say(f"[{k + 1}/{n}] check {case.label}")
        row = RowResult(case.key, case.label, case.unit, "ok")
        try:
            prep = case.prepare(ctx)
        except Unavailable as exc:
            row.status, row.reason = "not available", str(exc)
        except Exception as exc:  # a broken component is reported in its row, the others still run
            row.status = "error"
            row.reason = f"{type(exc).__name__}: {exc}"
            row.extra["traceback"] = traceback.format_exc(limit=6)
        else:
            row.check, row.extra = prep.check, dict(prep.extra)
            if prep.check.passed:
                prepared[case.key] = prep
            else:
                row.status = "check failed"
                row.reason = (
                    f"{prep.check.description}: {prep.check.error:.3g} > {prep.check.tolerance:.3g}; "
                    "not timed"
                )
        rows[case.key] = row
    return rows, prepared


def _time_all(config, cases, rows, prepared, say):
    """Round-robin: round r of every case before round r + 1 of any, so load bursts hit all alike."""
    times: dict[str, list[float]] = {k: [] for k in prepared}
    wanted = {c.key: (config.heavy_rounds if c.heavy else config.rounds) for c in cases if c.key in prepared}
    n, done = _steps(config, cases), len(cases)
    say(f"[{done + 1}/{n}] warm-up round")
    for prep in prepared.values():  # one untimed warm-up round each (caches, lazy imports)
        if prep.warm_up:
            prep.run()
    for r in range(max(wanted.values(), default=0)):
        say(f"[{done + 2 + r}/{n}] timing round {r + 1}/{max(wanted.values())}")
        for case in cases:
            key = case.key
            if key not in prepared or len(times[key]) >= wanted[key]:
                continue
            prep = prepared[key]
            gc.collect()
            gc.disable()  # a collection inside a round would land on whichever case is running
            try:
                t0 = _now_ns()
                prep.run()
                elapsed = _now_ns() - t0
            finally:
                gc.enable()
            times[key].append(elapsed / prep.units)
    for key, prep in prepared.items():
        row = rows[key]
        row.timing = _summarize(times[key], prep.units)
        row.per_evaluation_ns = row.timing.median_ns * prep.units / prep.evaluations


def _ratios_and_targets(cases, rows, judge: bool = True):
    for case in cases:
        row = rows[case.key]
        anchor = rows.get(case.anchor)
        base = anchor.timing.median_ns if anchor is not None and anchor.timing is not None else None
        if case.anchor != ANCHOR:
            row.extra["anchor"] = case.anchor
        if case.target is not None:
            row.target_text = case.target.text
        if row.timing is None:
            continue
        if base:
            row.ratio = row.per_evaluation_ns / base
        if "simulated_s" in row.extra:
            row.extra["real_time_factor"] = row.extra["simulated_s"] / (row.timing.median_ns * 1e-9)
        if not judge or case.target is None:
            continue
        if case.target.ratio_limit is not None:
            row.target_met = row.ratio is not None and row.ratio <= case.target.ratio_limit
            if not row.target_met and case.target.limited_by:
                row.extra["limited_by"] = case.target.limited_by
        else:
            row.target_met = row.timing.median_ns < case.target.limit_ns
            if not row.target_met and case.target.limited_by:
                row.extra["limited_by"] = case.target.limited_by
    # keep the case order
    ordered = [rows[c.key] for c in cases]
    rows.clear()
    rows.update({r.key: r for r in ordered})
