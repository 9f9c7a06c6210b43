"""``ppm-pin urdf``: write the manipulator's URDF, with its ``<loop>`` closures, for Table I."""

from __future__ import annotations

import argparse

from .common import log
from .outputs import _OutputFile

URDF_FILE = "ppm.urdf"
"""Default file of ``ppm-pin urdf``, in the current folder."""


def add_urdf(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--output",
        "-o",
        metavar="PATH",
        default=URDF_FILE,
        help=f"file to write (default ./{URDF_FILE}, in the current folder)",
    )


def run_urdf(args: argparse.Namespace) -> int:
    target = _OutputFile(args.output, "--output", args.force)
    from ..paper.urdf import write_urdf

    with target.staged() as tmp:
        write_urdf(tmp)
    log.info("wrote %s", target.path)
    return 0
