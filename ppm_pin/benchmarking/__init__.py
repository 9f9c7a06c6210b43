"""Benchmarks of dynamics queries, validation and simulation, measured side by side in one run.

- :mod:`.cases`: the rows (what is timed, on which seeded states, and the check that must pass first);
- :mod:`.runner`: check everything, then time round-robin (:func:`run_benchmarks`);
- :mod:`.report`: Markdown table and JSON;
- :mod:`.timing`: ``perf_counter_ns`` summaries and the machine description.

``ppm-pin bench`` and ``python benchmarks/run.py`` call :func:`run_benchmarks`.
"""

from .cases import ANCHOR, BenchConfig, Case, Check, Prepared, Target, Unavailable, default_cases
from .report import to_json, to_markdown
from .runner import BenchResult, RowResult, run_benchmarks

__all__ = [
    "run_benchmarks",
    "BenchConfig",
    "BenchResult",
    "RowResult",
    "Case",
    "Check",
    "Prepared",
    "Target",
    "Unavailable",
    "default_cases",
    "to_markdown",
    "to_json",
    "ANCHOR",
]
