"""Visual inspection of any closed chain in meshcat (all drawing I/O lives here and in the paper's viewer).

:class:`ChainViewer` shows any :class:`~ppm_pin.models.closed_chain.ClosedChainModel`
(a file's visual geometry, or a skeleton) with two markers at every loop
closure, and animates its motions; :func:`view_file` reads a robot file and
shows it. It derives from :class:`~ppm_pin.viewer.base.SceneViewer` (one
server, start-up, export and shutdown). The paper robot's
:class:`~ppm_pin.paper.viewer.MechanismViewer` is a :class:`ChainViewer` with
the paper's scene around it.
"""

from .base import SceneViewer
from .chain_viewer import ChainViewer, view_file

__all__ = [
    "SceneViewer",
    "ChainViewer",
    "view_file",
]
