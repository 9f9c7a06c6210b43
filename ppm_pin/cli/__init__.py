"""Command-line interface: ``ppm-pin <command> ...`` (also ``python -m ppm_pin``).

The CLI is one of the few places with I/O; each command calls the library.
Tests call :func:`main` with an argument list and get the exit code back:

- 0: done; 1: the result is a failure (a model fails validation, a
  benchmark check fails, a run fails or its loop is unstable);
- 2: bad input (an argument, an output path, a typed library error), one line on stderr;
- 130: interrupted (Ctrl-C), one line on stderr;
- 141: stdout was closed by its reader (``ppm-pin info | head -1``), nothing on stderr.

A negative number is an option's value in any notation (``--qd 0.1 -1e-1``, ``-1E+3``, ``-.5``).

Each command has its own module, ``ppm_pin/cli/<name>_command.py``
(:mod:`ppm_pin.cli.commands` is the registry). Only the chosen command's module
is imported and its arguments built, and heavy modules are imported inside the
command, so ``ppm-pin -h`` and ``--version`` start fast.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence

from .arguments import Parser, UsageError, _logging_parent
from .commands import COMMANDS, _command_line, _parents_of, _shared_arguments

__all__ = ["UsageError", "get_argument_parser", "main"]

_EPILOG = (
    "Units: a flag's value is in SI units (m, s, N, kg) unless its name ends in its unit "
    "(--horizon-ms, --q-mm, --noise-um, --wn-hz). Exit codes: 0 done, 1 the result is a failure, "
    "2 bad input, 130 interrupted, 141 stdout closed by its reader. Negative numbers are values in any "
    "notation (--qd 0.1 -1e-1). Files that ppm-pin did not write are never overwritten without --force. "
    "Progress bars go to stderr, only when it is a terminal (--progress: always; --no-progress, --quiet: never)."
)


class _VersionAction(argparse.Action):
    """``--version``: the installed version, read only when asked for (importlib.metadata is slow)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        print(f"ppm-pin {__version__}")  # on stdout, as argparse's own version action
        parser.exit()


def get_argument_parser(commands: Iterable[str] | None = None) -> Parser:
    """The ``ppm-pin`` argument parser.

    Args:
        commands: Build the arguments of these commands only (default: all).
            The others are listed (``ppm-pin -h``) but take no arguments;
            :func:`main` builds just the one it runs, so that the library's
            defaults (and the heavy modules holding them) load only when needed.
    """
    wanted = None if commands is None else set(commands)
    quiet_verbose = _logging_parent()
    parser = Parser(
        prog="ppm-pin",
        description="Dynamics, validation and computed-torque control of the Cheung & Hung (2005) planar "
        "parallel manipulator, on Pinocchio.",
        epilog=_EPILOG,
        parents=[quiet_verbose],
    )
    parser.add_argument("--version", action=_VersionAction, help="show the version and exit")
    # not required: a missing command gets its own message (the commands, one line) from _no_command
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    parser.set_defaults(handler=_no_command)
    for command in COMMANDS:
        build = wanted is None or command.name in wanted
        p = sub.add_parser(
            command.name,
            help=command.help,
            description=command.description,
            epilog=_EPILOG,
            parents=[quiet_verbose, *(_parents_of(command) if build else [])],
        )
        if build:
            command.add_arguments(p)
            _shared_arguments(command, p)
        p.set_defaults(handler=command.run if build else command.run_later)
    return parser


def _no_command(args: argparse.Namespace) -> int:
    names = ", ".join(c.name for c in COMMANDS)
    raise UsageError(f"a command is required; allowed: {names} (see 'ppm-pin -h')")


def _command_of(argv: Sequence[str]) -> str | None:
    """The command named in ``argv`` (the top-level options take no values, so the first word)."""
    names = {c.name for c in COMMANDS}
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in names else None


def _ignore_further_interrupts() -> None:
    """After the first Ctrl-C, a second one must not turn the clean exit 130 into a traceback."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code (see the module docstring)."""
    from_shell = argv is None
    try:
        code = _run(list(sys.argv[1:] if argv is None else argv), from_shell)
        if from_shell:
            sys.stdout.flush()  # a reader that went away shows here, not as a traceback at exit
        return code
    except BrokenPipeError:  # ppm-pin info | head -1: stop quietly, as a process ended by SIGPIPE
        if from_shell:
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # for the flush at exit
        return 141


def _run(argv: list[str], from_shell: bool) -> int:
    from ..errors import PPMError
    from .terminal import cli_logging

    command = _command_of(argv)
    prog = "ppm-pin" if command is None else f"ppm-pin {command}"
    verbose = 0
    try:
        parser = get_argument_parser([] if command is None else [command])
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # -h and --version print and exit 0
            return exc.code if isinstance(exc.code, int) else 0
        args.command_line = _command_line(argv)
        verbose = -1 if getattr(args, "quiet", False) else int(getattr(args, "verbose", 0) or 0)
        with cli_logging(verbose, getattr(args, "progress", None)):
            return int(args.handler(args) or 0)
    except KeyboardInterrupt:
        if from_shell:  # the process ends now; a caller's own process keeps its Ctrl-C
            _ignore_further_interrupts()
        print(f"{prog}: interrupted", file=sys.stderr, flush=True)
        return 130
    except PPMError as exc:
        if verbose > 0:
            import traceback

            traceback.print_exc()
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.filename is None:
            raise
        if verbose > 0:
            import traceback

            traceback.print_exc()
        print(f"{prog}: error: cannot write {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
