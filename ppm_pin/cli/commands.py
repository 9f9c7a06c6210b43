"""The ``ppm-pin`` commands: name, help and the options they share; each command's own module.

Every command ``NAME`` has its module, ``ppm_pin/cli/NAME_command.py``, holding its parser
setup ``add_NAME(parser)`` (the library's defaults imported there, so a default is never
retyped) and its ``run_NAME(args)``, which calls the library; heavy modules are imported inside
these functions, and every argument and output path is checked before any long work. What two
commands share lives in the shared modules beside them (``arguments``, ``robot_files``,
``file_moves``, ``closed_loop``, ``outputs``, ``terminal``, ``user_model``, ``common``), never in
a command's module. A command's module is imported only when that command is built or run,
so ``ppm-pin -h`` and ``ppm-pin info`` import no other command's code.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import shlex

from .arguments import Parser, _json_parent, _seed_parent, force_parent

__all__ = ["COMMANDS", "Command"]

# ------------------------------------------------------------------------------------------ registry


@dataclasses.dataclass(frozen=True)
class Command:
    """One ``ppm-pin`` command: its name, help and shared options; its arguments and what it runs
    are ``add_<name>`` and ``run_<name>`` of its own module (:attr:`module`), imported when asked for."""

    name: str
    help: str
    description: str
    output: tuple | None = None  # (default, help) of a folder --output/-o (default None: no folder), or None
    seed: str | None = None  # what --seed seeds, or None
    json: str | None = None  # what --json prints, or None
    force: bool = False

    @property
    def module(self) -> str:
        """The command's own module, ``ppm_pin.cli.<name>_command``."""
        return f"{__package__}.{self.name}_command"

    @property
    def add_arguments(self):
        """``add_<name>(parser)`` of the command's module: adds the command's arguments."""
        return getattr(importlib.import_module(self.module), f"add_{self.name}")

    @property
    def run(self):
        """``run_<name>(args)`` of the command's module: runs the command, returns the exit code."""
        return getattr(importlib.import_module(self.module), f"run_{self.name}")

    def run_later(self, args):
        """:attr:`run` of ``args``, the command's module imported only now (a command not built)."""
        return self.run(args)


COMMANDS = (
    Command(
        "info",
        "assembled state, G, M_p and actuator forces at the experiment's start",
        "Assemble the closed chain at the experiment's start point (eq. (2)) and print the tree configuration, "
        "G, the reduced mass matrix, the velocity terms and the actuator forces at an example state.",
        json="the state and the dynamics terms",
    ),
    Command(
        "urdf",
        "write the URDF (with loop closures) for Table I",
        "Write the manipulator's URDF, with its <loop> closures, for the Table I parameters.",
        force=True,
    ),
    Command(
        "convert",
        "write a robot file (any format FILE commands read) as URDF+ or MJCF",
        "Read FILE as every FILE command does and write the same mechanism to OUT: URDF+ (.urdf: <loop>, "
        "<coupling>, independent=) or MJCF (.xml, .mjcf: nested bodies, <equality>, <actuator>).",
        force=True,
    ),
    Command(
        "view",
        "show the mechanism in meshcat (local server on 127.0.0.1), animate moves, export HTML",
        "Show the mechanism in a meshcat viewer served on 127.0.0.1 until Ctrl-C, or write a self-contained "
        "HTML file with --export.",
        force=True,
    ),
    Command(
        "symbolic",
        "print the paper's printed model and the derived model; optionally emit C",
        "Print the closed forms of the printed model (eqs. (8)-(14)) and of the derived model, as text or "
        "LaTeX, and write the C sources of the derived model with --emit-c.",
        json="the LaTeX of each entry",
        force=True,
    ),
    Command(
        "bench",
        "benchmark dynamics queries, validation and simulation against pin.constraintDynamics (and MuJoCo)",
        "Check, then time side by side in one run: pin.constraintDynamics (the anchor), the Pinocchio "
        "reference model, the derived closed form (Python, vectorised, generated C), the validation harness, "
        "the paper-protocol closed loop, MuJoCo mj_forward. Exit code 1 if a check fails.",
        seed="the benchmark states",
        json="the benchmark result",
        force=True,
    ),
    Command(
        "montecarlo",
        "batched closed-loop runs of the paper's move over plant-parameter and gain uncertainty",
        "Simulate many runs of the paper's move at once (vectorised closed-form plant, one parameter set and "
        "one set of gains per run), re-simulate a sample on the Pinocchio plant, and write the distribution "
        "of settling time and end-point accuracy (PNG, JSON, Markdown).",
        output=("montecarlo", "output folder (default ./montecarlo); --output-dir is the older spelling"),
        seed="the parameter and gain draws",
        json="the distribution summary",
        force=True,
    ),
    Command(
        "validate",
        "validate a closed-form model against the Pinocchio reference; diagnose and report",
        "Compare a model's M and C with the Pinocchio reference over the actuator box, say what differs in "
        "the paper's terms (convention, dimensions, terms, corrections) and write Markdown, PNG and JSON "
        "reports with --output. Exit code 1 when the model fails.",
        output=(None, "write Markdown, PNG and JSON into DIR (with --reference: the entry map of M and C)"),
        seed="the sampled states",
        json="the verdict, the table and the findings",
        force=True,
    ),
    Command(
        "simulate",
        "one closed-loop run of eq. (18) on the Pinocchio plant (gains, model, non-idealities)",
        "Simulate the PID computed-torque loop (2 kHz, 0.2 um encoders) on the Pinocchio closed-chain plant "
        "and print Table II / III metrics; --output writes figures, Markdown and JSON. Exit code 1 when the "
        "run fails or the loop is unstable.",
        output=(None, "write figures, Markdown and JSON into DIR"),
        seed="the encoder read noise",
        json="the run's settings and metrics",
        force=True,
    ),
    Command(
        "reproduce",
        "the main job: validate the models, run the paper's experiment, write the report",
        "Validate the controller models with the harness, simulate the paper's Section V experiment with "
        "each (and the non-idealities and gains study), then write report.md, report.json and Figs. 6-14 "
        "into --output.",
        output=("experiment_report", "report folder (default ./experiment_report)"),
        json="the files written and the validation verdicts",
        force=True,
    ),
    Command(
        "identify",
        "search the paper's unreported choices (gains, sampling, delay, friction, sensing) for Table II",
        "Latin-hypercube search with local refinement on the batched closed-form plant for the "
        "configurations that reproduce Table II (settling 34.4 / 36.8 ms, accuracy 1.82 / 2.73 um); checks the "
        "best fits on the Pinocchio plant; writes identification.md, identification.json and figures.",
        output=("identification", "report folder (default ./identification)"),
        seed="every draw",
        json="the JSON report",
        force=True,
    ),
)
"""Every command, in the order ``ppm-pin -h`` lists them."""


def _shared_arguments(command: Command, p: argparse.ArgumentParser) -> None:
    """The options several commands share, spelled and checked the same everywhere."""
    if command.output is not None:
        default, text = command.output
        names = ("--output", "--output-dir", "-o") if command.name == "montecarlo" else ("--output", "-o")
        p.add_argument(*names, dest="output", metavar="DIR", default=default, help=text)


def _parents_of(command: Command) -> list[Parser]:
    out = []
    if command.seed is not None:
        out.append(_seed_parent(command.seed))
    if command.json is not None:
        out.append(_json_parent(command.json))
    if command.force:
        out.append(force_parent())
    return out


def _command_line(argv) -> str:
    """The command as typed (for reports)."""
    return " ".join(["ppm-pin", *(shlex.quote(a) for a in argv)])
