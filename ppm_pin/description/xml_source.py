"""Reading robot files safely: typed errors for missing, empty, truncated or non-XML input.

Every reader of :mod:`ppm_pin.description` opens its file through
:func:`read_xml`, so a directory, an empty file, a truncated document or a
file that is not XML at all gives one :class:`~ppm_pin.errors.DescriptionError`
naming the file and what was expected, never a parser's bare exception.
Numbers in attributes (``xyz="0 0 1"``) are parsed by :func:`_parse_numbers`,
which names the element and attribute on failure and refuses NaN/inf.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from ..errors import DescriptionError

__all__ = ["read_xml", "source_path"]


def source_path(path) -> Path:
    """``path`` as a :class:`Path` to an existing regular file, or a :class:`DescriptionError`."""
    if not isinstance(path, (str, Path)):
        raise DescriptionError(f"a robot file path must be a str or Path, got {type(path).__name__} {path!r}")
    if str(path) == "":
        raise DescriptionError("the robot file path is empty")
    p = Path(path)
    if p.is_dir():
        candidates = sorted(
            q.name for q in p.iterdir() if q.suffix.lower() in (".urdf", ".xml", ".mjcf", ".yaml", ".yml")
        )
        hint = f"; robot files in it: {candidates}" if candidates else ""
        raise DescriptionError(f"{str(p)!r} is a directory, not a robot file (.urdf or MJCF .xml){hint}")
    if not p.exists():
        raise DescriptionError(f"robot file {str(p)!r} does not exist")
    if not p.is_file():
        raise DescriptionError(f"{str(p)!r} is not a regular file")
    return p


def read_xml(source, what: str = "robot description") -> etree._Element:
    """Parse a path, an XML string or an element into the root element.

    Raises :class:`DescriptionError` for a missing path, a directory, an
    empty or whitespace-only file, and any XML syntax error (truncated file,
    binary data, not XML), naming the file and the parser's line.
    """
    if isinstance(source, etree._Element):
        return source
    if isinstance(source, bytes):
        text, name = source, "<bytes>"
    elif isinstance(source, str) and source.lstrip().startswith("<"):
        text, name = source.encode(), "<string>"
    else:
        path = source_path(source)
        text, name = path.read_bytes(), str(path)
    if not text.strip():
        raise DescriptionError(f"{name}: the file is empty; a {what} is an XML document")
    parser = etree.XMLParser(remove_comments=True, resolve_entities=False, no_network=True)
    try:
        root = etree.fromstring(text, parser)
    except etree.XMLSyntaxError as exc:
        raise DescriptionError(f"{name}: not a valid XML {what} (truncated or not XML?): {exc}") from exc
    except ValueError as exc:  # e.g. an encoding declaration lxml refuses
        raise DescriptionError(f"{name}: not a valid XML {what}: {exc}") from exc
    if root is None:
        raise DescriptionError(f"{name}: no XML root element; a {what} is an XML document")
    return root


def _parse_numbers(element, attribute: str, n: int, default: str | None, where: str) -> np.ndarray:
    """The ``n`` finite numbers of ``element``'s ``attribute`` (``default`` when absent).

    ``where`` names the element in errors (e.g. ``"loop 'tip'"``).
    """
    raw = element.get(attribute, default)
    if raw is None:
        raise DescriptionError(f'{where}: <{element.tag}> needs a {attribute}="..." attribute ({n} numbers)')
    try:
        values = np.array([float(v) for v in raw.split()], dtype=float)
    except ValueError as exc:
        raise DescriptionError(f"{where}: <{element.tag} {attribute}={raw!r}> is not {n} numbers") from exc
    if values.shape != (n,):
        raise DescriptionError(f"{where}: <{element.tag} {attribute}={raw!r}> must hold {n} numbers")
    if not np.all(np.isfinite(values)):
        raise DescriptionError(f"{where}: <{element.tag} {attribute}={raw!r}> must be finite (no NaN or inf)")
    return values


def _rpy_to_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw [rad] to a rotation matrix: ``R = Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _matrix_to_rpy(R) -> tuple[float, float, float]:
    """Inverse of :func:`_rpy_to_matrix` (pitch in [-pi/2, pi/2]) [rad]."""
    R = np.asarray(R, dtype=float)
    pitch = float(np.arcsin(np.clip(-R[2, 0], -1.0, 1.0)))
    if abs(np.cos(pitch)) > 1e-9:
        roll = float(np.arctan2(R[2, 1], R[2, 2]))
        yaw = float(np.arctan2(R[1, 0], R[0, 0]))
    else:  # gimbal lock: put the whole rotation about Z into yaw
        roll = 0.0
        yaw = float(np.arctan2(-R[0, 1], R[1, 1]))
    return roll, pitch, yaw
