"""Why a candidate differs, in the mechanism's bodies: attribution to inertial parameters and to parts of b.

The engine's analogue of the paper's attribution to printed terms. Two questions are asked of
the candidate's error, each answered with the mechanism's own names.

**Which part of the bias** (:func:`_bias_part_findings`). With the parity split of
:class:`~ppm_pin.validation.checks._BiasParts` on the candidate and on the reference, the error of a
bias entry ``C_i`` is split into its configuration part (``b(x, 0)``: gravity, springs), its
velocity-product part (Coriolis, centrifugal) and its part linear in ``u`` (dampers). An entry
whose error lies in one part only is named so: ``C2 (hip_b): the velocity-product part differs,
the configuration part agrees`` (a dropped or wrong velocity term), or the other way round (a
gravity term with the wrong sign).

**Which body** (:func:`_body_findings`). The reduced inverse dynamics of a closed chain is linear
in the tree bodies' inertial parameters ``pi`` (10 per body: mass, first moments ``m c``,
rotational inertia at the joint frame, Pinocchio's ``Inertia.toDynamicParameters`` order):

.. math:: F(x, u, u') = S^T \\big(Y(q, v, a)\\,\\pi + \\mathrm{armature}\\, a - \\tau_p(q, v)\\big),
    \\qquad v = S u,\\quad a = S u' + s,

``Y`` Pinocchio's joint-torque regressor (``computeJointTorqueRegressor``, gravity included),
``S`` the velocity map, ``s`` the drift, ``(q, v, a)`` the tree state the closed chain assembles
(:func:`_reduced_regressor`; a gear coupling is a row of the closure, so its ratio is in ``S`` and a
rotor's inertia enters the driven coordinate as ``ratio^2`` times itself). The candidate's error
``dF = F_c - F_ref`` at the sampled ``(x, u, u')`` is fitted by least squares, rows weighted by each
coordinate's force scale, on one body's parameter changes at a time, simplest first:

1. ``mass``: the mass alone, centre of mass and inertia at it kept (one column,
   ``d pi / d m``, exact);
2. ``scale``: every parameter of the body scaled (a denser body; one column ``pi_b``, exact);
3. ``centre of mass``: the centre of mass moved, mass and inertia kept (3 columns, to first order);
4. ``inertia``: the rotational inertia at the centre of mass (6 columns, exact);
5. ``all ten`` parameters (10 columns, exact).

A hypothesis *explains* the error when the residual's norm is at most :data:`_EXPLAINED_FRACTION`
of the error's. Of two bodies that explain it equally (the error cannot tell them apart), both
are named. When no single body does, bodies are added one by one (all ten parameters each, up to
:data:`_MAX_BODIES`) while that helps; else the error is *not explained by inertial parameters*.
Parameters the sample cannot see (a rotor's mass on its axis, a body hinged at the base's mass
when its centre of mass is at the hinge) are never named: a hypothesis column the regressor maps
to zero is skipped.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .checks import _BiasParts
from .named_findings import NamedFinding

__all__: list[str] = []

_EXPLAINED_FRACTION = 1e-3
"""A fit explains the error when the residual's norm is at most this fraction of the error's."""
_MAX_BODIES = 3
"""Most bodies the several-body fit adds before it says the error is not explained."""
_FIT_STATES = 96
"""States of the sample the body fit uses (the regressor is evaluated per state)."""
_HYPOTHESES = ("mass", "scale", "centre of mass", "inertia", "all ten")
"""The one-body hypotheses, in the order they are tried."""

_NAMES = ("m", "m c_x", "m c_y", "m c_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")


def _inertial_parameters(model) -> np.ndarray:
    """``pi`` of a Pinocchio model's bodies (joints 1 ... njoints - 1), ``(10 nb,)``."""
    return np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])


def _body_labels(model) -> tuple[str, ...]:
    """Each body's name for a reader: its link (the first body frame on the joint), else the joint's name."""
    import pinocchio as pin

    out = []
    for j in range(1, model.njoints):
        links = [f.name for f in model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY]
        out.append(links[0] if links else model.names[j])
    return tuple(out)


def _reduced_regressor(chain, x: np.ndarray, u: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``S^T Y(q, v, S u' + s)`` at independent states ``(N, nx)``, ``(N, nu)``, ``(N, nu)``: ``(N, nu, 10 nb)``.

    ``_reduced_regressor(...) @ inertial_parameters(chain.model)`` is ``chain.inverse_dynamics(x, u, a)``
    less the armature and joint-spring/damper terms (equal to rounding when the file has none).
    The tree accelerations come from the chain's constrained solve under the forces of that
    inverse dynamics, so they satisfy the closure's acceleration equation.
    """
    import pinocchio as pin

    model = chain.model
    data = model.createData()
    q = np.asarray(chain.assemble(x)).reshape(len(x), model.nq)
    S = np.asarray(chain.velocity_map(x)).reshape(len(x), model.nv, chain.nv)
    F = np.asarray(chain.inverse_dynamics(x, u, a)).reshape(len(x), chain.nv)
    ddq = np.asarray(chain.solve_constrained(x, u, F).a_tree).reshape(len(x), model.nv)
    v = np.einsum("nij,nj->ni", S, u)
    out = np.empty((len(x), chain.nv, 10 * (model.njoints - 1)))
    for k in range(len(x)):
        Y = pin.computeJointTorqueRegressor(model, data, q[k], v[k], ddq[k])
        out[k] = S[k].T @ Y
    return out


def _hypothesis_columns(inertia) -> dict[str, np.ndarray]:
    """Columns ``d pi / d theta`` (10, p) of each hypothesis for one body (module docstring)."""
    m = float(inertia.mass)
    c = np.asarray(inertia.lever, dtype=float)

    def parallel(cv: np.ndarray) -> np.ndarray:  # (c.c I - c c^T) in the order Ixx, Ixy, Iyy, Ixz, Iyz, Izz
        P = float(cv @ cv) * np.eye(3) - np.outer(cv, cv)
        return np.array([P[0, 0], P[0, 1], P[1, 1], P[0, 2], P[1, 2], P[2, 2]])

    mass = np.concatenate([[1.0], c, parallel(c)])
    com = np.zeros((10, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        # d/dc_k of m (c.c I - c c^T) = m (2 c_k I - e c^T - c e^T)
        D = m * (2.0 * c[k] * np.eye(3) - np.outer(e, c) - np.outer(c, e))
        com[1 + k, k] = m
        com[4:, k] = [D[0, 0], D[0, 1], D[1, 1], D[0, 2], D[1, 2], D[2, 2]]
    rot = np.zeros((10, 6))
    rot[4:, :] = np.eye(6)
    return {
        "mass": mass[:, None],
        "scale": np.asarray(inertia.toDynamicParameters(), dtype=float)[:, None],
        "centre of mass": com,
        "inertia": rot,
        "all ten": np.eye(10),
    }


@dataclasses.dataclass(frozen=True)
class _Fit:
    bodies: tuple[int, ...]
    hypothesis: str
    theta: np.ndarray
    residual: float  # norm of the residual over the norm of the error


def _solve(A: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, float]:
    theta, *_ = np.linalg.lstsq(A, e, rcond=1e-10)
    return theta, float(np.linalg.norm(e - A @ theta))


def _percent(new: float, old: float) -> str:
    return f"{100.0 * (new - old) / old:+.1f} %" if old != 0.0 else "new"


def _one_body_text(label: str, joint: str, hypothesis: str, theta: np.ndarray, inertia) -> tuple[str, dict]:
    m = float(inertia.mass)
    where = f"body {label} (joint {joint})"
    if hypothesis == "mass":
        new = m + float(theta[0])
        return (
            f"{where}: mass {new:.4g} kg where the reference has {m:.4g} kg ({_percent(new, m)}), "
            "its centre of mass and inertia kept",
            {"mass": new, "reference_mass": m},
        )
    if hypothesis == "scale":
        f = 1.0 + float(theta[0])
        return (
            f"{where}: every inertial parameter {f:.4g} times the reference's (mass {m * f:.4g} kg where the "
            f"reference has {m:.4g} kg, {_percent(m * f, m)})",
            {"factor": f, "mass": m * f, "reference_mass": m},
        )
    if hypothesis == "centre of mass":
        c = np.asarray(inertia.lever, dtype=float)
        new = c + theta
        return (
            f"{where}: centre of mass at [{', '.join(f'{v:.4g}' for v in new)}] m where the reference has "
            f"[{', '.join(f'{v:.4g}' for v in c)}] m (its joint frame; mass and inertia kept)",
            {"centre_of_mass": new.tolist(), "reference_centre_of_mass": c.tolist()},
        )
    if hypothesis == "inertia":
        names = ("I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
        I = np.asarray(inertia.inertia, dtype=float)
        ref = np.array([I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])
        big = [i for i in np.argsort(-np.abs(theta)) if abs(theta[i]) > 1e-6 * max(1e-12, np.abs(ref).max())]
        shown = ", ".join(f"{names[i]} {ref[i] + theta[i]:.4g} where {ref[i]:.4g}" for i in big[:3])
        return (
            f"{where}: rotational inertia at its centre of mass differs ({shown} kg m^2)",
            {"inertia_change": dict(zip(names, theta.tolist()))},
        )
    pi = np.asarray(inertia.toDynamicParameters(), dtype=float)
    big = [i for i in np.argsort(-np.abs(theta)) if abs(theta[i]) > 1e-9]
    shown = ", ".join(f"{_NAMES[i]} {pi[i] + theta[i]:.4g} where {pi[i]:.4g}" for i in big[:4])
    return (
        f"{where}: inertial parameters differ (least-squares change, parameters the sample cannot see "
        f"left at the reference's: {shown})",
        {"parameter_change": dict(zip(_NAMES, theta.tolist()))},
    )


def _body_findings(
    chain,
    x: np.ndarray,
    u: np.ndarray,
    a: np.ndarray,
    error: np.ndarray,
    force_scale: np.ndarray,
    failing: tuple[str, ...],
) -> list[NamedFinding]:
    """Attribute the inverse-dynamics error ``error`` ``(N, nu)`` at ``(x, u, a)`` to the bodies of ``chain``.

    ``force_scale`` ``(nu,)`` weighs each coordinate's row; ``failing``: the failing entries' labels
    (for the *unexplained* finding). Returns one finding (``body``, ``bodies`` or ``unexplained``).
    """
    model = chain.model
    nb = model.njoints - 1
    Y = _reduced_regressor(chain, x, u, a)  # (N, nu, 10 nb)
    w = 1.0 / force_scale
    A = (Y * w[None, :, None]).reshape(-1, 10 * nb)
    e = (error * w[None, :]).reshape(-1)
    e_norm = float(np.linalg.norm(e))
    labels = _body_labels(model)
    joints = tuple(model.names[1:])
    if e_norm == 0.0 or not math.isfinite(e_norm):
        return []
    a_scale = float(np.abs(A).max()) or 1.0
    best_per: dict[str, list[_Fit]] = {h: [] for h in _HYPOTHESES}
    for j in range(nb):
        inertia = model.inertias[j + 1]
        block = A[:, 10 * j : 10 * j + 10]
        for hyp, H in _hypothesis_columns(inertia).items():
            AH = block @ H
            keep = np.linalg.norm(AH, axis=0) > 1e-12 * a_scale * max(1.0, float(np.abs(H).max()))
            if not keep.any():
                continue
            theta = np.zeros(H.shape[1])
            theta[keep], r = _solve(AH[:, keep], e)
            best_per[hyp].append(_Fit((j,), hyp, theta, r / e_norm))
    best_single: _Fit | None = None
    for hyp in _HYPOTHESES:
        fits = sorted(best_per[hyp], key=lambda f: f.residual)
        if fits and (best_single is None or fits[0].residual < best_single.residual):
            best_single = fits[0]
        explained = [f for f in fits if f.residual <= _EXPLAINED_FRACTION]
        if not explained:
            continue
        first = explained[0]
        j = first.bodies[0]
        text, details = _one_body_text(labels[j], joints[j], hyp, first.theta, model.inertias[j + 1])
        others = [labels[f.bodies[0]] for f in explained[1:]]
        if others:
            text += f"; the sample cannot tell it from {', '.join(others)} (the same fit explains it)"
        return [
            NamedFinding(
                "body",
                text + f" (residual after the fit {first.residual:.1e} of the error)",
                bodies=(labels[j], *others),
                explains=True,
                details={
                    "hypothesis": hyp,
                    "residual_fraction": first.residual,
                    "joint": joints[j],
                    **details,
                },
            )
        ]
    # several bodies, greedily
    chosen: list[int] = []
    residual = 1.0
    for _ in range(min(_MAX_BODIES, nb)):
        trials = []
        for j in range(nb):
            if j in chosen:
                continue
            cols = np.concatenate([A[:, 10 * k : 10 * k + 10] for k in (*chosen, j)], axis=1)
            trials.append((_solve(cols, e)[1] / e_norm, j))
        if not trials:
            break
        r, j = min(trials)
        if r >= residual * (1.0 - 1e-6):
            break
        chosen.append(j)
        residual = r
        if residual <= _EXPLAINED_FRACTION:
            names = tuple(labels[k] for k in chosen)
            return [
                NamedFinding(
                    "bodies",
                    f"the inertial parameters of {len(chosen)} bodies together explain the error: "
                    f"{', '.join(names)} (residual after the fit {residual:.1e} of the error; no one body does)",
                    bodies=names,
                    explains=True,
                    details={"residual_fraction": residual},
                )
            ]
    best_text = ""
    if best_single is not None:
        best_text = (
            f" (the best one-body fit, {best_single.hypothesis} of {labels[best_single.bodies[0]]}, leaves "
            f"{best_single.residual:.0%} of the error)"
        )
    return [
        NamedFinding(
            "unexplained",
            "not explained by inertial parameters" + best_text + ": failing entries " + ", ".join(failing),
            entries=tuple(f.split(" ")[0] for f in failing),
            details={"best_single_residual_fraction": None if best_single is None else best_single.residual},
        )
    ]


def _bias_part_findings(
    candidate: _BiasParts,
    reference: _BiasParts,
    scale_b: np.ndarray,
    names: tuple[str, ...],
    units: tuple[str, ...],
    tol: float,
) -> list[NamedFinding]:
    """Bias entries whose error lies in one part only (module docstring), one finding per kind."""
    parts = {
        "configuration": candidate.configuration - reference.configuration,
        "velocity": candidate.quadratic - reference.quadratic,
        "damping": candidate.linear - reference.linear,
    }
    with np.errstate(invalid="ignore"):
        rel = {p: np.nanmax(np.abs(d), axis=0) / scale_b for p, d in parts.items()}
        absolute = {p: np.nanmax(np.abs(d), axis=0) for p, d in parts.items()}
    velocity: list[int] = []
    configuration: list[int] = []
    for i in range(len(names)):
        moving = rel["velocity"][i] > tol or rel["damping"][i] > tol
        if moving and rel["configuration"][i] <= tol:
            velocity.append(i)
        elif rel["configuration"][i] > tol and not moving:
            configuration.append(i)
    out = []
    if velocity:
        which = (
            "the velocity-product part (Coriolis, centrifugal)"
            if all(rel["damping"][i] <= tol for i in velocity)
            else "the part that depends on the velocities (velocity products, dampers)"
        )
        out.append(
            _part_finding(
                "velocity-terms",
                f"{which} differs, the configuration part (gravity, springs) agrees",
                velocity,
                names,
                units,
                [max(absolute["velocity"][i], absolute["damping"][i]) for i in velocity],
                [max(rel["velocity"][i], rel["damping"][i]) for i in velocity],
                {
                    "velocity_max_rel": [float(rel["velocity"][i]) for i in velocity],
                    "damping_max_rel": [float(rel["damping"][i]) for i in velocity],
                    "configuration_max_rel": [float(rel["configuration"][i]) for i in velocity],
                },
            )
        )
    if configuration:
        out.append(
            _part_finding(
                "configuration-terms",
                "the configuration part (gravity, springs) differs, the velocity-dependent part agrees",
                configuration,
                names,
                units,
                [absolute["configuration"][i] for i in configuration],
                [rel["configuration"][i] for i in configuration],
                {
                    "configuration_max_rel": [float(rel["configuration"][i]) for i in configuration],
                    "velocity_max_rel": [float(rel["velocity"][i]) for i in configuration],
                },
            )
        )
    return out


def _part_finding(
    kind: str,
    head: str,
    rows: list[int],
    names: tuple[str, ...],
    units: tuple[str, ...],
    largest: list,
    relative: list,
    details: dict,
) -> NamedFinding:
    """``"<head>: C2 (knee): max 0.31 N m (4.1e-02 of the entry's scale); ..."`` over bias ``rows``."""
    shown = "; ".join(
        f"C{i + 1} ({names[i]}): max {a:.3g} {units[i]} ({r:.2e} of the entry's scale)"
        for i, a, r in zip(rows, largest, relative)
    )
    return NamedFinding(
        kind,
        f"{head}: {shown}",
        coordinates=tuple(names[i] for i in rows),
        entries=tuple(f"C{i + 1}" for i in rows),
        details=details,
    )
