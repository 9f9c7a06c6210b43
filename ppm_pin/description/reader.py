"""One entry point for every robot-description format: :func:`read_description`.

The format is taken from the file unless ``format=`` says it:

==============  ===============================================================
format          chosen when
==============  ===============================================================
``mjcf``        the root element is ``<mujoco>`` (``.xml``, ``.mjcf``)
``urdf+yaml``   a URDF with ``robot.yaml`` or ``<stem>.yaml`` beside it (or ``yaml=``)
``urdf+``       a URDF with URDF+ elements (``<loop><predecessor>``, ``<coupling>``,
                ``independent=``)
``urdf``        a URDF with legacy ``<loop><parent>`` elements, or no closures at all
``onshape``     a URDF whose links include ``closing_<name>_1`` / ``closing_<name>_2``
``sdformat``    the root element is ``<sdf>`` (``.sdf``)
==============  ===============================================================

Options (``**options``) are passed to the reader: ``floating_base`` (URDF
formats), ``yaml`` (``urdf+yaml``), ``closure_type`` (``onshape``),
``strict_inertia`` (every format: refuse inertias no rigid body has). An option
the chosen reader does not take is a :class:`~ppm_pin.errors.DescriptionError`.
"""

from __future__ import annotations

from ..errors import DescriptionError
from .mechanism import MechanismDescription
from .mjcf import _read_mjcf
from .onshape import _closing_frames, _read_onshape
from .sdformat import _read_sdformat
from .urdf_plus import _is_urdf_plus, read_urdf_plus
from .urdf_yaml import _find_closure_yaml, _read_urdf_yaml
from .xml_source import read_xml, source_path

__all__ = ["read_description", "detect_format", "naming_file", "FORMATS"]

FORMATS = ("urdf", "urdf+", "urdf+yaml", "onshape", "mjcf", "sdformat")
"""Format names :func:`read_description` takes."""

_OPTIONS = {
    "urdf": ("floating_base", "strict_inertia"),
    "urdf+": ("floating_base", "strict_inertia"),
    "urdf+yaml": ("floating_base", "yaml", "strict_inertia"),
    "onshape": ("floating_base", "closure_type", "strict_inertia"),
    "mjcf": ("strict_inertia",),
    "sdformat": ("floating_base", "strict_inertia"),
}


def detect_format(path, *, yaml=None) -> str:
    """The format of the robot file at ``path`` (see the module docstring)."""
    p = source_path(path)
    root = read_xml(p)
    if root.tag == "mujoco":
        return "mjcf"
    if root.tag == "sdf":
        return "sdformat"
    if root.tag != "robot":
        raise DescriptionError(
            f"{str(p)!r}: the root element is <{root.tag}>; a robot file is a URDF (<robot>), MJCF (<mujoco>) "
            "or SDFormat (<sdf>)"
        )
    if yaml is not None or (root.find("loop") is None and _find_closure_yaml(p) is not None):
        return "urdf+yaml"
    if _is_urdf_plus(root):
        return "urdf+"
    if root.find("loop") is not None:
        return "urdf"
    if _closing_frames(link.get("name") for link in root.findall("link")):
        return "onshape"
    return "urdf"


def read_description(path, *, format: str | None = None, **options) -> MechanismDescription:
    """Read a robot file into a :class:`MechanismDescription` (format from the file unless given).

    Args:
        path: The robot file (URDF or MJCF).
        format: One of :data:`FORMATS`, or ``None`` to detect it.
        **options: Reader options (see the module docstring).

    Raises:
        DescriptionError: for an unknown format or option, and any fault of the file.
    """
    if format is None:
        format = detect_format(path, yaml=options.get("yaml"))
    if format not in FORMATS:
        raise DescriptionError(f"format {format!r} is not one of {FORMATS}")
    unknown = sorted(set(options) - set(_OPTIONS[format]))
    if unknown:
        raise DescriptionError(
            f"options {unknown} are not read by the {format!r} reader; it takes {list(_OPTIONS[format])}"
        )
    if "floating_base" in options and not isinstance(options["floating_base"], bool):
        raise DescriptionError(f"floating_base must be True or False, got {options['floating_base']!r}")
    if "strict_inertia" in options and not isinstance(options["strict_inertia"], bool):
        raise DescriptionError(f"strict_inertia must be True or False, got {options['strict_inertia']!r}")
    try:
        if format == "mjcf":
            return _read_mjcf(path, **options)
        if format == "sdformat":
            return _read_sdformat(path, **options)
        if format == "urdf+yaml":
            return _read_urdf_yaml(path, options.pop("yaml", None), **options)
        if format == "onshape":
            return _read_onshape(path, **options)
        description = read_urdf_plus(source_path(path), **options)
    except DescriptionError as exc:
        named = naming_file(exc, path)
        if named is exc:
            raise
        raise named from exc
    if format == "urdf+" and description.format != "urdf+":
        return description  # a plain URDF read as URDF+: nothing URDF+-specific in it
    return description


def naming_file(exc: DescriptionError, path) -> DescriptionError:
    """``exc`` with the file's name (``path``) in front, unless it names it already.

    A subclass of :class:`DescriptionError` (it may carry attributes) is returned as raised.
    """
    where = str(path)
    if type(exc) is not DescriptionError or where in str(exc):
        return exc
    return DescriptionError(f"{where}: {exc}")
