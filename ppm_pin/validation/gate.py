"""The gate between validation and control: only an approved model drives the controller.

An :class:`ModelApproval` is made either from a passing validation report
(:func:`approve`) or by an explicit, logged :func:`override` that every report
shows. The controller accepts nothing else.
"""

from __future__ import annotations

import dataclasses
import logging
from typing import Any

from ..errors import UnvalidatedModelError
from ..models.interface import DynamicsModel, check_model, coordinates_of

__all__ = ["ApprovalRecord", "ModelApproval", "approve", "override"]

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class ModelApproval:
    """A model cleared to drive the controller, with how it was cleared.

    Attributes:
        model: The model (common interface of :mod:`ppm_pin.models.interface`).
        report: The validation report it passed (``None`` for an override).
        overridden: True when the model was let through without passing.
        reason: Why it was overridden (empty when it passed).
    """

    model: DynamicsModel
    report: Any = None
    overridden: bool = False
    reason: str = ""

    def record(self) -> ApprovalRecord:
        """This approval without the model (picklable): see :class:`ApprovalRecord`."""
        passed = bool(getattr(self.report, "passed", False))
        return ApprovalRecord(
            model_name=str(getattr(self.model, "name", type(self.model).__name__)),
            passed=passed,
            overridden=self.overridden,
            reason=self.reason,
        )

    @classmethod
    def from_record(cls, model: DynamicsModel, record: ApprovalRecord) -> ModelApproval:
        """Clear ``model``, a rebuilt copy of the model ``record`` was made for, the same way."""
        check_model(model, "ModelApproval.from_record()")
        if not isinstance(record, ApprovalRecord):
            raise UnvalidatedModelError(f"from_record() needs an ApprovalRecord, got {type(record).__name__}")
        if not (record.passed or record.overridden):
            raise UnvalidatedModelError(
                f"the record of {record.model_name!r} is neither a pass nor an override"
            )
        return cls(model=model, report=record, overridden=record.overridden, reason=record.reason)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The names of the model's independent coordinates, in order.

        The model's own (``model.coordinates``), else those its validation report was made
        for, else ``nu`` numbered ones (:func:`~ppm_pin.models.interface.coordinates_of`).
        """
        if getattr(self.model, "coordinates", None) is None:
            names = getattr(self.report, "coordinates", None)
            if names is not None:
                return tuple(str(n) for n in names)
        return coordinates_of(self.model)

    @property
    def label(self) -> str:
        """Short text for reports: the model name and how it was cleared."""
        name = getattr(self.model, "name", type(self.model).__name__)
        return f"{name} (OVERRIDE: {self.reason})" if self.overridden else f"{name} (validated)"


@dataclasses.dataclass(frozen=True)
class ApprovalRecord:
    """How a model was cleared, without the model or its report: what travels to a worker process.

    A study that runs in other processes (:mod:`ppm_pin.studies`) clears its controller model
    once, here, and hands the workers this record; each worker rebuilds the same model (from the
    same file) and :meth:`ModelApproval.from_record` clears that copy as the original was.
    """

    model_name: str
    passed: bool
    overridden: bool
    reason: str


def approve(model: DynamicsModel, report: Any) -> ModelApproval:
    """Approve ``model`` on a validation ``report`` that passed and was made for this model.

    The report must have a boolean ``passed`` and the validated ``model``
    (identity is checked). Raises :class:`UnvalidatedModelError` otherwise.
    """
    check_model(model, "approve()")
    if report is None or not hasattr(report, "passed"):
        raise UnvalidatedModelError(f"approve() needs a validation report, got {report!r}")
    if getattr(report, "model", None) is not model:
        raise UnvalidatedModelError(
            f"the report validates {getattr(report, 'model', None)!r}, not the model {model!r}"
        )
    if not report.passed:
        raise UnvalidatedModelError(
            f"model {getattr(model, 'name', model)!r} failed validation; use override(model, reason) "
            "to run it anyway (every report will flag it)"
        )
    return ModelApproval(model=model, report=report)


def override(model: DynamicsModel, reason: str) -> ModelApproval:
    """Let an unvalidated (or failed) model drive the controller, logged and flagged."""
    check_model(model, "override()")
    if not isinstance(reason, str) or not reason.strip():
        raise UnvalidatedModelError("override() needs a non-empty reason, shown in every report")
    log.warning(
        "controller model %r used WITHOUT passing validation: %s", getattr(model, "name", model), reason
    )
    return ModelApproval(model=model, overridden=True, reason=reason.strip())
