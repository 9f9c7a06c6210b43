"""The paper's manipulator in meshcat: the engine's chain viewer and the paper's scene around it.

:class:`MechanismViewer` is the engine's :class:`~ppm_pin.viewer.ChainViewer`
(server, posing through the loop closures, placements, animation, export) of
the paper robot as a closed chain: the :class:`~ppm_pin.paper.models.ReferenceModel`
built from its URDF+ (:func:`ppm_pin.paper.urdf.robot_urdf_string`, Table I)
and the URDF's visual geometry (rail grey, sliders blue, links orange,
platform green, G red), posed at the configuration that closes both loops
for the actuated ``q = [d1, d3]`` [m]. What is the paper's:

* the **loop-closure points** as a bullseye of thin discs: the platform
  point P of both closures (white halo), the tip of link 2 (purple disc) and
  the tip of link 4 (yellow dot). They are geometry objects fixed to the links
  and the platform, posed by Pinocchio's kinematics like the rest, so a
  concentric bullseye *is* a closed loop, and an open loop would show the dots
  apart. They are lifted along +Z (normal to the plane of motion) above the
  platform to stay visible;
* the **reachable workspace** of G (optional): the image under eq. (1) of the
  boundary of the actuator box ``[d1_min, d1_max] x [d3_min, d3_max]``. Eq. (1)
  is one-to-one with a nonzero Jacobian determinant on the box (``d1 < d3``),
  so the image of the box's boundary is the boundary of the reachable set;
* a small **base-frame triad** at the origin O of Fig. 1 (X red, Y green),
  inside the default view;
* a **legend** with a **10 mm scale bar** (optional), a flat card below the
  rails: its texture is drawn to the card's size in metres, so the bar is
  10 mm in the plane of motion;
* for an animation, **G's path** as a red polyline.

The workspace outline is a black band 0.6 mm wide (a line would be one pixel
wide whatever its width, since WebGL ignores line widths) drawn above the
translucent green platform.

Animations (of a move such as :func:`ppm_pin.paper.control.paper_move`, or a
simulated run) are meshcat animations (:class:`meshcat.animation.Animation`), part of the scene
and of the self-contained HTML of :meth:`MechanismViewer.static_html`, slowed
:data:`DEFAULT_TIME_SCALE` times by default.

The camera looks down on the plane of motion (a narrow :data:`_CAMERA_FOV_DEG`
lens), framing the rails, the workspace, the origin O and the legend; as in
every chain viewer the scene is shifted so that their middle sits at the
viewer's origin (:attr:`MechanismViewer.scene_offset`); the base triad marks
the true origin. The server, Ctrl-C during start-up, ``host``/``port`` and the
notebook cell are :class:`~ppm_pin.viewer.base.SceneViewer`'s.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np

from ..errors import InputShapeError
from ..viewer.base import check_export_path, check_host_port, hex_colour
from ..viewer.chain_viewer import ChainViewer
from .kinematics import forward_kinematics
from .parameters import Parameters, as_parameters

__all__ = ["MechanismViewer", "show", "export_html", "DEFAULT_TIME_SCALE", "DEFAULT_FPS"]

log = logging.getLogger(__name__)

DEFAULT_TIME_SCALE = 20.0
"""Slow-motion factor of animations: the paper's 70 ms move plays in 1.4 s."""
DEFAULT_FPS = 30
"""Animation frames per second of playback."""
SCENE_ROOT = "ppm"
"""Meshcat path (under ``/meshcat``) holding everything this viewer draws."""

_COLOURS = {
    "platform": (0.15, 0.70, 0.30, 0.55),  # translucent, so the link tips under it show
    "apex_halo": (1.0, 1.0, 1.0, 0.75),
    "link2_tip": (0.45, 0.10, 0.60, 1.0),
    "link4_tip": (1.0, 0.85, 0.10, 1.0),
    "workspace": (0.0, 0.0, 0.0, 1.0),
    "g_path": (0.80, 0.00, 0.00, 1.0),
    "background_top": (0.97, 0.97, 0.97),
    "background_bottom": (0.82, 0.84, 0.86),
}
"""RGBA colours (0..1) the viewer adds to or overrides in the URDF's."""

# Heights above the plane of motion [m]: the URDF puts the platform top at
# 0.010 and G's sphere at 0.012 +- 0.003; markers and overlays go above both.
# The markers are thin discs, nearly at one height, so no parallax separates them.
_MARKER_THICKNESS = 0.0003
_HALO = (0.0026, 0.0160)  # (radius, z)
_TIP_MARKERS = ((0.0017, 0.0164), (0.0009, 0.0168))  # link 2 tip, link 4 tip
_OVERLAY_Z = 0.0156  # workspace outline and G's path
_TRIAD_LENGTH = 0.015
_WORKSPACE_BAND = 0.0006  # [m] width of the workspace outline
_SCALE_BAR_LENGTH = 0.010
"""Length [m] of the scale bar on the legend card."""
_LEGEND_SIZE = (0.190, 0.026)  # [m] card width, height in the plane of motion
_LEGEND_GAP = 0.010  # [m] between the rails and the card
_LEGEND_PX_PER_M = 8000.0  # texture resolution
_CAMERA_TILT = 1e-3  # a plan view; exactly vertical would make the orbit controls' up axis degenerate
_CAMERA_FOV_DEG = 30.0
"""Vertical field of view of the camera [deg] (meshcat's default is 75): a narrow lens
from farther away keeps the plan view close to orthographic."""
_ASSUMED_ASPECT = 4.0 / 3.0


def _workspace_outline(params: Parameters | None = None, points_per_edge: int = 50) -> np.ndarray:
    """Boundary of G's reachable set over the actuator box, as a closed polygon [m].

    The four edges of ``[d1_min, d1_max] x [d3_min, d3_max]`` are mapped
    through eq. (1); the map is one-to-one on the box, so their image is the
    boundary of the workspace.

    Returns:
        Array of shape ``(4 * points_per_edge, 2)`` of ``[x, y]`` of G, in order
        around the boundary (the last point connects back to the first).
    """
    p = as_parameters(params)
    if points_per_edge < 2:
        raise InputShapeError(f"points_per_edge must be >= 2, got {points_per_edge!r}")
    s = np.linspace(0.0, 1.0, points_per_edge, endpoint=False)
    lo1, hi1, lo3, hi3 = p.d1_min, p.d1_max, p.d3_min, p.d3_max
    corners = np.array([[lo1, lo3], [hi1, lo3], [hi1, hi3], [lo1, hi3]])
    edges = [a + s[:, None] * (b - a) for a, b in zip(corners, np.roll(corners, -1, axis=0))]
    return forward_kinematics(np.concatenate(edges), p)


def _workspace_band(outline: np.ndarray, width: float, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of a closed band of ``width`` [m] centred on the polygon ``outline``."""
    n = len(outline)
    tangent = np.roll(outline, -1, axis=0) - np.roll(outline, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    inner, outer = outline - 0.5 * width * normal, outline + 0.5 * width * normal
    vertices = np.column_stack([np.concatenate([inner, outer]), np.full(2 * n, z)])
    i = np.arange(n)
    j = (i + 1) % n
    faces = np.concatenate([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    return vertices, faces


def _legend_image(size_m: tuple[float, float] = _LEGEND_SIZE, px_per_m: float = _LEGEND_PX_PER_M) -> bytes:
    """PNG of the scene legend and the :data:`_SCALE_BAR_LENGTH` scale bar, drawn to ``size_m`` [m].

    The card is shown ``size_m`` wide in the plane of motion, so the bar,
    ``SCALE_BAR_LENGTH / size_m[0]`` of the image width, is that long in the scene.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Rectangle

    width, height = size_m
    dpi = 100.0
    fig = Figure(figsize=(width * px_per_m / dpi, height * px_per_m / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_xlim(0.0, width * 1e3)  # axes in mm of the scene
    ax.set_ylim(0.0, height * 1e3)
    ax.set_axis_off()
    ax.add_patch(Rectangle((0, 0), width * 1e3, height * 1e3, facecolor="white", edgecolor="0.3", lw=2))
    entries = [
        ("slider 1, 3 (actuated, +X)", (0.10, 0.35, 0.85)),
        ("links 2, 4", (0.95, 0.55, 0.10)),
        ("platform", _COLOURS["platform"][:3]),
        ("G and its path", (0.85, 0.10, 0.10)),
        ("workspace of G", _COLOURS["workspace"][:3]),
        ("loop closure (bullseye)", None),
        ("base frame O: X red, Y green", None),
    ]
    col_w, row_h = 0.35 * width * 1e3, 0.25 * height * 1e3
    font = 0.5 * row_h * 1e-3 * px_per_m * 72.0 / dpi  # [pt]: half a row high
    for k, (text, colour) in enumerate(entries):
        col, row = divmod(k, 3)
        x, y = 2.0 + col * col_w, height * 1e3 - (row + 1) * row_h
        if colour is not None:
            ax.add_patch(Rectangle((x, y - 1.0), 3.0, 2.0, facecolor=colour, edgecolor="0.2", lw=1))
        elif "closure" in text:
            for r, c in (
                (1.3, _COLOURS["apex_halo"]),
                (0.85, _COLOURS["link2_tip"]),
                (0.45, _COLOURS["link4_tip"]),
            ):
                ax.add_patch(Circle((x + 1.5, y), r, facecolor=c[:3], edgecolor="0.4", lw=0.5))
        else:
            ax.plot([x, x + 3.0], [y - 0.6, y - 0.6], color=(0.9, 0.1, 0.1), lw=3)
            ax.plot([x, x], [y - 0.6, y + 1.2], color=(0.1, 0.7, 0.1), lw=3)
        ax.text(x + 4.0, y, text, va="center", ha="left", fontsize=font)
    bar = _SCALE_BAR_LENGTH * 1e3
    x0, y0 = 2.0 + 2 * col_w, height * 1e3 - 3 * row_h
    ax.add_patch(Rectangle((x0, y0 - 0.5), bar, 1.0, facecolor="black"))
    ax.text(x0 + bar + 1.0, y0, f"{bar:g} mm", va="center", ha="left", fontsize=font)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


class MechanismViewer(ChainViewer):
    """The paper's manipulator in a meshcat scene, posed at actuated configurations ``q = [d1, d3]`` [m].

    The engine's :class:`~ppm_pin.viewer.ChainViewer` of the paper robot's
    :class:`~ppm_pin.paper.models.ReferenceModel` (its URDF+ with both loop closures, from
    :func:`ppm_pin.paper.urdf.robot_urdf_string`) and the URDF's visual geometry; what is the
    paper's: the bullseye closure markers, the plan view, G's workspace, the legend and G's path
    (see the module docstring).

    Args:
        params: Physical parameters (default :meth:`Parameters.paper`).
        viewer: An existing ``meshcat.Visualizer`` to draw into (it is not
            closed by :meth:`close`). Default: start a loopback-only server.
        workspace: Draw the outline of G's reachable workspace.
        q: Actuated configuration ``[d1, d3]`` [m] shown first (default: the
            middle of the actuator box).
        legend: Draw the legend card with its 10 mm scale bar (default True).
        host: Address the web page of the viewer's own server listens on
            (default ``"127.0.0.1"``, this machine only). Any other address
            serves the scene to the network, unauthenticated: a warning is
            logged; prefer an SSH tunnel (see the notebooks page of the docs).
        port: Web port of its own server (default: the first free from 7000).

    Use it as a context manager, or call :meth:`close`, to stop the server. The
    lifecycle and outputs (``url``, ``export_html``, ``jupyter_cell``, ``wait``,
    ``close``) are :class:`~ppm_pin.viewer.base.SceneViewer`'s; ``display(q)``,
    ``placements``, ``closure_gaps``, ``animate(times, q)`` and
    ``animate_trajectory(move)`` are :class:`~ppm_pin.viewer.ChainViewer`'s, with the
    paper's defaults: slowed :data:`DEFAULT_TIME_SCALE` times (the 70 ms move plays in
    1.4 s), :data:`DEFAULT_FPS` frames per second, G's path drawn.

    Example:
        >>> from ppm_pin.paper.viewer import MechanismViewer
        >>> with MechanismViewer() as view:             # doctest: +SKIP
        ...     view.display([0.0795, 0.1395])
        ...     view.animate_trajectory(paper_move())
        ...     view.export_html("scene.html")
    """

    _title = "ppm_pin mechanism (self-contained meshcat scene)"
    scene_root = SCENE_ROOT
    default_time_scale = DEFAULT_TIME_SCALE
    default_fps = DEFAULT_FPS

    def __init__(
        self,
        params: Parameters | None = None,
        *,
        viewer=None,
        workspace: bool = True,
        q=None,
        legend: bool = True,
        host: str = "127.0.0.1",
        port: int | None = None,
    ) -> None:
        check_host_port(host, port)
        self._init_lifecycle()
        with self._starting():
            from .models.reference import END_EFFECTOR_FRAME, ReferenceModel

            self.default_path_frame = END_EFFECTOR_FRAME  # every animation draws G's path
            self.params = as_parameters(params)
            self._workspace, self._legend = workspace, legend
            self.reference = ReferenceModel(self.params)
            """The paper robot's closed chain (the viewer's :attr:`model`)."""
            self._start(self.reference, self._urdf_visuals(), viewer, q, host, port)

    # ------------------------------------------------------------ set-up
    def _urdf_visuals(self):
        """The visual geometry of the paper robot's URDF, the platform made translucent."""
        import pinocchio as pin

        from .urdf import robot_urdf_string

        visual = pin.buildGeomFromUrdfString(
            self.reference.model, robot_urdf_string(self.params), pin.GeometryType.VISUAL
        )
        for obj in visual.geometryObjects:
            if obj.name.startswith("platform"):
                obj.meshColor = np.array(_COLOURS["platform"])
        return visual

    def _add_closure_markers(self, visual) -> list[tuple[str, ...]]:
        """The bullseye: a dot per link tip (sizes and colours alternate), one halo per platform point."""
        import coal
        import pinocchio as pin

        tree = self.reference.model
        markers: list[tuple] = []
        halos: dict[tuple, str] = {}
        names: list[tuple[str, ...]] = []
        for i, closure in enumerate(self.reference.closures):
            radius, z = _TIP_MARKERS[i % len(_TIP_MARKERS)]
            colour = _COLOURS[("link2_tip", "link4_tip")[i % 2]]
            markers.append(
                (f"{closure.name}/tip", closure.parent_link, closure.parent_xyz, radius, z, colour)
            )
            halo = halos.setdefault((closure.child_link, closure.child_xyz), f"{closure.name}/apex")
            names.append((f"{closure.name}/tip_marker", f"{halo}_marker"))
        for (link, xyz), name in halos.items():
            markers.append((name, link, xyz, *_HALO, _COLOURS["apex_halo"]))
        for name, link, xyz, radius, z, colour in markers:
            frame_id = tree.getFrameId(link)
            frame = tree.frames[frame_id]
            placement = frame.placement * pin.SE3(np.eye(3), np.asarray(xyz) + [0.0, 0.0, z])
            shape = coal.Cylinder(radius, _MARKER_THICKNESS)
            self._add_object(visual, f"{name}_marker", frame.parentJoint, frame_id, placement, shape, colour)
        return names

    def _setup_scene(self, full: np.ndarray) -> None:
        """The plan view framing the rail, the workspace, O and the legend; the overlays."""
        import meshcat.geometry as mg

        p = self.params
        vis = self.viewer
        outline = _workspace_outline(p)
        # Frame the rail, the workspace, the base origin O (its triad) and the legend card;
        # centre them at the viewer's origin.
        x_lo = min(0.0, p.d1_min - 0.03) - 0.012
        x_hi = p.d3_max + 0.03
        y_hi = float(outline[:, 1].max()) + 0.01
        card_w, card_h = _LEGEND_SIZE
        card_y = -_LEGEND_GAP - 0.5 * card_h - 0.006  # below the rail (6 mm half-width)
        y_lo = (card_y - 0.5 * card_h - 0.004) if self._legend else -0.012
        half_w, half_h = 0.5 * (x_hi - x_lo), 0.5 * (y_hi - y_lo)
        self._center_scene([0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi), 0.0])
        half_tan = np.tan(np.radians(0.5 * _CAMERA_FOV_DEG))
        distance = 1.1 * max(half_h / half_tan, half_w / (half_tan * _ASSUMED_ASPECT))
        self.camera_distance = float(distance)
        """Height of the camera above the plane of motion [m] (vertical field of view :data:`_CAMERA_FOV_DEG`)."""
        # render() updates the projection every frame, so setting the property is enough.
        vis["/Cameras/default/rotated/<object>"].set_property("fov", _CAMERA_FOV_DEG)
        self.set_camera([0.0, -_CAMERA_TILT * distance, distance])

        vis["/Background"].set_property("top_color", list(_COLOURS["background_top"]))
        vis["/Background"].set_property("bottom_color", list(_COLOURS["background_bottom"]))
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis[f"{SCENE_ROOT}/base_frame"].set_object(mg.triad(_TRIAD_LENGTH))
        if self._workspace:
            vertices, faces = _workspace_band(outline, _WORKSPACE_BAND, _OVERLAY_Z)
            vis[f"{SCENE_ROOT}/workspace"].set_object(
                mg.TriangularMeshGeometry(vertices, faces),
                mg.MeshBasicMaterial(color=hex_colour(_COLOURS["workspace"])),
            )
        if self._legend:
            card = mg.Box([card_w, card_h, _MARKER_THICKNESS])
            texture = mg.ImageTexture(image=mg.PngImage(_legend_image()))
            vis[f"{SCENE_ROOT}/legend"].set_object(card, mg.MeshBasicMaterial(map=texture))
            T = np.eye(4)
            T[:3, 3] = [x_lo + 0.004 + 0.5 * card_w, card_y, 0.0]
            vis[f"{SCENE_ROOT}/legend"].set_transform(T)
        self.legend_centre = None if not self._legend else np.array([x_lo + 0.004 + 0.5 * card_w, card_y])
        """Centre [m] (base frame) of the legend card, or None without one."""

    def _draw_path(self, points: np.ndarray, node: str = "g_path", colour=_COLOURS["g_path"]) -> None:
        """G's path, in the plane of motion at the overlays' height (above the platform and G)."""
        lifted = np.column_stack([np.asarray(points)[:, :2], np.full(len(points), _OVERLAY_Z)])
        super()._draw_path(lifted, node, colour)


def _apply_motion(view: MechanismViewer, motion, **options) -> None:
    if motion is None:
        return
    if hasattr(motion, "sample") and hasattr(motion, "duration"):
        view.animate_trajectory(motion, **options)
    else:
        try:
            times, q = motion
        except (TypeError, ValueError) as exc:
            raise InputShapeError(
                "motion must be a trajectory (with .sample and .duration) or a pair (times, q)"
            ) from exc
        view.animate(times, q, **options)


def show(
    q=None,
    *,
    motion=None,
    params: Parameters | None = None,
    workspace: bool = True,
    open_browser: bool = False,
    legend: bool = True,
    host: str = "127.0.0.1",
    port: int | None = None,
    **animation_options,
) -> MechanismViewer:
    """Start a viewer showing the mechanism at ``q`` [m] and, optionally, animating ``motion``.

    For scripts and notebooks; what ``ppm-pin view`` does. The caller owns the
    returned viewer and stops its server with ``close()`` (or ``with show() as view:``).

    Args:
        q: Actuated configuration ``[d1, d3]`` [m]; default: the paper's start
            point (Section V) through eq. (2).
        motion: A trajectory (``.sample``, ``.duration``) or a pair
            ``(times [s], q [m])`` to animate, or None.
        params: Physical parameters (default Table I).
        workspace: Draw G's reachable workspace.
        open_browser: Open the URL in the default browser.
        legend: Draw the legend card and its scale bar.
        host: Interface the web page is served on (see :class:`MechanismViewer`).
        port: Port the web page is served on (see :class:`MechanismViewer`).
        **animation_options: ``time_scale``, ``fps``, ``repetitions``, ``play``
            of :meth:`MechanismViewer.animate`.
    """
    view = MechanismViewer(
        params, workspace=workspace, q=_default_q(q, params), legend=legend, host=host, port=port
    )
    try:
        _apply_motion(view, motion, **animation_options)
        if open_browser:
            view.open()
    except BaseException:
        view.close()
        raise
    return view


def export_html(
    path,
    q=None,
    *,
    motion=None,
    params: Parameters | None = None,
    workspace: bool = True,
    legend: bool = True,
    overwrite: bool = False,
    **animation_options,
) -> Path:
    """Write a self-contained, offline HTML file of the scene (and animation); returns the path.

    Same arguments as :func:`show`, and ``overwrite`` as in
    :meth:`~ppm_pin.viewer.base.SceneViewer.export_html` (default: an existing
    ``path`` is refused with :class:`~ppm_pin.errors.OutputExistsError`). The
    path is checked first; then a temporary loopback server is started to
    build the page and stopped before returning.
    """
    check_export_path(path, overwrite)
    with show(
        q, motion=motion, params=params, workspace=workspace, legend=legend, **animation_options
    ) as view:
        return view.export_html(path, overwrite=overwrite)


def _default_q(q, params: Parameters | None):
    if q is not None:
        return q
    from .experiment import PAPER_EXPERIMENT
    from .kinematics import inverse_kinematics

    return inverse_kinematics(np.asarray(PAPER_EXPERIMENT.start_xy), params)
