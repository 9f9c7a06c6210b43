"""Attribution of a model's error to its printed terms, by exact least squares.

For one entry ``e`` (say ``M11``) the residual ``r = e_ref - e_cand`` is
fitted, over the workspace **and over several parameter sets**, by a linear
combination of columns (each an expression evaluated at every state):

.. math:: r(x, p) \\approx \\sum_k \\delta_k\\,t_k(x, p) + \\sum_j b_j\\,v_j(x, p),

where ``t_k`` are the candidate's printed terms (``delta_k = -2`` is a sign
flip, ``-1`` a term to drop, anything else a coefficient change) and ``v_j``
are the edits of :mod:`ppm_pin.validation.library` (dimension repairs,
library shapes, factor variants, split terms). Why several parameter sets:
over the workspace alone, ``m1``, ``mp/4`` and ``m2 r2/l`` are all constants
and cannot be told apart; as functions of the parameters they can. The
reference is re-evaluated for a few seeded, perturbed parameter sets
(Pinocchio, cached), the candidate through its terms.

Columns are taken in order of preference and a column in the span of those
before it is dropped (Gram-Schmidt), so the basis is linearly independent and
the least-squares solution unique: the fit prefers editing a printed term to
adding a library term. Stages add the edit families one at a time and stop at
the first that reproduces the residual; coefficients are then rounded to
simple fractions and the fit is re-checked with the rounded values, so an
explanation is either exact (to :data:`EXPLAIN_TOL`) or not claimed.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Callable, Sequence
from fractions import Fraction

import numpy as np
import sympy as sp

from ..errors import ParameterError
from ..parameters import Parameters
from .conventions import RowConvention
from .dimensions import ENTRY_DIMENSIONS, DimensionIssue, dimension_of
from .library import AttributionLibrary
from .sampling import SampleSpec
from .statistics import ENTRIES
from .terms import ModelTerm, TermSet, evaluate_expressions

__all__ = [
    "FitSet",
    "Edit",
    "EntryAttribution",
    "perturbed_parameters",
    "build_fit_set",
    "attribute_entry",
    "fit_black_box",
    "EXPLAIN_TOL",
    "DEPENDENCE_TOL",
    "MAX_DENOMINATOR",
]

EXPLAIN_TOL = 1e-10
"""Largest fit residual, relative to the RMS of the reference entry (per parameter set), of an explanation."""
DEPENDENCE_TOL = 1e-7
"""A column whose normalised part outside the span of the preferred columns is below this is dropped."""
MAX_DENOMINATOR = 24
"""Fitted coefficients are rounded to fractions with at most this denominator (then re-checked)."""
_ROUND_TOL = 1e-6
HOLDOUT_FRACTION = 3
"""One parameter set in this many is held out of the fit and only used to check it."""


@dataclasses.dataclass(frozen=True)
class FitSet:
    """States and parameter sets the attribution is fitted on, with the reference there.

    Attributes:
        params: Parameter sets (the first is the nominal one).
        q: Positions per set, each ``(n, 2)`` [m].
        qd: Velocities per set, each ``(n, 2)`` [m/s].
        ref: Reference entries per set, ``{entry: (n,)}``.
    """

    params: tuple[Parameters, ...]
    q: tuple[np.ndarray, ...]
    qd: tuple[np.ndarray, ...]
    ref: tuple[dict[str, np.ndarray], ...]


def perturbed_parameters(params: Parameters, n: int, seed: int, spread: float = 0.25) -> list[Parameters]:
    """``n`` seeded parameter sets near ``params``: each length, mass and inertia scaled by
    a factor in ``[1 - spread, 1 + spread]`` (the actuator box kept), redrawn until valid."""
    rng = np.random.default_rng(seed)
    names = ("l", "r2", "r4", "dy", "m1", "m2", "m3", "m4", "mp", "I2", "I4")
    out = []
    for _ in range(1000 * max(n, 1)):
        if len(out) == n:
            break
        f = rng.uniform(1 - spread, 1 + spread, size=len(names))
        try:
            cand = params.replace(**{k: getattr(params, k) * x for k, x in zip(names, f)})
        except ParameterError:
            continue
        # Keep clear of the singular stretched-out pose (sin theta2 -> 0) so no set dominates the fit.
        if (cand.d3_max - cand.d1_min) / (2 * cand.l) > 0.9:
            continue
        out.append(cand)
    return out


def build_fit_set(
    params: Parameters,
    n_sets: int,
    n_states: int,
    seed: int,
    qd_max: float,
    reference: Callable[[Parameters], object] | None,
) -> FitSet:
    """Nominal plus ``n_sets`` perturbed parameter sets, ``n_states`` random states each.

    ``reference(params)`` gives the reference model of a parameter set (default the
    cached Pinocchio :class:`~ppm_pin.ReferenceModel`); its values are cached in memory.
    """
    from .reference_data import reference_data, reference_model

    factory = reference_model if reference is None else reference
    sets = [params] + perturbed_parameters(params, n_sets, seed + 7919)
    qs, qds, refs = [], [], []
    for k, p in enumerate(sets):
        spec = SampleSpec(n_states=n_states, grid=0, qd_max=qd_max, seed=seed + 1 + k)
        data = reference_data(p, spec, None if reference is None else factory(p))
        M, C = data.M, data.C
        qs.append(data.sample.q)
        qds.append(data.sample.qd)
        refs.append({"M11": M[:, 0, 0], "M12": M[:, 0, 1], "M21": M[:, 1, 0], "M22": M[:, 1, 1],
                     "C1": C[:, 0], "C2": C[:, 1]})
    return FitSet(tuple(sets), tuple(qs), tuple(qds), tuple(refs))


@dataclasses.dataclass(frozen=True)
class Edit:
    """One change to a printed entry that the fit found (printed convention).

    Attributes:
        entry: The candidate's (printed) entry.
        kind: Finding kind (``"sign"``, ``"coefficient"``, ``"dimension"``, ``"form"``,
            ``"extra-term"``, ``"missing-term"``).
        term: The printed term edited (``None`` for a missing term).
        old: The printed expression (``None`` for a missing term).
        new: The corrected expression (``0`` to drop the term).
        coefficient: Fitted coefficient (``delta`` of the printed term, or ``b`` of the added shape).
        label: How the edit was found (``"dimension repair: times 1/r2"``, ``"library: derived"``).
        uses_library_auxiliaries: ``new`` must be evaluated with the library's auxiliary definitions.
    """

    entry: str
    kind: str
    term: ModelTerm | None
    old: sp.Expr | None
    new: sp.Expr
    coefficient: float
    label: str
    uses_library_auxiliaries: bool = False


@dataclasses.dataclass(frozen=True)
class EntryAttribution:
    """Result of fitting one entry's residual.

    Attributes:
        entry: Our entry (this toolkit's convention).
        source: The candidate's entry it comes from (``convention.source``).
        explained: True when an exact explanation was found.
        stage: 1-4, the edit family that sufficed (0 when not explained).
        residual_before: Max |residual| relative to the entry scale, before the fit.
        residual_after: Max |residual| relative after the (rounded) fit.
        edits: The edits, empty when not explained.
        n_columns: Columns offered / kept in the last stage tried.
    """

    entry: str
    source: str
    explained: bool
    stage: int
    residual_before: float
    residual_after: float
    edits: tuple[Edit, ...]
    n_columns: tuple[int, int]


@dataclasses.dataclass(frozen=True)
class _Column:
    kind: str  # "term", "repair", "library", "variant", "piece"
    expr: sp.Expr  # printed-convention expression added with coefficient 1
    term: ModelTerm | None
    label: str
    stage: int
    trusted_aux: bool = False


def _dims_ok(expr, entry, library: AttributionLibrary) -> bool:
    try:
        return dimension_of(expr, library.symbol_dimensions) == ENTRY_DIMENSIONS[entry]
    except DimensionIssue:
        return False


def _repairs(t: ModelTerm, entry: str, library: AttributionLibrary) -> list[tuple[sp.Expr, str]]:
    try:
        have = dict(dimension_of(t.expr, library.symbol_dimensions))
    except DimensionIssue:
        return []
    want = dict(ENTRY_DIMENSIONS[entry])
    other = {k for k in set(have) | set(want) if k != "length" and have.get(k, 0) != want.get(k, 0)}
    k = want.get("length", 0) - have.get("length", 0)
    if other or k == 0:
        return []
    return [(t.expr * L**k, f"dimension repair: times {L}^{k}" if k != 1 else f"dimension repair: times {L}")
            for L in library.length_symbols]


def _pieces(expr: sp.Expr, library: AttributionLibrary) -> list[sp.Expr]:
    pieces = [sp.expand(p * sp.diff(expr, p)) for p in library.inertial_symbols if expr.has(p)]
    pieces = [p for p in pieces if p != 0]
    if len(pieces) < 2 or sp.expand(expr - sum(pieces)) != 0:
        return []
    return pieces


def _columns(entry: str, src: str, sign: int, terms: TermSet, library: AttributionLibrary) -> list[_Column]:
    cols: list[_Column] = []
    own = terms.terms[src]
    for t in own:
        cols.append(_Column("term", t.expr, t, "printed term", 1))
    for t in own:
        if not _dims_ok(t.expr, entry, library):
            cols += [_Column("repair", e, t, lab, 1) for e, lab in _repairs(t, entry, library)]
    for expr, origin in library.shapes.get(entry, ()):
        cols.append(_Column("library", sign * expr, None, f"library: {origin}", 2, trusted_aux=True))
    for e in ENTRIES:
        for t in terms.terms[e]:
            if _dims_ok(t.expr, entry, library):
                cols.append(_Column("library", t.expr, None, f"printed in {t.where} ({e})", 2))
    for t in own:
        if not _dims_ok(t.expr, entry, library):
            continue
        for f, lab in library.factors:
            cols.append(_Column("variant", t.expr * f, t, f"factor variant: {lab}", 3))
        if library.mirror:
            m = t.expr.xreplace(dict(library.mirror))
            if sp.simplify(m - t.expr) != 0:
                cols.append(_Column("variant", m, t, "mirror: subscripts 2<->4 and 1<->3 swapped", 3))
    for t in own:
        cols += [_Column("piece", p, t, "part of a grouped term", 4) for p in _pieces(t.expr, library)]
    for expr, origin in library.shapes.get(entry, ()):
        cols += [_Column("library", sign * p, None, f"library: part of {origin}", 4, trusted_aux=True)
                 for p in _pieces(expr, library)]
    return [c for c in cols if c.kind == "term" or _dims_ok(c.expr, entry, library)]


def _stacked(fit: FitSet):
    """All fit rows at once: states and, per row, the parameter values of its set."""
    q = np.concatenate(fit.q)
    qd = np.concatenate(fit.qd)
    names = ("l", "r2", "r4", "dy", "m1", "m2", "m3", "m4", "mp", "I2", "I4",
             "d1_min", "d1_max", "d3_min", "d3_max")
    rows = types.SimpleNamespace(**{
        n: np.concatenate([np.full(x.shape[0], getattr(p, n)) for p, x in zip(fit.params, fit.q)]) for n in names
    })
    return q, qd, rows


def _evaluate(cols: Sequence[_Column], terms: TermSet, library: AttributionLibrary, fit: FitSet,
              sign: int, row_scale: np.ndarray) -> np.ndarray:
    q, qd, rows = _stacked(fit)
    exprs = []
    for c in cols:
        expr = c.expr
        if c.trusted_aux and library.auxiliary:
            expr = expr.xreplace(dict(library.auxiliary))
        exprs.append(terms.expand_auxiliaries(expr))
    A = evaluate_expressions(tuple(exprs), terms.state_symbols, q, qd, rows)
    return sign * A / row_scale[:, None]


def _independent(A: np.ndarray) -> list[int]:
    """Indices of columns kept, in order, dropping any in the span of those before it."""
    keep, Q = [], np.zeros((A.shape[0], 0))
    for k in range(A.shape[1]):
        v = A[:, k]
        n = np.linalg.norm(v)
        if not np.isfinite(n) or n == 0.0:
            continue
        v = v / n
        for _ in range(2):
            v = v - Q @ (Q.T @ v)
        w = np.linalg.norm(v)
        if w > DEPENDENCE_TOL:
            keep.append(k)
            Q = np.column_stack([Q, v / w])
    return keep


def _round(x: float) -> sp.Expr:
    f = Fraction(float(x)).limit_denominator(MAX_DENOMINATOR)
    if abs(float(f) - x) <= _ROUND_TOL * max(1.0, abs(x)):
        return sp.Rational(f.numerator, f.denominator)
    return sp.Float(x, 12)


def _edits(src: str, cols: list[_Column], coef: dict[int, sp.Expr], terms: TermSet,
           entry: str, library: AttributionLibrary) -> list[Edit]:
    edits: list[Edit] = []
    by_term: dict[int, list[int]] = {}
    for k, c in enumerate(cols):
        if c.term is not None and c.kind != "term":
            by_term.setdefault(id(c.term), []).append(k)
    for k, c in enumerate(cols):
        if c.kind != "term":
            continue
        t = c.term
        delta = coef.get(k, sp.S.Zero)
        extras = [j for j in by_term.get(id(t), []) if coef.get(j, 0) != 0]
        if delta == 0 and not extras:
            continue
        new = sp.expand((1 + delta) * t.expr) if delta != -1 else sp.S.Zero
        new = new + sum((coef[j] * cols[j].expr for j in extras), sp.S.Zero)
        new = sp.factor_terms(new)
        wrong_units = not _dims_ok(t.expr, entry, library)
        if extras:
            kind = "dimension" if wrong_units else "form"
            label = "; ".join(sorted({cols[j].label for j in extras}))
        elif delta == -2:
            kind, label = "sign", "sign flip (coefficient -1 times the printed term)"
        elif delta == -1:
            kind, label = "extra-term", "printed term absent from the reference"
        else:
            kind, label = "coefficient", f"coefficient {sp.sstr(1 + delta)} times the printed term"
        if wrong_units and kind not in ("dimension",):
            kind = "dimension"
        edits.append(Edit(src, kind, t, t.expr, new, float(delta), label))
    for k, c in enumerate(cols):
        if c.term is None and coef.get(k, 0) != 0:
            edits.append(Edit(src, "missing-term", None, None, sp.factor_terms(coef[k] * c.expr),
                              float(coef[k]), c.label, uses_library_auxiliaries=c.trusted_aux))
    return edits


def attribute_entry(
    entry: str,
    terms: TermSet,
    convention: RowConvention,
    fit: FitSet,
    library: AttributionLibrary,
) -> EntryAttribution:
    """Fit the residual of our ``entry`` by edits of the candidate's printed terms (see module doc)."""
    src, sign = convention.source(entry)
    scales = [float(np.sqrt(np.mean(r[entry] ** 2))) or 1.0 for r in fit.ref]
    row_scale = np.concatenate([np.full(q.shape[0], s) for q, s in zip(fit.q, scales)])
    ref = np.concatenate([r[entry] for r in fit.ref]) / row_scale
    q_all, qd_all, rows = _stacked(fit)
    cand = sign * terms.entry_columns(src, q_all, qd_all, rows).sum(axis=1) / row_scale
    r = ref - cand
    before = float(np.max(np.abs(r)))
    all_cols = _columns(entry, src, sign, terms, library)
    A_all = _evaluate(all_cols, terms, library, fit, sign, row_scale)
    # Rows of the held-out parameter sets only check a fit: an explanation that merely interpolates
    # (more state-independent columns than parameter sets) fails there.
    sizes = [q.shape[0] for q in fit.q]
    n_hold = len(sizes) // HOLDOUT_FRACTION if len(sizes) >= 2 * HOLDOUT_FRACTION else 0
    split = int(np.sum(sizes[: len(sizes) - n_hold]))
    last = (len(all_cols), 0)
    for stage in (1, 2, 3, 4):
        idx = [k for k, c in enumerate(all_cols) if c.stage <= stage]
        A = A_all[:, idx]
        keep = _independent(A[:split])
        last = (len(idx), len(keep))
        x, *_ = np.linalg.lstsq(A[:split, keep], r[:split], rcond=None)
        if not np.all(np.isfinite(x)):
            continue
        rounded = [_round(v) for v in x]
        xr = np.array([float(v) for v in rounded])
        after = float(np.max(np.abs(r - A[:, keep] @ xr)))
        if after > EXPLAIN_TOL:
            after_raw = float(np.max(np.abs(r - A[:, keep] @ x)))
            if after_raw > EXPLAIN_TOL:
                continue
            rounded, after = [sp.Float(v, 15) for v in x], after_raw
        cols = [all_cols[k] for k in idx]
        coef = {keep[i]: v for i, v in enumerate(rounded) if v != 0}
        edits = _edits(src, cols, coef, terms, entry, library)
        return EntryAttribution(entry, src, True, stage, before, after, tuple(edits), last)
    return EntryAttribution(entry, src, False, 0, before, before, (), last)


def fit_black_box(
    entry: str,
    residual: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    params: Parameters,
    library: AttributionLibrary,
    state_symbols,
    scale: float,
) -> tuple[list[tuple[str, float]], float]:
    """Fit a residual ``(N,)`` at fixed parameters by the library's shapes of ``entry``.

    Returns ``([(shape text, coefficient), ...], max |fit residual| / scale)``. At fixed
    parameters shapes that differ only in their parameters (all constants) merge; the
    first one of a dependent group stands for the group.
    """
    shapes = [e for e, _ in library.shapes.get(entry, ())]
    aux = dict(library.auxiliary)
    exprs = []
    for e in shapes:
        for _ in range(8):
            if not (e.free_symbols & set(aux)):
                break
            e = e.xreplace(aux)
        exprs.append(e)
    if not exprs:
        return [], float(np.max(np.abs(residual))) / scale
    A = evaluate_expressions(tuple(exprs), state_symbols, q, qd, params) / scale
    r = residual / scale
    keep = _independent(A)
    x, *_ = np.linalg.lstsq(A[:, keep], r, rcond=None)
    after = float(np.max(np.abs(r - A[:, keep] @ x)))
    fitted = [(sp.sstr(shapes[k]), float(v)) for k, v in zip(keep, x) if abs(v) > 1e-9]
    return fitted, after
