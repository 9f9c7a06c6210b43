"""Dynamic models: the Pinocchio reference (generic closed chain) and its PPM instance."""

from .closed_chain import ClosedChainModel, ConstraintSolution
from .interface import ClosedFormModel, DynamicsModel
from .reference import ReferenceModel

__all__ = ["ClosedChainModel", "ClosedFormModel", "ConstraintSolution", "DynamicsModel", "ReferenceModel"]
