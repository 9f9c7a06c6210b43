"""Compiling generated or shipped sources into the cache and loading them (internal, shared).

One home for what the compiled routes have in common: the process-wide switch, finding the
system compiler, the Python and numpy header flags of a CPython extension, running the
compiler, installing the result into the cache directory of :mod:`ppm_pin._cache_dir`
(built in a temporary folder beside it, moved into place by an atomic rename, a checksum
sidecar written after it: concurrent processes never load half a file, and a file whose
bytes do not match its checksum is rebuilt), and loading a CPython extension module from a
path. Used by the closed-chain kernel (:mod:`ppm_pin.models.kernel`) and the compiled
closed forms (:mod:`ppm_pin.symbolic.compiled`).

**Switch.** ``PPM_PIN_KERNEL=0`` (or ``off``, ``no``, ``false``) turns every compiled route
off for the process (the Python/numpy paths answer); unset, ``1``, ``on``, ``yes``, ``true``
leave them on; any other value raises :class:`~ppm_pin.errors.ParameterError`.
"""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import ParameterError

__all__ = [
    "KERNEL_SWITCH_ENV",
    "enabled",
    "compiler",
    "compiler_version",
    "extension_flags",
    "run_compiler",
    "digest",
    "install_cached",
    "load_extension",
]

_log = logging.getLogger(__name__)

KERNEL_SWITCH_ENV = "PPM_PIN_KERNEL"
"""Environment variable; ``0`` (or ``off``, ``no``, ``false``) turns the compiled routes off."""

_SWITCH_OFF = ("0", "off", "no", "false")
_SWITCH_ON = ("", "1", "on", "yes", "true")
_COMPILERS = {"c": ("CC", "cc", "gcc", "clang"), "c++": ("CXX", "c++", "g++", "clang++")}


def enabled() -> bool:
    """False when ``PPM_PIN_KERNEL`` switches the compiled routes off; a value that is neither raises."""
    value = os.environ.get(KERNEL_SWITCH_ENV, "").strip().lower()
    if value in _SWITCH_OFF:
        return False
    if value not in _SWITCH_ON:
        raise ParameterError(
            f"{KERNEL_SWITCH_ENV}={os.environ[KERNEL_SWITCH_ENV]!r}: use one of {_SWITCH_OFF} to turn the "
            f"compiled kernel off, or one of {_SWITCH_ON[1:]} (or leave it unset) to use it"
        )
    return True


def compiler(language: str) -> str | None:
    """Path of the system compiler for ``language`` (``"c"``: ``$CC``, cc, gcc, clang;
    ``"c++"``: ``$CXX``, c++, g++, clang++), or None."""
    env, *names = _COMPILERS[language]
    for name in (os.environ.get(env), *names):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def compiler_version(cmd: str) -> str:
    """First line of ``cmd --version`` (part of every cache key)."""
    out = subprocess.run([cmd, "--version"], capture_output=True, text=True, timeout=60)
    return out.stdout.splitlines()[0] if out.stdout else cmd


def extension_flags() -> list[str]:
    """``-I`` flags for Python's headers (``sysconfig``) and numpy's C API, or [] when either is missing."""
    import sysconfig

    import numpy as np

    python_include = Path(sysconfig.get_paths().get("include", ""))
    numpy_include = Path(np.get_include())
    if (
        not (python_include / "Python.h").is_file()
        or not (numpy_include / "numpy" / "arrayobject.h").is_file()
    ):
        return []
    return [f"-I{python_include}", f"-I{numpy_include}"]


def run_compiler(command: list[str]) -> None:
    """Run ``command``; raise :class:`subprocess.CalledProcessError` (with stderr) when it fails."""
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        raise subprocess.CalledProcessError(proc.returncode, proc.args, proc.stdout, proc.stderr)


def digest(path: Path) -> str:
    """sha256 of the file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def install_cached(
    folder: Path, name: str, build: Callable[[Path], None], *, force: bool = False, what: str = ""
) -> Path:
    """``folder / name``, built by ``build(out_path)`` unless a copy whose checksum matches is there.

    ``build`` writes the file at the path it is given (inside a temporary folder under
    ``folder``); the result is renamed into place (atomic) and its checksum written to
    ``name + ".sha256"``. A cached file whose bytes do not match its checksum is rebuilt, with a
    warning naming ``what``. Whatever ``build`` raises propagates.
    """
    target = folder / name
    check = folder / f"{name}.sha256"
    if not force and target.is_file() and check.is_file():
        if check.read_text().strip() == digest(target):
            return target
        _log.warning("the cached %s %s does not match its checksum; rebuilding it", what or name, target)
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        out = Path(tmp) / name
        build(out)
        sha = digest(out)
        os.replace(out, target)  # atomic: another process never loads half a file
    check.write_text(sha + "\n")
    return target


def load_extension(module_name: str, path: Path):
    """The CPython extension module at ``path`` (its init function ``PyInit_<last part of
    module_name>``), or None when it does not load as one."""
    import importlib.machinery
    import importlib.util

    try:
        loader = importlib.machinery.ExtensionFileLoader(module_name, str(path))
        spec = importlib.util.spec_from_loader(module_name, loader)
        if spec is None:
            return None
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except ImportError:
        return None
    return module
