"""Rows of the command line's start-up: wall time of a fresh ``python -m ppm_pin`` process.

Each round starts one process and waits for it (interpreter start, imports,
the command's own work, exit), so the row is what a user waits for at the
shell. Beside the two commands, the floor row times a process that only
imports what ``ppm-pin info`` cannot do without (numpy and Pinocchio; with the
compiled kernel the closed-chain engine needs no scipy for ``info``: its Python
path imports ``scipy.linalg`` at its first factorisation), measured in the same
run, so ``info`` minus the floor is the package's own share.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys

from .core import BenchContext, Case, Check, Prepared, Target

__all__ = ["startup_cases"]

_STARTUP_LIMIT_NS = 0.5e9
"""The start-up target of ``ppm-pin -h`` and ``ppm-pin info`` [ns] (0.5 s wall)."""

_FLOOR_IMPORTS = "import numpy, pinocchio"
"""What the floor row's process runs: the imports ``ppm-pin info`` needs whatever the package does."""

_COMMANDS = {
    "help": (["-m", "ppm_pin", "-h"], "reproduce"),
    "info": (["-m", "ppm_pin", "info"], "reduced mass matrix M_p(q) [kg]"),
    "floor": (["-c", f"{_FLOOR_IMPORTS}; print('imported')"], "imported"),
}

STARTUP_TARGET = Target(
    _STARTUP_LIMIT_NS,
    "< 0.5 s wall",
    "interpreter start and the imports of numpy and Pinocchio: compare the floor row",
)


def _run(argv: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env, timeout=120)


def _startup_case(ctx: BenchContext, which: str) -> Prepared:
    """A fresh process running ``which`` (``help``, ``info`` or ``floor``), checked by its output."""
    argv, expected = _COMMANDS[which]
    done = _run(argv)
    ok = done.returncode == 0 and expected in done.stdout
    check = Check(
        f"`python {' '.join(argv)}` exits 0 and prints {expected!r} (1 = it did not)", 0.0 if ok else 1.0, 0.0
    )

    def run():
        _run(argv)

    return Prepared(run, 1, 1, check, {"command": f"python {' '.join(argv)}"})


def startup_cases() -> list[Case]:
    """The rows ``startup_help``, ``startup_info`` (with the 0.5 s target) and ``startup_floor``."""
    labels = {
        "help": "start-up: `ppm-pin -h` in a fresh process",
        "info": "start-up: `ppm-pin info` in a fresh process",
        "floor": f"start-up floor: a process that runs `{_FLOOR_IMPORTS}`",
    }
    return [
        Case(
            f"startup_{which}",
            label,
            "run",
            functools.partial(_startup_case, which=which),
            heavy=True,
            target=None if which == "floor" else STARTUP_TARGET,
        )
        for which, label in labels.items()
    ]
