"""Symbolic models of the manipulator: the paper's eqs. (6)-(14) as printed, and a derived model.

- :mod:`.symbols`: the sympy symbols, their dimensions, parameter substitution.
- :mod:`.paper`: eqs. (6)-(14) transcribed symbol for symbol (nothing corrected).
- :mod:`.derived`: the Lagrangian model from the geometry, in the paper's layout.
- :mod:`.programs`: the evaluation forms and staged symbolic programs every printer starts from.
- :mod:`.numeric`: compiled, vectorised numerics behind the common model interface.
- :mod:`.terms`: any model given as additive sympy terms (:class:`TermSet`, :class:`TermModel`).
- :mod:`.perturbed`: the derived model with one parameter set per run (the Monte-Carlo plant).
- :mod:`.codegen`: C code (M, C, the eq. (18) force law) for a real-time controller.
- :mod:`.render`: LaTeX / pretty / Markdown forms for reports.

sympy work happens on first use and is cached, not at import.
"""

from .numeric import DerivedModel, PaperModel, SymbolicModel, derived_model, paper_model
from .paper import AUXILIARY, ENTRIES, Term, evaluate_terms, paper_entry, paper_terms
from .perturbed import PerturbedPlantModel
from .programs import evaluation_form
from .terms import ModelTerm, TermModel, TermSet, derived_term_set, paper_term_set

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
    "evaluation_form",
    "ModelTerm",
    "TermSet",
    "TermModel",
    "paper_term_set",
    "derived_term_set",
    "PerturbedPlantModel",
]
