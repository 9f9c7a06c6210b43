"""Helpers every command uses: the CLI's logger, ``--json`` output, ``--quiet``."""

from __future__ import annotations

import logging
import sys

from .outputs import _OutputFile
from .terminal import _dump_json

__all__ = ["log"]

log = logging.getLogger("ppm_pin.cli")


def _is_quiet(args) -> bool:
    """Whether ``--quiet`` was given (no progress bars, only warnings and errors)."""
    return bool(getattr(args, "quiet", False))


def _emit_json(args, data) -> bool:
    """Print ``data`` as JSON on stdout for a bare ``--json``; True when it replaces the text output."""
    if args.json is None:
        return False
    text = _dump_json(data) + "\n"
    if args.json == "-":
        sys.stdout.write(text)
        return True
    return False


def _json_target(args) -> _OutputFile | None:
    """The ``--json PATH`` file, checked before the run (None for stdout or no ``--json``)."""
    if args.json in (None, "-"):
        return None
    return _OutputFile(args.json, "--json", args.force)


def _write_json_target(target: _OutputFile | None, data) -> None:
    """Write ``data`` as JSON into the ``--json PATH`` file (nothing when there is none)."""
    if target is not None:
        target.write_text(_dump_json(data) + "\n")
        log.info("wrote %s", target.path)


def _cleared_derived_model(params=None):
    """The derived closed form of ``params`` (default Table I), validated and cleared by the gate."""
    from ..paper.symbolic import derived_model
    from ..paper.validation import validate
    from ..validation import approve

    log.info("validating the controller model (derived closed form)")
    model = derived_model(params)
    return approve(model, validate(model))
