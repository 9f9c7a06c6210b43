"""Validation of closed-form models against the Pinocchio reference, and the gate to the controller.

:func:`validate` compares any model of the common interface with the
reference over the actuator box and, when they disagree, says why in the
model's own terms (:class:`Finding`); :func:`approve` turns a passing
:class:`ValidationReport` into the :class:`ModelApproval` the controller needs.
:func:`compare` puts any two models with the same coordinates side by side at
states the caller chooses (another mechanism, in its own coordinates);
:func:`validate_chain` samples the states of a mechanism loaded with
:func:`ppm_pin.load` (any number of coordinates, idle ones, a floating base) and
makes a :class:`ChainValidationReport` the gate accepts.
"""

from .chain import ChainValidationReport, validate_chain
from .comparison import COMPARE_TOLERANCE, Comparison, compare
from .diagnosis import VERIFY_TOL
from .findings import FINDING_KINDS, Finding, Magnitude
from .gate import ModelApproval, approve, override
from .harness import DEFAULT_TOLERANCE, validate
from .library import AttributionLibrary, default_library
from .report import CorrectedModel, ValidationReport
from .sampling import SampleSpec, sample_states

__all__ = [
    "validate",
    "ValidationReport",
    "compare",
    "validate_chain",
    "ChainValidationReport",
    "Comparison",
    "COMPARE_TOLERANCE",
    "CorrectedModel",
    "Finding",
    "Magnitude",
    "FINDING_KINDS",
    "SampleSpec",
    "sample_states",
    "AttributionLibrary",
    "default_library",
    "DEFAULT_TOLERANCE",
    "VERIFY_TOL",
    "ModelApproval",
    "approve",
    "override",
]
