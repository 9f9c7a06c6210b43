"""A candidate right in other coordinates or units, detected from the data: :func:`_detect_coordinate_map`.

A model can be right and still unusable as given: its coordinates in another order, one of
them measured the other way, a length in mm, every mass in grams. Such a model is the
reference under a known map, and the map, not an error, should be reported. With ``q`` and
``v`` the reference's coordinates and the candidate's

.. math:: q_c = T q,\\quad v_c = T v,\\qquad F_c = k\\,R\\,T^{-T} F,

(``T`` a signed permutation or a diagonal of unit factors on the joint coordinates, a
free-flyer root's untouched; ``R`` a diagonal on the candidate's rows; ``k`` a number), the
candidate's values map back to the reference's coordinates as

.. math:: M = T^T R^{-1} M_c(T q)\\, T / k,\\qquad b = T^T R^{-1} b_c(T q, T v) / k.

Maps tried, each alone from the identity (the candidate evaluated at the mapped states of a
subset of the sample, :data:`_SEARCH_STATES`), simplest first:

1. ``T`` a signed permutation (``coordinate-order``, ``coordinate-sign``): every one for up to
   :data:`_FULL_SEARCH_UP_TO` joint coordinates, else each single reversal and each single swap;
   a reversed coordinate is ``q -> -q`` about the same zero;
2. ``k`` fitted by least squares (``scale``): every entry the same multiple of the reference's
   (masses in g for kg: ``k = 1000``);
3. ``R`` signs (``force-sign``): a generalised force defined the other way, its row of ``M`` and
   ``b`` negated (the coordinates as the reference's; up to :data:`_FULL_SEARCH_UP_TO` rows);
4. ``T`` a unit factor on one coordinate (``coordinate-unit``): :data:`_LENGTH_UNITS` on a length,
   :data:`_ANGLE_UNITS` on an angle;
5. ``R`` fitted per row (``force-unit``): a row in another force unit;
6. when none of these explains, compositions: a signed permutation of step 1 *and* a unit factor
   of step 4 on one coordinate (a tripod's slides reordered and one of them in mm). They are
   many (47 signed permutations times 12 units for three lengths), so each is first screened on
   :data:`_SCREEN_STATES` states (a map that explains, or partly explains, on the subset cannot
   fail the screen's bounds), and only units the magnitudes allow are tried: a coordinate in a
   unit ``f`` times the reference's has ``M_ii`` ``1 / f^2`` times the reference's diagonal entry
   it maps to, so a unit whose ``f^2`` puts the candidate's ``M_ii`` (median over the states it
   takes) more than :data:`_MAGNITUDE_BAND` from every reference diagonal scale is not tried.

A fitted factor within :data:`_SNAP_RANGE` of a common unit ratio (:data:`_SCALE_UNITS`,
:data:`_FORCE_UNITS`) is tried at that ratio, and named when the data match it. A map *explains*
the candidate when, undone, every entry is within ``tol`` of its scale (on the subset, then
verified on the whole sample); of several that do, the first in the order above is reported. A
map *partly explains* it when it leaves an RMS relative error below :data:`_PARTIAL_LIMIT` and
cuts it by :data:`_PARTIAL_GAIN` or more: another error remains, and the rest of the diagnosis
runs on the candidate with the map undone. Only a map without an unnamed fitted factor can
explain in part (a factor fitted to, say, a heavier body of a one-coordinate mechanism cuts the
error but is no unit).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Iterator

import numpy as np

from .named_findings import NamedFinding

__all__ = ["CoordinateMap"]

_SEARCH_STATES = 48
"""States of the sample the maps are tried on (the best is then checked on every state)."""
_FULL_SEARCH_UP_TO = 4
"""Every signed permutation is tried for up to this many joint coordinates (384 maps at 4)."""
_PARTIAL_GAIN = 10.0
"""A map that cuts the RMS relative error by this factor, without making it pass, partly explains it ..."""
_PARTIAL_LIMIT = 0.5
"""... when the RMS relative error left is below this (the candidate mostly agrees once the map is undone)."""
_SNAP_RANGE = 1e-2
"""A fitted factor within this relative distance of a named unit ratio is tried at that ratio."""
_FACTOR_MATCH = 1e-6
"""A fitted factor is a unit ratio when within this relative distance of it."""
_TIE = 1e-6
"""Maps whose RMS relative errors are within this relative distance fit the data equally (a symmetry
of the mechanism: a tripod's slides mirrored); the simplest of them is reported, the others named."""
_SCREEN_STATES = 4
"""States of the subset a composite map is screened on before it is tried on all of the subset."""
_MAGNITUDE_BAND = 30.0
"""Largest ratio, either way, between a candidate's ``M_ii`` times ``f^2`` and a reference diagonal
entry's scale for a unit ``f`` on coordinate ``i`` to be tried in a composite map (``M`` changes
by less over a sampled box; the units tried are further apart: 1550 for inches, 3283 for degrees)."""

_LENGTH_UNITS = ((1e3, "mm for m"), (1e2, "cm for m"), (1e-3, "km for m"), (1 / 0.0254, "inches for m"))
"""Unit factors tried on a length coordinate: (candidate value per reference value, name)."""
_ANGLE_UNITS = ((180.0 / math.pi, "degrees for radians"), (1.0 / (2.0 * math.pi), "turns for radians"))
"""Unit factors tried on an angle coordinate."""
_SCALE_UNITS = (
    (1e3, "g for kg: masses in grams"),
    (1e-3, "t for kg (or kg entered where g were meant)"),
    (9.80665, "kgf for kg: weights in N entered as masses"),
    (1.0 / 9.80665, "masses divided by g = 9.80665 m/s^2"),
    (1e6, "mg for kg"),
)
"""Named factors of the whole model (candidate over reference)."""
_FORCE_UNITS = {
    True: ((1e3, "mN for N"), (1e-3, "kN for N")),
    False: (
        (1e3, "N mm for N m"),
        (1e-3, "kN m for N m"),
        (math.pi / 180.0, "N m per degree for N m per radian"),
    ),
}
"""Named factors of one row (its force unit), by whether the row's coordinate is a length."""


@dataclasses.dataclass(frozen=True)
class CoordinateMap:
    """The map of the module docstring on the joint coordinates (a free-flyer root's excluded).

    Attributes:
        order: Candidate joint coordinate ``i`` is reference joint coordinate ``order[i]``.
        factors: ``v_c[i] = factors[i] * v[order[i]]`` (a sign, a unit factor, or both).
        rows: ``R``: the candidate's row ``i`` is ``rows[i]`` times its row in the mapped coordinates.
        scale: ``k``.
        root: Leading velocity coordinates of a free-flyer root (6, or 0), not mapped.
    """

    order: tuple[int, ...]
    factors: tuple[float, ...]
    rows: tuple[float, ...]
    scale: float = 1.0
    root: int = 0

    @classmethod
    def identity(cls, n_joints: int, root: int = 0) -> CoordinateMap:
        return cls(tuple(range(n_joints)), (1.0,) * n_joints, (1.0,) * (n_joints + root), 1.0, root)

    @property
    def is_identity(self) -> bool:
        return (
            self.order == tuple(range(len(self.order)))
            and all(f == 1.0 for f in self.factors)
            and all(r == 1.0 for r in self.rows)
            and self.scale == 1.0
        )

    def matrix(self) -> np.ndarray:
        """``T`` on all velocity coordinates, ``(nv, nv)``: ``v_c = T v``."""
        n = len(self.order)
        T = np.eye(self.root + n)
        J = np.zeros((n, n))
        J[np.arange(n), self.order] = self.factors
        T[self.root :, self.root :] = J
        return T

    def to_candidate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The candidate's coordinates of states ``(q, v)`` of the reference."""
        T = self.matrix()
        pos = 7 if self.root else 0  # a free-flyer root's position and quaternion
        qc = q.copy()
        qc[:, pos:] = q[:, pos:] @ T[self.root :, self.root :].T
        return qc, v @ T.T

    def to_reference(self, M: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The candidate's ``(M_c, b_c)`` at mapped states, in the reference's coordinates."""
        T = self.matrix()
        Rinv = 1.0 / (np.asarray(self.rows) * self.scale)
        M_r = np.einsum("ji,njk,kl->nil", T, Rinv[None, :, None] * M, T)
        b_r = np.einsum("ji,nj->ni", T, Rinv[None, :] * b)
        return M_r, b_r


Evaluate = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _errors(
    M: np.ndarray, b: np.ndarray, M_ref: np.ndarray, b_ref: np.ndarray, sM, sb
) -> tuple[float, float]:
    """(max relative error, RMS relative error) over every entry of the states given."""
    with np.errstate(invalid="ignore", over="ignore"):
        rel = np.concatenate([(np.abs(M - M_ref) / sM).reshape(len(M), -1), np.abs(b - b_ref) / sb], axis=1)
    if not np.isfinite(rel).all():
        return math.inf, math.inf
    return float(rel.max()), float(np.sqrt(np.mean(rel**2)))


def _unit_name(value: float, table) -> str | None:
    for factor, name in table:
        if abs(value / factor - 1.0) <= _FACTOR_MATCH:
            return name
    return None


def _signed_permutations(n: int):
    if n <= _FULL_SEARCH_UP_TO:
        for order in itertools.permutations(range(n)):
            for signs in itertools.product((1.0, -1.0), repeat=n):
                yield order, signs
        return
    ident = tuple(range(n))
    for i in range(n):
        yield ident, tuple(-1.0 if j == i else 1.0 for j in range(n))
    for i, j in itertools.combinations(range(n), 2):
        swapped = list(ident)
        swapped[i], swapped[j] = j, i
        yield tuple(swapped), (1.0,) * n


def _describe(m: CoordinateMap, names: tuple[str, ...], linear: tuple[bool, ...]) -> list[NamedFinding]:
    """The findings a map stands for, named (explains set by the caller)."""
    out: list[NamedFinding] = []
    r = m.root
    joints = names[r:]
    n = len(m.order)
    if m.order != tuple(range(n)):
        moved = [i for i in range(n) if m.order[i] != i]
        pairs = [
            f"{joints[m.order[i]]} <-> {joints[i]}"
            for i in moved
            if m.order[m.order[i]] == i and m.order[i] > i
        ]
        text = (
            f"the model's coordinates are the reference's in the order ({', '.join(joints[k] for k in m.order)}); "
            f"the reference's order is ({', '.join(joints)})"
        )
        if pairs and len(pairs) * 2 == len(moved):
            text += f": {', '.join(pairs)} swapped"
        out.append(
            NamedFinding(
                "coordinate-order",
                text,
                coordinates=tuple(joints[i] for i in moved),
                details={"order": [joints[k] for k in m.order]},
            )
        )
    reversed_ = [joints[m.order[i]] for i in range(n) if m.factors[i] < 0.0]
    if reversed_:
        out.append(
            NamedFinding(
                "coordinate-sign",
                f"{', '.join(reversed_)} reversed: the model's {' and '.join(reversed_)} "
                f"{'is' if len(reversed_) == 1 else 'are'} minus the reference's (measured the other way, "
                "about the same zero)",
                coordinates=tuple(reversed_),
                details={"reversed": reversed_},
            )
        )
    for i in range(n):
        f = abs(m.factors[i])
        if f != 1.0:
            c = joints[m.order[i]]
            table = _LENGTH_UNITS if linear[r + m.order[i]] else _ANGLE_UNITS
            unit = _unit_name(f, table) or f"a factor {f:.6g}"
            out.append(
                NamedFinding(
                    "coordinate-unit",
                    f"{c} in another unit: the model's {c} is {f:.6g} times the reference's ({unit})",
                    coordinates=(c,),
                    details={"coordinate": c, "factor": f, "unit": unit},
                )
            )
    flipped = [names[i] for i, s in enumerate(m.rows) if s == -1.0]
    if flipped:
        out.append(
            NamedFinding(
                "force-sign",
                f"the generalised force on {', '.join(flipped)} defined the other way: "
                f"{'its row' if len(flipped) == 1 else 'their rows'} of M and b negated",
                coordinates=tuple(flipped),
                details={"rows": flipped},
            )
        )
    scaled_rows = [(names[i], s) for i, s in enumerate(m.rows) if abs(s) not in (1.0,)]
    for c, s in scaled_rows:
        unit = _unit_name(s, _FORCE_UNITS[linear[names.index(c)]]) or f"a factor {s:.6g}"
        out.append(
            NamedFinding(
                "force-unit",
                f"the row of {c} (its generalised force) is {s:.6g} times the reference's ({unit})",
                coordinates=(c,),
                details={"coordinate": c, "factor": s, "unit": unit},
            )
        )
    if m.scale != 1.0:
        unit = _unit_name(m.scale, _SCALE_UNITS) or "no common unit ratio"
        out.append(
            NamedFinding(
                "scale",
                f"every entry of M and b is {m.scale:.6g} times the reference's ({unit})",
                details={"factor": m.scale, "unit": unit},
            )
        )
    return out


def _short(m: CoordinateMap, names: tuple[str, ...]) -> str:
    """``"order (b, a), factors (1, 57.3)"``: a map in a few words (its rows and scale when not 1)."""
    joints = names[m.root :]
    parts = [
        f"order ({', '.join(joints[k] for k in m.order)})",
        f"factors ({', '.join(f'{f:.6g}' for f in m.factors)})",
    ]
    if any(r != 1.0 for r in m.rows):
        parts.append(f"rows ({', '.join(f'{r:.6g}' for r in m.rows)})")
    if m.scale != 1.0:
        parts.append(f"scale {m.scale:.6g}")
    return ", ".join(parts)


def _factor_trials(fitted: float, table) -> list[float]:
    """The factors to try for a fitted one: the named unit ratio it is near (within
    :data:`_SNAP_RANGE`, its exact value), else the fitted value itself when it is not 1."""
    if not (math.isfinite(fitted) and fitted > 0.0):
        return []
    near = [f for f, _ in table if abs(fitted / f - 1.0) <= _SNAP_RANGE]
    if near:
        return near
    return [fitted] if abs(fitted - 1.0) > _FACTOR_MATCH else []


def _fit(c: np.ndarray, r: np.ndarray, w: np.ndarray) -> float:
    den = float(np.sum((r * w) ** 2))
    return float(np.sum(c * r * w**2) / den) if den > 0.0 else 1.0


def _plausible_units(M_c: np.ndarray, scale_M: np.ndarray, root: int) -> list[set[float]]:
    """Per candidate joint coordinate, the unit factors the magnitude of its ``M_ii`` allows (module
    docstring, step 6); every unit of both tables where the candidate gave no finite ``M_ii``."""
    n = M_c.shape[-1] - root
    diag_ref = np.diag(scale_M)[root:]
    out = []
    for i in range(n):
        values = np.abs(M_c[:, root + i, root + i])
        values = values[np.isfinite(values) & (values > 0.0)]
        units = {f for f, _ in _LENGTH_UNITS + _ANGLE_UNITS}
        if len(values):
            m = float(np.median(values))
            units = {
                f
                for f in units
                if any(abs(math.log(f * f * m / s)) <= math.log(_MAGNITUDE_BAND) for s in diag_ref if s > 0.0)
            }
        out.append(units)
    return out


def _composites(
    exact: Evaluate,
    ident: CoordinateMap,
    qs: np.ndarray,
    vs: np.ndarray,
    Ms: np.ndarray,
    bs: np.ndarray,
    M_c: np.ndarray,
    scale_M: np.ndarray,
    scale_b: np.ndarray,
    linear: tuple[bool, ...],
    tol: float,
    base: tuple[float, float],
) -> Iterator[CoordinateMap]:
    """Step 6: the maps of a signed permutation and a unit factor on one coordinate that pass the
    screen, in order (the fewest sign changes first)."""
    root, n = ident.root, len(ident.order)
    plausible = _plausible_units(M_c, scale_M, root)
    screen = np.linspace(0, len(qs) - 1, min(_SCREEN_STATES, len(qs))).round().astype(int)
    q4, v4, M4, b4 = qs[screen], vs[screen], Ms[screen], bs[screen]
    spread = math.sqrt(len(qs) / len(screen))  # an RMS over the subset bounds the screen's by this factor
    rms_bound = spread * min(_PARTIAL_LIMIT, base[1] / _PARTIAL_GAIN if math.isfinite(base[1]) else math.inf)
    maps = []
    for order, signs in sorted(_signed_permutations(n), key=lambda p: sum(s < 0 for s in p[1])):
        if order == tuple(range(n)) and all(s > 0 for s in signs):
            continue  # the identity: a unit alone was step 4
        for i in range(n):
            table = _LENGTH_UNITS if linear[root + order[i]] else _ANGLE_UNITS
            for unit, _ in table:
                if unit in plausible[i]:
                    factors = tuple(signs[j] * (unit if j == i else 1.0) for j in range(n))
                    maps.append(dataclasses.replace(ident, order=tuple(order), factors=factors))
    for m in maps:
        try:
            with np.errstate(all="ignore"):
                worst, rms = _errors(
                    *m.to_reference(*exact(*m.to_candidate(q4, v4))), M4, b4, scale_M, scale_b
                )
        except Exception:  # the candidate refuses a state under this map: not the map
            continue
        if worst <= tol or rms <= rms_bound:
            yield m


def _detect_coordinate_map(
    evaluate: Evaluate,
    q: np.ndarray,
    v: np.ndarray,
    M_ref: np.ndarray,
    b_ref: np.ndarray,
    scale_M: np.ndarray,
    scale_b: np.ndarray,
    names: tuple[str, ...],
    linear: tuple[bool, ...],
    tol: float,
    *,
    root: int = 0,
    exact: Evaluate | None = None,
) -> tuple[CoordinateMap | None, list[NamedFinding]]:
    """The map under which the candidate best matches the reference, if one explains it (module docstring).

    Args:
        evaluate: The candidate's checked values ``(q, v) -> (M, b)``.
        q: The sampled configurations ``(N, nq)`` (reference coordinates).
        v: The sampled velocities ``(N, nv)``.
        M_ref: The reference's mass matrices there ``(N, nv, nv)``.
        b_ref: The reference's bias forces there ``(N, nv)``.
        scale_M: Each mass-matrix entry's scale ``(nv, nv)``.
        scale_b: Each bias entry's scale ``(nv,)``.
        names: The velocity coordinates' names.
        linear: Whether each velocity coordinate is a length (True) or an angle.
        tol: The entries' relative tolerance.
        root: Leading velocity coordinates of a free-flyer root (not mapped).
        exact: The candidate's values as one call that raises where any state is refused (no
            per-state fallback), for the maps tried: a map under which the candidate refuses a
            state of the reference is not the map, and one call says so (default ``evaluate``).

    Returns:
        ``(map, findings)``: the map (``None`` when none explains the candidate, even partly) and
        its findings, with ``explains`` set (verified on every state).
    """
    n = len(names) - root
    if n < 1:
        return None, []
    exact = evaluate if exact is None else exact
    sub = np.linspace(0, len(q) - 1, min(_SEARCH_STATES, len(q))).round().astype(int)
    qs, vs, Ms, bs = q[sub], v[sub], M_ref[sub], b_ref[sub]
    ident = CoordinateMap.identity(n, root)
    M_c, b_c = evaluate(qs, vs)
    base = _errors(M_c, b_c, Ms, bs, scale_M, scale_b)
    tried: list[tuple[int, CoordinateMap, tuple[float, float], bool]] = []

    def trial(priority: int, m: CoordinateMap, values=None, named: bool = True) -> None:
        try:
            if values is None:
                with np.errstate(all="ignore"):  # states the candidate may not take: NaN, no warning
                    values = exact(*m.to_candidate(qs, vs))
            tried.append((priority, m, _errors(*m.to_reference(*values), Ms, bs, scale_M, scale_b), named))
        except Exception:  # a user's model at states it does not take: not this map
            return

    for order, signs in _signed_permutations(n):
        m = dataclasses.replace(ident, order=tuple(order), factors=tuple(signs))
        if not m.is_identity:
            trial(0, m)
    w_M, w_b = 1.0 / scale_M, 1.0 / scale_b
    k = _fit(
        np.concatenate([M_c.ravel(), b_c.ravel()]),
        np.concatenate([Ms.ravel(), bs.ravel()]),
        np.concatenate([np.broadcast_to(w_M, M_c.shape).ravel(), np.broadcast_to(w_b, b_c.shape).ravel()]),
    )
    for value in _factor_trials(k, _SCALE_UNITS):
        trial(
            1,
            dataclasses.replace(ident, scale=value),
            (M_c, b_c),
            _unit_name(value, _SCALE_UNITS) is not None,
        )
    if root + n <= _FULL_SEARCH_UP_TO:
        for signs in itertools.product((1.0, -1.0), repeat=root + n):
            if any(s < 0 for s in signs):
                trial(2, dataclasses.replace(ident, rows=tuple(signs)), (M_c, b_c))
    for i in range(n):
        for unit, _ in _LENGTH_UNITS if linear[root + i] else _ANGLE_UNITS:
            factors = tuple(unit if j == i else 1.0 for j in range(n))
            trial(3, dataclasses.replace(ident, factors=factors))
    rows = []
    for i in range(root + n):
        c = np.concatenate([M_c[:, i, :].ravel(), b_c[:, i]])
        r = np.concatenate([Ms[:, i, :].ravel(), bs[:, i]])
        wi = np.concatenate([np.broadcast_to(w_M[i], M_c[:, i, :].shape).ravel(), np.full(len(b_c), w_b[i])])
        fitted = _fit(c, r, wi)
        options = _factor_trials(abs(fitted), _FORCE_UNITS[linear[i]]) or [abs(fitted)]
        rows.append(float(np.sign(fitted) or 1.0) * options[0])
    if all(math.isfinite(r) and r != 0.0 for r in rows) and any(
        abs(abs(r) - 1.0) > _FACTOR_MATCH for r in rows
    ):
        named = all(
            abs(abs(r) - 1.0) <= _FACTOR_MATCH or _unit_name(abs(r), _FORCE_UNITS[linear[i]]) is not None
            for i, r in enumerate(rows)
        )
        trial(4, dataclasses.replace(ident, rows=tuple(rows)), (M_c, b_c), named)
    if not any(t[2][0] <= tol for t in tried):
        for m in _composites(exact, ident, qs, vs, Ms, bs, M_c, scale_M, scale_b, linear, tol, base):
            trial(5, m)
            if tried and tried[-1][1] is m and tried[-1][2][0] <= tol:
                break  # the first that explains: the simplest
    explaining = [t for t in tried if t[2][0] <= tol]
    if explaining:  # the simplest map that explains (priority order), then the closest
        best = min(explaining, key=lambda t: (t[0], t[2][1]))[1]
        equivalent = [t[1] for t in explaining if t[1] is not best]
    else:  # a factor fitted to an error of another kind is no unit: only named maps explain in part
        partial = [
            t
            for t in tried
            if t[3]
            and t[2][1] <= _PARTIAL_LIMIT
            and (not math.isfinite(base[1]) or t[2][1] * _PARTIAL_GAIN <= base[1])
        ]
        if not partial:
            return None, []
        least = min(t[2][1] for t in partial)
        tied = [t for t in partial if t[2][1] <= least * (1.0 + _TIE)]  # a symmetry: the simplest of them
        best = min(tied, key=lambda t: t[0])[1]
        equivalent = [t[1] for t in tied if t[1] is not best]
    # verified on every state
    try:
        M_all, b_all = best.to_reference(*exact(*best.to_candidate(q, v)))
    except Exception:
        return None, []
    full_max, full_rms = _errors(M_all, b_all, M_ref, b_ref, scale_M, scale_b)
    explains = bool(full_max <= tol)
    findings: list[NamedFinding] = []
    for finding in _describe(best, names, linear):
        details = dict(
            finding.details, max_rel_before=base[0], max_rel_after=full_max, rms_rel_after=full_rms
        )
        text = finding.text + (
            f"; undone, every entry agrees (max relative error {full_max:.2e})"
            if explains
            else f"; undone, an error remains (max relative error {full_max:.2e}, was {base[0]:.2e})"
        )
        if equivalent:
            shown = "; ".join(_short(m, names) for m in equivalent[:3])
            more = f" and {len(equivalent) - 3} more" if len(equivalent) > 3 else ""
            text += (
                f" (the data fit {len(equivalent)} other map{'s' if len(equivalent) > 1 else ''} as well, "
                f"a symmetry of the mechanism: {shown}{more})"
            )
            details["equivalent_maps"] = [_short(m, names) for m in equivalent]
        findings.append(dataclasses.replace(finding, text=text, explains=explains, details=details))
    return best, findings
