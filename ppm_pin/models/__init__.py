"""Dynamic models: every class that implements the common model interface, except the closed forms.

- :mod:`.interface`: the :class:`DynamicsModel` protocol, :class:`ClosedFormModel`, entry names;
- :mod:`.closed_chain`: the generic Pinocchio closed chain (built by :mod:`.chain_construction`,
  evaluated through :mod:`.chain_core` and :mod:`.chain_tree`); :mod:`.reference`: its PPM instance;
- :mod:`.convention`: a model seen through another row convention of eq. (3);
- :mod:`.mujoco_model`: the same mechanism in MuJoCo (optional peer);

The closed forms (sympy-derived models) live in :mod:`ppm_pin.symbolic`.
"""

from .closed_chain import ClosedChainModel, ConstraintSolution
from .convention import ConventionAdapted
from .interface import ClosedFormModel, DynamicsModel
from .reference import ReferenceModel

__all__ = [
    "ClosedChainModel",
    "ClosedFormModel",
    "ConstraintSolution",
    "ConventionAdapted",
    "DynamicsModel",
    "ReferenceModel",
]
