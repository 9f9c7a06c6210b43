"""The paper's robot as models of the engine's common interface.

- :mod:`.reference`: :class:`ReferenceModel`, the Pinocchio closed chain of the robot (the engine's
  :class:`~ppm_pin.models.closed_chain.ClosedChainModel` of its URDF+ file, with the actuator box
  and the closed-form guess of eq. (2));
- :mod:`.closed_form`: :class:`ClosedFormModel`, the base of the 2x2 closed forms in
  ``(d1, d3)`` (eq. (3)), and the names of their entries (``ENTRIES``);
- :mod:`.convention`: a model seen through another row convention of eq. (3);
- :mod:`.mujoco_model`: the same mechanism in MuJoCo (optional peer).

The closed forms themselves (sympy-derived models) live in :mod:`ppm_pin.paper.symbolic`.
"""

from .closed_form import ClosedFormModel
from .convention import ConventionAdapted
from .reference import END_EFFECTOR_FRAME, ReferenceModel

__all__ = ["ClosedFormModel", "ConventionAdapted", "END_EFFECTOR_FRAME", "ReferenceModel"]
