"""ppm_pin: dynamics and control of the Cheung & Hung (2005) planar parallel manipulator on Pinocchio.

Data flows one way: :mod:`parameters` -> :mod:`description` (URDF + loops) ->
:mod:`models` (Pinocchio reference) and :mod:`symbolic` (closed forms) ->
:mod:`validation` -> :mod:`control` and simulation -> reports and views.

The names below are imported on first use (PEP 562), so that ``import
ppm_pin.errors`` or the command line's ``--help`` does not load Pinocchio.
"""

from __future__ import annotations

import importlib

from .errors import PPMError

__all__ = [
    "PPMError",
    "Parameters",
    "ReferenceModel",
    "ClosedChainModel",
    "load",
    "save",
    "example_file",
    "forward_kinematics",
    "inverse_kinematics",
    "jacobian",
    "in_workspace",
]

_LAZY = {
    "Parameters": ".paper.parameters",
    "ReferenceModel": ".paper.models",
    "ClosedChainModel": ".models",
    "load": ".models.loader",
    "save": ".models.saving",
    "example_file": ".description.examples",
    "forward_kinematics": ".paper.kinematics",
    "inverse_kinematics": ".paper.kinematics",
    "jacobian": ".paper.kinematics",
    "in_workspace": ".paper.kinematics",
}


def _installed_version() -> str:
    """The installed distribution's version (read on first use: importlib.metadata is slow to import)."""
    import importlib.metadata

    try:
        return importlib.metadata.version("ppm_pin")
    except importlib.metadata.PackageNotFoundError:  # a source tree that is not installed
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        globals()[name] = version = _installed_version()
        return version
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    if not name.startswith("_"):  # a subpackage, as when ``import ppm_pin`` imported them all
        try:
            importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
        else:
            return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
