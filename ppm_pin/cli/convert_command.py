"""``ppm-pin convert FILE OUT``: read any robot file ``ppm_pin.load`` reads, write it as URDF+ or MJCF.

``FILE`` is read with the same options as every FILE command (``--actuated``, ``--floating-base``);
``OUT`` is written by :func:`ppm_pin.save` (format from its suffix, ``.urdf`` -> URDF+, ``.xml`` /
``.mjcf`` -> MJCF, or ``--format``). As every file the command line writes, ``OUT`` replaces an
existing file only when ppm-pin wrote it (its folder's manifest) or with ``--force``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import log
from .outputs import _OutputFile
from .robot_files import _add_load_options, _load_file

_CONVERT_FORMATS = ("urdf+", "mjcf")
"""Formats ``convert`` writes (:data:`ppm_pin.description.writers.WRITE_FORMATS`)."""


def add_convert(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "file",
        metavar="FILE",
        help="a robot file (URDF+, URDF + robot.yaml, onshape URDF, MJCF, SDFormat)",
    )
    p.add_argument("out", metavar="OUT", help="the file to write (.urdf: URDF+, .xml or .mjcf: MJCF)")
    p.add_argument(
        "--format",
        choices=_CONVERT_FORMATS,
        default=None,
        help="format of OUT (default: from its suffix)",
    )
    _add_load_options(p, "FILE")


def run_convert(args: argparse.Namespace) -> int:
    from ..description.writers import write_format
    from ..models.saving import save

    fmt = write_format(args.out, args.format)  # before loading: a bad suffix is said at once
    if not Path(args.file).exists():
        from .arguments import UsageError

        raise UsageError(f"FILE {args.file}: no such file")
    target = _OutputFile(args.out, "OUT", args.force)
    model = _load_file(args.file, args)
    with target.staged() as tmp:
        save(model, tmp, format=fmt)
    log.info("wrote %s (%s) from %s", target.path, fmt, args.file)
    return 0
