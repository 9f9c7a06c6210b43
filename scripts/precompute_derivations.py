"""Rewrite the derivations shipped with the package (ppm_pin/paper/symbolic/precomputed).

Runs the main job (``ppm-pin reproduce``) with an empty disk cache and keeps every entry it wrote, so
that a user's first run costs what a later one does. For developers, after a change to
``ppm_pin/paper/symbolic`` (``tests/test_symbolic_cache.py`` fails while the shipped entries are stale)::

    python scripts/precompute_derivations.py
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

from ppm_pin.cli import main
from ppm_pin.paper.symbolic import cache


def write_precomputed(directory: Path = cache.PRECOMPUTED) -> list[Path]:
    """The main job's entries, written into ``directory`` (its old entries removed); the files written."""
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[cache.CACHE_DIR_ENV] = str(Path(tmp) / "cache")
        os.environ.pop(cache.CACHE_SWITCH_ENV, None)
        cache.clear_memory()
        if main(["reproduce", "-q", "--output", str(Path(tmp) / "report")]) != 0:
            raise SystemExit("ppm-pin reproduce failed; nothing written")
        entries = sorted((Path(tmp) / "cache").glob("*/*.json"))
        directory.mkdir(parents=True, exist_ok=True)
        for old in directory.glob("*.json"):
            old.unlink()
        written = []
        for entry in entries:
            shutil.copyfile(entry, directory / entry.name)
            written.append(directory / entry.name)
    return written


if __name__ == "__main__":
    for path in write_precomputed(Path(sys.argv[1]) if len(sys.argv) > 1 else cache.PRECOMPUTED):
        print(path)
