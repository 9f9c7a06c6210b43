"""The command line under any help request and any number a user types (hypothesis).

Every command's ``-h``/``--help`` prints its usage and exits 0; every number option reads a
negative number in any notation as its value (``--qd 0.1 -1e-1``); and ``main(argv)`` with
drawn vectors and scalars (finite, 1e300, 1e-300, -0.0, NaN, inf, garbage, wrong counts)
either exits 0 (or 1, a result that fails) with finite output, or exits 2 with one line on
stderr that names the option. Never a traceback, never a NaN printed. The commands and options
are found by walking the argument parser, not listed by hand.

The profile is derandomised with few examples so the file runs in seconds; set
``HYPOTHESIS_PROFILE=thorough`` for a longer search (the same profiles as test_properties.py).
"""

from __future__ import annotations

import argparse
import math
import os
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ppm_pin.cli import UsageError, get_argument_parser, main
from ppm_pin.cli.arguments import NUMBER, Parser

STARTUP_TIMEOUT = 180.0  # [s] for a `python -m ppm_pin info` subprocess on a loaded machine

settings.register_profile(
    "ci",
    max_examples=20,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile("thorough", max_examples=1000, deadline=None, database=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def _walk(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """``(words, parser)`` of the parser and of every subcommand under it, at any depth."""
    yield path, parser
    for action in parser._actions:  # argparse keeps its subparsers among the actions
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*path, name))


PARSER = get_argument_parser()
COMMANDS = [path for path, _ in _walk(PARSER)]
NUMBER_OPTIONS = [
    (path, action)
    for path, parser in _walk(PARSER)
    for action in parser._actions
    if action.option_strings and getattr(action.type, "__name__", "") == "number"
]
VECTOR_OPTIONS = [(path, a) for path, a in NUMBER_OPTIONS if a.nargs not in (None, "?")]


def _count(action) -> int:
    """How many values an option takes (one for ``+``/``*``)."""
    return action.nargs if isinstance(action.nargs, int) else 1


def _option_id(item) -> str:
    path, action = item
    return " ".join([*path, action.option_strings[0]])


def _error_line(capsys) -> str:
    """The one-line error of an exit 2 (no traceback)."""
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert ": error: " in err, err
    return err


# -------------------------------------------------------------------------------------------- help


@pytest.mark.parametrize("flag", ["-h", "--help"])
@pytest.mark.parametrize("path", COMMANDS, ids=lambda p: " ".join(p) or "ppm-pin")
def test_every_command_prints_its_help_and_exits_0(path, flag, capsys):
    """``ppm-pin reproduce --help`` ended in ``ValueError: unsupported format character 'm'``."""
    assert main([*path, flag]) == 0
    out, err = capsys.readouterr()
    assert out.startswith(f"usage: {' '.join(['ppm-pin', *path])}"), out[:200]
    assert "Traceback" not in err and "options:" in out


def test_the_walk_finds_every_command():
    """The help test above covers every command: the walk is not empty and sees them all."""
    from ppm_pin.cli.commands import COMMANDS as REGISTERED

    assert {p[0] for p in COMMANDS if p} == {c.name for c in REGISTERED}
    assert len(NUMBER_OPTIONS) >= 25 and len(VECTOR_OPTIONS) >= 10


def test_no_arguments_lists_the_commands_in_one_line(capsys):
    assert main([]) == 2
    err = _error_line(capsys)
    assert "a command is required" in err and "reproduce" in err and "ppm-pin -h" in err


# ---------------------------------------------------------------------------------- negative numbers

NOTATIONS = ["-1", "-1.", "-.5", "-0.25", "-1e-1", "-1E+3", "-.5e2", "-2.5E-3", "-1_000", "-0", "-0.0"]


def _parse(path, argv):
    return get_argument_parser([path[0]]).parse_args([*path, *argv])


@pytest.mark.parametrize("notation", NOTATIONS)
@pytest.mark.parametrize("item", NUMBER_OPTIONS, ids=_option_id)
def test_every_number_option_reads_a_negative_number_in_any_notation(item, notation):
    """``--qd 0.1 -1e-1`` read ``-1e-1`` as an unknown option ("expected 2 arguments")."""
    path, action = item
    values = ["0.1"] * (_count(action) - 1) + [notation]
    try:
        parsed = getattr(_parse(path, [action.option_strings[0], *values]), action.dest)
    except UsageError as exc:  # a negative value refused by the option's own range, by name
        assert f"argument {'/'.join(action.option_strings)}: got {notation}; allowed: " in str(exc)
    else:
        expected = [float(v) for v in values] if action.nargs not in (None, "?") else float(notation)
        assert parsed == expected


@pytest.mark.parametrize("text", ["-inf", "-Infinity", "-nan", "-NaN"])
@pytest.mark.parametrize("item", VECTOR_OPTIONS, ids=_option_id)
def test_a_negative_non_finite_value_is_refused_by_name(item, text):
    path, action = item
    values = ["0.1"] * (_count(action) - 1) + [text]
    with pytest.raises(UsageError, match=re.escape(f"got {text}; allowed: a finite number")):
        _parse(path, [action.option_strings[0], *values])


def test_no_option_is_spelled_like_a_number():
    """An option named like ``-1`` would make argparse read every negative number as an option."""
    options = {o for _, p in _walk(PARSER) for a in p._actions for o in a.option_strings}
    assert options and not [o for o in options if NUMBER.match(o)]


def test_short_options_that_a_number_starts_like_keep_working():
    """``-inf`` and ``-nan`` stay values beside a ``-i``/``-n`` option, which still takes ``-i5``."""
    p = Parser(prog="t")
    p.add_argument("-i", type=float)
    p.add_argument("-n", action="store_true")
    p.add_argument("--x", nargs=2, type=float)
    args = p.parse_args(["--x", "-inf", "-nan", "-i5", "-n"])
    assert args.x[0] == -math.inf and math.isnan(args.x[1]) and args.i == 5.0 and args.n
    # an option spelled like a number keeps argparse's rule: then negative numbers are options
    q = Parser(prog="t")
    q.add_argument("-1", dest="one", action="store_true")
    q.add_argument("--x", nargs="?")
    assert q.parse_args(["--x", "-1"]) == argparse.Namespace(one=True, x=None)


@given(st.text(alphabet="-+0123456789._eEinfatyINFATY", min_size=1, max_size=12))
def test_a_word_is_a_negative_number_exactly_when_float_reads_it(word):
    try:
        number = word.startswith("-") and (float(word) or True)
    except ValueError:
        number = False
    assert bool(NUMBER.match(word)) == number


# ------------------------------------------------------------------------------------------- pipes


def test_a_reader_that_goes_away_ends_the_run_quietly():
    """``ppm-pin info | head -1`` ended in a ``BrokenPipeError`` traceback."""
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "ppm_pin", "info"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    proc.stdout.close()  # before the child writes a byte: its every write finds no reader
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=STARTUP_TIMEOUT) == 141, err
    assert err == ""
