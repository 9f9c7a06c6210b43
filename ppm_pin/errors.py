"""One exception hierarchy for the whole toolkit.

Every error raised on bad input derives from :class:`PPMError` and names the
offending value and what is allowed, so a caller can catch the family or a
specific case.
"""

from __future__ import annotations

__all__ = [
    "PPMError",
    "ParameterError",
    "InputShapeError",
    "InputTypeError",
    "ArgumentTypeError",
    "NonFiniteInputError",
    "ActuatorRangeError",
    "UnreachablePointError",
    "AssemblyError",
    "SingularConfigurationError",
    "DescriptionError",
    "IdleSpinError",
    "ValidationError",
    "UnvalidatedModelError",
    "UnstableGainsError",
    "TrajectoryError",
    "OptionalDependencyError",
    "ViewerError",
    "ModelEvaluationError",
    "ImmutableModelError",
    "UnknownNameError",
    "DimensionError",
    "SymbolicFormError",
    "BenchmarkUnavailableError",
    "OutputExistsError",
    "OutputPathError",
    "StoredReportError",
]


class PPMError(Exception):
    """Base class of every error raised by ppm_pin."""


class ParameterError(PPMError, ValueError):
    """A physical parameter is outside its allowed range."""


class InputShapeError(PPMError, ValueError):
    """An array argument has the wrong shape."""


class InputTypeError(InputShapeError, TypeError):
    """An array argument holds values that are not real numbers (complex, bool, text, objects).

    Also an :class:`InputShapeError` (the array is unusable as given) and a
    ``TypeError``, so either ``except`` catches it.
    """


class ArgumentTypeError(ParameterError, TypeError):
    """A non-array argument has the wrong type (e.g. ``None`` for a trajectory, ``"2000"`` for a rate).

    Also a :class:`ParameterError` and a ``TypeError``.
    """


class NonFiniteInputError(PPMError, ValueError):
    """An array argument holds NaN or infinity."""


class ActuatorRangeError(PPMError, ValueError):
    """Actuator positions outside the ranges of Table I (or the given ones)."""


class UnreachablePointError(PPMError, ValueError):
    """A Cartesian point the end-effector cannot reach."""


class AssemblyError(PPMError, RuntimeError):
    """The loop-closure equations have no solution at the requested state."""


class SingularConfigurationError(PPMError, ArithmeticError):
    """A closed chain at (or too near) a singular configuration: its dynamics are not defined there."""


class DescriptionError(PPMError, ValueError):
    """A robot description (URDF or loop element) is malformed or inconsistent."""


class IdleSpinError(DescriptionError):
    """A ball joint of an open tree spins freely about a constant axis of its child body (an idle DoF).

    Also raised for a spin shared by several ball joints (a rod ball-jointed at both ends in the
    tree), naming the ball whose child frame carries the spin axis; the others become dependent.

    Raised by a ``ClosedChainModel`` built directly on such a tree, whose independent
    coordinates must be scalars; ``ClosedChainModel.from_description`` (and so ``ppm_pin.load``)
    catches it and rewrites the ball as three revolute joints, the last of which is the spin
    (``ppm_pin.models.spin_joints``).

    Attributes:
        joint: Name of the ball joint.
        axis: Spin axis in the joint's child frame (unit 3-vector).
        rotation: The ball's rotation (3x3) at the closed configuration the analysis used.
        configuration: That closed configuration (full tree ``q``).
    """

    def __init__(self, message: str, joint: str, axis, rotation, configuration) -> None:
        super().__init__(message)
        self.joint = joint
        self.axis = axis
        self.rotation = rotation
        self.configuration = configuration


class ValidationError(PPMError, RuntimeError):
    """A model failed validation against the reference."""


class UnvalidatedModelError(PPMError, RuntimeError):
    """A model that has not passed validation was handed to the controller."""


class UnstableGainsError(PPMError, ValueError):
    """Controller gains whose closed loop (eq. (19)) is not stable."""


class TrajectoryError(PPMError, ValueError):
    """A motion that cannot be executed (e.g. it leaves the actuator ranges)."""


class OptionalDependencyError(PPMError, ImportError):
    """An optional package needed by this feature is not installed."""


class ViewerError(PPMError, RuntimeError):
    """The meshcat viewer could not start its server or talk to it."""


class ModelEvaluationError(PPMError, ArithmeticError):
    """A model cannot be evaluated at a state (e.g. a singular mass matrix)."""


class ImmutableModelError(PPMError, AttributeError):
    """An assignment that would change what a shared model computes; the message names the method that
    returns a new model instead."""


class UnknownNameError(PPMError, ValueError, KeyError):
    """A name (model kind, matrix entry, finding kind, benchmark row) that is not one of the allowed ones.

    Subclasses both :class:`ValueError` and :class:`KeyError` so code written against either keeps working;
    the message lists the allowed names.
    """

    __str__ = Exception.__str__  # KeyError would quote the message


class DimensionError(PPMError, ValueError):
    """An expression whose physical dimension cannot be found or is inconsistent (e.g. m + kg)."""


class SymbolicFormError(PPMError, ArithmeticError):
    """A symbolic model does not reduce to the form an algorithm relies on (e.g. polynomial in c, z, v)."""


class BenchmarkUnavailableError(PPMError, RuntimeError):
    """A benchmark row whose component is not installed or not there; the message says why."""


class OutputPathError(PPMError, OSError):
    """A file cannot be written where asked (an empty path, a directory, a missing or unwritable folder).

    Also an ``OSError``, so code catching file errors keeps working.
    """


class OutputExistsError(OutputPathError, FileExistsError):
    """A file is already where asked and the caller did not ask to overwrite it (``overwrite=True``)."""


class StoredReportError(PPMError, ValueError):
    """A stored report a command reads back (the ``identification.json`` of ``ppm-pin identify``) is
    missing, unreadable or not the file asked for; the message names the path and what was expected."""
