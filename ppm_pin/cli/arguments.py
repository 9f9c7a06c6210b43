"""Argument vocabulary shared by every ``ppm-pin`` command.

One rule for units: **a flag's value is in SI units (m, s, N, kg, rad) unless
the flag's name ends in its unit** (``--horizon-ms`` [ms], ``--q-mm`` [mm],
``--noise-um`` [um], ``--wn-hz`` [Hz]). Every help text states the unit in
brackets. One set of controller-model names
(:data:`ppm_pin.paper.control.study.MODEL_CHOICES`) for every command; the older
names ``paper`` and ``corrected`` are still accepted. Counts of sampled
states are ``--n-states`` everywhere.

Bad values are refused while the arguments are parsed (exit code 2, one line
naming the value and what is allowed), before any long work starts.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from typing import NoReturn

from ..errors import PPMError

__all__ = ["NUMBER", "Parser", "UsageError", "integer", "model_name", "real"]

_MODEL_ALIASES = {"paper": "paper-printed", "corrected": "paper-corrected"}
"""Older controller-model names (``ppm-pin validate --model paper``) and the name each now stands for."""


_DIGITS = r"\d(?:_?\d)*"
NUMBER = re.compile(
    rf"-(?:(?:(?:{_DIGITS})?\.{_DIGITS}|{_DIGITS}\.?)(?:e[+-]?{_DIGITS})?|inf|infinity|nan)\s*\Z",
    re.IGNORECASE,
)
"""A negative number in any notation Python's ``float`` reads (``-1``, ``-.5``, ``-1.``, ``-1e-1``,
``-1E+3``, ``-1_000``, ``-inf``, ``-nan``): an option's value, never an option name.

argparse's own test knows only ``-1`` and ``-.5`` and reads ``--qd 0.1 -1e-1`` as an unknown
option ``-1e-1``. ``-inf`` and ``-nan`` are read as values so that the option's type refuses them
by name (:func:`real`: "allowed: a finite number").
"""


class UsageError(PPMError, ValueError):
    """A command-line argument that is not allowed (exit code 2)."""


class Parser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose errors are one line, raised as :class:`UsageError`.

    ``main`` prints ``ppm-pin <command>: error: <message>`` and returns 2, so a
    test (or a script) calling ``main([...])`` gets the exit code back instead
    of a ``SystemExit``.

    A negative number in any notation (:data:`NUMBER`) is a value, as argparse reads ``-1``; no
    option of the CLI is spelled like a number (a test walks every parser to keep it so).
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NUMBER  # argparse's hook for "looks like a negative number"

    def _parse_optional(self, arg_string):
        # argparse first tries the word as an abbreviated or joined short option (-inf as -i nf,
        # were there a -i); a number is a value unless an option itself is spelled like a number.
        if (
            NUMBER.match(arg_string)
            and arg_string not in self._option_string_actions
            and not self._has_negative_number_optionals
        ):
            return None
        return super()._parse_optional(arg_string)

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} -h')")


def integer(minimum: int, what: str = "an integer") -> Callable[[str], int]:
    """An argparse type: an integer ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{text!r} is not an integer; allowed: {what} >= {minimum}"
            ) from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"got {value}; allowed: {what} >= {minimum}")
        return value

    parse.__name__ = "integer"
    return parse


def real(
    unit: str,
    minimum: float | None = None,
    *,
    strict: bool = False,
    maximum: float | None = None,
    maximum_strict: bool = False,
) -> Callable[[str], float]:
    """An argparse type: a finite number in ``[minimum, maximum]`` (``strict``: open at that end)."""
    low = "" if minimum is None else f"{'>' if strict else '>='} {minimum:g}"
    high = "" if maximum is None else f"{'<' if maximum_strict else '<='} {maximum:g}"
    unit_text = f" {unit}" if unit and unit != "-" else ""
    allowed = "a finite number" + "".join(f" {b}{unit_text}" for b in (low, high) if b)
    if low and high:
        allowed = f"a finite number {low} and {high}{unit_text}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; allowed: {allowed}") from None
        ok = math.isfinite(value)
        if ok and minimum is not None:
            ok = value > minimum if strict else value >= minimum
        if ok and maximum is not None:
            ok = value < maximum if maximum_strict else value <= maximum
        if not ok:
            raise argparse.ArgumentTypeError(f"got {text}; allowed: {allowed}")
        return value

    parse.__name__ = "number"
    return parse


def _add_n_states(
    p: argparse.ArgumentParser,
    default: int | None,
    what: str = "states per validation",
    *,
    shown: int | None = None,
    older: str | None = None,
) -> None:
    """``--n-states``, an integer >= 1: how many states a command samples (``what`` says for what).

    ``shown``: the default to print when ``default`` is None (the library's, chosen later);
    ``older``: an older spelling the command still takes.
    """
    names = ("--n-states",) if older is None else ("--n-states", older)
    note = "" if older is None else f"; {older} is the older spelling"
    p.add_argument(
        *names,
        dest="n_states",
        type=integer(1),
        default=default,
        help=f"{what} (default {default if shown is None else shown}){note}",
    )


def model_name(choices: Sequence[str]) -> Callable[[str], str]:
    """An argparse type: one of ``choices``, or an older name of :data:`_MODEL_ALIASES`."""

    def parse(text: str) -> str:
        name = _MODEL_ALIASES.get(text, text)
        if name not in choices:
            raise argparse.ArgumentTypeError(f"unknown model {text!r}; allowed: {', '.join(choices)}")
        return name

    parse.__name__ = "model"
    return parse


def _logging_parent() -> Parser:
    """``-q/--quiet``, ``-v/--verbose`` and ``--progress/--no-progress``, on the top level and every command."""
    p = Parser(add_help=False)
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="only warnings and errors on stderr; no progress bars",
    )
    g.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=argparse.SUPPRESS,
        help="more detail on stderr (the library's debug log)",
    )
    bars = p.add_mutually_exclusive_group()
    bars.add_argument(
        "--progress",
        dest="progress",
        action="store_true",
        default=argparse.SUPPRESS,
        help="progress bars on stderr even when it is not a terminal (default: only on a terminal)",
    )
    bars.add_argument(
        "--no-progress",
        dest="progress",
        action="store_false",
        default=argparse.SUPPRESS,
        help="no progress bars",
    )
    return p


def _seed_parent(what: str) -> Parser:
    """``--seed`` (an integer >= 0) of the random draws ``what``."""
    p = Parser(add_help=False)
    p.add_argument("--seed", type=integer(0), default=0, help=f"seed of {what}, an integer >= 0 (default 0)")
    return p


def _json_parent(what: str = "the results") -> Parser:
    """``--json [PATH]``: print ``what`` as JSON on stdout instead of text, or write it into PATH."""
    p = Parser(add_help=False)
    p.add_argument(
        "--json",
        nargs="?",
        const="-",
        default=None,
        metavar="PATH",
        help=f"print {what} as JSON on stdout instead of text; --json PATH writes the JSON into PATH "
        "(and keeps the text on stdout)",
    )
    return p


def force_parent() -> Parser:
    """``--force``: overwrite files that ppm-pin did not write (or that were changed since)."""
    p = Parser(add_help=False)
    p.add_argument(
        "--force",
        action="store_true",
        help="overwrite files of the same name that ppm-pin did not write, or that were edited since",
    )
    return p
