"""The cost of building ppm_pin from a clean source tree: wall time and each compiler's peak memory.

Builds a wheel (``pip wheel --no-deps``, with pip's build isolation: the build requirements of
pyproject.toml installed into a fresh environment, as on a user's machine) from a copy of the
source tree in a temporary folder, with a compiler launcher that records every compile's wall
time and peak resident memory, then installs that wheel into a fresh virtual environment. Prints
a Markdown table (``--json FILE`` also writes the figures). The targets of the build (issue
"built when the package is installed"): a clean build <= 90 s wall and <= 1.5 GB per compiler
process on a 2-core machine. Not a timed test: run it by hand on a quiet machine
(``python benchmarks/bench_build.py``); docs/benchmarks.md keeps the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WALL_TARGET_S = 90.0
MEMORY_TARGET_GB = 1.5

LAUNCHER = """#!{python}
# Compiler launcher: run the compile, append (output, wall s, peak RSS kB) to the log.
import resource, subprocess, sys, time
out = sys.argv[sys.argv.index("-o") + 1] if "-o" in sys.argv else "?"
start = time.perf_counter()
code = subprocess.call(sys.argv[1:])
wall = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
with open({log!r}, "a") as f:
    f.write(f"{{out}}\\t{{wall:.2f}}\\t{{peak}}\\n")
sys.exit(code)
"""


def _copy_tree(dst: Path) -> None:
    """The committed files of the source tree (git ls-files), or the tree without build products."""
    try:
        files = subprocess.run(
            ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
        ).stdout.split(b"\0")
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(ROOT, dst, ignore=shutil.ignore_patterns(".git", ".venv", "build", "dist", "site"))
        return
    for name in filter(None, files):
        src = ROOT / name.decode()
        if src.is_file():
            target = dst / name.decode()
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder (printed)")
    args = parser.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="ppm_pin_build_"))
    try:
        src, log = tmp / "src", tmp / "compiles.tsv"
        _copy_tree(src)
        launcher = tmp / "launcher.py"
        launcher.write_text(LAUNCHER.format(python=sys.executable, log=str(log)))
        launcher.chmod(0o755)
        env = dict(os.environ)
        env["CMAKE_ARGS"] = f"-DCMAKE_CXX_COMPILER_LAUNCHER={launcher} -DCMAKE_C_COMPILER_LAUNCHER={launcher}"
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp / "dist"), str(src)],
            env=env,
            check=True,
        )
        wheel_wall = time.perf_counter() - start
        wheel = next((tmp / "dist").glob("ppm_pin-*.whl"))
        subprocess.run([sys.executable, "-m", "venv", str(tmp / "venv")], check=True)
        start = time.perf_counter()
        subprocess.run([str(tmp / "venv" / "bin" / "pip"), "install", "-q", str(wheel)], check=True)
        install_wall = time.perf_counter() - start
        compiles = []
        for line in log.read_text().splitlines():
            out, wall, peak = line.split("\t")
            compiles.append({"object": Path(out).name, "wall_s": float(wall), "peak_gb": int(peak) / 2**20})
        compiles.sort(key=lambda c: -c["wall_s"])
        figures = {
            "wheel_wall_s": wheel_wall,
            "install_wheel_wall_s": install_wall,
            "compile_cpu_s": sum(c["wall_s"] for c in compiles),
            "peak_gb": max(c["peak_gb"] for c in compiles),
            "cpus": os.cpu_count(),
            "load_average_1_5_15min": list(os.getloadavg()),
            "compiles": compiles,
            "wheel_mb": wheel.stat().st_size / 2**20,
        }
        print("| what | measured | target |\n| --- | --- | --- |")
        print(
            f"| `pip wheel .` from a clean tree (build isolation) | {wheel_wall:.0f} s wall | <= {WALL_TARGET_S:.0f} s |"
        )
        print(f"| compiler processes, summed | {figures['compile_cpu_s']:.0f} s | |")
        print(f"| largest compiler peak memory | {figures['peak_gb']:.2f} GB | <= {MEMORY_TARGET_GB} GB |")
        print(f"| `pip install` of that wheel into a fresh venv | {install_wall:.0f} s wall | |")
        print(f"| wheel size | {figures['wheel_mb']:.2f} MB | |")
        print("\n| object | wall s | peak GB |\n| --- | --- | --- |")
        for c in compiles:
            print(f"| {c['object']} | {c['wall_s']:.1f} | {c['peak_gb']:.2f} |")
        print(f"\n{os.cpu_count()} CPUs, load average {os.getloadavg()}")
        if args.json:
            args.json.write_text(json.dumps(figures, indent=2) + "\n")
        return 0
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
