"""Meshcat view of any :class:`~ppm_pin.models.closed_chain.ClosedChainModel`, with its loop closures.

:class:`ChainViewer` draws the tree's visual geometry (what the file's reader
put in :attr:`MechanismDescription.visual_model
<ppm_pin.description.mechanism.MechanismDescription.visual_model>`: URDF
``<visual>`` elements, MJCF geoms) or, without one, a **skeleton**: a sphere at
every joint and a rod from each joint to its children's joints and to the
closure points on its body. It poses the tree at the configuration that closes
every loop for the independent coordinates ``x``, as
:meth:`~ppm_pin.models.closed_chain.ClosedChainModel.assemble` returns it.

Every closure gets **two markers**, one per side, fixed to the two bodies it
ties: a small opaque sphere at the parent-side placement and a larger
translucent one at the child-side placement. At a closed configuration they
are concentric; an open loop shows them apart. Marker sizes scale with the
mechanism's length scale (:attr:`ClosedChainModel.length_scale`).

:func:`view_file` is the one-call version used by ``ppm-pin view FILE``: it
reads the file (any format :func:`ppm_pin.load` reads), builds the model and
shows it with the file's own visual geometry.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputShapeError
from .base import SceneViewer, check_host_port

__all__ = ["ChainViewer", "view_file", "MARKER_COLOURS", "CHAIN_SCENE_ROOT"]

CHAIN_SCENE_ROOT = "chain"
"""Meshcat path (under ``/meshcat``) holding everything :class:`ChainViewer` draws."""
MARKER_COLOURS = {
    "parent": (0.85, 0.10, 0.10, 1.0),
    "child": (1.0, 1.0, 1.0, 0.55),
    "skeleton_joint": (0.35, 0.35, 0.40, 1.0),
    "skeleton_rod": (0.95, 0.55, 0.10, 1.0),
}
"""RGBA colours (0..1) of the closure markers and the skeleton."""
_PARENT_RADIUS, _CHILD_RADIUS = 0.035, 0.06  # fractions of the length scale
_ROD_RADIUS, _JOINT_RADIUS = 0.02, 0.04


def _segment_placement(pin, a: np.ndarray, b: np.ndarray):
    """Placement of a z-axis cylinder from ``a`` to ``b`` (its centre and orientation)."""
    d = b - a
    length = float(np.linalg.norm(d))
    R = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length).matrix()
    return pin.SE3(R, 0.5 * (a + b)), length


class ChainViewer(SceneViewer):
    """A closed-chain model in a meshcat scene, posed at independent coordinates ``x``.

    Args:
        model: The closed-chain model.
        visual_model: A ``pin.GeometryModel`` of ``model.model``'s visual geometry (e.g. a
            description's ``visual_model``); ``None`` draws the skeleton.
        viewer: An existing ``meshcat.Visualizer`` (not closed by :meth:`close`); default: start a
            loopback-only server.
        x: Independent coordinates shown first (default: ``model.reference_coordinates()``).
        host: Address the web page of the viewer's own server listens on (default ``"127.0.0.1"``;
            any other is served unauthenticated, with a warning).
        port: Web port of its own server (default: the first free from 7000).

    Use it as a context manager, or call :meth:`close`, to stop the server. The
    lifecycle and outputs (``url``, ``export_html``, ``jupyter_cell``, ``wait``,
    ``close``) are :class:`~ppm_pin.viewer.base.SceneViewer`'s.
    """

    _title = "ppm_pin closed chain (self-contained meshcat scene)"

    def __init__(
        self,
        model,
        visual_model=None,
        *,
        viewer=None,
        x=None,
        host: str = "127.0.0.1",
        port: int | None = None,
    ) -> None:
        check_host_port(host, port)
        self._init_lifecycle()
        with self._starting():
            self.model = model
            x0 = model.reference_coordinates() if x is None else x
            full = model.assemble(x0)  # bad input fails here, before a server is started
            self._connect(viewer, host, port)
            self.skeleton = visual_model is None
            self.visual_model = self._geometry(visual_model, full)
            self._build()
            self._show(np.asarray(x0, dtype=float), full)

    # ------------------------------------------------------------ set-up
    def _geometry(self, visual_model, full: np.ndarray):
        import coal
        import pinocchio as pin

        tree = self.model.model
        scale = float(self.model.length_scale)
        visual = pin.GeometryModel() if visual_model is None else pin.GeometryModel(visual_model)

        def add(name, joint, frame, placement, shape, colour):
            obj = pin.GeometryObject(name, joint, frame, placement, shape)
            obj.meshColor = np.array(colour)
            visual.addGeometryObject(obj)

        if visual_model is None:  # skeleton: joints and rods, in each joint's frame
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
                add(
                    f"skeleton/{tree.names[j]}/joint",
                    j,
                    0,
                    pin.SE3.Identity(),
                    coal.Sphere(_JOINT_RADIUS * scale),
                    MARKER_COLOURS["skeleton_joint"],
                )
            for j, points in ends.items():
                for k, p in enumerate(points):
                    if np.linalg.norm(p) < 1e-9:
                        continue
                    placement, length = _segment_placement(pin, np.zeros(3), np.asarray(p, dtype=float))
                    add(
                        f"skeleton/{tree.names[j]}/rod{k}",
                        j,
                        0,
                        placement,
                        coal.Cylinder(_ROD_RADIUS * scale, length),
                        MARKER_COLOURS["skeleton_rod"],
                    )
        self.marker_names: list[tuple[str, str]] = []
        for c in self.model.closures:
            names = []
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
                add(name, f.parentJoint, fid, pose, coal.Sphere(radius * scale), MARKER_COLOURS[side])
                names.append(name)
            self.marker_names.append(tuple(names))
        return visual

    def _build(self) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        viz = MeshcatVisualizer(self.model.model, None, self.visual_model)
        viz.initViewer(viewer=self.viewer)
        viz.loadViewerModel(rootNodeName=CHAIN_SCENE_ROOT)
        self._visualizer = viz
        self.viewer["/Grid"].set_property("visible", False)

    def _frame_camera(self, full: np.ndarray) -> None:
        """Centre the drawn geometry at the viewer's origin and look at it from -y, a little above."""
        points = np.array([T[:3, 3] for T in self.placements(full).values()])
        lo, hi = points.min(axis=0), points.max(axis=0)
        self.scene_offset = 0.5 * (lo + hi)
        T = np.eye(4)
        T[:3, 3] = -self.scene_offset
        self.viewer[CHAIN_SCENE_ROOT].set_transform(T)
        distance = 2.5 * max(float(np.max(hi - lo)), self.model.length_scale)
        # The camera node is rotated +90 deg about X (three.js is Y-up): world (x, y, z) = local (x, z, -y).
        o = np.array([0.25 * distance, -distance, 0.35 * distance])
        self.viewer["/Cameras/default/rotated/<object>"].set_property("position", [o[0], o[2], -o[1]])

    # ---------------------------------------------------------- drawing
    def display(self, x) -> np.ndarray:
        """Pose the mechanism at independent coordinates ``x``; returns the full tree configuration."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.model.nx,):
            raise InputShapeError(f"expected one state x of shape ({self.model.nx},), got shape {x.shape}")
        full = self.model.assemble(x)
        self._show(x, full)
        return full

    def _show(self, x: np.ndarray, full: np.ndarray) -> None:
        self._visualizer.display(full)
        self.x = x
        self._full = full
        if not hasattr(self, "scene_offset"):
            self._frame_camera(full)

    def placements(self, full: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """World placements (4x4, before :attr:`scene_offset`) of every drawn geometry, by geometry name."""
        import pinocchio as pin

        viz = self._visualizer
        full = self._full if full is None else np.asarray(full, dtype=float)
        pin.forwardKinematics(viz.model, viz.data, full)
        pin.updateGeometryPlacements(viz.model, viz.data, viz.visual_model, viz.visual_data)
        return {
            obj.name: viz.visual_data.oMg[gid].homogeneous.copy()
            for gid, obj in enumerate(viz.visual_model.geometryObjects)
        }

    def _nodes(self, full: np.ndarray) -> dict[str, np.ndarray]:
        """The meshcat node (path under ``/meshcat``) of every drawn geometry and its placement at ``full``."""
        import pinocchio as pin

        viz = self._visualizer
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
        x,
        *,
        time_scale: float = 1.0,
        fps: int = 30,
        repetitions: int = 1,
        play: bool = True,
        path_frame: str | None = None,
    ) -> int:
        """Animate a sampled motion ``x(t)`` of the independent coordinates (e.g. a simulated run).

        Args:
            times: Sample times [s], ``(N,)``, strictly increasing, ``N >= 2``.
            x: Independent coordinates at ``times``, ``(N, nx)``; linearly interpolated between
                samples, each frame assembled (the loops closed) by the model.
            time_scale: Playback is this many times slower than real time.
            fps: Animation frames per second of playback.
            repetitions: How many times the clip plays.
            play: Start playing at once (otherwise use the viewer's controls).
            path_frame: A frame whose path is drawn as a line (the end effector), or None.

        Returns:
            The number of animation frames.
        """
        from ..errors import TrajectoryError

        t = np.asarray(times, dtype=float)
        x = np.asarray(x, dtype=float)
        if t.ndim != 1 or len(t) < 2 or x.shape != (len(t), self.model.nx):
            raise InputShapeError(
                f"need times (N,) and x (N, {self.model.nx}) with N >= 2, got shapes {t.shape} and {x.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0.0) and np.all(np.isfinite(x))):
            raise TrajectoryError("times must be finite and strictly increasing, and x finite")
        frames = self._frame_times(t[0], t[-1], time_scale, fps)
        x_frames = np.column_stack([np.interp(frames, t, x[:, i]) for i in range(x.shape[1])])
        fulls = self.model.assemble(x_frames)  # every frame closes before anything is drawn
        if path_frame is not None:
            import meshcat.geometry as mg

            from ..models.frames import frame_positions

            pts = frame_positions(self.model, x, path_frame)
            self.viewer[f"{CHAIN_SCENE_ROOT}/path"].set_object(
                mg.Line(mg.PointsGeometry(pts.T.astype(np.float32)), mg.LineBasicMaterial(color=0xD62728))
            )
        self._show(x_frames[0], fulls[0])
        return self._play([self._nodes(full) for full in fulls], fps, repetitions, play)

    def animate_trajectory(self, trajectory, **options) -> int:
        """Animate a trajectory (``.duration`` [s], ``.sample(t) -> (x, xd, xdd)``) from 0 to its end."""
        t = np.linspace(0.0, float(trajectory.duration), 201)
        return self.animate(t, np.asarray(trajectory.sample(t)[0], dtype=float), **options)

    def closure_gaps(self, full: np.ndarray | None = None) -> dict[str, float]:
        """Distance between the two markers of each closure [m] (0 on a closed loop)."""
        T = self.placements(full)
        return {
            c.name: float(np.linalg.norm(T[a][:3, 3] - T[b][:3, 3]))
            for c, (a, b) in zip(self.model.closures, self.marker_names)
        }


def view_file(
    path,
    *,
    x=None,
    viewer=None,
    skeleton: bool = False,
    host: str = "127.0.0.1",
    port: int | None = None,
    **load_options,
) -> ChainViewer:
    """Read a robot file, build its closed-chain model and show it (the caller closes the viewer).

    Args:
        path: Any file :func:`ppm_pin.load` reads.
        x: Independent coordinates to show (default: the model's reference).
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
    return ChainViewer(model, visual, viewer=viewer, x=x, host=host, port=port)
