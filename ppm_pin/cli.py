"""Command-line interface: ``ppm-pin <command> ...``.

The CLI is one of the few places with I/O; each command calls the library.
Tests call :func:`main` with an argument list.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

__all__ = ["get_argument_parser", "main"]


def _info(args: argparse.Namespace) -> int:
    from . import forward_kinematics, inverse_kinematics
    from .experiment import PAPER_EXPERIMENT
    from .models import ReferenceModel
    from .parameters import Parameters

    params = Parameters.paper()
    ref = ReferenceModel(params)
    q = inverse_kinematics(np.array(PAPER_EXPERIMENT.start_xy), params)
    qd = np.array(args.qd, dtype=float)
    qdd = np.array(args.qdd, dtype=float)
    full = ref.assemble(q)
    np.set_printoptions(precision=6, suppress=False, linewidth=110)
    print("Cheung & Hung (2005) planar parallel manipulator, Table I parameters")
    print(f"experiment start point G = {np.array(PAPER_EXPERIMENT.start_xy) * 1e3} mm")
    print(f"actuated q = [d1, d3] = {q * 1e3} mm  (eq. (2))")
    print("assembled tree configuration:")
    for name, value in ref.joint_positions(full).items():
        unit = "rad" if name.startswith("hinge") else "m"
        print(f"  {name:<12s} {float(value): .9f} {unit}")
    print(f"closure residuals = {ref.closure_residual(full)} m")
    print(f"G (Pinocchio frame) = {ref.end_effector(q) * 1e3} mm; eq. (1): {forward_kinematics(q) * 1e3} mm")
    print(f"reduced mass matrix M_p(q) [kg]:\n{ref.mass_matrix(q)}")
    print(f"velocity terms C_p(q, qd) [N] at qd = {qd} m/s: {ref.bias(q, qd)}")
    print(f"actuator forces F = [F1, F3] [N] (+X) for qd = {qd} m/s, qdd = {qdd} m/s^2:")
    print(f"  {ref.inverse_dynamics(q, qd, qdd)}")
    return 0


def _urdf(args: argparse.Namespace) -> int:
    from .description import PAPER_URDF, write_urdf

    path = write_urdf(args.output or PAPER_URDF)
    print(f"wrote {path}")
    return 0


def get_argument_parser() -> argparse.ArgumentParser:
    """The ``ppm-pin`` argument parser with all subcommands."""
    parser = argparse.ArgumentParser(prog="ppm-pin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="assembled state, G, M_p and actuator forces at the experiment's start")
    p.add_argument("--qd", nargs=2, type=float, default=[0.1, -0.1], metavar=("D1", "D3"), help="[m/s]")
    p.add_argument("--qdd", nargs=2, type=float, default=[1.0, 2.0], metavar=("D1", "D3"), help="[m/s^2]")
    p.set_defaults(handler=_info)

    p = sub.add_parser("urdf", help="write the URDF (with loop closures) for Table I")
    p.add_argument("--output", "-o", default=None, help="output path (default: urdf/ppm.urdf)")
    p.set_defaults(handler=_urdf)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    from .errors import PPMError

    parser = get_argument_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except PPMError as exc:
        print(f"ppm-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
