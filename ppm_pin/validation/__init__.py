"""Validation of a model of any mechanism against its reference, and the gate to the controller.

:func:`compare` puts any two models with the same coordinates side by side at
states the caller chooses (any mechanism, in its own coordinates);
:func:`validate_chain` samples the states of a mechanism loaded with
:func:`ppm_pin.load` (any number of coordinates, idle ones, a floating base) and
makes a :class:`ChainValidationReport` the gate accepts; :func:`approve` turns a
passing report into the :class:`ModelApproval` the controller needs, :func:`override`
lets a model through explicitly and logged.

The paper's harness (its actuator box, the diagnosis in the symbols of eqs. (8)-(14)) is
:func:`ppm_pin.paper.validation.validate`, built on this package.
"""

from .chain import ChainValidationReport, validate_chain
from .comparison import COMPARE_TOLERANCE, Comparison, compare
from .gate import ModelApproval, approve, override

__all__ = [
    "compare",
    "validate_chain",
    "ChainValidationReport",
    "Comparison",
    "COMPARE_TOLERANCE",
    "ModelApproval",
    "approve",
    "override",
]
