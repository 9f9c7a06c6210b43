"""Dynamic models: the Pinocchio reference (generic closed chain) and its PPM instance."""

from .closed_chain import ClosedChainModel, ConstraintSolution
from .reference import ReferenceModel

__all__ = ["ClosedChainModel", "ConstraintSolution", "ReferenceModel"]
