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
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ppm_pin.cli import UsageError, get_argument_parser, main
from ppm_pin.cli.arguments import NUMBER, Parser

STARTUP_TIMEOUT = 180.0  # [s] for a `python -m ppm_pin info` subprocess on a loaded machine

# profiles: tests/conftest.py ("ci" by default; --hypothesis-profile=thorough for a long search)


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


# ------------------------------------------------------------------------------- drawn numbers

INTEGER_OPTIONS = [
    (path, action)
    for path, parser in _walk(PARSER)
    for action in parser._actions
    if action.option_strings and getattr(action.type, "__name__", "") == "integer"
]
FINITE_FORMATS = ["{!r}", "{:e}", "{:E}", "{:.3g}", "{:.12f}"]
SPECIAL_WORDS = ["nan", "-nan", "NaN", "inf", "-inf", "Infinity", "1e400", "-1e400"]
EXTREME_WORDS = [
    "1e300",
    "-1e300",
    "1.7976931348623157e308",
    "1e154",
    "-1e154",
    "1e-300",
    "-1e-300",
    "5e-324",
]
ZERO_WORDS = ["0", "-0", "-0.0", "0e0", "-0e-0"]
GARBAGE_WORDS = ["", " ", "abc", "1,5", "0x10", "1e", "1.2.3", "--", "-", "1__0", "\u221e", "1 2", "0.1mm"]


@st.composite
def number_words(draw) -> str:
    """What a user may type for a number: any notation, extreme, zero, non-finite or garbage."""
    kind = draw(st.sampled_from(["finite", "small", "extreme", "zero", "special", "garbage", "integer"]))
    if kind == "finite":
        value = draw(st.floats(-1e6, 1e6, allow_nan=False))
        return draw(st.sampled_from(FINITE_FORMATS)).format(value)
    if kind == "small":
        return draw(st.sampled_from(FINITE_FORMATS)).format(draw(st.floats(-2.0, 2.0)))
    if kind == "integer":
        return str(draw(st.integers(-(10**20), 10**20)))
    return draw(
        st.sampled_from(
            {
                "extreme": EXTREME_WORDS,
                "zero": ZERO_WORDS,
                "special": SPECIAL_WORDS,
                "garbage": GARBAGE_WORDS,
            }[kind]
        )
    )


def _is_refused_by_name(exc: UsageError, action) -> bool:
    text = str(exc)
    return "\n" not in text and f"argument {'/'.join(action.option_strings)}: " in text


@given(
    item=st.sampled_from(NUMBER_OPTIONS + INTEGER_OPTIONS),
    words=st.lists(number_words(), min_size=1, max_size=3),
    short=st.booleans(),
)
def test_a_number_option_reads_a_finite_value_or_refuses_it_by_name(item, words, short):
    """Parsing alone, every number option of every command: finite values or one line naming it."""
    path, action = item
    n = _count(action)
    values = (words * n)[: n - 1 if short and n > 1 else n]
    try:
        parsed = getattr(_parse(path, [action.option_strings[0], *values]), action.dest)
    except UsageError as exc:
        assert _is_refused_by_name(exc, action), str(exc)
        return
    assert len(values) == n, f"{values} accepted for {n} values"
    parsed = parsed if isinstance(parsed, list) else [parsed]
    assert len(parsed) == n and all(math.isfinite(v) for v in parsed), parsed
    assert parsed == [action.type(v) for v in values]


FAST_RUNS = {
    "info": [],
    "simulate": ["--horizon-ms", "100"],
    "validate": ["--n-states", "8", "--model", "derived"],
}
"""Commands run whole under drawn options (the others take seconds per run and are checked by parsing)."""
RUN_LENGTH_OPTIONS = {"--horizon-ms", "--duration-ms", "--n-states"}
"""Options that set how long a run takes (drawn magnitudes would take minutes), left to the parse test."""
RUN_OPTIONS = [
    (path, action)
    for path, action in NUMBER_OPTIONS + INTEGER_OPTIONS
    if path[0] in FAST_RUNS and not RUN_LENGTH_OPTIONS & set(action.option_strings)
]
NAN = re.compile(r"\bnan\b", re.IGNORECASE)
INF = re.compile(r"\binf\b", re.IGNORECASE)


@st.composite
def drawn_runs(draw):
    """``(argv, names)``: a fast command with up to three number options given drawn words.

    ``names``: the option strings given, and a surplus word when one was given (a surplus value
    is read as the next argument: the robot FILE, which the error then names).
    """
    command = draw(st.sampled_from(sorted(FAST_RUNS)))
    options = [(p, a) for p, a in RUN_OPTIONS if p[0] == command]
    chosen = draw(st.lists(st.sampled_from(options), min_size=1, max_size=3, unique_by=_option_id))
    argv = [command, *FAST_RUNS[command]]
    names = {w for w in argv if w.startswith("--")}  # the run's own options may be the ones at fault
    for _, action in chosen:
        n = _count(action) + draw(st.sampled_from([0, 0, 0, 0, -1, 1]))
        words = draw(st.lists(number_words(), min_size=max(1, n), max_size=max(1, n)))
        argv += [action.option_strings[0], *words]
        names |= set(action.option_strings)
        if n > _count(action):  # a surplus word is the robot FILE, or a second one is unrecognised
            names |= {f"'{words[-1]}'", "robot file", f"unrecognized arguments: {words[-1]}"}
    return argv, names


@settings(max_examples=max(1, 3 * settings.default.max_examples))
@given(run=drawn_runs())
def test_a_run_under_drawn_numbers_ends_well_or_names_the_option(run, capsys):
    """``main(argv)``: 0 (or 1, a run that fails) with finite output, or 2 with one line naming an option."""
    argv, names = run
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out
    assert not NAN.search(out), out
    assert code in (0, 1, 2), (code, err)
    if code == 0:
        assert not INF.search(out), out
    if code == 2:  # the error is the last line, and the only one (log lines of the run may precede it)
        lines = err.strip().splitlines()
        assert len([x for x in lines if ": error: " in x]) == 1 and ": error: " in lines[-1], err
        message = lines[-1].split(": error: ", 1)[1]
        assert any(name in message for name in names), (names, message)


# ------------------------------------------------------------------------------ named extremes


def _example_file() -> str:
    import ppm_pin

    return str(ppm_pin.example_file())


EXTREME_CASES = {
    # found by the drawn runs above; each ended in a message without the option or a hang before
    "info --qd 1e200 (qd^2 overflows)": (["info", "--qd", "1e200", "1"], "--qd 1e+200 1: "),
    "simulate --wn-hz 1e300 (Kp overflows)": (["simulate", "--wn-hz", "1e300"], "--wn-hz 1e+300 "),
    "simulate --zeta 1e300 (unstable)": (["simulate", "--zeta", "1e300"], "--zeta 1e+300 "),
    "simulate --delay-ms 1e6 (a 2e6-row stability matrix)": (
        ["simulate", "--delay-ms", "1e6"],
        "--delay-ms 1e+06: allowed: < 200 ms",
    ),
    "validate --v-max 1e300 (the reference overflows)": (
        ["validate", "--model", "derived", "--n-states", "8", "--v-max", "1e300"],
        "--v-max 1e+300 m/s",
    ),
    "validate --v-max 0": (
        ["validate", "--v-max", "0"],
        "argument --v-max: got 0; allowed: a finite number > 0",
    ),
    "validate --a-max -1": (
        ["validate", "--a-max", "-1"],
        "argument --a-max: got -1; allowed: a finite number > 0",
    ),
    "simulate --mass-scale 5e-324 (a mass underflows to 0)": (
        ["simulate", "--mass-scale", "5e-324"],
        "--mass-scale 4.94066e-324: ",
    ),
    "simulate FILE --delay-ms 1e6": (
        ["simulate", "FILE", "--to", "base_l=0.3", "--delay-ms", "1e6"],
        "--delay-ms 1e+06: allowed: < 300 ms",
    ),
}


@pytest.mark.parametrize("case", EXTREME_CASES, ids=str)
def test_an_extreme_value_is_refused_naming_its_option(case, capsys):
    argv, fragment = EXTREME_CASES[case]
    argv = [_example_file() if a == "FILE" else a for a in argv]
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(lines) and ": error: " in lines[-1], lines
    assert fragment in lines[-1], lines[-1]
