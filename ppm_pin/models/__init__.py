"""Dynamic models of any mechanism: the common interface and the Pinocchio closed chain.

- :mod:`.interface`: the :class:`DynamicsModel` protocol (and :class:`DifferentiableModel`), in
  Pinocchio's names ``q, v, a, tau`` and ``nq, nv, nu, coordinates``;
- :mod:`.functions`: :func:`from_functions`, the model of two callables ``M(q)`` and ``bias(q, v)``;
- :mod:`.closed_chain`: the generic Pinocchio closed chain (built by :mod:`.chain_construction`,
  evaluated through :mod:`.chain_core` and :mod:`.chain_tree`), :mod:`.mobility`,
  :mod:`.frames`, :mod:`.loader` (``ppm_pin.load``) and :mod:`.saving`.

The paper's robot (its :class:`~ppm_pin.paper.models.reference.ReferenceModel`, the 2x2
:class:`~ppm_pin.paper.models.closed_form.ClosedFormModel`, the MuJoCo peer) is in
:mod:`ppm_pin.paper.models`.
"""

from .closed_chain import ClosedChainModel, ConstraintSolution
from .functions import from_functions
from .interface import DynamicsModel

__all__ = [
    "ClosedChainModel",
    "ConstraintSolution",
    "DynamicsModel",
    "from_functions",
]
