"""Visual inspection of the closed chain in meshcat (the only viewer; all drawing I/O lives here).

:class:`MechanismViewer` poses the URDF's visual geometry at any actuated
``q = [d1, d3]`` [m] with Pinocchio's ``MeshcatVisualizer``, marks the loop
closures and G, draws the workspace, animates motions and exports a
self-contained HTML page. :func:`show` and :func:`export_html` are the
one-call versions used by ``ppm-pin view``.

:class:`ChainViewer` shows any :class:`~ppm_pin.models.closed_chain.ClosedChainModel`
(a file's visual geometry, or a skeleton) with two markers at every loop
closure; :func:`view_file` reads a robot file and shows it. Both derive from
:class:`~ppm_pin.viewer.base.SceneViewer`: one server, start-up, export and
shutdown for all.
"""

from .base import SceneViewer
from .chain_viewer import CHAIN_SCENE_ROOT, MARKER_COLOURS, ChainViewer, view_file
from .meshcat_viewer import (
    COLOURS,
    DEFAULT_FPS,
    DEFAULT_TIME_SCALE,
    MechanismViewer,
    export_html,
    show,
    workspace_outline,
)

__all__ = [
    "SceneViewer",
    "MechanismViewer",
    "ChainViewer",
    "view_file",
    "MARKER_COLOURS",
    "CHAIN_SCENE_ROOT",
    "show",
    "export_html",
    "workspace_outline",
    "COLOURS",
    "DEFAULT_FPS",
    "DEFAULT_TIME_SCALE",
]
