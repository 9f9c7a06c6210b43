"""A user's dynamics model named on the command line: ``--model PATH.py:NAME`` or ``--model MODULE:NAME``.

``PATH.py`` is a Python file (imported under a private module name, so it needs no package);
``MODULE`` is an importable module (``mypkg.models``). ``NAME`` is an object of the common
model interface (:mod:`ppm_pin.models.interface`: ``dynamics``, ``mass_matrix``, ``bias``),
or a class or function that gives one when called without arguments. Importing the file
runs its code: name only files you trust, as with any Python script.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

from .arguments import UsageError

__all__ = ["is_model_spec", "load_user_model"]

_MODULE_PREFIX = "ppm_pin_user_model_"


def is_model_spec(text: str) -> bool:
    """Whether ``text`` names a user's model (``PATH.py:NAME`` or ``MODULE:NAME``)."""
    head, sep, tail = text.rpartition(":")
    return bool(sep and head and tail)


def _module(source: str, flag: str):
    if source.endswith(".py") or "/" in source or "\\" in source:
        path = Path(source)
        if not path.is_file():
            raise UsageError(f"{flag} {source}: no such Python file")
        name = _MODULE_PREFIX + str(abs(hash(str(path.resolve()))))
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise UsageError(f"{flag} {source}: not a Python file that can be imported")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[name]
            raise UsageError(f"{flag} {source}: importing it raised {type(exc).__name__}: {exc}") from exc
        return module
    try:
        return importlib.import_module(source)
    except ImportError as exc:
        raise UsageError(f"{flag} {source}: no importable module of that name ({exc})") from exc
    except Exception as exc:
        raise UsageError(f"{flag} {source}: importing it raised {type(exc).__name__}: {exc}") from exc


def load_user_model(spec: str, flag: str = "--model"):
    """The model ``spec`` names (see the module docstring); :class:`UsageError` if it cannot be had."""
    from ..models.interface import MODEL_METHODS

    source, _, attr = spec.rpartition(":")
    module = _module(source, flag)
    if not hasattr(module, attr):
        public = sorted(n for n in vars(module) if not n.startswith("_"))
        raise UsageError(f"{flag} {spec}: {source} has no {attr!r}; it defines {public}")
    obj = getattr(module, attr)
    is_model = not isinstance(obj, type) and all(callable(getattr(obj, n, None)) for n in MODEL_METHODS)
    if not is_model and callable(obj):  # a class or a factory function
        try:
            obj = obj()
        except Exception as exc:
            raise UsageError(f"{flag} {spec}: calling {attr}() raised {type(exc).__name__}: {exc}") from exc
    missing = [n for n in MODEL_METHODS if not callable(getattr(obj, n, None))]
    if missing:
        raise UsageError(
            f"{flag} {spec}: {attr} is not a dynamics model (it lacks {missing}); give an object with "
            "dynamics(q, qd), mass_matrix(q) and bias(q, qd) (ppm_pin.models.interface), or a function "
            "returning one"
        )
    return obj
