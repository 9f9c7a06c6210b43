"""Compare any two models at states you choose: the statistics of :func:`~ppm_pin.validation.validate` without its sampler.

:func:`~ppm_pin.validation.validate` samples a mechanism's feasible states, tests the candidate's
properties and diagnoses its errors; :func:`compare` only puts two models with the same
coordinates (any number ``n``, idle ones and a floating base included) side by side at the states
the caller gives, in the mechanism's own coordinates and units: the same per-entry statistics
(relative to the RMS of each reference entry, floored by the size of its row and column, see
:func:`~ppm_pin.validation.statistics._entry_scales`) and, with accelerations, the same effect on
motion. Its :class:`Comparison` is not a report the gate accepts.

The models take what the reference's ``dynamics(q, v)`` takes: positions ``q`` of
shape ``(N, nq)`` and velocities ``v`` of ``(N, nv)``; ``nq = nv`` except on a
floating base, whose 7 position coordinates (``[m]`` then a unit quaternion
``(x, y, z, w)``) stand for its 6 velocity coordinates (LOCAL frame: linear [m/s]
then angular [rad/s]), so ``nq = nv + 1``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .._arrays import as_state_array, broadcast_states
from ..errors import ArgumentTypeError, InputShapeError, ParameterError
from ..models.interface import DynamicsModel, check_model, model_dynamics
from .statistics import (
    EntryStats,
    MotionStats,
    _entry_scales,
    entry_names,
    entry_statistics,
    entry_values,
    motion_statistics,
)

__all__ = ["Comparison", "compare", "COMPARE_TOLERANCE"]

COMPARE_TOLERANCE = 1e-8
"""Default relative tolerance per entry (as :data:`~ppm_pin.validation.checks.DEFAULT_TOLERANCE`)."""


@dataclasses.dataclass(frozen=True)
class Comparison:
    """A candidate against a reference at given states.

    Attributes:
        candidate_name: The candidate's ``name``.
        reference_name: The reference's ``name``.
        tolerance: Relative tolerance per entry (against the RMS of the reference entry).
        passed: Every entry within tolerance.
        entries: Per-entry statistics; ``worst_q``/``worst_v`` are in the models' coordinates and
            ``unit`` is the one given to :func:`compare`.
        motion: Effect on accelerations and forces at the given accelerations (``None`` without them).
        n_states: Number of states compared.
    """

    candidate_name: str
    reference_name: str
    tolerance: float
    passed: bool
    entries: dict[str, EntryStats]
    motion: MotionStats | None
    n_states: int

    @property
    def failed_entries(self) -> tuple[str, ...]:
        """Entries outside the tolerance."""
        return tuple(e for e, s in self.entries.items() if not s.passed)

    def summary(self) -> str:
        """One line per entry and the verdict."""
        verdict = "PASSED" if self.passed else "FAILED"
        lines = [
            f"{self.candidate_name}: {verdict} against {self.reference_name} at {self.n_states} states "
            f"(tol {self.tolerance:.1e} relative)"
        ]
        for s in self.entries.values():
            mark = "ok  " if s.passed else "FAIL"
            lines.append(
                f"  {mark} {s.entry:>3}: max rel error {s.max_rel:.2e} ({s.max_abs:.3e} {s.unit}, "
                f"scale {s.scale:.3e} {s.unit}) worst at q = [{', '.join(f'{v:.4g}' for v in s.worst_q)}]"
            )
        if self.motion is not None:
            lines.append(
                f"  accelerations: max |da| {self.motion.a_max_abs:.3e}; "
                f"computed-torque force error max {self.motion.tau_max_abs:.3e}"
            )
        return "\n".join(lines)


def _values(model: DynamicsModel, q: np.ndarray, qd: np.ndarray, role: str):
    return model_dynamics(model, q, qd, role)


def _units(units, nu: int) -> dict[str, str]:
    names = entry_names(nu)
    if isinstance(units, tuple) and len(units) == 2 and all(isinstance(u, str) for u in units):
        return {e: units[0] if e.startswith("M") else units[1] for e in names}
    if (
        isinstance(units, dict)
        and set(units) == set(names)
        and all(isinstance(u, str) for u in units.values())
    ):
        return dict(units)
    raise ArgumentTypeError(
        "units must be a pair of strings (mass entries, bias entries) or a mapping of every entry "
        f"{names[0]}...{names[-1]} to its unit (ppm_pin.validation.statistics.entry_units), got {units!r:.120}"
    )


def compare(
    candidate: Any,
    reference: Any,
    q,
    v,
    a=None,
    *,
    tol: float = COMPARE_TOLERANCE,
    units: tuple[str, str] | dict[str, str] = ("kg", "N"),
) -> Comparison:
    """Compare ``candidate`` with ``reference`` (both of the common interface, ``dynamics`` evaluated) at states ``q, v``.

    Args:
        candidate: The model under test, with as many independent coordinates as the states.
        reference: The model taken as truth (e.g. ``ppm_pin.load(...)``).
        q: Positions, shape ``(N, nq)``, in the models' coordinates (a floating base's with its
            quaternion: ``nq = nv + 1``).
        v: Velocities, shape ``(N, nv)`` (use nonzero ones: velocity terms are where errors hide).
        a: Optional typical accelerations ``(N, nv)``; with them the effect on motion is measured.
        tol: Relative tolerance per entry, against the scale of the reference entry
            (:func:`~ppm_pin.validation.statistics._entry_scales`).
        units: Units of the mass-matrix and bias entries, a pair (``("kg m^2", "N m")`` for
            angles) or one per entry (:func:`~ppm_pin.validation.statistics._entry_units`).

    Returns:
        A :class:`Comparison`; entries ``M11 ... Mnn``, ``C1 ... Cn``
        (:func:`~ppm_pin.validation.statistics.entry_names`).

    Raises:
        ArgumentTypeError: a model without ``mass_matrix``/``bias``/``dynamics``, bad ``units``.
        ParameterError: a bad ``tol``.
        InputShapeError, NonFiniteInputError: bad states.
        ValidationError: a model whose outputs are not ``(N, nv, nv)`` and ``(N, nv)``.
    """
    check_model(candidate, "compare()")
    check_model(reference, "compare(reference=...)")
    if isinstance(tol, bool) or not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be a finite number > 0, got {tol!r}")
    q_arr = np.asarray(q) if not isinstance(q, np.ndarray) else q
    v_arr = np.asarray(v) if not isinstance(v, np.ndarray) else v
    nx = int(q_arr.shape[-1]) if q_arr.ndim else 2
    nu = int(v_arr.shape[-1]) if v_arr.ndim else 2
    ref_nx, ref_nu = getattr(reference, "nq", None), getattr(reference, "nv", None)
    if isinstance(ref_nx, int) and isinstance(ref_nu, int):
        if (nx, nu) != (ref_nx, ref_nu):
            raise InputShapeError(
                f"q has {nx} and v {nu} coordinates; the reference {getattr(reference, 'name', '')!r} "
                f"takes nq = {ref_nx} and nv = {ref_nu}"
            )
    elif nx != nu:
        raise InputShapeError(
            f"q has {nx} coordinates and v {nu}: a reference without nq/nv attributes (a floating base's "
            "model declares them) takes as many of each"
        )
    unit_of = _units(units, nu)
    arrays = [as_state_array(q, "q", nx), as_state_array(v, "v", nu)]
    names: tuple[str, ...] = ("q", "v")
    if a is not None:
        arrays.append(as_state_array(a, "a", nu))
        names += ("a",)
    arrays = [arr.reshape(-1, arr.shape[-1]) for arr in broadcast_states(*arrays, names=names)]
    q, v = arrays[0], arrays[1]
    M_r, C_r = _values(reference, q, v, "reference")
    M_c, C_c = _values(candidate, q, v, "candidate")
    ref, cand = entry_values(M_r, C_r), entry_values(M_c, C_c)
    stats = entry_statistics(ref, cand, q, v, tol, units=unit_of, scales=_entry_scales(ref))
    motion = motion_statistics(M_r, C_r, M_c, C_c, q, arrays[2]) if a is not None else None
    return Comparison(
        candidate_name=str(getattr(candidate, "name", type(candidate).__name__)),
        reference_name=str(getattr(reference, "name", type(reference).__name__)),
        tolerance=float(tol),
        passed=all(s.passed for s in stats.values()),
        entries=stats,
        motion=motion,
        n_states=int(q.shape[0]),
    )
