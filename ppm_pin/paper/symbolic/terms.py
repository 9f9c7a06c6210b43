"""Models given as additive sympy terms: evaluation over states and parameter sets, and :class:`TermModel`.

Why here, with the closed forms, and not in :mod:`ppm_pin.validation`: a
:class:`TermSet` *is* a model (its entries are the sums of its terms), so it
belongs with the other sympy models, and :class:`TermModel` needs it; the
harness only reads it (to attribute errors to printed terms and to build the
corrected model). Keeping both here lets the data flow point one way:
validation imports symbolic, never the reverse.

The harness attributes errors to *terms*, so it needs a model's entries as
sums of named terms (``M11 = m1 + m2 - m2 r2^2/l + ...``, eq. (8)) that it can
evaluate at any state **and any parameter set**. A :class:`TermSet` holds them:
per entry a tuple of :class:`ModelTerm` (equation label, position, sympy
expression, words), plus the definitions of auxiliary symbols (``theta2``,
``h1`` of eq. (13), ``h2`` of eq. (14)) substituted before evaluation.

Symbols are resolved by name: the four state symbols (``d1, d3, d1dot,
d3dot`` by default) take the states, any symbol named like a
:class:`~ppm_pin.Parameters` field takes that parameter's value.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import sympy as sp

from ...errors import ArgumentTypeError, UnknownNameError, ValidationError
from ..models.closed_form import ENTRIES, ClosedFormModel
from ..parameters import Parameters

__all__ = [
    "ModelTerm",
    "TermSet",
    "TermModel",
    "evaluate_expressions",
    "paper_term_set",
    "derived_term_set",
    "term_set_of",
]

_PARAMETER_NAMES = tuple(f.name for f in dataclasses.fields(Parameters))


@dataclasses.dataclass(frozen=True)
class ModelTerm:
    """One additive term of an entry.

    Attributes:
        entry: ``"M11"`` ... ``"C2"``.
        equation: Equation label (``"8"`` for the paper's eq. (8)).
        index: 0-based position of the term in its printed sum.
        expr: The term (sympy), possibly in auxiliary symbols.
        description: What the term is, in words.
    """

    entry: str
    equation: str
    index: int
    expr: sp.Expr
    description: str = ""

    @classmethod
    def from_term(cls, term: Any, entry: str | None = None, index: int | None = None) -> "ModelTerm":
        """From a term object or a bare sympy expression.

        ``term`` is a :class:`ModelTerm`, any object with ``entry, equation, index, expr``
        (e.g. a ``ppm_pin.paper.symbolic.paper.Term``), or a sympy expression (or a real number);
        a bare expression needs ``entry`` and ``index`` and has no equation label.

        Raises:
            ArgumentTypeError: text, ``None`` or any other object (terms are sympy
                expressions in the symbols of :mod:`ppm_pin.paper.symbolic.symbols`).
        """
        if isinstance(term, ModelTerm):
            return term
        if all(hasattr(term, a) for a in ("entry", "equation", "index", "expr")):
            return cls(
                entry=str(term.entry),
                equation=str(term.equation),
                index=int(term.index),
                expr=_term_expr(term.expr, f"term {term.entry}[{term.index}]"),
                description=str(getattr(term, "description", "")),
            )
        where = f"term {entry}[{index}]" if entry is not None else "a term"
        expr = _term_expr(term, where)
        if entry is None or index is None:
            raise ArgumentTypeError(
                f"{where}: a bare expression {term!r} needs its entry and index "
                "(ModelTerm(entry, equation, index, expr), or TermSet.from_terms({entry: [exprs]}))"
            )
        return cls(entry=str(entry), equation="", index=int(index), expr=expr)

    @property
    def where(self) -> str:
        """``"eq. (8), term 3"`` (1-based, as a reader counts); ``"term 3"`` without an equation label."""
        if not self.equation:
            return f"term {self.index + 1}"
        eq = f"eq. ({self.equation})" if self.equation[:1].isdigit() else self.equation
        return f"{eq}, term {self.index + 1}"

    @property
    def text(self) -> str:
        """The expression as plain text (sympy's string form)."""
        return sp.sstr(self.expr)


@dataclasses.dataclass(frozen=True)
class TermSet:
    """A model as additive terms per entry.

    Attributes:
        terms: ``{entry: tuple[ModelTerm, ...]}`` for every entry of ``ENTRIES``.
        auxiliary: ``{symbol: definition}`` substituted (repeatedly) before evaluation.
        auxiliary_equations: ``{symbol: equation label}`` of the definitions (for diagnosis).
        state_symbols: The symbols of ``(d1, d3, d1dot, d3dot)``.
        name: What the terms are (e.g. ``"paper-printed"``).
    """

    terms: Mapping[str, tuple[ModelTerm, ...]]
    auxiliary: Mapping[sp.Symbol, sp.Expr]
    auxiliary_equations: Mapping[sp.Symbol, str]
    state_symbols: tuple[sp.Symbol, sp.Symbol, sp.Symbol, sp.Symbol]
    name: str = "terms"

    @classmethod
    def from_terms(
        cls,
        terms: Mapping[str, Sequence[Any]],
        auxiliary: Mapping[sp.Symbol, Any] | None = None,
        state_symbols: Sequence[sp.Symbol] | None = None,
        name: str = "terms",
    ) -> "TermSet":
        """Build from ``{entry: [term, ...]}``, every entry of ``ENTRIES`` present.

        A term is a sympy expression (numbered in list order, labelled by its entry),
        a :class:`ModelTerm`, or any object with ``entry, equation, index, expr``.
        ``auxiliary`` values may be expressions or ``(equation label, expression)``
        pairs (the form of :data:`ppm_pin.paper.symbolic.paper.AUXILIARY`).

        Raises:
            ArgumentTypeError: ``terms`` not a mapping of lists; a term that is text or
                not an expression; a bad ``auxiliary`` or ``state_symbols``.
            UnknownNameError: an entry name other than ``ENTRIES``.
            ValidationError: a missing entry, or a term filed under another entry.
        """
        if isinstance(terms, TermSet):
            raise ArgumentTypeError("terms is already a TermSet: use it as it is (TermModel(terms))")
        if not isinstance(terms, Mapping):
            raise ArgumentTypeError(
                f"terms must be a mapping {{entry: [term, ...]}} over the entries {ENTRIES}, e.g. "
                f"{{'M11': [m1, m2 * r2 / l], ...}}; got {type(terms).__name__} {terms!r:.120}"
            )
        unknown = [e for e in terms if e not in ENTRIES]
        if unknown:
            raise UnknownNameError(f"unknown entries {unknown} in the terms; the entries are {ENTRIES}")
        per_entry = {}
        for e in (e for e in ENTRIES if e in terms):
            seq = terms[e]
            if isinstance(seq, (str, bytes, sp.Basic, int, float)) or not isinstance(seq, Sequence):
                raise ArgumentTypeError(
                    f"terms[{e!r}] must be a list of terms (one sympy expression per additive term, "
                    f"e.g. [m1, m2, -m2 * r2 / l]), got {type(seq).__name__} {seq!r:.120}"
                )
            built = tuple(ModelTerm.from_term(t, e, i) for i, t in enumerate(seq))
            wrong = [t for t in built if t.entry != e]
            if wrong:
                raise ValidationError(
                    f"terms[{e!r}] holds a term of entry {wrong[0].entry!r} ({wrong[0].text}); "
                    "each list holds the terms of its own entry"
                )
            per_entry[e] = built
        missing = [e for e in ENTRIES if e not in terms]
        if missing:
            raise ValidationError(
                f"a term set needs every entry {ENTRIES}; missing {missing} "
                "(give an entry that is zero as [0] or [])"
            )
        if auxiliary is not None and not isinstance(auxiliary, Mapping):
            raise ArgumentTypeError(
                f"auxiliary must be a mapping {{sympy Symbol: expression or (label, expression)}}, "
                f"got {type(auxiliary).__name__} {auxiliary!r:.120}"
            )
        defs, labels = {}, {}
        for s, v in (auxiliary or {}).items():
            if not isinstance(s, sp.Symbol):
                raise ArgumentTypeError(
                    f"auxiliary keys must be sympy Symbols (e.g. ppm_pin.paper.symbolic.symbols.theta2), got {s!r}"
                )
            if isinstance(v, tuple):
                if len(v) != 2:
                    raise ArgumentTypeError(
                        f"auxiliary[{s}] must be an expression or a (label, expression) pair, got {v!r}"
                    )
                labels[s], defs[s] = str(v[0]), _term_expr(v[1], f"auxiliary[{s}]")
            else:
                defs[s] = _term_expr(v, f"auxiliary[{s}]")
        if state_symbols is None:
            from .symbols import STATE_SYMBOLS

            state_symbols = STATE_SYMBOLS
        state_symbols = tuple(state_symbols)
        if len(state_symbols) != 4 or not all(isinstance(x, sp.Symbol) for x in state_symbols):
            raise ArgumentTypeError(
                f"state_symbols must be four sympy Symbols (d1, d3, d1dot, d3dot), got {state_symbols!r}"
            )
        return cls(
            terms=per_entry,
            auxiliary=defs,
            auxiliary_equations=labels,
            state_symbols=state_symbols,
            name=name,
        )

    def replace_terms(self, terms: Mapping[str, Sequence[ModelTerm]], name: str | None = None) -> "TermSet":
        """The same auxiliaries and symbols with other terms."""
        return dataclasses.replace(
            self, terms={e: tuple(terms[e]) for e in ENTRIES}, name=self.name if name is None else name
        )

    def expand_auxiliaries(self, expr: sp.Expr) -> sp.Expr:
        """``expr`` with every auxiliary symbol replaced by its definition (recursively)."""
        return _expand(expr, tuple(self.auxiliary.items()))

    def evaluate(self, exprs: Sequence[sp.Expr], q: np.ndarray, qd: np.ndarray, params) -> np.ndarray:
        """Columns ``(N, len(exprs))`` of the expressions at the states, for ``params``
        (a :class:`~ppm_pin.Parameters` or per-state parameter arrays, see :func:`evaluate_expressions`)."""
        full = tuple(self.expand_auxiliaries(sp.sympify(e)) for e in exprs)
        return evaluate_expressions(full, self.state_symbols, q, qd, params)

    def entry_columns(self, entry: str, q, qd, params) -> np.ndarray:
        """Each term of ``entry`` evaluated, ``(N, n_terms)``."""
        return self.evaluate([t.expr for t in self.terms[entry]], q, qd, params)

    def entry_sums(self, q, qd, params) -> dict[str, np.ndarray]:
        """``{entry: sum of its terms (N,)}``."""
        return {e: self.entry_columns(e, q, qd, params).sum(axis=1) for e in ENTRIES}


def _term_expr(value: Any, where: str) -> sp.Expr:
    """``value`` as a sympy expression; text and non-numeric objects are refused by name."""
    if isinstance(value, sp.Basic):
        if not isinstance(value, sp.Expr):
            raise ArgumentTypeError(
                f"{where} must be a sympy expression, got {type(value).__name__} {value!r}"
            )
        return value
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return sp.sympify(value)
    if isinstance(value, str):
        raise ArgumentTypeError(
            f"{where} is the text {value!r}: give a sympy expression built from the symbols of "
            "ppm_pin.paper.symbolic.symbols (e.g. m2 * r2 / l), not a string, so symbols keep their assumptions"
        )
    raise ArgumentTypeError(
        f"{where} must be a sympy expression (or a real number), got {type(value).__name__} {value!r:.120}"
    )


@functools.lru_cache(maxsize=8192)
def _expand(expr: sp.Expr, aux: tuple) -> sp.Expr:
    defs = dict(aux)
    for _ in range(8):
        if not (expr.free_symbols & set(defs)):
            return expr
        expr = expr.xreplace(defs)
    raise ValidationError(f"auxiliary definitions are circular: {defs}")


@functools.lru_cache(maxsize=4096)
def _compiled(expr: sp.Expr, state: tuple):
    names = {s.name for s in state}
    free = expr.free_symbols
    unknown = sorted(s.name for s in free if s.name not in names and s.name not in _PARAMETER_NAMES)
    if unknown:
        raise ValidationError(
            f"term {expr} has symbols {unknown} that are neither states {sorted(names)} nor "
            f"parameters {list(_PARAMETER_NAMES)}"
        )
    params = tuple(sorted((s for s in free if s.name in _PARAMETER_NAMES), key=lambda s: s.name))
    fn = sp.lambdify(state + params, expr, modules="numpy")
    return fn, tuple(s.name for s in params)


def evaluate_expressions(exprs, state_symbols, q, qd, params) -> np.ndarray:
    """Evaluate sympy expressions (no auxiliaries left) at states ``q, qd`` (N, 2): ``(N, len(exprs))``.

    ``params`` is a :class:`~ppm_pin.Parameters`, or any object whose attributes of the
    same names are arrays of shape ``(N,)`` (a parameter set per state).
    """
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    qd = np.asarray(qd, dtype=float).reshape(-1, 2)
    n = q.shape[0]
    out = np.empty((n, len(exprs)))
    args = (q[:, 0], q[:, 1], qd[:, 0], qd[:, 1])
    for k, e in enumerate(exprs):
        fn, pnames = _compiled(e, tuple(state_symbols))
        with np.errstate(all="ignore"):
            out[:, k] = np.broadcast_to(
                np.asarray(fn(*args, *(getattr(params, p) for p in pnames)), float), (n,)
            )
    return out


class TermModel(ClosedFormModel):
    """A closed-form model whose entries are the sums of a :class:`TermSet` (common interface).

    Args:
        term_set: The terms, in this toolkit's convention (F along +X).
        params: Physical parameters (default Table I).
        name: Model name (default the term set's).
        check_range: Reject states outside the actuator box (default True).
    """

    def __init__(
        self,
        term_set: TermSet,
        params: Parameters | None = None,
        name: str | None = None,
        check_range: bool = True,
    ) -> None:
        if not isinstance(term_set, TermSet):
            hint = " (build one with TermSet.from_terms(...))" if isinstance(term_set, Mapping) else ""
            raise ArgumentTypeError(
                f"TermModel needs a TermSet{hint}, got {type(term_set).__name__} {term_set!r:.120}"
            )
        super().__init__(params, check_range)
        self.terms = term_set
        self.name = term_set.name if name is None else name

    def _sums(self, d1, d3, d1dot, d3dot, entries):
        q = np.stack([d1, d3], -1)
        qd = np.stack([d1dot, d3dot], -1)
        return [self.terms.entry_columns(e, q, qd, self.params).sum(axis=1) for e in entries]

    def _mass_matrix_kernel(self, d1, d3):
        z = np.zeros_like(d1)
        return tuple(self._sums(d1, d3, z, z, ("M11", "M12", "M21", "M22")))

    def _bias_kernel(self, d1, d3, d1dot, d3dot):
        return tuple(self._sums(d1, d3, d1dot, d3dot, ("C1", "C2")))


def paper_term_set() -> TermSet:
    """The paper's printed terms, eqs. (8)-(14), from :mod:`ppm_pin.paper.symbolic.paper`."""
    from .paper import AUXILIARY, paper_terms

    return TermSet.from_terms(paper_terms(), AUXILIARY, name="paper-printed")


def derived_term_set() -> TermSet:
    """The derived (Lagrange) model in the paper's layout, from :mod:`ppm_pin.paper.symbolic.derived`."""
    from .derived import derived_terms
    from .paper import AUXILIARY

    return TermSet.from_terms(derived_terms(), AUXILIARY, name="derived")


def term_set_of(model: Any) -> TermSet | None:
    """The terms of ``model`` if it exposes them (``model.terms``), else for the paper's known models.

    The paper-printed and derived models of :mod:`ppm_pin.paper.symbolic` are recognised
    by module and name. Returns ``None`` for a model given only as numbers (a black box).
    """
    terms = getattr(model, "terms", None)
    if isinstance(terms, TermSet):
        return terms
    if callable(terms):
        terms = terms()
    if isinstance(terms, Mapping):
        aux = getattr(model, "auxiliary", None)
        if aux is None:
            from .paper import AUXILIARY as aux
        return TermSet.from_terms(terms, aux, name=getattr(model, "name", "terms"))
    if type(model).__module__.startswith(__package__):
        name = getattr(model, "name", "")
        if name == "paper-printed":
            return paper_term_set()
        if name == "derived":
            return derived_term_set()
    return None
