"""The paper: Cheung & Hung (2005)'s planar parallel manipulator, one use of the engine.

Everything here is about that one robot and that one paper, and is built on the engine
(:mod:`ppm_pin.description`, :mod:`ppm_pin.models`, :mod:`ppm_pin.validation`,
:mod:`ppm_pin.control`, :mod:`ppm_pin.studies`, :mod:`ppm_pin.reports`, :mod:`ppm_pin.viewer`),
which works for any mechanism and never imports this package:

- :mod:`.parameters`: Table I (:class:`~ppm_pin.paper.parameters.Parameters`);
  :mod:`.experiment`: the experiment of Section V and Tables II, III as data;
- :mod:`.kinematics`: eqs. (1)-(2); :mod:`.urdf`: the robot as a URDF+ file (package data
  ``data/ppm.urdf``);
- :mod:`.models`: its Pinocchio :class:`~ppm_pin.paper.models.reference.ReferenceModel`, the 2x2
  :class:`~ppm_pin.paper.models.closed_form.ClosedFormModel`, the MuJoCo peer;
- :mod:`.symbolic`: eqs. (6)-(14) as printed, the derived model, compiled numerics, generated C;
- :mod:`.validation`: the harness over the actuator box and its diagnosis in the paper's terms;
- :mod:`.control`: the rig (2 kHz, 30 N, 0.2 um), the move of Section V, the study and its
  findings, the loop study, the Monte-Carlo, the Table II identification;
- :mod:`.reports`: its reports; :mod:`.viewer`: the robot in meshcat.

The command line (``ppm-pin`` without ``FILE``) and the benchmarks use this package; the
engine never does (``tests/test_architecture.py``).
"""

__all__: list[str] = []
