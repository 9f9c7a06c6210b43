"""A user's dynamics model named on the command line: ``--model PATH.py:NAME`` or ``--model MODULE:NAME``.

``PATH.py`` is a Python file (imported under a private module name, so it needs no package);
``MODULE`` is an importable module (``mypkg.models``). ``NAME`` is an object of the common
model interface (:mod:`ppm_pin.models.interface`: ``dynamics(q, v)``, ``mass_matrix(q)``,
``bias(q, v)``), or a class or function that gives one when called without arguments; or two
functions ``M(q)`` and ``bias(q, v)``, named ``PATH.py:M,bias`` (or one name holding the pair),
made a model by :func:`ppm_pin.models.from_functions` with the module's ``COORDINATES`` (the
names of the independent coordinates, in order). Importing the file runs its code: name only
files you trust, as with any Python script.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from pathlib import Path

from .arguments import UsageError

__all__: list[str] = []

_MODULE_PREFIX = "ppm_pin_user_model_"


def _is_model_spec(text: str) -> bool:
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


def _load_user_model(spec: str, flag: str = "--model"):
    """The model ``spec`` names (see the module docstring); :class:`UsageError` if it cannot be had."""
    from ..models.interface import MODEL_METHODS

    source, _, attr = spec.rpartition(":")
    module = _module(source, flag)
    names = [n.strip() for n in attr.split(",")]
    for name in names:
        if not hasattr(module, name):
            public = sorted(n for n in vars(module) if not n.startswith("_"))
            raise UsageError(f"{flag} {spec}: {source} has no {name!r}; it defines {public}")
    if len(names) == 2:
        return _from_functions(spec, flag, module, getattr(module, names[0]), getattr(module, names[1]))
    if len(names) != 1:
        raise UsageError(
            f"{flag} {spec}: name one model (NAME) or two functions (M,bias), got {len(names)} names"
        )
    obj = getattr(module, attr)
    if isinstance(obj, (tuple, list)) and len(obj) == 2 and all(callable(f) for f in obj):
        return _from_functions(spec, flag, module, obj[0], obj[1])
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
            "dynamics(q, v), mass_matrix(q) and bias(q, v) (ppm_pin.models.interface), or a function "
            "returning one, or two functions M(q) and bias(q, v) as PATH.py:M,bias"
        )
    return obj


def _from_functions(spec: str, flag: str, module, mass_matrix, bias):
    """The model of the two functions ``M(q)``, ``bias(q, v)`` with the module's ``COORDINATES``."""
    from ..errors import PPMError
    from ..models.functions import from_functions

    coordinates = getattr(module, "COORDINATES", None)
    if coordinates is None:
        raise UsageError(
            f"{flag} {spec}: two functions M(q) and bias(q, v) need the names of their coordinates: define "
            "COORDINATES = (...) in the module (the independent coordinates, in order)"
        )
    try:
        return from_functions(
            mass_matrix,
            bias,
            coordinates=coordinates,
            nq=getattr(module, "NQ", None),
            nu=getattr(module, "NU", None),
            name=spec,
        )
    except PPMError as exc:
        raise UsageError(f"{flag} {spec}: {exc}") from None
