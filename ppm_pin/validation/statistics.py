"""Error statistics of a candidate's ``M`` and ``C`` against the reference, entry by entry.

Relative errors are taken against a **scale per entry**: the RMS of the
reference entry over the sample,

.. math:: \\mathrm{scale}_e = \\sqrt{\\tfrac1N \\textstyle\\sum_n e_{\\mathrm{ref}}(x_n)^2},

not against the pointwise value, because ``M12``, ``M21`` and ``C`` cross or
touch zero inside the box (a pointwise ratio would blow up there and mean
nothing). An entry passes when ``max_n |e_cand - e_ref| <= tol * scale_e``.

Any number ``n`` of coordinates: the entries are ``M11 ... Mnn`` (row-major) then
``C1 ... Cn`` (:func:`entry_names`; ``M1,10`` style past nine coordinates). A
mechanism in its own coordinates often has entries that are zero by structure
(a planar linkage on a floating base: the out-of-plane couplings) and hold only
round-off; :func:`_entry_scales` floors each scale at :data:`_ENTRY_SCALE_FLOOR`
times the scale of its row and column (``sqrt(scale_ii scale_jj)`` for ``M_ij``,
the same mass-weighted size for ``C_i``), so such an entry is judged against the
size of the matrix around it, not against its own round-off.

The effect on motion is measured with the sample's typical accelerations
``qdd_ref``: the reference forces ``F = M_ref qdd_ref + C_ref`` are applied to
the candidate (``qdd_cand = M_cand^{-1} (F - C_cand)``), and the force a
computed-torque law built on the candidate would command for ``qdd_ref`` is
compared with ``F``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "first_order_accelerations",
    "EntryStats",
    "entry_names",
    "MotionStats",
    "entry_values",
    "with_entries",
    "entry_statistics",
    "motion_statistics",
    "solve_accelerations",
]

_ENTRY_SCALE_FLOOR = 1e-4
"""Smallest scale of an entry, as a fraction of the scale of its row and column (:func:`_entry_scales`)."""


def entry_names(n: int) -> tuple[str, ...]:
    """Entry names of an ``n``-coordinate model: ``M11 ... Mnn`` row-major, then ``C1 ... Cn``.

    Indices are 1-based; past nine coordinates they are separated by a comma (``M1,10``).
    ``entry_names(2)`` is ``("M11", "M12", "M21", "M22", "C1", "C2")`` (the paper's robot:
    :data:`~ppm_pin.paper.models.closed_form.ENTRIES`).
    """
    sep = "," if n > 9 else ""
    return tuple(f"M{i + 1}{sep}{j + 1}" for i in range(n) for j in range(n)) + tuple(
        f"C{i + 1}" for i in range(n)
    )


def _index(n: int) -> dict[str, tuple[int, int]]:
    names = entry_names(n)
    return {names[i * n + j]: (i, j) for i in range(n) for j in range(n)}


def _entry_units(linear) -> dict[str, str]:
    """Units of each entry for coordinates that are lengths (``True``) or angles (``False``).

    ``M_ij = dF_i / dqdd_j``: kg between two lengths, kg m between a length and an angle,
    kg m^2 between two angles; ``C_i`` in N on a length, N m on an angle.
    """
    linear = [bool(v) for v in linear]
    n = len(linear)
    mass = {2: "kg", 1: "kg m", 0: "kg m^2"}
    units = {e: mass[linear[i] + linear[j]] for e, (i, j) in _index(n).items()}
    for i, e in enumerate(entry_names(n)[n * n :]):
        units[e] = "N" if linear[i] else "N m"
    return units


def entry_values(M: np.ndarray, C: np.ndarray) -> dict[str, np.ndarray]:
    """``{entry: values (N,)}`` from ``M`` (N, n, n) and ``C`` (N, n), names of :func:`entry_names`."""
    n = M.shape[-1]
    out = {e: M[:, i, j] for e, (i, j) in _index(n).items()}
    for i, e in enumerate(entry_names(n)[n * n :]):
        out[e] = C[:, i]
    return out


def with_entries(values: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`entry_values`: ``(M (N, n, n), C (N, n))``."""
    n = sum(1 for e in values if e.startswith("C"))
    names = entry_names(n)
    count = np.shape(values[names[-1]])[0]
    M = np.empty((count, n, n))
    for e, (i, j) in _index(n).items():
        M[:, i, j] = values[e]
    return M, np.stack([values[e] for e in names[n * n :]], axis=-1)


def _entry_scales(ref: dict[str, np.ndarray], floor: float = _ENTRY_SCALE_FLOOR) -> dict[str, float]:
    """The scale of each entry: its RMS over the sample, floored by the size of its row and column.

    With ``s_e`` the RMS of entry ``e`` and ``m_i = s_{M_ii}`` (``1`` if zero),
    ``scale(M_ij) = max(s, floor sqrt(m_i m_j))`` and ``scale(C_i) = max(s, floor sqrt(m_i) c)``,
    ``c = max_k s_{C_k} / sqrt(m_k)`` the bias's mass-weighted size (the same unit on every
    coordinate: a length's ``N / sqrt(kg)`` is an angle's ``N m / sqrt(kg m^2)``). An entry
    zero over the whole sample, in a model whose bias is zero too, keeps scale ``1`` (its
    errors are then judged absolutely, in its unit).
    """
    n = sum(1 for e in ref if e.startswith("C"))
    names = entry_names(n)
    index = _index(n)
    rms = {e: float(np.sqrt(np.mean(np.asarray(ref[e], dtype=float) ** 2))) for e in names}
    diag = [rms[names[i * n + i]] or 1.0 for i in range(n)]
    bias = names[n * n :]
    c = max((rms[e] / math.sqrt(diag[i]) for i, e in enumerate(bias)), default=0.0)
    out = {}
    for e in names:
        if e in index:
            i, j = index[e]
            out[e] = max(rms[e], floor * math.sqrt(diag[i] * diag[j]))
        else:
            i = bias.index(e)
            out[e] = max(rms[e], floor * math.sqrt(diag[i]) * c) or 1.0
    return out


def first_order_accelerations(M: np.ndarray, C: np.ndarray, dM: np.ndarray, dC: np.ndarray, tau: np.ndarray):
    """The change of ``qdd = M^{-1}(F - C)`` under ``M -> M + dM``, ``C -> C + dC``, to first order.

    .. math:: \\delta\\ddot q = -M^{-1}\\,(\\delta M\\,\\ddot q + \\delta C),

    the derivative of the forward dynamics along the entry change (the same map the closed
    forms' ``forward_dynamics_derivatives`` apply to ``dM/dq``, ``dC/dq``). The exact change is
    ``-(M + dM)^{-1} (dM qdd + dC)``, so the two differ by a relative ``O(|M^{-1} dM|)``.
    Shapes ``(N, 2, 2)``, ``(N, 2)``; returns ``(N, 2)`` [m/s^2] (NaN where ``M`` is singular).
    """
    qdd = solve_accelerations(M, C, tau)
    r = np.einsum("nij,nj->ni", dM, qdd) + dC
    return -solve_accelerations(M, np.zeros_like(C), r)


@dataclasses.dataclass(frozen=True)
class EntryStats:
    """Error of one entry over the sample.

    Attributes:
        entry: ``"M11"`` ... ``"C2"`` (``"Mnn"``, ``"Cn"`` for ``n`` coordinates: :func:`entry_names`).
        unit: ``"kg"`` or ``"N"`` on the manipulator (:func:`_entry_units` for other coordinates).
        scale: RMS of the reference entry over the sample [unit] (the relative-error scale;
            floored by :func:`_entry_scales` where the caller asks for it).
        max_abs: Largest ``|cand - ref|`` [unit].
        rms_abs: RMS of ``cand - ref`` [unit].
        max_rel: ``max_abs / scale``.
        rms_rel: ``rms_abs / scale``.
        worst_q: The configuration ``q`` of the largest error (all the model's coordinates, in their units).
        worst_v: Its velocity ``v`` (all the model's velocity coordinates).
        tolerance: Relative tolerance the entry was judged against.
        passed: ``max_rel <= tolerance``.
        raw_max_rel: ``max_rel`` before any row convention was applied (equal to
            ``max_rel`` when none was).
    """

    entry: str
    unit: str
    scale: float
    max_abs: float
    rms_abs: float
    max_rel: float
    rms_rel: float
    worst_q: tuple[float, ...]
    worst_v: tuple[float, ...]
    tolerance: float
    passed: bool
    raw_max_rel: float

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["worst_q"], d["worst_v"] = list(self.worst_q), list(self.worst_v)
        return d


def _scale(ref: np.ndarray) -> float:
    s = float(np.sqrt(np.mean(ref**2)))
    # An entry identically zero over the sample: judge absolute errors in its unit.
    return s if s > 0.0 else 1.0


def entry_statistics(
    ref: dict[str, np.ndarray],
    cand: dict[str, np.ndarray],
    q: np.ndarray,
    v: np.ndarray,
    tol: float,
    raw: dict[str, np.ndarray] | None = None,
    *,
    units: dict[str, str],
    scales: dict[str, float] | None = None,
) -> dict[str, EntryStats]:
    """Per-entry error statistics of ``cand`` against ``ref`` (both ``{entry: (N,)}``, any ``n``).

    ``units``: each entry's unit (:func:`_entry_units`; the paper's robot:
    :data:`~ppm_pin.paper.models.closed_form.ENTRY_UNITS`); ``scales`` default to the RMS of each
    reference entry (``1`` for an entry zero over the sample).
    """
    out = {}
    for e in ref:
        err = np.asarray(cand[e], dtype=float) - ref[e]
        scale = _scale(ref[e]) if scales is None else float(scales[e])
        bad = ~np.isfinite(err)
        abs_err = np.where(bad, np.inf, np.abs(err))
        k = int(np.argmax(abs_err))
        max_abs = float(abs_err[k])
        rms = float(np.sqrt(np.mean(np.where(bad, np.inf, err) ** 2)))
        raw_max = max_abs if raw is None else float(np.max(np.abs(np.asarray(raw[e]) - ref[e])))
        out[e] = EntryStats(
            entry=e,
            unit=units[e],
            scale=scale,
            max_abs=max_abs,
            rms_abs=rms,
            max_rel=max_abs / scale,
            rms_rel=rms / scale,
            worst_q=tuple(float(x) for x in q[k]),
            worst_v=tuple(float(x) for x in v[k]),
            tolerance=float(tol),
            passed=bool(max_abs <= tol * scale),
            raw_max_rel=raw_max / scale,
        )
    return out


def solve_accelerations(M: np.ndarray, C: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """``a = M^{-1} (tau - C)`` for stacks of ``n x n`` ``M`` (NaN where ``M`` is singular).

    2x2: the explicit inverse (exactly singular: NaN); larger: LU per state (NaN where LAPACK
    finds it singular or the result is not finite).
    """
    if M.shape[-1] != 2:
        return _solve_each(M, tau - C)
    det = M[:, 0, 0] * M[:, 1, 1] - M[:, 0, 1] * M[:, 1, 0]
    b = tau - C
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = (M[:, 1, 1] * b[:, 0] - M[:, 0, 1] * b[:, 1]) / det
        x1 = (M[:, 0, 0] * b[:, 1] - M[:, 1, 0] * b[:, 0]) / det
    out = np.stack([x0, x1], axis=-1)
    out[det == 0.0] = np.nan
    return out


def _solve_each(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.full(b.shape, np.nan)
    for k in range(M.shape[0]):
        try:
            x = np.linalg.solve(M[k], b[k])
        except np.linalg.LinAlgError:
            continue
        if np.isfinite(x).all():
            out[k] = x
    return out


@dataclasses.dataclass(frozen=True)
class MotionStats:
    """What the candidate's error does to accelerations and computed-torque forces.

    Attributes:
        a_max_abs: Largest ``|a_cand - a_ref|`` (2-norm per state) under the reference forces of
            the typical accelerations, in the coordinates' acceleration units (the paper's robot:
            m/s^2).
        a_rms_abs: Its RMS (same units).
        a_max_rel: ``a_max_abs`` over the RMS of ``|a_ref|``.
        a_worst_q: The configuration ``q`` of the largest acceleration error (all coordinates).
        tau_max_abs: Largest ``|M_cand a_ref + bias_cand - tau|`` (2-norm), in the coordinates'
            force units (the paper's robot: N): the force error of a computed-torque law built on
            the candidate.
        tau_rms_abs: Its RMS (same units).
        tau_max_rel: ``tau_max_abs`` over the RMS of ``|tau|``.
    """

    a_max_abs: float
    a_rms_abs: float
    a_max_rel: float
    a_worst_q: tuple[float, ...]
    tau_max_abs: float
    tau_rms_abs: float
    tau_max_rel: float

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["a_worst_q"] = list(self.a_worst_q)
        return d


def _norms(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1)
    return np.where(np.isfinite(n), n, np.inf)


def motion_statistics(
    M_ref: np.ndarray,
    C_ref: np.ndarray,
    M_cand: np.ndarray,
    C_cand: np.ndarray,
    q: np.ndarray,
    a: np.ndarray,
) -> MotionStats:
    """Acceleration and force errors of the candidate at the typical accelerations ``a``."""
    F = np.einsum("nij,nj->ni", M_ref, a) + C_ref
    dq = _norms(solve_accelerations(M_cand, C_cand, F) - a)
    dF = _norms(np.einsum("nij,nj->ni", M_cand, a) + C_cand - F)
    k = int(np.argmax(dq))
    qdd_scale = float(np.sqrt(np.mean(np.sum(a**2, axis=-1)))) or 1.0
    F_scale = float(np.sqrt(np.mean(np.sum(F**2, axis=-1)))) or 1.0
    return MotionStats(
        a_max_abs=float(dq[k]),
        a_rms_abs=float(np.sqrt(np.mean(dq**2))),
        a_max_rel=float(dq[k]) / qdd_scale,
        a_worst_q=tuple(float(v) for v in q[k]),
        tau_max_abs=float(np.max(dF)),
        tau_rms_abs=float(np.sqrt(np.mean(dF**2))),
        tau_max_rel=float(np.max(dF)) / F_scale,
    )
