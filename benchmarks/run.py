"""Run the benchmark table: ``python benchmarks/run.py [options]`` is ``ppm-pin bench [options]``.

Examples::

    python benchmarks/run.py                       # full sizes, prints the Markdown table
    python benchmarks/run.py --quick               # a few seconds
    python benchmarks/run.py --markdown benchmarks/baseline.md --json benchmarks/baseline.json
"""

from __future__ import annotations

import sys

from ppm_pin.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
