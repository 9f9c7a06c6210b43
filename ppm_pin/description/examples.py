"""Example closed-chain mechanisms as descriptions (URDF strings + closures in code).

Written for this project (tests and benchmarks use them; users can try the engine on them):
each function returns a :class:`~ppm_pin.description.mechanism.MechanismDescription`.

All are in the x-z plane or spatial, gravity along -z (Pinocchio's default), SI units.

- ``five_bar``: planar five-bar, both base joints actuated, one point closure (1 redundant row).
- ``four_bar_point``: planar four-bar, crank actuated, point closure at the coupler-rocker joint.
- ``four_bar_axis``: the same four-bar with a 3-revolute (ball-like) coupler joint at the crank
  and an **axis** closure (revolute about y) at the rocker: physically the same mechanism.
- ``four_bar_weld``: the same four-bar as a serial chain crank-coupler-rocker-stub whose massless
  stub is **welded** to the ground: physically the same mechanism again.
- ``ball_rod``: a crank (rz) drives a rod through a 3-revolute ball joint; the rod's far end is
  point-closed onto a slider: the rod's spin about its own axis is an **idle** DoF.
- ``geared_pair``: two wheels about y, the second **coupled** to the first (ratio -0.5, offset 0.3).
- ``floating_leg``: a free-flyer trunk with a hip-driven thigh, a knee, and a knee linkage
  (crank on the trunk, rod to the shank): a five-bar loop under a floating base.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .mechanism import JointCoupling, JointDynamics, LoopClosure, MechanismDescription

__all__ = [
    "example_file",
    "five_bar",
    "four_bar_point",
    "four_bar_axis",
    "four_bar_weld",
    "ball_rod",
    "geared_pair",
    "floating_leg",
    "urdf",
    "EXAMPLES",
]

L_CRANK, L_COUPLER, L_ROCKER, L_GROUND = 0.10, 0.25, 0.20, 0.22  # [m]


def _inertial(mass, com, diag):
    ixx, iyy, izz = diag
    return (
        f'<inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>'
    )


def _bar(name, length, mass, axis="x"):
    """A slender bar along ``axis`` from the link origin, with some thickness (nonzero spin inertia)."""
    com = {"x": (length / 2, 0, 0), "z": (0, 0, length / 2)}[axis]
    i_long = mass * 1e-4
    i_trans = mass * length**2 / 12 + i_long
    diag = (i_long, i_trans, i_trans) if axis == "x" else (i_trans, i_trans, i_long)
    return f'<link name="{name}">{_inertial(mass, com, diag)}</link>'


def _massless(name):
    """A nearly massless link (1 g): keeps the tree mass matrix invertible for constraintDynamics."""
    return f'<link name="{name}">{_inertial(1e-3, (0, 0, 0), (1e-7, 1e-7, 1e-7))}</link>'


def _joint(name, kind, parent, child, xyz=(0, 0, 0), axis=(0, 1, 0), rpy=(0, 0, 0)):
    limit = (
        '<limit lower="-10" upper="10" effort="100" velocity="100"/>'
        if kind in ("revolute", "prismatic")
        else ""
    )
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
        f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>{limit}</joint>'
    )


def urdf(name, parts):
    return f'<robot name="{name}"><link name="base"/>{"".join(parts)}</robot>'


def _build(xml, root_joint=None):
    if root_joint is None:
        return pin.buildModelFromXML(xml)
    return pin.buildModelFromXML(xml, root_joint)


def five_bar() -> MechanismDescription:
    """Base joints at x = -+0.1 (about y), proximal 0.2 m, distal 0.25 m, tips point-closed."""
    parts = [
        _bar("prox_l", 0.2, 0.4),
        _bar("dist_l", 0.25, 0.3),
        _bar("prox_r", 0.2, 0.4),
        _bar("dist_r", 0.25, 0.3),
        _joint("base_l", "revolute", "base", "prox_l", (-0.1, 0, 0)),
        _joint("elbow_l", "revolute", "prox_l", "dist_l", (0.2, 0, 0)),
        _joint("base_r", "revolute", "base", "prox_r", (0.1, 0, 0)),
        _joint("elbow_r", "revolute", "prox_r", "dist_r", (0.2, 0, 0)),
    ]
    model = _build(urdf("five_bar", parts))
    closure = LoopClosure("tips", "dist_l", (0.25, 0, 0), "dist_r", (0.25, 0, 0))
    # Upper working mode: left arm up-left, right arm up-right (rotation about +y takes +x to -z).
    q0 = np.array([-2.0, 1.2, -1.1, -1.2])
    return MechanismDescription(model, (closure,), actuated_joints=("base_l", "base_r"), q_reference=q0)


def _four_bar_links():
    return [_bar("crank", L_CRANK, 0.2), _bar("coupler", L_COUPLER, 0.5), _bar("rocker", L_ROCKER, 0.4)]


def four_bar_point() -> MechanismDescription:
    parts = _four_bar_links() + [
        _joint("crank_joint", "revolute", "base", "crank"),
        _joint("coupler_joint", "revolute", "crank", "coupler", (L_CRANK, 0, 0)),
        _joint("rocker_joint", "revolute", "base", "rocker", (L_GROUND, 0, 0)),
    ]
    closure = LoopClosure("knee", "coupler", (L_COUPLER, 0, 0), "rocker", (L_ROCKER, 0, 0))
    q0 = np.array([-1.2, 0.9, -1.7])
    return MechanismDescription(
        _build(urdf("four_bar", parts)), (closure,), actuated_joints=("crank_joint",), q_reference=q0
    )


def four_bar_axis() -> MechanismDescription:
    parts = _four_bar_links() + [
        '<link name="ball_a"/>',  # truly massless: this model never calls constraintDynamics
        '<link name="ball_b"/>',
        _joint("crank_joint", "revolute", "base", "crank"),
        _joint("ball_x", "revolute", "crank", "ball_a", (L_CRANK, 0, 0), axis=(1, 0, 0)),
        _joint("coupler_joint", "revolute", "ball_a", "ball_b"),
        _joint("ball_z", "revolute", "ball_b", "coupler", axis=(0, 0, 1)),
        _joint("rocker_joint", "revolute", "base", "rocker", (L_GROUND, 0, 0)),
    ]
    closure = LoopClosure(
        "knee", "coupler", (L_COUPLER, 0, 0), "rocker", (L_ROCKER, 0, 0), type="axis", axis=(0, 1, 0)
    )
    q0 = np.array([-1.2, 0.05, 0.9, -0.05, -1.7])
    return MechanismDescription(
        _build(urdf("four_bar_axis", parts)), (closure,), actuated_joints=("crank_joint",), q_reference=q0
    )


def four_bar_weld() -> MechanismDescription:
    parts = _four_bar_links() + [
        _massless("stub"),
        _joint("crank_joint", "revolute", "base", "crank"),
        _joint("coupler_joint", "revolute", "crank", "coupler", (L_CRANK, 0, 0)),
        _joint("knee_joint", "revolute", "coupler", "rocker", (L_COUPLER, 0, 0)),
        _joint("ground_joint", "revolute", "rocker", "stub", (L_ROCKER, 0, 0)),
    ]
    # The stub frame must coincide with a frame fixed at the ground pivot.
    closure = LoopClosure("ground", "stub", (0, 0, 0), "base", (L_GROUND, 0, 0), type="weld")
    q0 = np.array([-1.2, 0.9, 0.5, 0.0])
    return MechanismDescription(
        _build(urdf("four_bar_weld", parts)), (closure,), actuated_joints=("crank_joint",), q_reference=q0
    )


def ball_rod() -> MechanismDescription:
    """Crank about z (0.08 m), rod 0.3 m through a 3-revolute ball, far end on a slider along x."""
    parts = [
        _bar("crank", 0.08, 0.3),
        _massless("ball_a"),
        _massless("ball_b"),
        _bar("rod", 0.3, 0.6),
        f'<link name="slider">{_inertial(0.5, (0, 0, 0), (1e-3, 1e-3, 1e-3))}</link>',
        _joint("crank_joint", "revolute", "base", "crank", axis=(0, 0, 1)),
        _joint("ball_x", "revolute", "crank", "ball_a", (0.08, 0, 0), axis=(1, 0, 0)),
        _joint("ball_y", "revolute", "ball_a", "ball_b", axis=(0, 1, 0)),
        _joint("ball_z", "revolute", "ball_b", "rod", axis=(0, 0, 1)),
        _joint("slide", "prismatic", "base", "slider", (0, 0.05, 0.1), axis=(1, 0, 0)),
    ]
    closure = LoopClosure("rod_end", "rod", (0.3, 0, 0), "slider", (0, 0, 0))
    q0 = np.array([0.3, 0.0, -0.3, 0.0, 0.35])
    return MechanismDescription(
        _build(urdf("ball_rod", parts)), (closure,), actuated_joints=("crank_joint",), q_reference=q0
    )


GEAR_RATIO, GEAR_OFFSET = -0.5, 0.3


def geared_pair() -> MechanismDescription:
    """Two wheels about y with COM offsets 0.02 and 0.03 m; wheel_b = -0.5 wheel_a + 0.3; a spring on a."""
    parts = [
        f'<link name="wheel_a">{_inertial(1.0, (0.02, 0, 0), (2e-3, 3e-3, 2e-3))}</link>',
        f'<link name="wheel_b">{_inertial(2.0, (0.03, 0, 0), (5e-3, 8e-3, 5e-3))}</link>',
        _joint("a", "revolute", "base", "wheel_a"),
        _joint("b", "continuous", "base", "wheel_b", (0.15, 0, 0)),
    ]
    coupling = JointCoupling("gear", "b", "a", GEAR_RATIO, GEAR_OFFSET)
    dynamics = {"a": JointDynamics(stiffness=0.4, damping=0.0, springref=0.1, armature=1e-3)}
    return MechanismDescription(
        _build(urdf("geared_pair", parts)), (), (coupling,), actuated_joints=("a",), joint_dynamics=dynamics
    )


def floating_leg() -> MechanismDescription:
    """Free-flyer trunk; hip (actuated) - thigh 0.3 - knee - shank 0.3; knee crank (actuated) on the
    trunk, rod 0.3 from the crank tip to a point 0.06 m down the shank."""
    parts = [
        f'<link name="trunk">{_inertial(3.0, (0, 0, 0.05), (0.02, 0.03, 0.02))}</link>',
        _bar("thigh", 0.3, 0.8),
        _bar("shank", 0.3, 0.5),
        _bar("knee_crank", 0.06, 0.2),
        _bar("rod", 0.3, 0.2),
        _joint("hip", "revolute", "trunk", "thigh"),
        _joint("knee", "revolute", "thigh", "shank", (0.3, 0, 0)),
        _joint("crank_joint", "revolute", "trunk", "knee_crank"),
        _joint("rod_joint", "revolute", "knee_crank", "rod", (0.06, 0, 0)),
    ]
    xml = urdf("floating_leg", parts).replace('<link name="base"/>', "")
    model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer())
    closure = LoopClosure("knee_link", "rod", (0.3, 0, 0), "shank", (0.06, 0, 0))
    q0 = pin.neutral(model)
    names = list(model.names)
    for joint, value in (("hip", 1.2), ("knee", -0.6), ("crank_joint", 0.3), ("rod_joint", 0.9)):
        q0[model.joints[names.index(joint)].idx_q] = value
    return MechanismDescription(model, (closure,), actuated_joints=("hip", "crank_joint"), q_reference=q0)


EXAMPLES: dict[str, Callable[[], MechanismDescription]] = {
    "five_bar": five_bar,
    "four_bar_point": four_bar_point,
    "four_bar_axis": four_bar_axis,
    "four_bar_weld": four_bar_weld,
    "ball_rod": ball_rod,
    "geared_pair": geared_pair,
    "floating_leg": floating_leg,
}
"""Every example mechanism by name (the tests and the closed-chain benchmark rows use this one list)."""


_EXAMPLE_FILES = {"five_bar": "five_bar.urdf"}
"""Robot files shipped with the package (in ``ppm_pin/description/data``; the paper's robot is in ``ppm_pin/paper/data``), by name: ``five_bar`` is
:func:`five_bar` written as URDF+ (its zero configuration the upper working mode, a ``tip`` frame
at the closed tips): a file to try ``ppm-pin simulate FILE`` and the other commands on."""


def example_file(name: str = "five_bar"):
    """The path of a robot file shipped with the package (:data:`_EXAMPLE_FILES`)."""
    from pathlib import Path

    from ..errors import UnknownNameError

    if name not in _EXAMPLE_FILES:
        raise UnknownNameError(f"no example file {name!r}; there are {sorted(_EXAMPLE_FILES)}")
    return Path(__file__).resolve().parent / "data" / _EXAMPLE_FILES[name]
