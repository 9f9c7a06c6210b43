"""URDFs shipped by example-robot-data, found through the installed distribution.

example-robot-data 6.x ships URDF/SRDF/meshes but no Python loader; its
``robots`` folder lives under ``cmeel.prefix/share/example-robot-data`` of the
installed distribution.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from ..errors import DescriptionError, OptionalDependencyError

__all__ = ["example_robot_urdf"]

_EXAMPLE_ROBOT_URDFS = {
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "double_pendulum_continuous": "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
}
"""Short names of a few models and their paths inside the robots folder."""


def _robots_dir() -> Path:
    """The installed ``example-robot-data`` robots folder."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise OptionalDependencyError(
            "example-robot-data is not installed: pip install example-robot-data"
        ) from exc
    # locate_file is typed as a SimplePath (not necessarily os.PathLike); its text is the path
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not path.is_dir():
        raise DescriptionError(f"example-robot-data is installed but has no robots folder at {path}")
    return path


def example_robot_urdf(name: str) -> Path:
    """Path of a known example-robot-data URDF by short name (see :data:`_EXAMPLE_ROBOT_URDFS`)."""
    if name not in _EXAMPLE_ROBOT_URDFS:
        raise DescriptionError(f"unknown example robot {name!r}; known: {sorted(_EXAMPLE_ROBOT_URDFS)}")
    path = _robots_dir() / _EXAMPLE_ROBOT_URDFS[name]
    if not path.is_file():
        raise DescriptionError(f"{name!r}: {path} is missing from this example-robot-data version")
    return path
