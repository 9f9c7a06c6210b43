"""The paper's validation harness: a closed form of the robot against the Pinocchio reference.

:func:`validate` compares any model of the common interface with the
reference over the actuator box of Table I and, when they disagree, says why in the
model's own terms (:class:`Finding`: the row convention of eq. (3), the dimension of a
term, a sign, a coefficient, a missing or extra term of eqs. (8)-(14)). A passing
:class:`ValidationReport` goes through the engine's gate,
:func:`ppm_pin.validation.approve`, like any other.
"""

from .diagnosis import VERIFY_TOL
from .findings import FINDING_KINDS, Finding, Magnitude
from .harness import DEFAULT_TOLERANCE, validate
from .library import AttributionLibrary, default_library
from .report import ValidationReport
from .sampling import SampleSpec, sample_states

__all__ = [
    "validate",
    "ValidationReport",
    "Finding",
    "Magnitude",
    "FINDING_KINDS",
    "SampleSpec",
    "sample_states",
    "AttributionLibrary",
    "default_library",
    "DEFAULT_TOLERANCE",
    "VERIFY_TOL",
]
