"""Robot description: an open tree plus what closes it, read from the formats people use.

``read_description(path)`` reads URDF+, URDF + YAML closure lists,
onshape-to-robot URDFs and MJCF files into one
:class:`~ppm_pin.description.mechanism.MechanismDescription` (one small
reader module per format). The paper's robot is written as URDF+ by
:mod:`ppm_pin.paper.urdf`, which uses this package, never the reverse.

The names below are imported on first use (PEP 562): a model that needs the
loop reader only does not load the format readers (YAML, MJCF) and what they import.
"""

from __future__ import annotations

import importlib

__all__ = [
    "FORMATS",
    "JointCoupling",
    "JointDynamics",
    "MechanismDescription",
    "detect_format",
    "read_description",
    "LoopClosure",
    "read_loop_closures",
    "read_actuated_joints",
]

_HOME = {
    "LoopClosure": ".mechanism",
    "read_actuated_joints": ".loops",
    "read_loop_closures": ".loops",
    "JointCoupling": ".mechanism",
    "JointDynamics": ".mechanism",
    "MechanismDescription": ".mechanism",
    "FORMATS": ".reader",
    "detect_format": ".reader",
    "read_description": ".reader",
}


def __getattr__(name: str):
    if name in _HOME:
        value = getattr(importlib.import_module(_HOME[name], __name__), name)
        globals()[name] = value
        return value
    if not name.startswith("_"):  # a submodule, as when this package imported its readers eagerly
        try:
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
