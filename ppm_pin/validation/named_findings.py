"""What a validation says is wrong with a candidate, named in the mechanism's own terms: :class:`NamedFinding`.

A :class:`~ppm_pin.validation.checks.Check` says whether a property holds; a finding says
*why* a candidate differs from the reference, with the names a user of that mechanism knows:
its coordinates (``hip_a``, ``slide_2``), the entries of ``M`` and ``b`` by those coordinates,
its bodies (the links of the file). Kinds, in the order they are reported:

``coordinate-order``, ``coordinate-sign``, ``coordinate-unit``
    the candidate equals the reference in other coordinates: permuted, reversed (``q -> -q``),
    or in another unit (mm for m, degrees for radians)
    (:mod:`~ppm_pin.validation.coordinate_maps`);
``force-sign``, ``force-unit``, ``scale``
    its rows (the generalised forces) in another sign or unit, or the whole model a constant
    times the reference (masses in g for kg);
``velocity-terms``, ``configuration-terms``
    the error of a bias entry lies only in its velocity-product part, or only in its
    configuration part (gravity, springs) (:mod:`~ppm_pin.validation.inertial_attribution`);
``body``
    one body's inertial parameters explain the error (mass, centre of mass, inertia);
``bodies``
    the inertial parameters of several bodies together explain it;
``unexplained``
    none of the above does: the failing entries with their sizes.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .._json import json_safe
from ..errors import UnknownNameError

__all__ = ["NamedFinding"]

_NAMED_FINDING_KINDS = (
    "coordinate-order",
    "coordinate-sign",
    "coordinate-unit",
    "force-sign",
    "force-unit",
    "scale",
    "velocity-terms",
    "configuration-terms",
    "body",
    "bodies",
    "unexplained",
)
"""The kinds of :class:`NamedFinding`, in the order they are reported."""


@dataclasses.dataclass(frozen=True)
class NamedFinding:
    """One reason a candidate differs from the reference.

    Attributes:
        kind: One of :data:`_NAMED_FINDING_KINDS`.
        text: One sentence with the names and the numbers.
        coordinates: The coordinates it is about (in the reference's names).
        entries: The entries of ``M`` and ``b`` it is about (``M12``, ``C2``).
        bodies: The bodies it is about (link names of the file).
        explains: True when undoing it makes the candidate pass the entry check (verified on
            every sampled state); False when another error remains or it is a description only.
        details: Machine-readable numbers (fitted values, residuals before and after).
    """

    kind: str
    text: str
    coordinates: tuple[str, ...] = ()
    entries: tuple[str, ...] = ()
    bodies: tuple[str, ...] = ()
    explains: bool = False
    details: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in _NAMED_FINDING_KINDS:
            raise UnknownNameError(
                f"unknown finding kind {self.kind!r}; expected one of {_NAMED_FINDING_KINDS}"
            )

    def summary(self) -> str:
        """``"[body] body rod_a: mass 0.36 kg where ..."``."""
        return f"[{self.kind}] {self.text}"

    def to_dict(self) -> dict:
        return json_safe(dataclasses.asdict(self))
