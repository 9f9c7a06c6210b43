"""Validation of a model of any mechanism against its reference, and the gate to the controller.

:func:`validate` samples the states of a mechanism loaded with :func:`ppm_pin.load` (any number
of coordinates, idle ones, a floating base; or the states of any reference model you give),
compares a candidate with it entry by entry, tests the properties every correct model has (``M``
symmetric and positive definite, ``Mdot - 2C`` skew, the power balance; each within its
:class:`Tolerances`) and, when the candidate differs, says why in the mechanism's own names
(coordinates swapped or reversed, units, the part of the bias, the body whose inertial
parameters explain it): a :class:`ValidationReport` the gate accepts when it passed.
:func:`compare` puts any two models with the same coordinates side by side at states the caller
chooses. :func:`approve` turns a passing report into the :class:`ModelApproval` the controller
needs, :func:`override` lets a model through explicitly and logged.

The paper's harness (its actuator box, the diagnosis in the symbols of eqs. (8)-(14)) is
:func:`ppm_pin.paper.validation.validate`, built on this package.
"""

from .checks import CHECK_KINDS, Check, Tolerances
from .comparison import COMPARE_TOLERANCE, Comparison, compare
from .gate import ModelApproval, approve, override
from .named_findings import NamedFinding
from .validator import ValidationReport, validate

__all__ = [
    "validate",
    "ValidationReport",
    "Check",
    "CHECK_KINDS",
    "Tolerances",
    "NamedFinding",
    "compare",
    "Comparison",
    "COMPARE_TOLERANCE",
    "ModelApproval",
    "approve",
    "override",
]
