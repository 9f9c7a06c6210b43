"""On-disk cache of the derived closed forms, so a new process does not re-derive them with sympy.

Deriving the Lagrangian model, rewriting it into the evaluation form and differentiating it
takes seconds of sympy work in every process that builds a closed-form model (``validate``,
``simulate``, ``symbolic``, a notebook). :func:`_disk_cached` stores each result in a user
cache directory (``platformdirs.user_cache_dir("ppm_pin")``; ``PPM_PIN_CACHE_DIR`` overrides
it, ``PPM_PIN_CACHE=off`` disables the cache) as one JSON file per result:

.. code-block:: text

    {"format": 2, "key": {...}, "sha256": "<of the payload text>", "payload": "<JSON text>"}

**Key.** The function's name and arguments (a :class:`~ppm_pin.Parameters` by its field
values), the package version, the sympy and Python versions, and a hash of the source
of every module the derivation runs (the whole :mod:`ppm_pin.paper.symbolic` package and the
entry names of :mod:`ppm_pin.paper.models.closed_form`): editing the derivation invalidates it.
Entries live in a folder named after that source hash, so one file per result is kept
per version of the code.

**Never trusted.** An entry is used only if it parses, its checksum matches its payload and
its stored key equals the expected key; otherwise it is reported (``logging``, warning) and
rebuilt. Writes go to a temporary file renamed into place (atomic), so concurrent processes
never see half a file. A directory that cannot be written makes the cache a no-op, not an error.

**Shipped with the package.** The derivations the main job needs at the Table I parameters
(``ppm-pin reproduce``: the paper's and the derived closed forms, their evaluation forms, kernel
sources and layouts) come precomputed in ``ppm_pin/paper/symbolic/precomputed/`` (written by
``python scripts/precompute_derivations.py``; a test fails when their source hash is not the code's), so
a first run costs what later runs cost. They are read when the user cache misses and copied into
it; their key is compared without the sympy and Python versions (the payload is expression
text and generated source, valid whatever sympy reads it). ``PPM_PIN_CACHE=off`` skips them too.

**What is stored.** sympy expressions as ``sympy.srepr`` text, re-read by evaluating that
text with only sympy's expression classes and constants in scope (no builtins, no parsers), plus strings, numbers, tuples, dicts,
matrices, the :class:`~ppm_pin.paper.symbolic.paper.Term` and
:class:`~ppm_pin.paper.symbolic._forms.EvaluationForm` records, and generated kernel source
(Python text the package itself produced). As with Python's own ``__pycache__``, the cache
folder must not be writable by others.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import os
import platform
import tempfile
from collections.abc import Callable
from pathlib import Path

import sympy as sp

from ..._cache_dir import CACHE_DIR_ENV, CACHE_SWITCH_ENV, cache_dir

__all__ = ["cache_dir", "source_hash", "clear_memory", "CACHE_DIR_ENV", "CACHE_SWITCH_ENV"]

log = logging.getLogger(__name__)

_FORMAT = 2
_KEEP_VERSIONS = 8  # source-hash folders kept (other worktrees / versions); older ones are removed
_KEEP_FILES = 256  # entries kept per folder (one per parameter set for the kernels); oldest removed
_PACKAGE = Path(__file__).resolve().parent.parent
PRECOMPUTED = Path(__file__).resolve().parent / "precomputed"
"""The folder of the entries shipped with the package (see the module docstring)."""
_VERSION_FIELDS = ("sympy", "python")  # not compared for a shipped entry


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """sha256 of the derivation's source files (the symbolic package and the closed forms' entry names)."""
    h = hashlib.sha256()
    files = sorted((_PACKAGE / "symbolic").glob("*.py")) + [_PACKAGE / "models" / "closed_form.py"]
    for path in files:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _key(name: str, args: tuple) -> dict:
    from ... import __version__

    return {
        "function": name,
        "args": [_describe(a) for a in args],
        "package": __version__,
        "sympy": sp.__version__,
        "python": platform.python_version(),
        "sources": source_hash(),
    }


def _describe(arg) -> object:
    """A JSON-able, exact description of a cache-key argument."""
    from ..parameters import Parameters

    if isinstance(arg, Parameters):
        return {f.name: float(getattr(arg, f.name)).hex() for f in dataclasses.fields(arg)}
    if isinstance(arg, (str, int, bool)) or arg is None:
        return arg
    raise TypeError(f"cannot key the disk cache on {type(arg).__name__} {arg!r}")


# --- encoding --------------------------------------------------------------------------------------
def _records() -> dict[str, type]:
    from ._forms import EvaluationForm
    from .paper import Term

    return {"Term": Term, "EvaluationForm": EvaluationForm}


def _encode(obj):
    if isinstance(obj, sp.MatrixBase):
        return {"matrix": [[_encode(x) for x in obj.row(i)] for i in range(obj.rows)]}
    if isinstance(obj, sp.Basic):
        return {"sympy": sp.srepr(obj)}
    if isinstance(obj, bool) or obj is None or isinstance(obj, (int, float, str)):
        return obj
    if isinstance(obj, (list, tuple)):
        return {"tuple" if isinstance(obj, tuple) else "list": [_encode(x) for x in obj]}
    if isinstance(obj, dict):
        if not all(isinstance(k, str) for k in obj):
            raise TypeError("only dicts with string keys can be cached")
        return {"dict": [[k, _encode(v)] for k, v in obj.items()]}  # pairs: the order is kept
    for tag, cls in _records().items():
        if type(obj) is cls and dataclasses.is_dataclass(obj):  # the records are dataclasses
            return {
                "record": tag,
                "fields": {f.name: _encode(getattr(obj, f.name)) for f in dataclasses.fields(obj)},
            }
    raise TypeError(f"cannot cache a {type(obj).__name__}")


@functools.lru_cache(maxsize=1)
def _sympy_names() -> dict:
    """What ``srepr`` text may name: sympy's expression classes and constants, nothing else.

    Functions such as ``sympify`` (which parses strings) are left out, so an entry can only
    build expressions.
    """
    names = {}
    for k in dir(sp):
        v = getattr(sp, k)
        if k.startswith("_"):
            continue
        if (isinstance(v, type) and issubclass(v, sp.Basic)) or isinstance(v, sp.Basic):
            names[k] = v
    return names


def _decode(obj):
    if isinstance(obj, dict):
        if "sympy" in obj:
            return eval(obj["sympy"], {"__builtins__": {}}, _sympy_names())  # noqa: S307 - sympy names only
        if "matrix" in obj:
            return sp.Matrix([[_decode(x) for x in row] for row in obj["matrix"]])
        if "tuple" in obj:
            return tuple(_decode(x) for x in obj["tuple"])
        if "list" in obj:
            return [_decode(x) for x in obj["list"]]
        if "dict" in obj:
            return {k: _decode(v) for k, v in obj["dict"]}
        if "record" in obj:
            cls = _records()[obj["record"]]
            return cls(**{k: _decode(v) for k, v in obj["fields"].items()})
        raise ValueError(f"unknown cache record {sorted(obj)}")
    return obj


# --- files -----------------------------------------------------------------------------------------
def _path(root: Path, key: dict) -> Path:
    args = hashlib.sha256(json.dumps(key["args"], sort_keys=True).encode()).hexdigest()[:20]
    return root / f"{key['package']}-{key['sources'][:16]}" / f"{key['function']}-{args}.json"


def _load(path: Path, key: dict, ignore: tuple[str, ...] = ()):
    """The cached value, or raise ValueError saying why the entry cannot be trusted.

    ``ignore``: key fields not compared (a shipped entry's sympy and Python versions)."""
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"unreadable ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT or not isinstance(doc.get("payload"), str):
        raise ValueError("not a cache entry of this format")
    if hashlib.sha256(doc["payload"].encode()).hexdigest() != doc.get("sha256"):
        raise ValueError("checksum mismatch (corrupt)")
    stored = doc.get("key")
    if not isinstance(stored, dict) or {k: v for k, v in stored.items() if k not in ignore} != {
        k: v for k, v in key.items() if k not in ignore
    }:
        raise ValueError("stale: written for another key (version, sources or arguments)")
    try:
        return _decode(json.loads(doc["payload"]))
    except Exception as exc:  # a valid checksum over a payload we cannot read: never trust it
        raise ValueError(f"payload does not decode ({type(exc).__name__}: {exc})") from exc


def _store(path: Path, key: dict, value) -> None:
    try:
        payload = json.dumps(_encode(value), sort_keys=True)
    except TypeError as exc:  # pragma: no cover - a value type the cache does not know: skip, do not fail
        log.warning("ppm_pin cache: cannot store %s (%s)", key["function"], exc)
        return
    doc = {
        "format": _FORMAT,
        "key": key,
        "sha256": hashlib.sha256(payload.encode()).hexdigest(),
        "payload": payload,
    }
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w") as fh:
            json.dump(doc, fh)
        os.replace(tmp, path)
    except OSError as exc:
        log.warning("ppm_pin cache: cannot write %s (%s); continuing without the disk cache", path, exc)
        return
    _prune(path.parent.parent, keep=path.parent)


def _prune(root: Path, keep: Path) -> None:
    """Remove the oldest source-hash folders beyond ``_KEEP_VERSIONS``, oldest files beyond ``_KEEP_FILES``."""
    try:
        files = sorted(keep.glob("*.json"), key=lambda p: p.stat().st_mtime, reverse=True)
        for old_file in files[_KEEP_FILES:]:
            old_file.unlink()
        folders = sorted(
            (p for p in root.iterdir() if p.is_dir()), key=lambda p: p.stat().st_mtime, reverse=True
        )
        for old in folders[_KEEP_VERSIONS:]:
            if old != keep:
                for f in old.glob("*.json"):
                    f.unlink()
                old.rmdir()
    except OSError:  # another process pruning at the same time, or a file we do not own
        pass


_MEMORY: dict[tuple, object] = {}
_MISS = object()


def clear_memory() -> None:
    """Forget the in-process copies (the disk entries stay); for tests and long sessions."""
    _MEMORY.clear()


def _disk_cached(fn: Callable) -> Callable:
    """Cache ``fn(*args)`` in memory and on disk (see the module docstring). ``args`` must be keyable."""
    name = f"{fn.__module__.rsplit('.', 1)[-1]}.{fn.__qualname__}"

    @functools.wraps(fn)
    def wrapper(*args):
        mem = (name, args)
        if mem in _MEMORY:
            return _MEMORY[mem]
        root = cache_dir()
        value = _MISS
        if root is not None:
            key = _key(name, args)
            path = _path(root, key)
            if path.exists():
                try:
                    value = _load(path, key)
                    log.debug("ppm_pin cache: hit %s", path)
                except ValueError as why:
                    log.warning("ppm_pin cache: ignoring %s: %s; rebuilding it", path, why)
        if value is _MISS and root is not None:
            shipped = PRECOMPUTED / path.name
            if shipped.exists():
                try:
                    value = _load(shipped, key, ignore=_VERSION_FIELDS)
                    log.debug("ppm_pin cache: read the shipped entry %s", shipped)
                except ValueError as why:
                    log.debug("ppm_pin cache: ignored the shipped entry %s: %s", shipped, why)
                if value is not _MISS:
                    _store(path, key, value)
        if value is _MISS:
            value = fn(*args)
            if root is not None:
                _store(path, key, value)
                log.debug("ppm_pin cache: stored %s", path)
        _MEMORY[mem] = value
        return value

    wrapper.uncached = fn  # type: ignore[attr-defined]
    return wrapper
