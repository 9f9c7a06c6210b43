"""Symbolic models of the manipulator: the paper's eqs. (6)-(14) as printed, and a derived model.

- :mod:`.symbols`: the sympy symbols, their dimensions, parameter substitution.
- :mod:`.paper`: eqs. (6)-(14) transcribed symbol for symbol (nothing corrected).
- :mod:`.derived`: the Lagrangian model from the geometry, in the paper's layout.
- :mod:`.numeric`: compiled, vectorised numerics behind the common model interface.
- :mod:`.codegen`: C code (M, C, the eq. (18) force law) for a real-time controller.
- :mod:`.render`: LaTeX / pretty / Markdown forms for reports.

sympy work happens on first use and is cached, not at import.
"""

from .numeric import DerivedModel, PaperModel, SymbolicModel, derived_model, paper_model
from .paper import AUXILIARY, ENTRIES, Term, evaluate_terms, paper_entry, paper_terms

__all__ = [
    "paper_model",
    "derived_model",
    "PaperModel",
    "DerivedModel",
    "SymbolicModel",
    "Term",
    "ENTRIES",
    "AUXILIARY",
    "paper_terms",
    "paper_entry",
    "evaluate_terms",
]
