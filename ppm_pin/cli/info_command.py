"""``ppm-pin info [FILE]``: the paper's robot assembled at the experiment's start (tree
configuration, G, M_p, C_p and the actuator forces), or a FILE's closures and mobility table.
"""

from __future__ import annotations

import argparse

from .arguments import UsageError, real
from .common import _emit_json
from .robot_files import (
    _add_file_arguments,
    _refuse_file_options,
    load_options,
)

INFO_QD = (0.1, -0.1)
"""Actuator speeds [m/s] at which ``ppm-pin info`` evaluates C_p and F (an example state, not a default of the library)."""

INFO_QDD = (1.0, 2.0)
"""Actuator accelerations [m/s^2] at which ``ppm-pin info`` evaluates F."""


def add_info(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--qd",
        nargs=2,
        type=real("m/s"),
        default=list(INFO_QD),
        metavar=("D1", "D3"),
        help=f"actuator speeds [m/s] (default {INFO_QD[0]:g} {INFO_QD[1]:g})",
    )
    p.add_argument(
        "--qdd",
        nargs=2,
        type=real("m/s^2"),
        default=list(INFO_QDD),
        metavar=("D1", "D3"),
        help=f"actuator accelerations [m/s^2] (default {INFO_QDD[0]:g} {INFO_QDD[1]:g})",
    )
    _add_file_arguments(p, "print its closures and mobility table instead")


def _info_file(args: argparse.Namespace) -> int:
    from ..models.loader import load

    model = load(args.file, **load_options(args))
    closures = [
        {
            "name": c.name,
            "type": c.type,
            "equations": c.n_equations,
            "parent": c.parent_link,
            "child": c.child_link,
        }
        for c in model.closures
    ]
    data = {
        "file": args.file,
        "name": model.model.name,
        "closures": closures,
        "couplings": len(model.couplings),
        "mobility": model.mobility.summary(),
        "reference_coordinates": model.reference_coordinates(),
        "passive": not model.actuated_joints,
        "warnings": list(model.warnings),
    }
    if _emit_json(args, data):
        return 0
    print(
        f"{args.file}: {model.model.name}, {len(model.closures)} closures, {len(model.couplings)} couplings"
    )
    for c in closures:
        print(
            f"  closure {c['name']!r}: {c['type']} ({c['equations']} equations) {c['parent']} -- {c['child']}"
        )
    print(data["mobility"])
    if data["passive"]:
        print(
            "passive mechanism (the file declares no actuation): independent coordinates chosen by a "
            "column-pivoted QR of the scaled closure Jacobian at the closed reference; --actuated chooses"
        )
    print(f"reference coordinates q = {data['reference_coordinates']}")
    for text in model.warnings:
        print(f"warning: {text}")
    return 0


def run_info(args: argparse.Namespace) -> int:
    _refuse_file_options(args, {})
    if args.file is not None:
        return _info_file(args)
    import numpy as np

    from .. import forward_kinematics, inverse_kinematics
    from ..errors import PPMError
    from ..paper import experiment
    from ..paper.models import ReferenceModel
    from ..paper.parameters import Parameters

    start = np.array(experiment.PAPER_EXPERIMENT.start_xy)
    params = Parameters.paper()
    ref = ReferenceModel(params)
    q = inverse_kinematics(start, params)
    qd = np.array(args.qd, dtype=float)
    qdd = np.array(args.qdd, dtype=float)
    full = ref.assemble(q)
    joints = {name: float(value) for name, value in ref.joint_positions(full).items()}
    residual = np.asarray(ref.closure_residual(full))
    g_pin = ref.end_effector(q)
    g_eq1 = forward_kinematics(q)
    mass = ref.mass_matrix(q)
    try:
        bias = ref.bias(q, qd)
    except PPMError as exc:  # e.g. --qd 1e200 1e200: qd^2 overflows
        raise UsageError(f"--qd {args.qd[0]:g} {args.qd[1]:g}: {exc}") from None
    try:
        force = ref.inverse_dynamics(q, qd, qdd)
    except PPMError as exc:
        raise UsageError(
            f"--qd {args.qd[0]:g} {args.qd[1]:g} --qdd {args.qdd[0]:g} {args.qdd[1]:g}: {exc}"
        ) from None
    data = {
        "parameters": "Table I",
        "start_G_mm": start * 1e3,
        "q_mm": q * 1e3,
        "joint_positions": joints,
        "closure_residual_m": residual,
        "G_pinocchio_mm": g_pin * 1e3,
        "G_eq1_mm": g_eq1 * 1e3,
        "qd_m_s": qd,
        "qdd_m_s2": qdd,
        "mass_matrix_kg": mass,
        "bias_N": bias,
        "force_N": force,
    }
    if _emit_json(args, data):
        return 0
    with np.printoptions(precision=6, suppress=False, linewidth=110):
        print("Cheung & Hung (2005) planar parallel manipulator, Table I parameters")
        print(f"experiment start point G = {start * 1e3} mm")
        print(f"actuated q = [d1, d3] = {q * 1e3} mm  (eq. (2))")
        print("assembled tree configuration:")
        for name, value in joints.items():
            unit = "rad" if name.startswith("hinge") else "m"
            print(f"  {name:<12s} {value: .9f} {unit}")
        print(f"closure residuals = {residual} m")
        print(f"G (Pinocchio frame) = {g_pin * 1e3} mm; eq. (1): {g_eq1 * 1e3} mm")
        print(f"reduced mass matrix M_p(q) [kg]:\n{mass}")
        print(f"velocity terms C_p(q, qd) [N] at qd = {qd} m/s: {bias}")
        print(f"actuator forces F = [F1, F3] [N] (+X) for qd = {qd} m/s, qdd = {qdd} m/s^2:")
        print(f"  {force}")
    return 0
