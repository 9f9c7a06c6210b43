"""The meshcat view of any closed chain, posed at the configuration that closes every loop.

:class:`ChainViewer` draws the tree's visual geometry (what the file's reader
put in :attr:`MechanismDescription.visual_model
<ppm_pin.description.mechanism.MechanismDescription.visual_model>`: URDF
``<visual>`` elements, MJCF geoms) or, without one, a **skeleton**: a sphere at
every joint and a rod from each joint to its children's joints and to the
closure points on its body. It poses the tree at the configuration that closes
every loop for the independent coordinates ``q`` (``model.coordinates``), as
:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.assemble` returns it, and
animates a sampled motion or a trajectory of them (a planned move, a simulated
run), with the path of a named frame.

Every closure gets **two markers**, one per side, fixed to the two bodies it
ties: a small opaque sphere at the parent-side placement and a larger
translucent one at the child-side placement. At a closed configuration they
are concentric; an open loop shows them apart. Marker sizes scale with the
mechanism's length scale (:attr:`ClosedChainModel.length_scale`).

A use of the engine with a scene of its own (the paper robot's
:class:`~ppm_pin.paper.viewer.MechanismViewer`) derives from it and replaces
only what is its own: the closure markers (:meth:`ChainViewer._add_closure_markers`),
the camera and overlays (:meth:`ChainViewer._setup_scene`), how a frame's path
is drawn (:meth:`ChainViewer._draw_path`) and the scene's root node
(:attr:`ChainViewer.scene_root`).

:func:`view_file` is the one-call version used by ``ppm-pin view FILE``: it
reads the file (any format :func:`ppm_pin.load` reads), builds the model and
shows it with the file's own visual geometry.
"""

from __future__ import annotations

import numpy as np

from .._arrays import as_state_array
from ..errors import InputShapeError, TrajectoryError
from .base import SceneViewer, check_host_port, hex_colour

__all__ = ["ChainViewer", "view_file"]

_CHAIN_SCENE_ROOT = "chain"
"""Meshcat path (under ``/meshcat``) holding everything :class:`ChainViewer` draws."""
_MARKER_COLOURS = {
    "parent": (0.85, 0.10, 0.10, 1.0),
    "child": (1.0, 1.0, 1.0, 0.55),
    "skeleton_joint": (0.35, 0.35, 0.40, 1.0),
    "skeleton_rod": (0.95, 0.55, 0.10, 1.0),
    "path": (0.84, 0.15, 0.16, 1.0),
}
"""RGBA colours (0..1) of the closure markers, the skeleton and a frame's path."""
_PARENT_RADIUS, _CHILD_RADIUS = 0.035, 0.06  # fractions of the length scale
_ROD_RADIUS, _JOINT_RADIUS = 0.02, 0.04


def _segment_placement(pin, a: np.ndarray, b: np.ndarray):
    """Placement of a z-axis cylinder from ``a`` to ``b`` (its centre and orientation)."""
    d = b - a
    length = float(np.linalg.norm(d))
    R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length).matrix()
    return pin.SE3(R, 0.5 * (a + b)), length


class ChainViewer(SceneViewer):
    """A closed-chain model in a meshcat scene, posed at independent coordinates ``q``.

    Args:
        model: The closed-chain model (a :class:`~ppm_pin.models.closed_chain.ClosedChainModel`).
        visual_model: A ``pin.GeometryModel`` of ``model.model``'s visual geometry (e.g. a
            description's ``visual_model``); ``None`` draws the skeleton.
        viewer: An existing ``meshcat.Visualizer`` (not closed by :meth:`close`); default: start a
            loopback-only server.
        q: Independent coordinates shown first, ``(nq,)`` in the order of ``model.coordinates``
            (default: ``model.reference_coordinates()``).
        host: Address the web page of the viewer's own server listens on (default ``"127.0.0.1"``;
            any other is served unauthenticated, with a warning).
        port: Web port of its own server (default: the first free from 7000).

    Use it as a context manager, or call :meth:`close`, to stop the server. The
    lifecycle and outputs (``url``, ``export_html``, ``jupyter_cell``, ``wait``,
    ``close``) are :class:`~ppm_pin.viewer.base.SceneViewer`'s.
    """

    _title = "ppm_pin closed chain (self-contained meshcat scene)"
    scene_root = _CHAIN_SCENE_ROOT
    """Meshcat path (under ``/meshcat``) holding everything the viewer draws."""
    default_time_scale: float = 1.0
    """Slow-motion factor of an animation unless one is given."""
    default_fps: int = 30
    """Animation frames per second of playback unless given."""
    default_path_frame: str | None = None
    """Frame whose path an animation draws unless one is given (None: no path)."""

    def __init__(
        self,
        model,
        visual_model=None,
        *,
        viewer=None,
        q=None,
        host: str = "127.0.0.1",
        port: int | None = None,
    ) -> None:
        check_host_port(host, port)
        self._init_lifecycle()
        with self._starting():
            self._start(model, visual_model, viewer, q, host, port)

    def _start(self, model, visual_model, viewer, q, host: str, port: int | None) -> None:
        """Build the scene (inside :meth:`_starting`): check ``q``, connect, draw, pose."""
        self.model = model
        q0 = self._configuration(model.reference_coordinates() if q is None else q)
        full = model.assemble(q0)  # bad input fails here, before a server is started
        self._connect(viewer, host, port)
        self.skeleton = visual_model is None
        self.visual_model = self._geometry(visual_model, full)
        self._build()
        self._setup_scene(full)
        self._show(q0, full)

    def _configuration(self, q) -> np.ndarray:
        """``q`` as one configuration ``(nq,)`` of the independent coordinates, or a typed error."""
        n = self.model.nq
        q = as_state_array(q, "q", n)
        if q.ndim != 1:
            raise InputShapeError(
                f"expected one configuration {list(self.model.coordinates)} of shape ({n},), got shape {q.shape}"
            )
        return q

    # ------------------------------------------------------------ set-up
    def _geometry(self, visual_model, full: np.ndarray):
        """A copy of ``visual_model`` (or the skeleton) with the closure markers added."""
        import pinocchio as pin

        visual = pin.GeometryModel() if visual_model is None else pin.GeometryModel(visual_model)
        if visual_model is None:
            self._add_skeleton(visual, full)
        self.marker_names: list[tuple[str, ...]] = [
            tuple(f"{self.scene_root}/visuals/{name}" for name in names)
            for names in self._add_closure_markers(visual)
        ]
        """Per closure, the meshcat paths (keys of :meth:`placements`) of its markers, parent side first."""
        return visual

    @staticmethod
    def _add_object(visual, name: str, joint: int, frame: int, placement, shape, colour) -> None:
        import pinocchio as pin

        obj = pin.GeometryObject(name, joint, frame, placement, shape)
        obj.meshColor = np.array(colour)
        visual.addGeometryObject(obj)

    def _add_skeleton(self, visual, full: np.ndarray) -> None:
        """Joints and rods, in each joint's frame (for a model without visual geometry)."""
        import coal
        import pinocchio as pin

        tree = self.model.model
        scale = float(self.model.length_scale)
        data = tree.createData()
        pin.forwardKinematics(tree, data, full)
        ends: dict[int, list[np.ndarray]] = {j: [] for j in range(tree.njoints)}
        for j in range(1, tree.njoints):
            ends[tree.parents[j]].append(tree.jointPlacements[j].translation)
        for c in self.model.closures:
            for frame, xyz in ((c.parent_link, c.parent_xyz), (c.child_link, c.child_xyz)):
                f = tree.frames[tree.getFrameId(frame)]
                ends[f.parentJoint].append(f.placement.act(np.asarray(xyz, dtype=float)))
        for j in range(1, tree.njoints):
            self._add_object(
                visual,
                f"skeleton/{tree.names[j]}/joint",
                j,
                0,
                pin.SE3.Identity(),
                coal.Sphere(_JOINT_RADIUS * scale),
                _MARKER_COLOURS["skeleton_joint"],
            )
        for j, points in ends.items():
            for k, p in enumerate(points):
                if np.linalg.norm(p) < 1e-9:
                    continue
                placement, length = _segment_placement(pin, np.zeros(3), np.asarray(p, dtype=float))
                self._add_object(
                    visual,
                    f"skeleton/{tree.names[j]}/rod{k}",
                    j,
                    0,
                    placement,
                    coal.Cylinder(_ROD_RADIUS * scale, length),
                    _MARKER_COLOURS["skeleton_rod"],
                )

    def _add_closure_markers(self, visual) -> list[tuple[str, ...]]:
        """Two spheres per closure, one per side, at its placements; returns their geometry names per closure."""
        import coal
        import pinocchio as pin

        tree = self.model.model
        scale = float(self.model.length_scale)
        names = []
        for c in self.model.closures:
            pair = []
            for side, frame, xyz, rpy, radius in (
                ("parent", c.parent_link, c.parent_xyz, c.parent_rpy, _PARENT_RADIUS),
                ("child", c.child_link, c.child_xyz, c.child_rpy, _CHILD_RADIUS),
            ):
                fid = tree.getFrameId(frame)
                f = tree.frames[fid]
                pose = f.placement * pin.SE3(
                    pin.rpy.rpyToMatrix(np.asarray(rpy, float)), np.asarray(xyz, float)
                )
                name = f"closure/{c.name}/{side}"
                self._add_object(
                    visual, name, f.parentJoint, fid, pose, coal.Sphere(radius * scale), _MARKER_COLOURS[side]
                )
                pair.append(name)
            names.append(tuple(pair))
        return names

    def _build(self) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        viz = MeshcatVisualizer(self.model.model, None, self.visual_model)
        viz.initViewer(viewer=self.viewer)
        viz.loadViewerModel(rootNodeName=self.scene_root)
        self._visualizer = viz

    def _setup_scene(self, full: np.ndarray) -> None:
        """Centre the drawn geometry at the viewer's origin and look at it from -y, a little above.

        meshcat 0.3.2's orbit controls always look at the origin and cannot be re-targeted from
        Python, so the scene is shifted by :attr:`scene_offset` instead.
        """
        self.viewer["/Grid"].set_property("visible", False)
        points = np.array([T[:3, 3] for T in self.placements(full).values()])
        lo, hi = points.min(axis=0), points.max(axis=0)
        self._center_scene(0.5 * (lo + hi))
        distance = 2.5 * max(float(np.max(hi - lo)), self.model.length_scale)
        self.set_camera([0.25 * distance, -distance, 0.35 * distance])

    def _center_scene(self, offset) -> None:
        """Shift everything under :attr:`scene_root` by ``-offset`` [m] (world), so ``offset`` is at the origin."""
        self.scene_offset = np.asarray(offset, dtype=float).reshape(3)
        """World point [m] drawn at the viewer's origin: positions read in the viewer are offset by it."""
        T = np.eye(4)
        T[:3, 3] = -self.scene_offset
        self.viewer[self.scene_root].set_transform(T)

    def set_camera(self, offset) -> None:
        """Put the camera at ``offset`` [m] (world X, Y, Z) from the scene centre, looking at it."""
        o = np.asarray(offset, dtype=float).reshape(3)
        # The camera node is rotated +90 deg about X (three.js is Y-up): world (x, y, z) = local (x, z, -y).
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [o[0], o[2], -o[1]])

    # ---------------------------------------------------------- drawing
    def display(self, q) -> np.ndarray:
        """Pose the mechanism at independent coordinates ``q`` ``(nq,)``; returns the full tree configuration.

        The model's :meth:`~ppm_pin.models.closed_chain.ClosedChainModel.assemble` raises for a
        configuration outside its range or one whose loops cannot close.
        """
        q = self._configuration(q)
        full = self.model.assemble(q)
        self._show(q, full)
        return full

    def _show(self, q: np.ndarray, full: np.ndarray) -> None:
        self._visualizer.display(full)
        self.q = q
        """Independent coordinates on display (the first frame after an animation)."""
        self._full = full

    def placements(self, full: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World placements (4x4, before :attr:`scene_offset`, mesh scale applied) of every drawn geometry.

        Keys are the meshcat paths under ``/meshcat`` (``<scene_root>/visuals/<geometry name>``);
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

    def closure_gaps(self, full: np.ndarray | None = None) -> dict[str, float]:
        """Point gap [m] of each closure at tree configuration ``full`` (default: on display; 0 when closed)."""
        full = self._full if full is None else np.asarray(full, dtype=float)
        gaps = self.model.closure_residual(full)
        return {c.name: float(g) for c, g in zip(self.model.closures, gaps)}

    def animate(
        self,
        times,
        q,
        *,
        time_scale: float | None = None,
        fps: int | None = None,
        repetitions: int = 1,
        play: bool = True,
        path_frame: str | None = None,
    ) -> int:
        """Animate a sampled motion ``q(t)`` of the independent coordinates (e.g. a simulated run).

        Args:
            times: Sample times [s], ``(N,)``, strictly increasing, ``N >= 2``.
            q: Independent coordinates at ``times``, ``(N, nq)``; linearly interpolated between
                samples, each frame assembled (the loops closed) by the model.
            time_scale: Playback is this many times slower than real time (default
                :attr:`default_time_scale`).
            fps: Animation frames per second of playback (default :attr:`default_fps`).
            repetitions: How many times the clip plays.
            play: Start playing at once (otherwise use the viewer's controls).
            path_frame: A frame whose path through the samples is drawn as a line (the end
                effector; default :attr:`default_path_frame`, none for a plain chain).

        Returns:
            The number of animation frames.
        """
        n = self.model.nq
        t = np.asarray(times, dtype=float)
        q = as_state_array(q, "q", n)
        if t.ndim != 1 or len(t) < 2 or q.shape != (len(t), n):
            raise InputShapeError(
                f"need times (N,) and q (N, {n}) with N >= 2, got shapes {t.shape} and {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0)):
            raise TrajectoryError("times must be finite and strictly increasing")
        fps = self.default_fps if fps is None else fps
        frames = self._frame_times(
            t[0], t[-1], self.default_time_scale if time_scale is None else time_scale, fps
        )
        q_frames = np.column_stack([np.interp(frames, t, q[:, i]) for i in range(n)])
        return self._animate(q_frames, q, fps, repetitions, play, path_frame)

    def animate_trajectory(
        self,
        trajectory,
        *,
        time_scale: float | None = None,
        fps: int | None = None,
        repetitions: int = 1,
        play: bool = True,
        path_frame: str | None = None,
    ) -> int:
        """Animate a trajectory (``.duration`` [s], ``.sample(t) -> (q, v, a)``) from ``t = 0`` to its end.

        The trajectory is sampled at the frame times themselves (no interpolation); the options
        are :meth:`animate`'s.
        """
        fps = self.default_fps if fps is None else fps
        scale = self.default_time_scale if time_scale is None else time_scale
        frames = self._frame_times(0.0, float(trajectory.duration), scale, fps)
        q_frames = as_state_array(np.asarray(trajectory.sample(frames)[0], dtype=float), "q", self.model.nq)
        return self._animate(q_frames, q_frames, fps, repetitions, play, path_frame)

    def _animate(self, q_frames, q_path, fps, repetitions, play, path_frame) -> int:
        fulls = self.model.assemble(q_frames)  # every frame closes before anything is drawn
        path_frame = self.default_path_frame if path_frame is None else path_frame
        if path_frame is not None:
            from ..models.frames import frame_positions

            self._draw_path(frame_positions(self.model, q_path, path_frame))
        self._show(q_frames[0], fulls[0])
        return self._play([self.placements(full) for full in fulls], fps, repetitions, play)

    def _draw_path(self, points: np.ndarray, node: str = "path", colour=_MARKER_COLOURS["path"]) -> None:
        """Draw a frame's path, world positions ``(N, 3)`` [m], as the line ``<scene_root>/<node>``."""
        import meshcat.geometry as mg

        self.viewer[f"{self.scene_root}/{node}"].set_object(
            mg.Line(
                mg.PointsGeometry(np.asarray(points, dtype=np.float32).T),
                mg.LineBasicMaterial(color=hex_colour(colour)),
            )
        )


def view_file(
    path,
    *,
    q=None,
    viewer=None,
    skeleton: bool = False,
    host: str = "127.0.0.1",
    port: int | None = None,
    **load_options,
) -> ChainViewer:
    """Read a robot file, build its closed-chain model and show it (the caller closes the viewer).

    Args:
        path: Any file :func:`ppm_pin.load` reads.
        q: Independent coordinates to show (default: the model's reference).
        viewer: An existing ``meshcat.Visualizer`` to draw into.
        skeleton: Draw the skeleton instead of the file's visual geometry (a file without any
            visual geometry is drawn as its skeleton anyway).
        host: Address of the viewer's web page (see :class:`ChainViewer`).
        port: Web port of the viewer's own server (see :class:`ChainViewer`).
        **load_options: Passed to :func:`ppm_pin.models.loader.model_from_description` and the reader
            (``actuated``, ``q_reference``, ``format``, ``floating_base``, ...).
    """
    from ..description.reader import read_description
    from ..models.loader import model_from_description

    model_keys = ("actuated", "q_reference", "joint_dynamics")
    model_options = {k: load_options.pop(k) for k in model_keys if k in load_options}
    desc = read_description(path, **load_options)
    model = model_from_description(desc, **model_options)
    model.name = str(path)
    visual = desc.visual_model
    if skeleton or visual is None or visual.ngeoms == 0:  # nothing to draw in the file: its skeleton
        visual = None
    return ChainViewer(model, visual, viewer=viewer, q=q, host=host, port=port)
