"""Timing primitives and machine description for the benchmark runner.

Times come from :func:`time.perf_counter_ns`. A case runs a whole batch of
calls per timing round; the runner interleaves the rounds of all cases
(round-robin), so a burst of load from other processes on a shared machine
hits every case alike and the ratios stay meaningful. Each case reports the
median and the minimum over its rounds.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import statistics
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

__all__ = ["Timing"]

_now_ns = time.perf_counter_ns


@dataclasses.dataclass(frozen=True)
class Timing:
    """Per-unit times of one case over its timing rounds.

    Attributes:
        median_ns: Median over rounds of (round time / units in the round) [ns].
        min_ns: Minimum over rounds [ns].
        rounds: Number of rounds.
        units_per_round: Calls (or states, or runs) timed in each round.
    """

    median_ns: float
    min_ns: float
    rounds: int
    units_per_round: int


def _summarize(per_unit_ns: list[float], units_per_round: int) -> Timing:
    """The :class:`Timing` of a list of per-unit round times [ns]."""
    return Timing(
        median_ns=float(statistics.median(per_unit_ns)),
        min_ns=float(min(per_unit_ns)),
        rounds=len(per_unit_ns),
        units_per_round=int(units_per_round),
    )


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        out = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def _machine_info() -> dict:
    """CPU model, core counts, load average, OS and the versions that matter."""
    usable: int | None  # None: the OS does not say
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = None
    return {
        "cpu": _cpu_model(),
        "logical_cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average_1_5_15min": load,
        "platform": platform.platform(),
        "python": sys.version.split()[0],
        "versions": {
            name: _version(dist)
            for name, dist in (
                ("numpy", "numpy"),
                ("scipy", "scipy"),
                ("pin", "pin"),
                ("mujoco", "mujoco"),
                ("sympy", "sympy"),
                ("ppm_pin", "ppm_pin"),
            )
        },
        "git_commit": _git_commit(),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
