"""Row conventions of eq. (3), detected from data: a force defined along -X, or the rows swapped.

A model may be right in a different convention: if its F3 points along -X its
whole second equation ``F3 = M21 qdd1 + M22 qdd2 + C2`` is multiplied by -1; if
it orders the equations ``[F3, F1]`` its rows are swapped. Such a model is not
*wrong*, but it cannot drive a controller that applies ``F`` along +X, so the
harness reports the convention separately from errors and measures the errors
after undoing it.

A :class:`RowConvention` maps the candidate's rows to ours:
``row_ours[i] = signs[i] * row_candidate[order[i]]`` (``M[i, :]`` and ``C[i]`` together).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from ..models.closed_form import ENTRIES, ENTRY_ROWS

__all__ = ["RowConvention"]

_FORCE_NAMES = ("F1", "F3")
"""Names of the two actuator forces of eq. (4), in row order."""
_CONVENTION_GAIN = 4.0
"""A non-identity convention is reported only if it cuts the summed squared relative error by this factor,
and leaves each changed row's RMS relative error below 1/2 (the row must mostly agree)."""

_COL = {"M11": 0, "M12": 1, "M21": 0, "M22": 1}


@dataclasses.dataclass(frozen=True)
class RowConvention:
    """Signed permutation of the rows of eq. (3): ``ours[i] = signs[i] * candidate[order[i]]``."""

    signs: tuple[int, int] = (1, 1)
    order: tuple[int, int] = (0, 1)

    @property
    def is_identity(self) -> bool:
        return self.signs == (1, 1) and self.order == (0, 1)

    def source(self, entry: str) -> tuple[str, int]:
        """The candidate entry and sign that give our ``entry``."""
        row = ENTRY_ROWS[entry]
        src_row = self.order[row]
        if entry.startswith("M"):
            name = f"M{src_row + 1}{_COL[entry] + 1}"
        else:
            name = f"C{src_row + 1}"
        return name, self.signs[row]

    def apply(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Candidate ``{entry: values}`` in our convention."""
        out = {}
        for e in ENTRIES:
            src, s = self.source(e)
            out[e] = values[src] if s == 1 else -np.asarray(values[src])
        return out

    def label(self) -> str:
        """Plain words, e.g. ``"F3 defined along -X (second row of eq. (3) multiplied by -1)"``."""
        if self.is_identity:
            return "same convention (F1, F3 along +X, rows in order)"
        parts = []
        if self.order != (0, 1):
            parts.append(f"rows of eq. (3) in the order [{_FORCE_NAMES[1]}, {_FORCE_NAMES[0]}]")
        for i, s in enumerate(self.signs):
            if s < 0:
                which = ("first", "second")[i]
                parts.append(f"{_FORCE_NAMES[i]} defined along -X ({which} row of eq. (3) multiplied by -1)")
        return "; ".join(parts)

    def to_dict(self) -> dict:
        return {
            "signs": list(self.signs),
            "order": list(self.order),
            "identity": self.is_identity,
            "label": self.label(),
        }


_IDENTITY = RowConvention()
_ALL = tuple(
    RowConvention((s1, s3), order)
    for order in ((0, 1), (1, 0))
    for s1, s3 in itertools.product((1, -1), repeat=2)
)


def _row_costs(ref, cand, conv: RowConvention, scales) -> np.ndarray:
    """Mean squared relative error of each of our rows under ``conv``."""
    moved = conv.apply(cand)
    cost = np.zeros(2)
    for e in ENTRIES:
        cost[ENTRY_ROWS[e]] += np.mean(((np.asarray(moved[e]) - ref[e]) / scales[e]) ** 2) / 3.0
    return cost


def _detect_convention(
    ref: dict[str, np.ndarray], cand: dict[str, np.ndarray], scales: dict[str, float]
) -> tuple[RowConvention, dict]:
    """The row convention under which ``cand`` best matches ``ref``, with the evidence.

    Returns:
        ``(convention, evidence)``; ``evidence`` holds the per-row RMS relative error
        before and after (``rows_rms_rel_before``, ``rows_rms_rel_after``) and, for the
        mass matrix, the candidate's symmetry defect ``max |M12 - M21| / scale``.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        base = _row_costs(ref, cand, _IDENTITY, scales)
        best, best_cost = _IDENTITY, base
        for conv in _ALL[1:]:
            cost = _row_costs(ref, cand, conv, scales)
            if np.nansum(cost) < np.nansum(best_cost):
                best, best_cost = conv, cost
    changed = [i for i in range(2) if best.signs[i] != 1 or best.order[i] != i]
    decisive = (
        not best.is_identity
        and np.isfinite(np.sum(base))
        and np.sum(best_cost) * _CONVENTION_GAIN <= np.sum(base)
        and all(best_cost[i] <= 0.25 for i in changed)
    )
    if not decisive:
        best, best_cost = _IDENTITY, base
    scale_m = max(scales["M12"], scales["M21"])
    evidence = {
        "rows_rms_rel_before": [float(np.sqrt(c)) for c in base],
        "rows_rms_rel_after": [float(np.sqrt(c)) for c in best_cost],
        "mass_matrix_symmetry_defect": float(np.max(np.abs(np.asarray(cand["M12"]) - cand["M21"])) / scale_m),
        "mass_matrix_antisymmetry_defect": float(
            np.max(np.abs(np.asarray(cand["M12"]) + cand["M21"])) / scale_m
        ),
    }
    return best, evidence
