"""Benchmarks kept by other parts of the project, run from the same command.

``benchmarks/bench_closed_form.py`` (the symbolic package's own detailed
timing of the closed forms: bare kernels, the printed model, best of N) offers
``run(n, repeat, ...) -> dict``; it lives in the source checkout, not in the
installed package, so it is loaded from its path.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from .cases import Unavailable

__all__ = ["CLOSED_FORM_SCRIPT", "closed_form_detail"]

CLOSED_FORM_SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_closed_form.py"
"""The symbolic package's benchmark script in the source checkout."""


def closed_form_detail(n: int = 100_000, repeat: int = 7) -> dict:
    """``bench_closed_form.run(n=n, repeat=repeat)``; raises :class:`Unavailable` outside a checkout."""
    if not CLOSED_FORM_SCRIPT.is_file():
        raise Unavailable(f"{CLOSED_FORM_SCRIPT} not found (run from a source checkout)")
    spec = importlib.util.spec_from_file_location("ppm_pin_bench_closed_form", CLOSED_FORM_SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "run"):
        raise Unavailable(f"{CLOSED_FORM_SCRIPT} has no run() function")
    return module.run(n=n, repeat=repeat)
