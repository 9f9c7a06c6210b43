"""Generate the manipulator's URDF+ file (open tree + URDF+ ``<loop>`` joints) from Parameters.

The open tree (joint order is depth-first, as Pinocchio needs)::

    base ──slider1 (prismatic X, q = d1)──> slider_1 ──hinge2 (revolute Z)──> link2
         ──slider3 (prismatic X, q = d3)──> slider_3 ──hinge4 (revolute Z)──> link4
         ──platform_x (prismatic X)──> platform_carriage ──platform_y (prismatic Y)──> platform
                                                            platform ──fixed (0, dy, 0)──> end_effector

The belt that stops the platform rotating is modelled as the platform's own
translating branch (two prismatic joints, no rotational freedom): the platform
can only translate, whatever the links do. Two URDF+ loop joints of type
``revolute`` about Z (the pins at the apex P) tie the tips of links 2 and 4
(at ``x = l`` in each link frame) to the platform origin: ``axis`` closures,
whose two orientation rows are identically satisfied in this planar
mechanism (every joint axis is Z or in the XY plane), so the model may use
their point part only. The sliders carry ``independent="true"`` (the
independent coordinates d1, d3), the other joints ``independent="false"``;
``<transmission>`` elements name the same two joints as actuated. Tree: 6
coordinates; closures: 4 independent in-plane equations; mobility 2 = [d1, d3].

Link frames of links 2 and 4 have their X axis along the link, hinge to tip,
so hinge2 = theta2 and hinge4 = pi - theta4 (both in (0, pi)). COMs lie on
that axis at r2 and r4. Only I_zz acts in the plane; I_xx and I_yy are set to
those of a slender bar (small, and satisfying the triangle inequality).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from lxml import etree

from .._files import output_path, write_text_file
from .parameters import Parameters, as_parameters

if TYPE_CHECKING:
    import yourdfpy

__all__ = ["PAPER_URDF", "ACTUATED_JOINTS", "JOINT_NAMES", "generate_urdf", "robot_urdf_string", "write_urdf"]

_URDF_DIR = Path(__file__).resolve().parent / "data"
"""The package-data folder holding the paper robot's shipped file."""
PAPER_URDF = _URDF_DIR / "ppm.urdf"
"""The shipped URDF+ file of Table I (package data, installed with the wheel)."""
_ROBOT_NAME = "ppm"
JOINT_NAMES = ("slider1", "hinge2", "slider3", "hinge4", "platform_x", "platform_y")
"""The moving joints of the generated URDF, depth-first (the MJCF of :mod:`ppm_pin.paper.models.mujoco_model`
uses the same names): sliders 1 and 3 [m], hinges 2 and 4 [rad], the platform's X and Y slides [m]."""
ACTUATED_JOINTS = (JOINT_NAMES[0], JOINT_NAMES[2])
"""The actuated joints (d1, d3), in the order of ``q``."""

# Visual geometry only [m]; none of it enters the dynamics.
_SLIDER_SIZE = (0.020, 0.012, 0.010)
_LINK_WIDTH = 0.006
_PLATFORM_SIZE = (0.020, 0.020, 0.004)
_MARKER_RADIUS = 0.003
_RAIL_SIZE_Y = 0.008
_COLOURS = {
    "rail": (0.35, 0.35, 0.38, 1.0),
    "slider": (0.10, 0.35, 0.85, 1.0),
    "link": (0.95, 0.55, 0.10, 1.0),
    "platform": (0.15, 0.70, 0.30, 1.0),
    "marker": (0.85, 0.10, 0.10, 1.0),
}


def _origin(xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def _box_inertia(mass: float, size) -> np.ndarray:
    a, b, c = size
    return np.diag([mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12])


def _bar_inertia(izz: float) -> np.ndarray:
    # Slender bar along X: I_yy = I_zz, small I_xx; only I_zz matters in the plane.
    return np.diag([0.05 * izz, izz, izz])


def _visual(name, geometry, material, xyz=(0.0, 0.0, 0.0)) -> yourdfpy.Visual:
    import yourdfpy  # lazy: it pulls in trimesh and scipy (~1 s of imports)

    return yourdfpy.Visual(
        name=name, origin=_origin(xyz), geometry=geometry, material=yourdfpy.Material(name=material)
    )


def _box(size) -> yourdfpy.Geometry:
    import yourdfpy  # lazy: it pulls in trimesh and scipy (~1 s of imports)

    return yourdfpy.Geometry(box=yourdfpy.Box(size=np.asarray(size, dtype=float)))


def _build_robot(params: Parameters | None = None) -> yourdfpy.Robot:
    """The open kinematic tree as yourdfpy model classes (no loop elements)."""
    import yourdfpy  # lazy: it pulls in trimesh and scipy (~1 s of imports)

    p = Parameters.paper() if params is None else params
    rail_length = p.d3_max - p.d1_min + 2 * _SLIDER_SIZE[0] + 0.02
    rail_centre = 0.5 * (p.d1_min + p.d3_max)
    materials = [
        yourdfpy.Material(name=n, color=yourdfpy.Color(rgba=np.asarray(c))) for n, c in _COLOURS.items()
    ]

    def slider(name, mass):
        return yourdfpy.Link(
            name=name,
            inertial=yourdfpy.Inertial(origin=_origin(), mass=mass, inertia=_box_inertia(mass, _SLIDER_SIZE)),
            visuals=[_visual(f"{name}_visual", _box(_SLIDER_SIZE), "slider", (0, 0, -0.004))],
        )

    def bar(name, mass, r, izz):
        return yourdfpy.Link(
            name=name,
            inertial=yourdfpy.Inertial(origin=_origin((r, 0, 0)), mass=mass, inertia=_bar_inertia(izz)),
            visuals=[
                _visual(f"{name}_visual", _box((p.l, _LINK_WIDTH, 0.003)), "link", (0.5 * p.l, 0, 0.004))
            ],
        )

    links = [
        yourdfpy.Link(
            name="base",
            visuals=[
                _visual(
                    "rail_visual",
                    _box((rail_length, _RAIL_SIZE_Y, 0.004)),
                    "rail",
                    (rail_centre, 0, -0.012),
                )
            ],
        ),
        slider("slider_1", p.m1),
        bar("link2", p.m2, p.r2, p.I2),
        slider("slider_3", p.m3),
        bar("link4", p.m4, p.r4, p.I4),
        yourdfpy.Link(name="platform_carriage"),
        yourdfpy.Link(
            name="platform",
            inertial=yourdfpy.Inertial(
                origin=_origin(), mass=p.mp, inertia=_box_inertia(p.mp, _PLATFORM_SIZE)
            ),
            visuals=[_visual("platform_visual", _box(_PLATFORM_SIZE), "platform", (0, 0.5 * p.dy, 0.008))],
        ),
        yourdfpy.Link(
            name="end_effector",
            visuals=[
                _visual(
                    "end_effector_visual",
                    yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=_MARKER_RADIUS)),
                    "marker",
                    (0, 0, 0.012),
                )
            ],
        ),
    ]
    x_axis, y_axis, z_axis = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])
    half_pi_span = np.pi

    def joint(name, jtype, parent, child, axis=None, lower=None, upper=None, xyz=(0, 0, 0)):
        limit = None
        if lower is not None:
            limit = yourdfpy.Limit(effort=1000.0, velocity=100.0, lower=lower, upper=upper)
        return yourdfpy.Joint(
            name=name, type=jtype, parent=parent, child=child, origin=_origin(xyz), axis=axis, limit=limit
        )

    slider1, hinge2, slider3, hinge4, platform_x, platform_y = JOINT_NAMES
    joints = [
        joint(slider1, "prismatic", "base", "slider_1", x_axis, p.d1_min, p.d1_max),
        joint(hinge2, "revolute", "slider_1", "link2", z_axis, 0.0, half_pi_span),
        joint(slider3, "prismatic", "base", "slider_3", x_axis, p.d3_min, p.d3_max),
        joint(hinge4, "revolute", "slider_3", "link4", z_axis, 0.0, half_pi_span),
        joint(platform_x, "prismatic", "base", "platform_carriage", x_axis, p.d1_min, p.d3_max),
        joint(platform_y, "prismatic", "platform_carriage", "platform", y_axis, 0.0, p.l),
        joint("end_effector_joint", "fixed", "platform", "end_effector", xyz=(0.0, p.dy, 0.0)),
    ]
    return yourdfpy.Robot(name=_ROBOT_NAME, links=links, joints=joints, materials=materials)


def _extension_elements(p: Parameters) -> list[etree._Element]:
    elements = []
    for link in ("link2", "link4"):
        loop = etree.Element("loop", name=f"{link}_tip_platform", type="revolute")
        pred = etree.SubElement(loop, "predecessor", link=link)
        etree.SubElement(pred, "origin", xyz=f"{p.l!r} 0 0", rpy="0 0 0")
        succ = etree.SubElement(loop, "successor", link="platform")
        etree.SubElement(succ, "origin", xyz="0 0 0", rpy="0 0 0")
        etree.SubElement(loop, "axis", xyz="0 0 1")
        elements.append(loop)
    for i, name in enumerate(ACTUATED_JOINTS, start=1):
        tr = etree.Element("transmission", name=f"actuator{i}")
        etree.SubElement(tr, "type").text = "transmission_interface/SimpleTransmission"
        j = etree.SubElement(tr, "joint", name=name)
        etree.SubElement(j, "hardwareInterface").text = "hardware_interface/EffortJointInterface"
        act = etree.SubElement(tr, "actuator", name=f"linear_motor{i}")
        etree.SubElement(act, "mechanicalReduction").text = "1"
        elements.append(tr)
    return elements


def _urdf_string(params: Parameters | None = None) -> str:
    """The full URDF+ text: yourdfpy's open tree, ``independent`` marks, ``<loop>`` and ``<transmission>``."""
    import yourdfpy  # lazy: it pulls in trimesh and scipy (~1 s of imports)

    p = as_parameters(params)
    urdf = yourdfpy.URDF(robot=_build_robot(p), build_scene_graph=False, load_meshes=False)
    root = urdf.write_xml().getroot()
    for joint in root.findall("joint"):
        if joint.get("type") != "fixed":
            joint.set("independent", "true" if joint.get("name") in ACTUATED_JOINTS else "false")
    root.insert(0, etree.Comment(" Generated by ppm_pin.paper.urdf.generate_urdf; do not edit by hand. "))
    for element in _extension_elements(p):
        root.append(element)
    etree.indent(root, space="  ")
    return etree.tostring(root, xml_declaration=True, encoding="utf-8", pretty_print=True).decode()


def robot_urdf_string(params: Parameters | None = None) -> str:
    """The robot's URDF+ text for ``params``: the shipped :data:`PAPER_URDF` for Table I, else generated.

    The shipped file is byte-for-byte what :func:`_urdf_string` writes for Table I (a test checks it);
    reading it spares the models the generator's imports (yourdfpy, trimesh: about a second).
    """
    p = as_parameters(params)
    if p == Parameters.paper() and PAPER_URDF.is_file():
        return PAPER_URDF.read_text(encoding="utf-8")
    return _urdf_string(p)


def write_urdf(path, params: Parameters | None = None) -> Path:
    """Write the URDF for ``params`` (default Table I) to ``path`` and return the path.

    ``path`` is the file to write (replaced if it exists: the caller names it); its folder must exist.

    Raises:
        ArgumentTypeError: ``path`` not a ``str``/``os.PathLike``, or ``params`` not a
            :class:`~ppm_pin.Parameters` (e.g. the text ``"paper"``).
        OutputPathError: an empty path, a directory, a missing folder, or a file that cannot be written.
    """
    p = as_parameters(params)
    target = output_path(path, "ppm.urdf")  # checked before the text is generated
    return write_text_file(target, _urdf_string(p), overwrite=True, example="ppm.urdf")


def generate_urdf(params: Parameters | None = None) -> str:
    """Alias of :func:`_urdf_string`, the generator the committed file is checked against."""
    return _urdf_string(params)
