"""Properties every correct model of a mechanism has, tested on the candidate alone: :class:`Check`.

A model of the reduced dynamics of a holonomic mechanism in its independent coordinates
``q`` (velocities ``v``), ``F = M(q) a + b(q, v)``, is a Lagrangian system: whatever the
mechanism, ``M`` is symmetric and positive definite, and the velocity-dependent part of ``b``
is fixed by ``M``. These checks read the candidate's own outputs (no reference) at the sampled
states, so they say *what kind* of error a model has before any comparison:

``symmetry``
    :math:`\\max |M_{ij} - M_{ji}|` over the states, relative to the scale of the entry
    (:func:`~ppm_pin.validation.statistics._entry_scales` of the reference); tolerance: twice the
    entries' ``tol`` (the reference is symmetric to rounding, so two entries each within ``tol``
    of it are symmetric to ``2 tol``: the check adds nothing to a model whose entries pass, and
    says, of one whose entries fail, that one of a pair is wrong).
``positive-definite``
    the smallest eigenvalue of :math:`D^{-1/2} \\tfrac12 (M + M^T) D^{-1/2}` (``D`` the diagonal
    of the reference's entry scales, so the test is unit-free) must exceed ``tol`` at every state.
``skew``
    with the Coriolis matrix :math:`C(q, v)` of the candidate's bias and :math:`\\dot M` along
    the motion, :math:`N = \\dot M - 2 C` must be skew-symmetric, :math:`N + N^T = 0`
    (the Christoffel form of ``C``, with the bracket term of a free-flyer root's LOCAL twist: below).
``power-balance``
    along the sampled motion ``(q, v, a)``:
    :math:`v^T (F - g - d) = \\tfrac{d}{dt} \\tfrac12 v^T M v = v^T M a + \\tfrac12 v^T \\dot M v`,
    ``F = M a + b`` the candidate's inverse dynamics, ``g = b(q, 0)`` its configuration part
    (gravity, springs) and ``d`` the part of ``b`` odd in ``v`` (dampers).

**How C is had from b.** The bias splits by its parity in ``v``:
``b(q, v) = g(q) + d(q, v) + h(q, v)`` with ``g = b(q, 0)``, ``d = (b(q, v) - b(q, -v)) / 2`` and
the velocity-product part ``h = (b(q, v) + b(q, -v)) / 2 - g`` (exact splits, no step). For a
Lagrangian model ``h = Gamma(v, v)`` is quadratic, with ``Gamma`` the Christoffel symbols (symmetric
in their two velocity slots), so the Christoffel ``C(q, v) = Gamma(v, .)`` is had by polarisation,
``C e_j = (h(v + s e_j) - h(v - s e_j)) / (4 s)``, exact for a quadratic ``h`` at any ``s`` (``s =
|v|`` keeps the magnitudes of the evaluations those of the sample): ``4 n + 3`` evaluations of ``b``
per state batch, no difference step.

**On a floating base** the velocities are not the rates of the coordinates: a free-flyer root's
six are its LOCAL twist ``(nu, omega)`` (the quaternion has four numbers, the tangent three),
quasi-velocities whose frame fields do not commute. The dynamics is still the geodesic equation of
the metric ``M`` (Boltzmann-Hamel), but of its connection polarisation sees only the part symmetric
in the two velocity slots: the Levi-Civita connection in a frame with brackets ``[e_i, e_j]`` is,
lowered by ``M``, ``B(v, w) = Gamma_sym(v, w) + M [v, w] / 2`` (Koszul; torsion-free means
``B(v, w) - B(w, v) = M [v, w]``). For the root's LOCAL twist the bracket is the motion cross
product of se(3), ``[v, w] = (omega x nu' + nu x omega', omega x omega')`` on its six coordinates
(left-invariant fields), zero on the joints' (which commute with everything):
:func:`free_flyer_bracket`. So on a floating base ``C(q, v) w = Gamma_sym(v, w) + M [v, w] / 2``,
and ``Mdot - 2C`` is skew for a Lagrangian model as in true coordinates (metric compatibility),
with ``Mdot`` differenced on the manifold (below). The check is stronger than the power balance
there too: ``w x (I w)`` dropped from a root's angular rows does no work (the power balance
holds) but breaks the skew. Measured (256 states, seed 4): the MJCF leg of ``tests/mechanisms`` (a
free joint, one loop; a second load as the candidate) holds it to 3.4e-9, the hand-derived
Kirchhoff equations of a four-bar on a free trunk (``tests/chain_closed_forms.py``) to 2.1e-10;
without the bracket term both fail at 1.4 (of the size of ``Mdot``).

**How Mdot is had.** Central differences of the candidate's ``M`` along the motion,
:math:`D(h) = (M(q \\oplus h v) - M(q \\ominus h v)) / (2 h)`, at ``h`` and ``h / 2`` combined by
Richardson, :math:`\\dot M \\approx (4 D(h/2) - D(h)) / 3`; ``(+)`` the integration of the
coordinates (a free-flyer root on its Lie group, scalars linearly; the closure follows, as every
independent state is a closed one), with ``h`` per state so that the largest coordinate step is
:data:`_DIFFERENCE_STEP` (in radians, or in the mechanism's length scale for a length). The
combination errs by the truncation ``O(step^4)`` and the rounding ``3 rho / step`` of a model whose
values are good to ``rho`` relative (:data:`_ROUNDING_LEVEL`: a candidate evaluated through a
closure solve); the skew and power tolerance is :data:`DIFFERENCE_TOL` =
``_DIFFERENCE_SAFETY * (step^4 + 3 rho / step)`` = 1e-5 of each check's scale. Measured (256 states
each, a second load of the same file as the candidate): the 9 test mechanisms of
``tests/mechanisms`` tried and the 7 examples of :mod:`ppm_pin.description.examples` hold the skew to
4e-7 or better (a leg on a rig and a gear pair, at the rounding of their closure solve; the
tripod, whose ``M`` changes fastest near the edge of its box, to 3e-8, where plain central
differences at ``step = 1e-5`` left 7e-5) and the power balance to 2e-8.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .._json import json_safe
from ..errors import ParameterError, UnknownNameError

__all__ = ["Check", "CHECK_KINDS", "Tolerances", "DEFAULT_TOLERANCE", "free_flyer_bracket", "DIFFERENCE_TOL"]

CHECK_KINDS = ("entries", "symmetry", "positive-definite", "skew", "power-balance")
"""The checks of every validation, in the order they are reported."""

_DIFFERENCE_STEP = 3e-5
"""Largest coordinate step of the differences of ``M`` along the motion [rad; length scales]."""
_ROUNDING_LEVEL = 1e-12
"""Relative accuracy assumed of a candidate's values (a closure solved by Newton to its tolerance)."""
_DIFFERENCE_SAFETY = 100.0
"""Margin of the difference tolerance over its error estimate."""
DIFFERENCE_TOL = _DIFFERENCE_SAFETY * (_DIFFERENCE_STEP**4 + 3.0 * _ROUNDING_LEVEL / _DIFFERENCE_STEP)
"""Tolerance of the skew and power-balance checks, relative to their scales: 1e-5."""
_RATE_FLOOR = 1e-4
"""Smallest scale of the skew check, as a fraction of the rate ``max_i |v_i| / width_i`` (for a
mechanism whose ``M`` does not change, e.g. a gear pair, ``Mdot`` and ``C`` are zero)."""

DEFAULT_TOLERANCE = 1e-8
"""Default relative tolerance per entry of ``M`` and ``b`` (two exact routes agree to ~1e-12)."""
_TOLERANCE_NAMES = {
    "entries": "entries",
    "symmetry": "symmetry",
    "positive-definite": "positive_definite",
    "skew": "skew",
    "power-balance": "power_balance",
}
"""Check kind -> :class:`Tolerances` field."""


@dataclasses.dataclass(frozen=True)
class Tolerances:
    """The tolerance each check is judged against, each relative to that check's scale (module docstring).

    The defaults are for an exact candidate (a closed form, a second load of the file); a model
    identified from measured data agrees only to its noise, and passes the same structural checks
    with looser tolerances stated here, e.g. ``Tolerances(entries=1e-3, symmetry=1e-3, skew=1e-3,
    power_balance=1e-3)``. The report names the tolerance each check used.

    Attributes:
        entries: Largest error of every entry of ``M`` and ``b`` over its scale [-] (> 0).
        symmetry: Largest ``|M_ij - M_ji|`` over the entry's scale [-] (> 0); default
            ``2 * entries`` (two entries each within ``entries`` of a symmetric reference).
        positive_definite: The margin the smallest eigenvalue of the scaled ``M`` must exceed [-]
            (>= 0; 1 is the size of its diagonal); default ``entries``.
        skew: Largest ``|N + N^T|`` of ``N = Mdot - 2C`` over the size of ``Mdot`` [-] (> 0);
            default :data:`DIFFERENCE_TOL` (the error of the differences of ``M``).
        power_balance: Largest power-balance defect over the RMS power [-] (> 0); default
            :data:`DIFFERENCE_TOL`.

    Raises:
        ParameterError: a value that is not a finite number, or not > 0 (>= 0 for
            ``positive_definite``).
    """

    entries: float = DEFAULT_TOLERANCE
    symmetry: float | None = None
    positive_definite: float | None = None
    skew: float = DIFFERENCE_TOL
    power_balance: float = DIFFERENCE_TOL

    def __post_init__(self) -> None:
        bad = []
        for kind, field in _TOLERANCE_NAMES.items():
            value = getattr(self, field)
            if value is None and field in ("symmetry", "positive_definite"):
                continue
            number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
            low_ok = number and (value >= 0 if field == "positive_definite" else value > 0)
            if not (number and math.isfinite(value) and low_ok):
                bad.append(f"{kind}={value!r}")
        if bad:
            raise ParameterError(
                f"tolerances: {', '.join(bad)}: each must be a finite number > 0 (the positive-definite "
                "margin >= 0), relative to its check's scale"
            )
        for field in _TOLERANCE_NAMES.values():
            value = getattr(self, field)
            if value is not None:
                object.__setattr__(self, field, float(value))
        if self.symmetry is None:
            object.__setattr__(self, "symmetry", 2.0 * self.entries)
        if self.positive_definite is None:
            object.__setattr__(self, "positive_definite", self.entries)

    @classmethod
    def from_mapping(cls, values: Mapping[str, float], entries: float | None = None) -> Tolerances:
        """``{check kind: tolerance}`` (kinds of :data:`CHECK_KINDS`; the others their defaults).

        ``entries``: the entries' tolerance when the mapping does not name it (``validate(tol=)``).

        Raises:
            ParameterError: a name that is no check kind; a bad value.
        """
        if not isinstance(values, Mapping):
            raise ParameterError(
                f"tolerances must be a Tolerances or a mapping {{check kind: tolerance}}, got "
                f"{type(values).__name__} {values!r:.80}"
            )
        unknown = [k for k in values if k not in _TOLERANCE_NAMES]
        if unknown:
            raise ParameterError(
                f"tolerances: unknown check name(s) {', '.join(map(repr, unknown))}; the checks are "
                f"{', '.join(CHECK_KINDS)}"
            )
        fields = {_TOLERANCE_NAMES[k]: v for k, v in values.items()}
        if entries is not None:
            fields.setdefault("entries", entries)
        return cls(**fields)

    def of(self, kind: str) -> float:
        """The tolerance of the check ``kind`` (one of :data:`CHECK_KINDS`)."""
        if kind not in _TOLERANCE_NAMES:
            raise UnknownNameError(f"unknown check {kind!r}; the checks are {CHECK_KINDS}")
        return float(getattr(self, _TOLERANCE_NAMES[kind]))

    def as_dict(self) -> dict[str, float]:
        """``{check kind: tolerance}`` in :data:`CHECK_KINDS` order."""
        return {kind: self.of(kind) for kind in CHECK_KINDS}

    def changed(self) -> tuple[str, ...]:
        """The check kinds whose tolerance is not the default for this ``entries``."""
        default = Tolerances(entries=self.entries)
        out = tuple(k for k in CHECK_KINDS if k != "entries" and self.of(k) != default.of(k))
        return (("entries",) if self.entries != DEFAULT_TOLERANCE else ()) + out


Evaluate = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``(q (N, nq), v (N, nv)) -> (M (N, nv, nv), b (N, nv))``: a model's checked values."""


@dataclasses.dataclass(frozen=True)
class Check:
    """One property tested, with the numbers.

    Attributes:
        kind: One of :data:`CHECK_KINDS`.
        passed: Whether the property holds within ``tolerance`` at every state.
        measured: The largest defect over the states, relative to the check's scale (module docstring).
        tolerance: The relative tolerance it was judged against.
        evidence: One sentence with the coordinates' names and the numbers.
        coordinates: The coordinates the worst defect is about (e.g. the two of an entry).
        worst_q: The state of the worst defect (independent coordinates ``q``).
        worst_v: Its velocities ``v``.
        details: Machine-readable numbers.
    """

    kind: str
    passed: bool
    measured: float
    tolerance: float
    evidence: str
    coordinates: tuple[str, ...] = ()
    worst_q: tuple[float, ...] = ()
    worst_v: tuple[float, ...] = ()
    details: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in CHECK_KINDS:
            raise UnknownNameError(f"unknown check {self.kind!r}; the checks are {CHECK_KINDS}")

    def summary(self) -> str:
        """``"[skew] passed: ..."``: the kind, the verdict and the evidence."""
        return f"[{self.kind}] {'passed' if self.passed else 'FAILED'}: {self.evidence}"

    def to_dict(self) -> dict:
        return json_safe(dataclasses.asdict(self))


def _coordinate_pair(names: tuple[str, ...], i: int, j: int) -> str:
    """``"(hip_a, hip_b)"``: the coordinates of row ``i`` and column ``j``."""
    return f"({names[i]}, {names[j]})"


def _state(q: np.ndarray) -> str:
    shown = ", ".join(f"{v:.4g}" for v in q[:8])
    return "[" + shown + (f", ... ({len(q)} in all)" if len(q) > 8 else "") + "]"


def _worst(values: np.ndarray) -> int:
    bad = ~np.isfinite(values)
    return int(np.argmax(np.where(bad, np.inf, values)))


# ---------------------------------------------------------------------------------------- pieces
@dataclasses.dataclass(frozen=True)
class _BiasParts:
    """The bias split by its parity in the velocities (module docstring), each ``(N, nv)``.

    Attributes:
        configuration: ``g = b(q, 0)``: gravity, springs, anything of the configuration alone.
        quadratic: ``h = (b(q, v) + b(q, -v)) / 2 - g``: the velocity-product (Coriolis,
            centrifugal) part.
        linear: ``d = (b(q, v) - b(q, -v)) / 2``: the part odd in ``v`` (dampers).
    """

    configuration: np.ndarray
    quadratic: np.ndarray
    linear: np.ndarray


def _bias_parts(evaluate: Evaluate, q: np.ndarray, v: np.ndarray, b: np.ndarray | None = None) -> _BiasParts:
    """:class:`_BiasParts` of a model at ``(q, v)``; ``b``: its bias there, if already evaluated."""
    if b is None:
        b = evaluate(q, v)[1]
    b_minus = evaluate(q, -v)[1]
    g = evaluate(q, np.zeros_like(v))[1]
    return _BiasParts(configuration=g, quadratic=0.5 * (b + b_minus) - g, linear=0.5 * (b - b_minus))


def _coriolis_matrix(
    evaluate: Evaluate, q: np.ndarray, v: np.ndarray, g: np.ndarray | None = None
) -> np.ndarray:
    """The Christoffel Coriolis matrix ``C(q, v)`` ``(N, nv, nv)`` of a model's bias, by polarisation.

    ``C[:, :, j] = (h(v + s e_j) - h(v - s e_j)) / (4 s)``, ``h`` the velocity-product part of the
    bias (:func:`_bias_parts`), ``s = |v|`` per state (1 where ``v = 0``); ``C v = h`` exactly when
    ``h`` is quadratic in ``v``. ``g``: the bias at zero velocity, if already evaluated.
    """
    n = v.shape[1]
    if g is None:
        g = evaluate(q, np.zeros_like(v))[1]
    s = np.linalg.norm(v, axis=1)
    s = np.where(s > 0.0, s, 1.0)[:, None]

    def h(w: np.ndarray) -> np.ndarray:
        return 0.5 * (evaluate(q, w)[1] + evaluate(q, -w)[1]) - g

    C = np.empty(v.shape + (n,))
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1.0
        C[:, :, j] = (h(v + s * e) - h(v - s * e)) / (4.0 * s)
    return C


def free_flyer_bracket(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The bracket term ``M ad(v) / 2`` ``(N, nv, nv)`` of a free-flyer root's Coriolis matrix (module docstring).

    ``v`` ``(N, nv)`` starts with the root's LOCAL twist, linear then angular (Pinocchio's
    ``JointModelFreeFlyer``); ``ad(v) w = [v, w]`` is the motion cross product on those six,
    zero on the rest. Added to the polarised :func:`_coriolis_matrix`, it gives the ``C`` for which
    ``Mdot - 2C`` is skew.
    """
    n = v.shape[1]
    ad = np.zeros(v.shape + (n,))
    linear, angular = _cross_matrix(v[:, :3]), _cross_matrix(v[:, 3:6])
    ad[:, :3, :3] = angular
    ad[:, :3, 3:6] = linear
    ad[:, 3:6, 3:6] = angular
    return 0.5 * np.einsum("nij,njk->nik", M, ad)


def _cross_matrix(a: np.ndarray) -> np.ndarray:
    """``[a]x`` ``(N, 3, 3)``: ``[a]x b = a x b``."""
    out = np.zeros(a.shape + (3,))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -a[:, 2], a[:, 1], -a[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = a[:, 2], -a[:, 1], a[:, 0]
    return out


def _mass_matrix_rate(
    evaluate: Evaluate,
    integrate: Callable[[np.ndarray, np.ndarray], np.ndarray],
    q: np.ndarray,
    v: np.ndarray,
    widths: np.ndarray,
    step: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``dM/dt`` along the motion ``(q, v)``: ``(Mdot (N, nv, nv), h (N,))`` (module docstring).

    Central differences at ``h`` and ``h / 2`` combined by Richardson,
    ``Mdot = (4 D(h / 2) - D(h)) / 3``, ``D(h) = (M(q (+) h v) - M(q (-) h v)) / (2 h)``.
    ``integrate(q, w)``: the coordinates ``q`` moved by the tangent step ``w`` (``(N, nv)``; a
    free-flyer root on its Lie group). ``h`` per state makes the largest ``|h v_i| / widths_i``
    equal to ``step`` (default :data:`_DIFFERENCE_STEP`; ``widths``: 1 rad for an angle, the
    length scale for a length).
    """
    step = _DIFFERENCE_STEP if step is None else step
    rate = np.max(np.abs(v) / widths, axis=1)
    h = step / np.where(rate > 0.0, rate, 1.0)
    zero = np.zeros_like(v)

    def central(hk: np.ndarray) -> np.ndarray:
        M_plus = evaluate(integrate(q, hk[:, None] * v), zero)[0]
        M_minus = evaluate(integrate(q, -hk[:, None] * v), zero)[0]
        return (M_plus - M_minus) / (2.0 * hk)[:, None, None]

    return (4.0 * central(0.5 * h) - central(h)) / 3.0, h


# ---------------------------------------------------------------------------------------- checks
def _entries_check(entries: dict, labels: Callable[[str], str], tol: float) -> Check:
    """Every entry of ``M`` and ``b`` within ``tol`` of its scale (the per-entry statistics)."""
    worst = max(entries.values(), key=lambda s: s.max_rel if np.isfinite(s.max_rel) else np.inf)
    failed = [e for e, s in entries.items() if not s.passed]
    if failed:
        shown = ", ".join(f"{labels(e)} {entries[e].max_rel:.2e}" for e in failed[:8])
        more = f" and {len(failed) - 8} more" if len(failed) > 8 else ""
        evidence = (
            f"{len(failed)} of {len(entries)} entries differ from the reference by more than {tol:.1e} of "
            f"their scale (max relative error): {shown}{more}"
        )
    else:
        evidence = (
            f"every entry within {tol:.1e} of its scale; the largest, {labels(worst.entry)}, at "
            f"{worst.max_rel:.2e}"
        )
    names = labels(worst.entry)
    inside = names[names.find("(") + 1 : -1] if "(" in names else ""
    return Check(
        kind="entries",
        passed=not failed,
        measured=float(worst.max_rel),
        tolerance=float(tol),
        evidence=evidence,
        coordinates=tuple(c.strip() for c in inside.split(",") if c.strip()),
        worst_q=worst.worst_q,
        worst_v=worst.worst_v,
        details={"failed_entries": failed, "worst_entry": worst.entry},
    )


def _symmetry_check(
    M: np.ndarray, scale: np.ndarray, names: tuple[str, ...], q: np.ndarray, v: np.ndarray, tol: float
) -> Check:
    """``M`` symmetric at every state: ``|M_ij - M_ji| <= tol * scale_ij`` (``scale`` ``(nv, nv)``)."""
    n = M.shape[-1]
    defect = np.abs(M - np.swapaxes(M, -1, -2)) / scale
    per_state = defect.reshape(len(M), -1).max(axis=1) if n > 1 else np.zeros(len(M))
    k = _worst(per_state)
    value = float(per_state[k]) if len(per_state) else 0.0
    passed = bool(value <= tol)
    if n == 1:
        evidence = "one coordinate: M is a scalar"
        coords: tuple[str, ...] = ()
    else:
        i, j = sorted(divmod(int(np.argmax(np.where(np.isfinite(defect[k]), defect[k], np.inf))), n))
        coords = (names[i], names[j])
        if passed:
            evidence = f"M symmetric to {value:.2e} of its entries' scale at every state"
        else:
            evidence = (
                f"M is not symmetric: M{_coordinate_pair(names, i, j)} - M{_coordinate_pair(names, j, i)} = "
                f"{M[k, i, j] - M[k, j, i]:.4g} ({value:.2e} of the entry's scale) at q = {_state(q[k])}"
            )
    return Check(
        kind="symmetry",
        passed=passed,
        measured=value,
        tolerance=float(tol),
        evidence=evidence,
        coordinates=coords,
        worst_q=tuple(map(float, q[k])),
        worst_v=tuple(map(float, v[k])),
    )


def _direction(vector: np.ndarray, names: tuple[str, ...]) -> str:
    """``"hip_a - 0.71 hip_b"``: an eigenvector by its largest components."""
    v = vector / vector[np.argmax(np.abs(vector))]
    parts: list[str] = []
    for i in np.argsort(-np.abs(v))[:3]:
        if abs(v[i]) < 1e-3:
            continue
        c = v[i]
        if not parts:
            parts.append(names[i] if c == 1.0 else f"{c:.2g} {names[i]}")
        else:
            parts.append(f"{'+' if c > 0 else '-'} {abs(c):.2g} {names[i]}")
    return " ".join(parts)


def _positive_definite_check(
    M: np.ndarray, diag_scale: np.ndarray, names: tuple[str, ...], q: np.ndarray, v: np.ndarray, tol: float
) -> Check:
    """``M`` positive definite at every state: the smallest eigenvalue of the scaled symmetric part > ``tol``."""
    d = 1.0 / np.sqrt(diag_scale)
    sym = 0.5 * (M + np.swapaxes(M, -1, -2)) * d[:, None] * d[None, :]
    finite = np.isfinite(sym).all(axis=(1, 2))
    lowest = np.full(len(M), -np.inf)
    vectors = np.zeros((len(M), M.shape[-1]))
    if finite.any():
        w, V = np.linalg.eigh(sym[finite])
        lowest[finite] = w[:, 0]
        vectors[finite] = V[:, :, 0]
    k = int(np.argmin(lowest))
    value = float(lowest[k])
    passed = bool(value > tol)
    if passed:
        evidence = (
            f"M positive definite at every state: the smallest eigenvalue of the scaled M is {value:.3g} "
            "(1 is the size of its diagonal)"
        )
    elif not finite[k]:
        evidence = f"M is not finite at q = {_state(q[k])}"
    else:
        evidence = (
            f"M is not positive definite: eigenvalue {value:.3g} of the scaled M (its diagonal about 1) "
            f"along {_direction(vectors[k] * d, names)} at q = {_state(q[k])}"
        )
    return Check(
        kind="positive-definite",
        passed=passed,
        measured=value,
        tolerance=float(tol),
        evidence=evidence,
        coordinates=() if passed else tuple(names[i] for i in np.argsort(-np.abs(vectors[k]))[:2]),
        worst_q=tuple(map(float, q[k])),
        worst_v=tuple(map(float, v[k])),
        details={"smallest_scaled_eigenvalue": value},
    )


def _skew_check(
    Mdot: np.ndarray,
    C: np.ndarray,
    diag_scale: np.ndarray,
    widths: np.ndarray,
    names: tuple[str, ...],
    q: np.ndarray,
    v: np.ndarray,
    tol: float = DIFFERENCE_TOL,
) -> Check:
    """``Mdot - 2 C`` skew-symmetric: ``max |(N + N^T)_ij|`` over the size of ``Mdot`` and ``2 C``.

    Every matrix scaled by ``D^{-1/2}`` on both sides (``diag_scale``: the reference's diagonal
    entry scales); the size is the larger RMS over the states of ``max |Mdot_ij|`` and
    ``max |2 C_ij|``, floored at :data:`_RATE_FLOOR` times the RMS of ``max_i |v_i| / widths_i``.
    """
    d = 1.0 / np.sqrt(diag_scale)
    W = d[:, None] * d[None, :]
    N = Mdot - 2.0 * C
    sym = np.abs(N + np.swapaxes(N, -1, -2)) * W

    def rms(A: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.max(np.abs(A * W), axis=(1, 2)) ** 2)))

    rate = np.max(np.abs(v) / widths, axis=1)
    size = max(rms(Mdot), rms(2.0 * C), _RATE_FLOOR * float(np.sqrt(np.mean(rate**2)))) or 1.0
    per_state = sym.reshape(len(N), -1).max(axis=1) / size
    k = _worst(per_state)
    value = float(per_state[k])
    n = N.shape[-1]
    i, j = divmod(int(np.argmax(np.where(np.isfinite(sym[k]), sym[k], np.inf))), n)
    passed = bool(value <= tol)
    if passed:
        evidence = f"Mdot - 2C skew-symmetric to {value:.2e} of the size of Mdot at every state"
    else:
        evidence = (
            f"Mdot - 2C is not skew-symmetric: (N + N^T){_coordinate_pair(names, i, j)} = "
            f"{(N[k, i, j] + N[k, j, i]):.4g} ({value:.2e} of the size of Mdot) at q = {_state(q[k])}, "
            f"v = {_state(v[k])}: the velocity-product part of the bias does not come from this M"
        )
    return Check(
        kind="skew",
        passed=passed,
        measured=value,
        tolerance=float(tol),
        evidence=evidence,
        coordinates=(names[i], names[j]),
        worst_q=tuple(map(float, q[k])),
        worst_v=tuple(map(float, v[k])),
        details={"scale": size, "difference_step": _DIFFERENCE_STEP},
    )


def _power_balance_check(
    M: np.ndarray,
    Mdot: np.ndarray,
    parts: _BiasParts,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    tol: float = DIFFERENCE_TOL,
) -> Check:
    """``v^T (F - g - d) = d/dt (v^T M v / 2)`` along ``(q, v, a)``, relative to the RMS of that power."""
    Ma = np.einsum("nij,nj->ni", M, a)
    F = Ma + parts.configuration + parts.quadratic + parts.linear
    supplied = np.einsum("ni,ni->n", v, F - parts.configuration - parts.linear)
    kinetic_rate = np.einsum("ni,ni->n", v, Ma) + 0.5 * np.einsum("ni,nij,nj->n", v, Mdot, v)
    size = float(np.sqrt(np.mean(kinetic_rate**2))) or 1.0
    defect = np.abs(supplied - kinetic_rate) / size
    k = _worst(defect)
    value = float(defect[k])
    passed = bool(value <= tol)
    if passed:
        evidence = f"power balance holds to {value:.2e} of the RMS power d/dt(v^T M v / 2) along the motion"
    else:
        evidence = (
            f"power balance broken: v^T (F - g - d) = {supplied[k]:.4g} but d/dt(v^T M v / 2) = "
            f"{kinetic_rate[k]:.4g} ({value:.2e} of the RMS power) at q = {_state(q[k])}, v = {_state(v[k])}: "
            "the velocity-product forces do work"
        )
    return Check(
        kind="power-balance",
        passed=passed,
        measured=value,
        tolerance=float(tol),
        evidence=evidence,
        worst_q=tuple(map(float, q[k])),
        worst_v=tuple(map(float, v[k])),
        details={"rms_power": size, "difference_step": _DIFFERENCE_STEP},
    )
