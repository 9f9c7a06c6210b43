"""Attribution of a model's error to its printed terms, by exact least squares.

For one entry ``e`` (say ``M11``) the residual ``r = e_ref - e_cand`` is
fitted, over the workspace **and over several parameter sets**, by a linear
combination of columns (each an expression evaluated at every state):

.. math:: r(x, p) \\approx \\sum_k \\delta_k\\,t_k(x, p) + \\sum_j b_j\\,v_j(x, p),

where ``t_k`` are the candidate's printed terms (``delta_k = -2`` is a sign
flip, ``-1`` a term to drop, anything else a coefficient change) and ``v_j``
are the edits of :mod:`ppm_pin.paper.validation.library` (dimension repairs,
library shapes, factor variants, split terms). Why several parameter sets:
over the workspace alone, ``m1``, ``mp/4`` and ``m2 r2/l`` are all constants
and cannot be told apart; as functions of the parameters they can. The
reference is re-evaluated for a few seeded, perturbed parameter sets
(Pinocchio, cached), the candidate through its terms.

Columns are taken in order of preference and a column in the span of those
before it is dropped (Gram-Schmidt), so the basis is linearly independent and
the least-squares solution unique: the fit prefers editing a printed term to
adding a library term. The search is for the *fewest* edit groups (a
printed term with its variants, or one library shape): every combination of
up to :data:`MAX_GROUPS` groups, fewest first, printed terms before library
shapes; beyond that, whole edit families in several orders
(:data:`FAMILY_ORDERS`), keeping the explanation with the fewest edits.
Coefficients are rounded to simple fractions and the fit is re-checked
with the rounded values, on the fitted parameter sets and on held-out ones,
so an explanation is either exact (to :data:`_EXPLAIN_TOL`) or not claimed.
"""

from __future__ import annotations

import dataclasses
import itertools
import types
from collections.abc import Callable, Sequence
from fractions import Fraction

import numpy as np
import sympy as sp

from ...errors import ParameterError
from ...models.interface import DynamicsModel
from ..models.closed_form import ENTRIES
from ..parameters import Parameters
from ..symbolic.terms import ModelTerm, TermSet, evaluate_expressions
from .conventions import RowConvention
from .dimensions import _ENTRY_DIMENSIONS, _DimensionIssue, dimension_of
from .library import AttributionLibrary
from .sampling import SampleSpec

__all__ = ["perturbed_parameters"]

_EXPLAIN_TOL = 1e-10
"""Largest fit residual, relative to the RMS of the reference entry (per parameter set), of an explanation."""
_DEPENDENCE_TOL = 1e-7
"""A column whose normalised part outside the span of the preferred columns is below this is dropped."""
_MAX_DENOMINATOR = 24
"""Fitted coefficients are rounded to fractions with at most this denominator (then re-checked)."""
_ROUND_TOL = 1e-6
MAX_GROUPS = 3
"""Explanations with up to this many edit groups are searched exhaustively (fewest first)."""
FAMILY_ORDERS = ((1,), (1, 3), (1, 2), (1, 3, 2), (1, 4), (1, 3, 4), (1, 2, 4), (1, 3, 2, 4))
"""Edit families tried (1: printed terms and dimension repairs, 2: library shapes, 3: factor and
mirror variants, 4: split terms), each order giving a basis; the exact explanation with the fewest
edits wins (the first such on a tie), so a family never hides a simpler explanation in another."""
HOLDOUT_FRACTION = 3
"""One parameter set in this many is held out of the fit and only used to check it."""


@dataclasses.dataclass(frozen=True)
class _FitSet:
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
    out: list[Parameters] = []
    for _ in range(1000 * max(n, 1)):
        if len(out) == n:
            break
        f = rng.uniform(1 - spread, 1 + spread, size=len(names))
        try:
            cand = params.scaled(dict(zip(names, f)))
        except ParameterError:
            continue
        # Keep clear of the singular stretched-out pose (sin theta2 -> 0) so no set dominates the fit.
        if (cand.d3_max - cand.d1_min) / (2 * cand.l) > 0.9:
            continue
        out.append(cand)
    return out


def _build_fit_set(
    params: Parameters,
    n_sets: int,
    n_states: int,
    seed: int,
    qd_max: float,
    reference: Callable[[Parameters], DynamicsModel] | None,
) -> _FitSet:
    """Nominal plus ``n_sets`` perturbed parameter sets, ``n_states`` random states each.

    ``reference(params)`` gives the reference model of a parameter set (default the
    cached Pinocchio :class:`~ppm_pin.ReferenceModel`); its values are cached in memory.
    """
    from .reference_data import _reference_model, reference_data

    factory = _reference_model if reference is None else reference
    sets = [params] + perturbed_parameters(params, n_sets, seed + 7919)
    qs, qds, refs = [], [], []
    for k, p in enumerate(sets):
        spec = SampleSpec(n_states=n_states, grid=0, qd_max=qd_max, seed=seed + 1 + k)
        data = reference_data(p, spec, None if reference is None else factory(p))
        M, C = data.M, data.C
        qs.append(data.sample.q)
        qds.append(data.sample.qd)
        refs.append(
            {
                "M11": M[:, 0, 0],
                "M12": M[:, 0, 1],
                "M21": M[:, 1, 0],
                "M22": M[:, 1, 1],
                "C1": C[:, 0],
                "C2": C[:, 1],
            }
        )
    return _FitSet(tuple(sets), tuple(qs), tuple(qds), tuple(refs))


@dataclasses.dataclass(frozen=True)
class _Edit:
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
class _EntryAttribution:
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
    edits: tuple[_Edit, ...]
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
        return dimension_of(expr, library.symbol_dimensions) == _ENTRY_DIMENSIONS[entry]
    except _DimensionIssue:
        return False


def _repairs(t: ModelTerm, entry: str, library: AttributionLibrary) -> list[tuple[sp.Expr, str]]:
    try:
        have = dict(dimension_of(t.expr, library.symbol_dimensions))
    except _DimensionIssue:
        return []
    want = dict(_ENTRY_DIMENSIONS[entry])
    other = {k for k in set(have) | set(want) if k != "length" and have.get(k, 0) != want.get(k, 0)}
    k = want.get("length", 0) - have.get("length", 0)
    if other or k == 0:
        return []
    return [
        (t.expr * L**k, f"dimension repair: times {L}^{k}" if k != 1 else f"dimension repair: times {L}")
        for L in library.length_symbols
    ]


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
    # A shape the model itself prints elsewhere is the likelier missing term, so it comes first.
    for e in ENTRIES:
        for t in terms.terms[e]:
            if _dims_ok(t.expr, entry, library):
                cols.append(_Column("library", t.expr, None, f"printed in {t.where} ({e})", 2))
    for expr, origin in library.shapes.get(entry, ()):
        cols.append(_Column("library", sign * expr, None, f"library: {origin}", 2, trusted_aux=True))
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
        cols += [
            _Column("library", sign * p, None, f"library: part of {origin}", 4, trusted_aux=True)
            for p in _pieces(expr, library)
        ]
    return [c for c in cols if c.kind == "term" or _dims_ok(c.expr, entry, library)]


def _stacked(fit: _FitSet):
    """All fit rows at once: states and, per row, the parameter values of its set."""
    q = np.concatenate(fit.q)
    qd = np.concatenate(fit.qd)
    names = [f.name for f in dataclasses.fields(Parameters)]
    rows = types.SimpleNamespace(
        **{
            n: np.concatenate([np.full(x.shape[0], getattr(p, n)) for p, x in zip(fit.params, fit.q)])
            for n in names
        }
    )
    return q, qd, rows


def _evaluate(
    cols: Sequence[_Column],
    terms: TermSet,
    library: AttributionLibrary,
    fit: _FitSet,
    sign: int,
    row_scale: np.ndarray,
) -> np.ndarray:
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
    return _gram_schmidt(A)[0]


def _gram_schmidt(A: np.ndarray):
    """Kept column indices, orthonormal ``Q`` and upper-triangular ``R`` with ``A[:, keep] / norms = Q R``."""
    keep, rs, norms = [], [], []
    n_rows = A.shape[0]
    Q = np.zeros((n_rows, 0))
    for k in range(A.shape[1]):
        v = A[:, k]
        n = np.linalg.norm(v)
        if not np.isfinite(n) or n == 0.0:
            continue
        v = v / n
        coeff = np.zeros(Q.shape[1])
        for _ in range(2):  # twice is enough (Kahan-Parlett)
            c = Q.T @ v
            v = v - Q @ c
            coeff += c
        w = np.linalg.norm(v)
        if w > _DEPENDENCE_TOL:
            keep.append(k)
            norms.append(n)
            rs.append(np.append(coeff, w))
            Q = np.column_stack([Q, v / w])
    R = np.zeros((len(keep), len(keep)))
    for j, col in enumerate(rs):
        R[: j + 1, j] = col
    return keep, Q, R, np.array(norms)


def _least_squares(A: np.ndarray, r: np.ndarray):
    """``keep, x`` minimising ``|A[:, keep] x - r|`` over an independent subset of columns (no LAPACK SVD)."""
    keep, Q, R, norms = _gram_schmidt(A)
    if not keep:
        return keep, np.zeros(0)
    y = np.linalg.solve(R, Q.T @ r) if len(keep) > 1 else (Q.T @ r) / R[0, 0]
    return keep, y / norms


def _groups(cols: list[_Column], A: np.ndarray) -> list[list[int]]:
    """Edit groups: each printed term with its repairs/variants/parts, then each distinct library shape."""
    by_term: dict[int, list[int]] = {}
    library: list[int] = []
    for k, c in enumerate(cols):
        if c.term is not None:
            by_term.setdefault(id(c.term), []).append(k)
        else:
            library.append(k)
    norms = np.linalg.norm(A, axis=0)
    distinct: list[int] = []
    for k in library:
        if not np.isfinite(norms[k]) or norms[k] == 0.0:
            continue
        v = A[:, k] / norms[k]
        # The same shape printed in several entries (or in the trusted model) is one group.
        if all(abs(abs(float(v @ (A[:, j] / norms[j]))) - 1.0) > 1e-12 for j in distinct):
            distinct.append(k)
    return list(by_term.values()) + [[k] for k in distinct]


def _round(x: float) -> sp.Expr:
    f = Fraction(float(x)).limit_denominator(_MAX_DENOMINATOR)
    if abs(float(f) - x) <= _ROUND_TOL * max(1.0, abs(x)):
        return sp.Rational(f.numerator, f.denominator)
    return sp.Float(x, 12)


def _edits(
    src: str,
    cols: list[_Column],
    coef: dict[int, sp.Expr],
    terms: TermSet,
    entry: str,
    library: AttributionLibrary,
) -> list[_Edit]:
    edits: list[_Edit] = []
    by_term: dict[int, list[int]] = {}
    for k, c in enumerate(cols):
        if c.term is not None and c.kind != "term":
            by_term.setdefault(id(c.term), []).append(k)
    for k, c in enumerate(cols):
        t = c.term
        if c.kind != "term" or t is None:  # a "term" column always carries its printed term
            continue
        delta = coef.get(k, sp.S.Zero)
        extras = [j for j in by_term.get(id(t), []) if coef.get(j, 0) != 0]
        if delta == 0 and not extras:
            continue
        new = (1 + delta) * t.expr if delta != -1 else sp.S.Zero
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
        edits.append(_Edit(src, kind, t, t.expr, new, float(delta), label))
    for k, c in enumerate(cols):
        if c.term is None and coef.get(k, 0) != 0:
            edits.append(
                _Edit(
                    src,
                    "missing-term",
                    None,
                    None,
                    sp.factor_terms(coef[k] * c.expr),
                    float(coef[k]),
                    c.label,
                    uses_library_auxiliaries=c.trusted_aux,
                )
            )
    return edits


def _attribute_entry(
    entry: str,
    terms: TermSet,
    convention: RowConvention,
    fit: _FitSet,
    library: AttributionLibrary,
) -> _EntryAttribution:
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

    def try_columns(idx):
        A = A_all[:, idx]
        keep, x = _least_squares(A[:split], r[:split])
        if not np.all(np.isfinite(x)):
            return None
        rounded = [_round(v) for v in x]
        after = float(np.max(np.abs(r - A[:, keep] @ np.array([float(v) for v in rounded]))))
        if after > _EXPLAIN_TOL:
            after_raw = float(np.max(np.abs(r - A[:, keep] @ x)))
            if after_raw > _EXPLAIN_TOL:
                return None
            rounded, after = [sp.Float(v, 15) for v in x], after_raw
        cols = [all_cols[k] for k in idx]
        coef = {keep[i]: v for i, v in enumerate(rounded) if v != 0}
        # Simplicity on a tie: fewer variant/library coefficients, then fewer coefficients.
        score = (sum(1 for j in coef if cols[j].kind != "term"), len(coef))
        return _edits(src, cols, coef, terms, entry, library), after, (len(idx), len(keep)), score

    # 1) The fewest edit groups (a printed term with its variants, or one library shape) that explain
    #    the residual exactly; the simplest such (ties: printed terms before library shapes).
    groups = _groups(all_cols, A_all[:split])
    for k in range(1, MAX_GROUPS + 1):
        best = None
        for combo in itertools.combinations(range(len(groups)), k):
            idx = [j for g in combo for j in groups[g]]
            found = try_columns(idx)
            if found is not None and (best is None or found[3] < best[0][3]):
                best = (found, idx)
        if best is not None:
            (edits, after, last, _), idx = best
            stage = max(all_cols[j].stage for j in idx)
            return _EntryAttribution(entry, src, True, stage, before, after, tuple(edits), last)
    # 2) More edits than that: whole families at once, in several orders; the fewest edits wins.
    best_family: _EntryAttribution | None = None
    for order in FAMILY_ORDERS:
        idx = [k for fam in order for k, c in enumerate(all_cols) if c.stage == fam]
        found = try_columns(idx)
        if found is None:
            continue
        edits, after, last, _ = found
        if best_family is None or len(edits) < len(best_family.edits):
            best_family = _EntryAttribution(entry, src, True, max(order), before, after, tuple(edits), last)
    if best_family is not None:
        return best_family
    return _EntryAttribution(entry, src, False, 0, before, before, (), last)


def _fit_black_box(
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
    keep, x = _least_squares(A, r)
    after = float(np.max(np.abs(r - A[:, keep] @ x)))
    fitted = [(sp.sstr(shapes[k]), float(v)) for k, v in zip(keep, x) if abs(v) > 1e-9]
    return fitted, after
