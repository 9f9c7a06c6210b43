"""Writing one text file from the library: typed errors, and no file replaced unless asked.

The command line keeps its own, stricter rule (a manifest of the files it
wrote, :mod:`ppm_pin.cli.outputs`); library functions that write a file the
caller names (``write_urdf``, the viewers' ``export_html``) use this one.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from .errors import ArgumentTypeError, OutputExistsError, OutputPathError

__all__ = ["output_path", "write_text_file"]


def output_path(path, example: str) -> Path:
    """``path`` checked as a file to write: a str/PathLike, not empty, not a directory, in a folder.

    Args:
        path: The file to write.
        example: A file name to suggest when ``path`` is a directory (e.g. ``scene.html``).

    Raises:
        ArgumentTypeError: ``path`` is not a ``str`` or ``os.PathLike``.
        OutputPathError: an empty path, a directory, or a folder that does not exist.
    """
    if isinstance(path, (bytes, bytearray)) or not isinstance(path, (str, os.PathLike)):
        raise ArgumentTypeError(f"path must be a file path (str or os.PathLike), got {path!r}")
    if str(path).strip() == "":
        raise OutputPathError(f"path must name a file, got the empty path {str(path)!r}")
    target = Path(path)
    if target.is_dir():
        raise OutputPathError(
            f"{str(target)!r} is a directory; give a file path such as {str(target / example)!r}"
        )
    folder = target.parent
    if not folder.is_dir():
        what = "is not a directory" if folder.exists() else "does not exist"
        raise OutputPathError(f"cannot write {str(target)!r}: its folder {str(folder)!r} {what}")
    return target


def write_text_file(path, text: str, *, overwrite: bool, example: str = "out.txt") -> Path:
    """Write ``text`` (UTF-8) to the file ``path`` and return it as a :class:`~pathlib.Path`.

    With ``overwrite=False`` the file is created exclusively (``open(..., "x")``),
    so an existing file is refused, also one that appears meanwhile; a write
    that fails half-way removes the file it created.

    Raises:
        ArgumentTypeError: ``path`` is not a ``str`` or ``os.PathLike``.
        OutputExistsError: ``path`` exists and ``overwrite`` is False.
        OutputPathError: an empty path, a directory, a missing folder, or a file that cannot be written.
    """
    target = output_path(path, example)
    try:
        f = open(target, "w" if overwrite else "x", encoding="utf-8")
    except FileExistsError:
        raise OutputExistsError(f"{str(target)!r} exists; pass overwrite=True to replace it") from None
    except OSError as exc:
        raise OutputPathError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from exc
    try:
        with f:
            f.write(text)
    except BaseException as exc:
        if not overwrite:
            with contextlib.suppress(OSError):
                target.unlink()
        if isinstance(exc, OSError):
            raise OutputPathError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from exc
        raise
    return target
