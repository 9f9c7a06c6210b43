"""Meshcat view of the closed chain, on Pinocchio's ``MeshcatVisualizer``.

The URDF's visual geometry (rail grey, sliders blue, links orange, platform
green, G red) is loaded by :class:`pinocchio.visualize.MeshcatVisualizer` on
the :class:`~ppm_pin.ReferenceModel`'s tree and posed at the configuration that
closes both loops for the actuated ``q = [d1, d3]`` [m]. Added to it:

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

Animations use :class:`meshcat.animation.Animation`, so they are part of the
scene and of the self-contained HTML of :meth:`MechanismViewer.static_html`.

By default the viewer starts its own meshcat server listening on 127.0.0.1
only (first free ports from 7000 for the web page, 6000 for ZMQ) and stops it
in :meth:`MechanismViewer.close`; ``host``/``port`` serve the page elsewhere
(a warning is logged when the host is not a loopback address; the ZMQ socket
stays on loopback). In a notebook, :meth:`MechanismViewer.jupyter_cell` (and
the viewer's ``_repr_html_``) embed the self-contained page inline, so it works
on a remote kernel with no server reachable from the browser.

A Ctrl-C (SIGINT) while a viewer starts is held until the start-up is
consistent, then the half-built viewer is closed and ``KeyboardInterrupt``
raised: no server is left behind. :meth:`MechanismViewer.wait` blocks until
Ctrl-C or SIGTERM, also in a process started in the background of a shell
script (which starts with SIGINT ignored).

The whole scene is shifted so that the middle of the mechanism's range sits at
the viewer's origin: meshcat 0.3.2's orbit controls always look at the origin
and cannot be re-targeted from Python. Positions read in the viewer are
therefore offset by :attr:`MechanismViewer.scene_offset`; the base triad marks
the true origin.
"""

from __future__ import annotations

import io
import logging
from pathlib import Path

import numpy as np

from .._arrays import as_state_array
from ..errors import InputShapeError, TrajectoryError
from ..viewer.base import SceneViewer, check_export_path, check_host_port
from .kinematics import forward_kinematics
from .parameters import Parameters, as_parameters

__all__ = [
    "MechanismViewer",
    "show",
    "export_html",
    "workspace_outline",
    "DEFAULT_TIME_SCALE",
    "DEFAULT_FPS",
    "COLOURS",
    "CAMERA_FOV_DEG",
    "SCALE_BAR_LENGTH",
    "legend_image",
]

log = logging.getLogger(__name__)

DEFAULT_TIME_SCALE = 20.0
"""Slow-motion factor of animations: the paper's 70 ms move plays in 1.4 s."""
DEFAULT_FPS = 30
"""Animation frames per second of playback."""
SCENE_ROOT = "ppm"
"""Meshcat path (under ``/meshcat``) holding everything this viewer draws."""

COLOURS = {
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
SCALE_BAR_LENGTH = 0.010
"""Length [m] of the scale bar on the legend card."""
_LEGEND_SIZE = (0.190, 0.026)  # [m] card width, height in the plane of motion
_LEGEND_GAP = 0.010  # [m] between the rails and the card
_LEGEND_PX_PER_M = 8000.0  # texture resolution
_CAMERA_TILT = 1e-3  # a plan view; exactly vertical would make the orbit controls' up axis degenerate
CAMERA_FOV_DEG = 30.0
"""Vertical field of view of the camera [deg] (meshcat's default is 75): a narrow lens
from farther away keeps the plan view close to orthographic."""
_ASSUMED_ASPECT = 4.0 / 3.0


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * c)) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def workspace_outline(params: Parameters | None = None, points_per_edge: int = 50) -> np.ndarray:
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


def legend_image(size_m: tuple[float, float] = _LEGEND_SIZE, px_per_m: float = _LEGEND_PX_PER_M) -> bytes:
    """PNG of the scene legend and the :data:`SCALE_BAR_LENGTH` scale bar, drawn to ``size_m`` [m].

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
        ("platform", COLOURS["platform"][:3]),
        ("G and its path", (0.85, 0.10, 0.10)),
        ("workspace of G", COLOURS["workspace"][:3]),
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
                (1.3, COLOURS["apex_halo"]),
                (0.85, COLOURS["link2_tip"]),
                (0.45, COLOURS["link4_tip"]),
            ):
                ax.add_patch(Circle((x + 1.5, y), r, facecolor=c[:3], edgecolor="0.4", lw=0.5))
        else:
            ax.plot([x, x + 3.0], [y - 0.6, y - 0.6], color=(0.9, 0.1, 0.1), lw=3)
            ax.plot([x, x], [y - 0.6, y + 1.2], color=(0.1, 0.7, 0.1), lw=3)
        ax.text(x + 4.0, y, text, va="center", ha="left", fontsize=font)
    bar = SCALE_BAR_LENGTH * 1e3
    x0, y0 = 2.0 + 2 * col_w, height * 1e3 - 3 * row_h
    ax.add_patch(Rectangle((x0, y0 - 0.5), bar, 1.0, facecolor="black"))
    ax.text(x0 + bar + 1.0, y0, f"{bar:g} mm", va="center", ha="left", fontsize=font)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def _single_configuration(q) -> np.ndarray:
    q = as_state_array(q, "q")
    if q.shape != (2,):
        raise InputShapeError(f"expected one configuration [d1, d3] of shape (2,), got shape {q.shape}")
    return q


class MechanismViewer(SceneViewer):
    """The manipulator in a meshcat scene, posed at actuated configurations.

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
    ``close``) are :class:`~ppm_pin.viewer.base.SceneViewer`'s.

    Example:
        >>> from ppm_pin.paper.viewer import MechanismViewer
        >>> with MechanismViewer() as view:             # doctest: +SKIP
        ...     view.display([0.0795, 0.1395])
        ...     view.animate_trajectory(paper_move())
        ...     view.export_html("scene.html")
    """

    _title = "ppm_pin mechanism (self-contained meshcat scene)"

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
            self._start(params, viewer, workspace, q, legend, host, port)

    def _start(self, params, viewer, workspace, q, legend, host, port) -> None:
        from .models import ReferenceModel

        self.params = as_parameters(params)
        self.reference = ReferenceModel(self.params)
        mid = [
            0.5 * (self.params.d1_min + self.params.d1_max),
            0.5 * (self.params.d3_min + self.params.d3_max),
        ]
        q = _single_configuration(mid if q is None else q)
        self.reference.assemble(q)  # bad input fails here, before a server is started
        self._connect(viewer, host, port)
        self._visualizer = self._build_visualizer()
        self._setup_scene(workspace, legend)
        self.display(q)

    # ------------------------------------------------------------ set-up
    def _build_visualizer(self):
        import coal
        import pinocchio as pin
        from pinocchio.visualize import MeshcatVisualizer

        from .urdf import robot_urdf_string

        model = self.reference.model
        visual = pin.buildGeomFromUrdfString(model, robot_urdf_string(self.params), pin.GeometryType.VISUAL)
        for obj in visual.geometryObjects:
            if obj.name.startswith("platform"):
                obj.meshColor = np.array(COLOURS["platform"])
        # The closure points, attached to the links' and the platform's joints:
        # a dot per link tip (sizes and colours alternate) and one halo per platform point.
        markers, halos = [], {}
        for i, closure in enumerate(self.reference.closures):
            radius, z = _TIP_MARKERS[i % len(_TIP_MARKERS)]
            colour = COLOURS[("link2_tip", "link4_tip")[i % 2]]
            markers.append(
                (f"{closure.name}/tip", closure.parent_link, closure.parent_xyz, radius, z, colour)
            )
            halos.setdefault((closure.child_link, closure.child_xyz), f"{closure.name}/apex")
        for (link, xyz), name in halos.items():
            markers.append((name, link, xyz, *_HALO, COLOURS["apex_halo"]))
        for name, link, xyz, radius, z, colour in markers:
            frame_id = model.getFrameId(link)
            frame = model.frames[frame_id]
            placement = frame.placement * pin.SE3(np.eye(3), np.asarray(xyz) + [0.0, 0.0, z])
            marker = pin.GeometryObject(
                f"{name}_marker",
                frame.parentJoint,
                frame_id,
                placement,
                coal.Cylinder(radius, _MARKER_THICKNESS),
            )
            marker.meshColor = np.array(colour)
            visual.addGeometryObject(marker)
        self.visual_model = visual
        viz = MeshcatVisualizer(model, None, visual)
        viz.initViewer(viewer=self.viewer)
        viz.loadViewerModel(rootNodeName=SCENE_ROOT)
        return viz

    def _setup_scene(self, workspace: bool, legend: bool) -> None:
        import meshcat.geometry as mg

        p = self.params
        vis = self.viewer
        outline = workspace_outline(p)
        # Frame the rail, the workspace, the base origin O (its triad) and the legend card;
        # centre them at the viewer's origin.
        x_lo = min(0.0, p.d1_min - 0.03) - 0.012
        x_hi = p.d3_max + 0.03
        y_hi = float(outline[:, 1].max()) + 0.01
        card_w, card_h = _LEGEND_SIZE
        card_y = -_LEGEND_GAP - 0.5 * card_h - 0.006  # below the rail (6 mm half-width)
        y_lo = (card_y - 0.5 * card_h - 0.004) if legend else -0.012
        half_w, half_h = 0.5 * (x_hi - x_lo), 0.5 * (y_hi - y_lo)
        self.scene_offset = np.array([0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi), 0.0])
        T = np.eye(4)
        T[:3, 3] = -self.scene_offset
        vis[SCENE_ROOT].set_transform(T)
        half_tan = np.tan(np.radians(0.5 * CAMERA_FOV_DEG))
        distance = 1.1 * max(half_h / half_tan, half_w / (half_tan * _ASSUMED_ASPECT))
        self.camera_distance = float(distance)
        """Height of the camera above the plane of motion [m] (vertical field of view :data:`CAMERA_FOV_DEG`)."""
        # render() updates the projection every frame, so setting the property is enough.
        vis["/Cameras/default/rotated/<object>"].set_property("fov", CAMERA_FOV_DEG)
        self.set_camera([0.0, -_CAMERA_TILT * distance, distance])

        vis["/Background"].set_property("top_color", list(COLOURS["background_top"]))
        vis["/Background"].set_property("bottom_color", list(COLOURS["background_bottom"]))
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis[f"{SCENE_ROOT}/base_frame"].set_object(mg.triad(_TRIAD_LENGTH))
        if workspace:
            vertices, faces = _workspace_band(outline, _WORKSPACE_BAND, _OVERLAY_Z)
            vis[f"{SCENE_ROOT}/workspace"].set_object(
                mg.TriangularMeshGeometry(vertices, faces),
                mg.MeshBasicMaterial(color=_hex(COLOURS["workspace"])),
            )
        if legend:
            card = mg.Box([card_w, card_h, _MARKER_THICKNESS])
            texture = mg.ImageTexture(image=mg.PngImage(legend_image()))
            vis[f"{SCENE_ROOT}/legend"].set_object(card, mg.MeshBasicMaterial(map=texture))
            T = np.eye(4)
            T[:3, 3] = [x_lo + 0.004 + 0.5 * card_w, card_y, 0.0]
            vis[f"{SCENE_ROOT}/legend"].set_transform(T)
        self.legend_centre = None if not legend else np.array([x_lo + 0.004 + 0.5 * card_w, card_y])
        """Centre [m] (base frame) of the legend card, or None without one."""

    def set_camera(self, offset) -> None:
        """Put the camera at ``offset`` [m] (world X, Y, Z) from the scene centre, looking at it."""
        o = np.asarray(offset, dtype=float).reshape(3)
        # The camera node is rotated +90 deg about X (three.js is Y-up): world (x, y, z) = local (x, z, -y).
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [o[0], o[2], -o[1]])

    # ---------------------------------------------------------- drawing
    def display(self, q) -> np.ndarray:
        """Pose the mechanism at actuated ``q = [d1, d3]`` [m]; returns the full tree configuration.

        Raises :class:`~ppm_pin.errors.ActuatorRangeError` outside the actuator
        ranges and :class:`~ppm_pin.errors.AssemblyError` if the loops cannot close.
        """
        q = _single_configuration(q)
        full = self.reference.assemble(q)
        self._show(q, full)
        return full

    def _show(self, q: np.ndarray, full: np.ndarray) -> None:
        self._visualizer.display(full)
        self.q = q
        """Actuated configuration on display [m] (the first frame after an animation)."""
        self._full = full

    def placements(self, full: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World placements (4x4, base frame, before :attr:`scene_offset`) of every drawn geometry.

        Keys are the meshcat paths under ``/meshcat`` (e.g. ``ppm/visuals/link2_0``);
        ``full`` is a tree configuration (default: the one on display).
        """
        import pinocchio as pin

        viz = self._visualizer
        full = self._full if full is None else np.asarray(full, dtype=float)
        pin.forwardKinematics(viz.model, viz.data, full)
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        out = {}
        for gid, obj in enumerate(viz.visual_model.geometryObjects):
            T = viz.visual_data.oMg[gid].homogeneous.copy()
            T[:3, :3] = T[:3, :3] @ np.diag(obj.meshScale)
            out[viz.getViewerNodeName(obj, pin.GeometryType.VISUAL)] = T
        return out

    def animate(
        self,
        times,
        q,
        *,
        time_scale: float = DEFAULT_TIME_SCALE,
        fps: int = DEFAULT_FPS,
        repetitions: int = 1,
        play: bool = True,
    ) -> int:
        """Animate a sampled motion ``q(t)`` and draw G's path.

        Args:
            times: Sample times [s], shape ``(N,)``, increasing.
            q: Actuated positions ``[d1, d3]`` [m] at ``times``, shape ``(N, 2)``;
                linearly interpolated between samples.
            time_scale: Playback is this many times slower than real time.
            fps: Animation frames per second of playback.
            repetitions: How many times the clip plays.
            play: Start playing at once (otherwise use the viewer's controls).

        Returns:
            The number of animation frames.
        """
        t = np.asarray(times, dtype=float)
        q = as_state_array(q, "q")
        if t.ndim != 1 or q.shape != t.shape + (2,) or len(t) < 2:
            raise InputShapeError(
                f"need times (N,) and q (N, 2) with N >= 2, got shapes {t.shape} and {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0)):
            raise TrajectoryError("times must be finite and strictly increasing")
        frames = self._frame_times(t[0], t[-1], time_scale, fps)
        q_frames = np.column_stack([np.interp(frames, t, q[:, i]) for i in range(2)])
        return self._animate(frames, q_frames, q, fps, repetitions, play)

    def animate_trajectory(
        self,
        trajectory,
        *,
        time_scale: float = DEFAULT_TIME_SCALE,
        fps: int = DEFAULT_FPS,
        repetitions: int = 1,
        play: bool = True,
    ) -> int:
        """Animate a trajectory with ``.duration`` [s] and ``.sample(t) -> (q, qd, qdd)``
        (e.g. :func:`ppm_pin.paper.control.paper_move`) from ``t = 0`` to its duration."""
        frames = self._frame_times(0.0, float(trajectory.duration), time_scale, fps)
        q_frames = np.asarray(trajectory.sample(frames)[0], dtype=float)
        return self._animate(frames, q_frames, q_frames, fps, repetitions, play)

    def _animate(self, frames, q_frames, q_path, fps, repetitions, play) -> int:
        import meshcat.geometry as mg

        fulls = self.reference.assemble(q_frames)  # checks ranges and closure first
        G = self.reference.end_effector(q_path)
        pts = np.column_stack([G, np.full(len(G), _OVERLAY_Z)])
        self.viewer[f"{SCENE_ROOT}/g_path"].set_object(
            mg.Line(
                mg.PointsGeometry(pts.T.astype(np.float32)),
                mg.LineBasicMaterial(color=_hex(COLOURS["g_path"])),
            )
        )
        self._show(q_frames[0], fulls[0])
        return self._play([self.placements(full) for full in fulls], fps, repetitions, play)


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
