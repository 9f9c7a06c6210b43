"""What the command line shows: logging on stderr, progress bars, tables and JSON on stdout.

Results go to stdout (text, or JSON with ``--json``); everything else (what
is being done, files written, warnings) goes through :mod:`logging` to
stderr, so ``--quiet``/``--verbose`` set one level for the CLI and the
library alike and stdout stays clean for a pipe.

**Progress bars** (``tqdm``) are drawn by :func:`_progress_bar` only, always on
stderr: off with ``--quiet``, off when stderr is not a terminal (a log file,
a pipe, CI) unless ``--progress`` asks for them, off with ``--no-progress``.
The library reports progress through a callback; :func:`_fraction_callback`
(a fraction done) and :func:`_step_callback` (texts ``"[i/n] what"``) turn a
bar into one.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import re
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence

__all__ = ["cli_logging", "fmt", "table"]

log = logging.getLogger("ppm_pin.cli")

_progress_choice: list[bool | None] = [None]  # None: bars when stderr is a terminal; set by cli_logging


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.levelno >= logging.WARNING:
            text = f"{record.levelname.lower()}: {text}"
        if record.exc_info and record.levelno <= logging.DEBUG:
            text += "\n" + self.formatException(record.exc_info)
        return text


@contextlib.contextmanager
def cli_logging(verbosity: int, progress: bool | None = None) -> Iterator[None]:
    """Send the ``ppm_pin`` log (and Python warnings, as one line each) to stderr at a level.

    ``verbosity``: -1 quiet (warnings and errors), 0 normal (info), >= 1 debug.
    ``progress``: progress bars on (``--progress``), off (``--no-progress``) or, with None,
    only when stderr is a terminal; ``--quiet`` turns them off in any case.
    Everything is restored afterwards, so ``main`` can be called again in the
    same process (tests).
    """
    saved_progress = _progress_choice[0]
    _progress_choice[0] = False if verbosity < 0 else progress
    level = logging.WARNING if verbosity < 0 else logging.INFO if verbosity == 0 else logging.DEBUG
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Formatter())
    logger = logging.getLogger("ppm_pin")
    saved = (logger.level, logger.propagate)
    logger.addHandler(handler)
    logger.setLevel(level)
    logger.propagate = False
    warn_log = logging.getLogger("ppm_pin.warnings")

    def show(message, category, filename, lineno, file=None, line=None):
        # one line, no source path: a warning is a message to the user here
        warn_log.warning("%s (%s)", message, category.__name__)

    with warnings.catch_warnings():
        warnings.showwarning = show
        try:
            yield
        finally:
            _progress_choice[0] = saved_progress
            logger.removeHandler(handler)
            logger.setLevel(saved[0])
            logger.propagate = saved[1]


def _progress_enabled(quiet: bool = False) -> bool:
    """Whether a progress bar is drawn now (see the module docstring)."""
    if quiet:
        return False
    choice = _progress_choice[0]
    if choice is not None:
        return choice
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        return False


def _progress_bar(label: str, total: float | None, unit: str = "it", quiet: bool = False):
    """A ``tqdm`` bar on stderr (drawn when :func:`_progress_enabled`); ``unit="%"`` for a fraction."""
    from tqdm import tqdm

    percent = {"bar_format": "{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining}"} if unit == "%" else {}
    return tqdm(
        **percent,
        total=total,
        desc=label,
        unit=unit,
        file=sys.stderr,
        disable=not _progress_enabled(quiet),
        leave=False,
        dynamic_ncols=True,
        mininterval=0.5,
    )


def _fraction_callback(bar) -> Callable[[float], None]:
    """A ``progress(fraction)`` callback that moves ``bar`` (total 100)."""

    def update(fraction: float) -> None:
        bar.update(max(0.0, 100.0 * float(fraction) - bar.n))

    return update


def _count_callback(bar) -> Callable[[int, int], None]:
    """A ``progress(done, total)`` callback that moves ``bar`` (total: the count)."""

    def update(done: int, total: int) -> None:
        bar.update(done - bar.n)

    return update


_STEP = re.compile(r"^\[(\d+)/(\d+)\]\s*")


def _step_callback(bar, log_text: Callable[[str], None] | None = None) -> Callable[[str], None]:
    """A ``progress(text)`` callback for texts ``"[i/n] what"``: step i of n on ``bar``, ``what`` beside it.

    A text without the ``[i/n]`` prefix counts as the next step. Every text also goes to
    ``log_text`` (e.g. the debug log), so ``--verbose`` keeps the record.
    """

    def step(text: str) -> None:
        match = _STEP.match(text)
        if match:
            bar.total = int(match.group(2))
            bar.n = int(match.group(1)) - 1
        else:
            bar.n += 1
        bar.set_postfix_str(_STEP.sub("", text)[:60], refresh=False)
        bar.refresh()
        if log_text is not None:
            log_text(text)

    return step


def fmt(value: float | None, digits: int, none: str = "-") -> str:
    """``value`` with ``digits`` decimals; ``none`` for None; ``not settled`` for infinity."""
    if value is None:
        return none
    if math.isinf(value):
        return "not settled"
    return f"{value:.{digits}f}"


def table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table, first column left-aligned, the others right-aligned."""
    cells = [list(header)] + [list(r) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]

    def line(r):
        return "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))
        ).rstrip()

    return "\n".join([line(cells[0]), line(["-" * w for w in widths])] + [line(r) for r in cells[1:]])


def _plain(x):
    """JSON-ready: numpy scalars and arrays to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if hasattr(x, "tolist"):
        return _plain(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    return str(x)


def _dump_json(data) -> str:
    """``data`` as indented, strict JSON (NaN and infinity become null)."""
    return json.dumps(_plain(data), indent=2, allow_nan=False)
