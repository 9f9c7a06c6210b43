"""The paper: Cheung & Hung (2005)'s planar parallel manipulator, one use of the engine.

Everything here is about that one robot and that one paper, and is built on the engine
(:mod:`ppm_pin.description`, :mod:`ppm_pin.models`, :mod:`ppm_pin.validation`,
:mod:`ppm_pin.control`, :mod:`ppm_pin.studies`, :mod:`ppm_pin.reports`, :mod:`ppm_pin.viewer`),
which works for any mechanism and never imports this package:

- :mod:`.parameters`: Table I (:class:`~ppm_pin.paper.parameters.Parameters`);
  :mod:`.experiment`: the experiment of Section V and Tables II, III as data;
- :mod:`.kinematics`: eqs. (1)-(2); :mod:`.urdf`: the robot as a URDF+ file (package data
  ``data/ppm.urdf``).
"""

__all__: list[str] = []
