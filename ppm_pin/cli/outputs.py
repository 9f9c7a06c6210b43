"""Where the command line writes, and how it avoids losing a user's file.

Every output is checked before any long work starts: an empty path, a file
where a folder is expected (or the reverse), a missing parent folder, or a
place that cannot be written is refused at once with :class:`UsageError`.

**A user's file is never overwritten silently.** Each folder the CLI writes
into gets a small manifest, ``.ppm-pin-manifest.json``, listing the files it
wrote there with their SHA-256. A file of the same name is overwritten only
when the manifest lists it with its current content (so a hand-edited
``ppm_dynamics.c`` is refused too), or with ``--force``. Results are first
written into a staging folder beside their destination and moved in at the
end; if a clash is found only then, the results are kept in a new folder and
the error names it.
"""

from __future__ import annotations

import contextlib
import datetime
import hashlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

from .arguments import UsageError

__all__: list[str] = []

_MANIFEST_NAME = ".ppm-pin-manifest.json"
"""The manifest the CLI keeps in each folder it writes into."""

_STAGING_PREFIX = ".ppm-pin-staging-"
_log = logging.getLogger(__name__)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _probe_writable(folder: Path, option: str, shown: str) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=_STAGING_PREFIX, dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"{option} {shown}: cannot write into {folder} ({exc.strerror})") from None


class _OutputFolder:
    """A folder the CLI writes results into (created with its parents if missing).

    Args:
        path: The folder.
        option: The option that named it (for messages), e.g. ``--output``.
        force: Overwrite clashing files that ppm-pin did not write.
        create: Create the folder (False: it must exist; used for a single file's parent).
    """

    def __init__(
        self, path, option: str, force: bool = False, *, create: bool = True, shown: str | None = None
    ) -> None:
        text = os.fspath(path)
        if text.strip() == "":
            raise UsageError(f"{option} {text!r}: allowed: a folder path (not empty)")
        self.path = Path(text)
        self.option = option
        self.force = force
        self.shown = text if shown is None else shown
        if self.path.exists() and not self.path.is_dir():
            raise UsageError(f"{option} {text}: is a file; allowed: a folder (existing or new)")
        if create:
            try:
                self.path.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise UsageError(f"{option} {text}: cannot create the folder ({exc.strerror})") from None
        _probe_writable(self.path, option, self.shown)
        self._manifest = self._read_manifest()

    @property
    def manifest_path(self) -> Path:
        return self.path / _MANIFEST_NAME

    def _read_manifest(self) -> dict[str, str]:
        try:
            data = json.loads(self.manifest_path.read_text(encoding="utf-8"))
            files = data["files"]
            if isinstance(files, dict) and all(isinstance(v, str) for v in files.values()):
                return dict(files)
        except FileNotFoundError:
            return {}
        except (OSError, ValueError, KeyError, TypeError):
            pass
        _log.warning(
            "%s is unreadable: no file in %s is taken as written by ppm-pin", self.manifest_path, self
        )
        return {}

    def __str__(self) -> str:
        return str(self.path)

    def owns(self, name: str) -> bool:
        """Whether ``name`` (relative to the folder) was written by ppm-pin and is unchanged since."""
        digest = self._manifest.get(name)
        target = self.path / name
        return digest is not None and target.is_file() and _sha256(target) == digest

    def clashes(self, names: Iterable[str]) -> list[str]:
        """Names that exist in the folder and may not be overwritten (empty with ``force``)."""
        out = []
        for name in names:
            target = self.path / name
            if target.is_dir() and not target.is_symlink():
                out.append(f"{name} (a folder)")
            elif (target.exists() or target.is_symlink()) and not self.force and not self.owns(name):
                out.append(name)
        return out

    def check(self, names: Iterable[str]) -> None:
        """Refuse (:class:`UsageError`) if any of ``names`` would overwrite a file ppm-pin did not write."""
        clash = self.clashes(names)
        if clash:
            raise UsageError(self._clash_message(clash))

    def _clash_message(self, clash: list[str]) -> str:
        if self.shown != str(self.path) and len(clash) == 1:  # a single file: its path says it all
            where = f"{self.option} {self.shown}: the file exists"
        else:
            names = ", ".join(clash[:5]) + (f" and {len(clash) - 5} more" if len(clash) > 5 else "")
            where = f"{self.option} {self.shown}: {names} {'exists' if len(clash) == 1 else 'exist'} there"
        return (
            f"{where} and ppm-pin did not write it (or it was edited since); allowed: another "
            f"{self.option}, or --force to overwrite"
        )

    @contextlib.contextmanager
    def staging(self) -> Iterator[Path]:
        """A temporary folder beside the results: write into it, then :meth:`commit` it."""
        stage = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=self.path))
        try:
            yield stage
        finally:
            if stage.exists():
                shutil.rmtree(stage, ignore_errors=True)

    def commit(self, stage: Path) -> list[Path]:
        """Move every file of ``stage`` into the folder, record them in the manifest; return their paths.

        A clash found only now (a name not checked before the run) keeps the
        results in a new folder ``ppm-pin-unsaved-<time>`` and raises.
        """
        names = sorted(str(p.relative_to(stage)) for p in stage.rglob("*") if p.is_file())
        clash = self.clashes(names)
        if clash:
            keep = self.path / f"ppm-pin-unsaved-{datetime.datetime.now():%Y%m%d-%H%M%S}"
            stage.rename(keep)
            raise UsageError(self._clash_message(clash) + f"; the results are in {keep}")
        written = []
        # what is on disk now: another writer into this folder (e.g. --markdown and --json of one
        # run) may have recorded its files since this one read the manifest
        self._manifest = self._read_manifest()
        for name in names:
            target = self.path / name
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / name, target)
            self._manifest[name] = _sha256(target)
            written.append(target)
        self._write_manifest()
        return written

    def _write_manifest(self) -> None:
        from .. import __version__

        data = {
            "written_by": f"ppm-pin {__version__}",
            "note": "files ppm-pin wrote here, with their SHA-256; others are never overwritten without --force",
            "files": dict(sorted(self._manifest.items())),
        }
        fd, tmp = tempfile.mkstemp(prefix=_STAGING_PREFIX, dir=self.path)
        umask = os.umask(0o022)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary file, not mkstemp's 0600
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(data, f, indent=1)
            f.write("\n")
        os.replace(tmp, self.manifest_path)

    def write_with(self, writer: Callable[[Path], object]):
        """Run ``writer(stage)`` on a staging folder, :meth:`commit` what it wrote, return its paths here.

        ``writer`` returns the paths it wrote (a path, or a list or dict of them), as the
        report writers do; they come back relocated into this folder.
        """
        with self.staging() as stage:
            paths = writer(stage)
            self.commit(stage)
        return self.relocate(stage, paths)

    def relocate(self, stage: Path, paths):
        """Map paths returned by a writer into ``stage`` to where :meth:`commit` put them."""
        if isinstance(paths, dict):
            return {k: self.relocate(stage, v) for k, v in paths.items()}
        if isinstance(paths, (list, tuple)):
            return [self.relocate(stage, v) for v in paths]
        return self.path / Path(paths).relative_to(stage)


class _OutputFile:
    """A single file the CLI writes (its folder must exist); checked like :class:`_OutputFolder`."""

    def __init__(self, path, option: str, force: bool = False) -> None:
        text = os.fspath(path)
        if text.strip() == "":
            raise UsageError(f"{option} {text!r}: allowed: a file path (not empty)")
        self.path = Path(text)
        self.option = option
        if self.path.is_dir() or text.endswith(("/", os.sep)):
            raise UsageError(f"{option} {text}: is a folder; allowed: a file path")
        parent = self.path.parent
        if not parent.exists():
            raise UsageError(
                f"{option} {text}: the folder {parent} does not exist; allowed: a file in an existing folder"
            )
        if not parent.is_dir():
            raise UsageError(
                f"{option} {text}: {parent} is not a folder; allowed: a file in an existing folder"
            )
        self.folder = _OutputFolder(parent, option, force, create=False, shown=text)
        self.folder.check([self.path.name])

    def write_text(self, text: str) -> Path:
        """Write ``text`` (UTF-8)."""
        with self.folder.staging() as stage:
            (stage / self.path.name).write_text(text, encoding="utf-8")
            self.folder.commit(stage)
        return self.path

    @contextlib.contextmanager
    def staged(self) -> Iterator[Path]:
        """A temporary path to write the file to; moved into place when the block ends without error."""
        with self.folder.staging() as stage:
            yield stage / self.path.name
            self.folder.commit(stage)
