"""Benchmarks of dynamics queries, validation and simulation, measured side by side in one run.

- :mod:`.core`: the data model (configuration, seeded states, checks, rows, the shared context);
- :mod:`.cases`: the rows (:func:`default_cases`), one module per family (``*_cases.py``);
- :mod:`.closed_form_detail`: the closed forms' own detailed timing (``--closed-form-detail``);
- :mod:`.runner`: check everything, then time round-robin (:func:`run_benchmarks`);
- :mod:`.report`: Markdown table and JSON;
- :mod:`.timing`: ``perf_counter_ns`` summaries and the machine description.

``ppm-pin bench`` and ``python benchmarks/run.py`` call :func:`run_benchmarks`.
"""

from .cases import default_cases
from .core import ANCHOR, BenchConfig, Case, Check, Prepared, Target, Unavailable
from .report import to_json, to_markdown
from .runner import BenchResult, run_benchmarks

__all__ = [
    "run_benchmarks",
    "BenchConfig",
    "BenchResult",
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
