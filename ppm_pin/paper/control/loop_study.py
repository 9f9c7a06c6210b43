"""The paper's loop study: the sampled loop of eq. (18) linearised along its move, for every
controller model x gain set x smooth non-ideality of its experiment.

:func:`~ppm_pin.control.loop_linearization.linearised_loop` (the engine's, for any mechanism)
is run on the derived closed form of the paper's robot (the harness checks it against the
Pinocchio reference to 1e-9; its analytical derivatives make the linearisation cheap: about
50 ms per case) along the move of Section V, for the gain sets of the experiment study and the
Monte-Carlo draws and the effects of :data:`LOOP_STUDY_EFFECTS`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ...control.gains import DEFAULT_KI_RATIO, DEFAULT_ZETA, PIDGains
from ...control.loop_linearization import LinearisedLoop, linearised_loop, per_coordinate
from ...control.trajectory import JointTrajectory
from ...errors import ParameterError
from ..parameters import as_parameters
from ..symbolic import derived_model
from .montecarlo import MonteCarloSpec
from .rig import paper_controller
from .scenarios import PRESETS
from .study import STUDY_WN_HZ
from .trajectory import paper_move

__all__ = ["LOOP_STUDY_EFFECTS", "LoopCase", "loop_study", "study_gains"]


LOOP_STUDY_EFFECTS = ("ideal", "mass+10%", "mass-10%", "delay", "delay+lag")
"""Non-idealities of :data:`~ppm_pin.paper.control.scenarios.PRESETS` a linear loop can carry (the smooth
ones: plant-model mismatch, actuation delay, actuator lag). Friction, read noise and the drag are
non-smooth or random and stay with the simulation."""


@dataclasses.dataclass(frozen=True)
class LoopCase:
    """One controller model, gain set and effect of :func:`loop_study`.

    Attributes:
        model: The controller model's gate label (flags an override, with the reason).
        model_short: The model name and ``validated`` or ``OVERRIDE``, for tables.
        gains: Label of the gain set (``"wn = 50 Hz, zeta = 1"``).
        wn_hz: Natural frequency of the gains [Hz] (``sqrt(Kp) / 2 pi``, first coordinate).
        zeta: Damping ratio of the gains [-] (``Kd / (2 sqrt(Kp))``, first coordinate).
        effect: Name in :data:`LOOP_STUDY_EFFECTS`.
        rho_min, rho_max: Range of the spectral radius of ``Phi_k`` along the move [-].
        lti_rho: The perfect-model loop of :func:`~ppm_pin.control.gains.discrete_spectral_radius` [-].
        peak_growth: Largest singular value of any ``Phi_{k-1} ... Phi_0`` over the horizon [-].
        final_growth: Same over the whole horizon [-].
        max_error: Largest predicted ``|e|`` per coordinate (the paper's robot: d1, d3 [m]),
            ``n`` values in each coordinate's unit (m or rad).
        max_error_from_model: Largest ``|e|`` per coordinate driven by the model error ``w_k`` alone.
        loop: The linearised loop itself.
    """

    @property
    def stable(self) -> bool:
        """Every frozen-time spectral radius along the move below 1.

        For this slowly varying loop that is what decides (the growth of the product shrinks
        as ``rho^k`` after its transient: see ``final_growth`` over a long enough horizon); a
        fast-varying loop could be unstable with every frozen radius below 1.
        """
        return self.rho_max < 1.0

    def to_dict(self) -> dict:
        """Plain numbers for reports (the loop matrices left out)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "loop"}
        d["stable"] = self.stable
        return d

    model: str
    model_short: str
    gains: str
    wn_hz: float
    zeta: float
    effect: str
    rho_min: float
    rho_max: float
    lti_rho: float
    peak_growth: float
    final_growth: float
    max_error: tuple[float, ...]
    max_error_from_model: tuple[float, ...]
    loop: LinearisedLoop


def study_gains(wn_hz=None) -> list[tuple[str, PIDGains]]:
    """The gain sets the studies run: the default and the soft loops of the experiment study
    (``wn_hz`` [Hz], default :data:`~ppm_pin.paper.control.study.STUDY_WN_HZ`), and the corners of the
    Monte-Carlo draws (:class:`~ppm_pin.paper.control.montecarlo.MonteCarloSpec` ``wn_hz`` x ``zeta``)."""
    out: list[tuple[str, PIDGains]] = []
    spec = MonteCarloSpec()
    soft = STUDY_WN_HZ if wn_hz is None else tuple(float(f) for f in wn_hz)
    pairs = [(50.0, DEFAULT_ZETA)] + [(f, DEFAULT_ZETA) for f in soft]
    pairs += [(f, z) for f in spec.wn_hz for z in spec.zeta]
    for f, z in dict.fromkeys(pairs):
        out.append(
            (
                f"wn = {f:g} Hz, zeta = {z:g}",
                PIDGains.from_damping(z, 2.0 * math.pi * f, DEFAULT_KI_RATIO, n=2),
            )
        )
    return out


def loop_study(
    approvals,
    *,
    params=None,
    gains=None,
    effects=LOOP_STUDY_EFFECTS,
    horizon: float = 0.2,
    trajectory: JointTrajectory | None = None,
) -> list[LoopCase]:
    """:func:`linearised_loop` for every controller model x gain set x effect.

    The plant is the derived closed form at the effect's plant parameters (the harness checks
    it against the Pinocchio reference to 1e-9; its analytical derivatives make the
    linearisation cheap: about 50 ms per case).

    Args:
        approvals: Controller models cleared by the gate (:class:`~ppm_pin.validation.gate.ModelApproval`).
        params: Parameters (default Table I).
        gains: ``[(label, PIDGains)]`` (default :func:`study_gains`).
        effects: Names of :data:`~ppm_pin.paper.control.scenarios.PRESETS` among :data:`LOOP_STUDY_EFFECTS`.
        horizon: Time covered [s].
        trajectory: The move (default :func:`~ppm_pin.paper.control.trajectory.paper_move`).
    """
    bad = [e for e in effects if e not in LOOP_STUDY_EFFECTS]
    if bad:
        raise ParameterError(f"effects {bad} have no linear model; choose from {LOOP_STUDY_EFFECTS}")
    p = as_parameters(params)
    move = paper_move(p) if trajectory is None else trajectory
    gain_sets = study_gains() if gains is None else list(gains)
    plants = {}
    cache: dict = {}
    out = []
    for approval in approvals:
        for label, g in gain_sets:
            controller = paper_controller(approval, g)
            for e in effects:
                ni = PRESETS[e]
                if ni.mass_scale not in plants:
                    plants[ni.mass_scale] = derived_model(ni.plant_params(p))
                loop = linearised_loop(
                    controller,
                    plants[ni.mass_scale],
                    move,
                    horizon=horizon,
                    delay=ni.delay,
                    actuator_time_constant=ni.actuator_time_constant or None,
                    cache=cache,
                )
                rho = loop.spectral_radius()
                growth = loop.transition_growth()
                pred = loop.predict()
                out.append(
                    LoopCase(
                        model=approval.label,
                        model_short=f"{getattr(approval.model, 'name', 'model')} "
                        f"({'OVERRIDE' if approval.overridden else 'validated'})",
                        gains=label,
                        wn_hz=float(math.sqrt(g.kp[0]) / (2.0 * math.pi)),
                        zeta=float(g.kd[0] / (2.0 * math.sqrt(g.kp[0]))),
                        effect=e,
                        rho_min=float(rho.min()),
                        rho_max=float(rho.max()),
                        lti_rho=loop.lti_spectral_radius,
                        peak_growth=float(growth.max()),
                        final_growth=float(growth[-1]),
                        max_error=per_coordinate(np.abs(pred.error).max(axis=0)),
                        max_error_from_model=per_coordinate(np.abs(pred.from_model_error).max(axis=0)),
                        loop=loop,
                    )
                )
    return out
