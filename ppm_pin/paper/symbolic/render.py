"""LaTeX, pretty-printed and Markdown forms of the printed and the derived models.

Terms are shown in their own order (the paper's printed order for
``"paper"``), not sympy's sorted order, so each line can be held beside
eqs. (8)-(14). Pure functions: they return strings, the caller does the I/O.
"""

from __future__ import annotations

import sympy as sp

from ...errors import UnknownNameError
from .paper import AUXILIARY, Term, paper_terms
from .symbols import _LATEX_NAMES

__all__ = ["MODEL_KINDS", "latex_model", "latex_auxiliaries", "pretty_model", "markdown_block"]

MODEL_KINDS = ("paper", "derived")
_TITLES = {
    "paper": "Printed model, eqs. (8)-(12) (as printed)",
    "derived": "Derived model (Lagrange, F along +X)",
}
_EQUATION = {"M11": "(8)", "M12": "(9)", "M21": "(10)", "M22": "(11)", "C1": "(12)", "C2": "(12)"}
_LATEX_ENTRY = {e: f"{e[0]}_{{{e[1:]}}}" for e in ("M11", "M12", "M21", "M22", "C1", "C2")}


def _model_terms(kind: str) -> dict[str, list[Term]]:
    """Additive terms per entry of ``kind`` (``"paper"`` or ``"derived"``)."""
    if kind == "paper":
        return paper_terms()
    if kind == "derived":
        from .derived import derived_terms

        return derived_terms()
    raise UnknownNameError(f"unknown model kind {kind!r}; expected one of {MODEL_KINDS}")


def _join_latex(terms: list[Term]) -> str:
    out = ""
    for t in terms:
        s = t.latex.strip()
        if not out:
            out = s
        elif s.startswith("-"):
            out += " - " + s[1:].lstrip()
        else:
            out += " + " + s
    return out or "0"


def latex_model(kind: str) -> dict[str, str]:
    """``{entry: LaTeX of the right-hand side}`` for ``kind``, terms in their own order."""
    return {e: _join_latex(ts) for e, ts in _model_terms(kind).items()}


def latex_auxiliaries() -> dict[str, str]:
    """LaTeX of ``theta2`` (after eq. (5)), ``h1`` (13) and ``h2`` (14) as printed, by symbol name."""
    return {s.name: sp.latex(e, symbol_names=_LATEX_NAMES) for s, (_, e) in AUXILIARY.items()}


def pretty_model(kind: str, use_unicode: bool = True) -> str:
    """Multi-line text form of ``kind``: each entry with its terms in their own order."""
    lines = [_TITLES[kind] if kind in _TITLES else kind, ""]
    for entry, terms in _model_terms(kind).items():
        expr = sp.Add(*(sp.factor_terms(t.expr) for t in terms), evaluate=False) if terms else sp.S.Zero
        tag = f"  eq. {_EQUATION[entry]}" if kind == "paper" else ""
        lines.append(f"{entry} ={tag}")
        lines.append(sp.pretty(expr, use_unicode=use_unicode, order="none", wrap_line=False))
        lines.append("")
    if kind == "paper":
        for s, (label, e) in AUXILIARY.items():
            lines.append(f"{s.name} =  eq. {label}")
            lines.append(sp.pretty(e, use_unicode=use_unicode, wrap_line=False))
            lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def markdown_block(kinds: tuple[str, ...] = MODEL_KINDS) -> str:
    """A Markdown section with each entry of each model as display math, for the reports."""
    out = []
    for kind in kinds:
        out.append(f"**{_TITLES[kind]}**\n")
        for entry, latex in latex_model(kind).items():
            tag = f" \\tag{{{_EQUATION[entry][1:-1]}}}" if kind == "paper" else ""
            out.append(f"$$ {_LATEX_ENTRY[entry]} = {latex}{tag} $$\n")
        if kind == "paper":
            labels = {s.name: label for s, (label, _) in AUXILIARY.items()}
            for name, latex in latex_auxiliaries().items():
                lhs = _LATEX_NAMES[next(s for s in AUXILIARY if s.name == name)]
                tag = f" \\tag{{{labels[name]}}}" if labels[name].isdigit() else ""
                out.append(f"$$ {lhs} = {latex}{tag} $$\n")
    return "\n".join(out)
