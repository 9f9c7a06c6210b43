"""Visual inspection of the closed chain in meshcat (the only viewer; all drawing I/O lives here).

:class:`MechanismViewer` poses the URDF's visual geometry at any actuated
``q = [d1, d3]`` [m] with Pinocchio's ``MeshcatVisualizer``, marks the loop
closures and G, draws the workspace, animates motions and exports a
self-contained HTML page. :func:`show` and :func:`export_html` are the
one-call versions used by ``ppm-pin view``.
"""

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
    "MechanismViewer",
    "show",
    "export_html",
    "workspace_outline",
    "COLOURS",
    "DEFAULT_FPS",
    "DEFAULT_TIME_SCALE",
]
