"""Validation of closed-form models against the Pinocchio reference, and the gate to the controller."""

from .gate import ModelApproval, approve, override

__all__ = ["ModelApproval", "approve", "override"]
