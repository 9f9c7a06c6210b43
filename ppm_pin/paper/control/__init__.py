"""The paper's experiment on the engine's control loop: Section V, Tables II/III, its studies.

- :mod:`.rig`: the paper's set-up as the simulation models it (the 2 kHz controller
  :func:`paper_controller`, the 0.2 um encoders, the laser sensor on G, the force limit);
- :mod:`.trajectory`: the move of Section V (:func:`paper_move`) through eq. (2);
- :mod:`.metrics`: Table II / III metrics of a run (:func:`experiment_metrics`);
- :mod:`.scenarios`: switchable non-idealities and presets (:data:`PRESETS`);
- :mod:`.study`: the simulated experiment over controller models, effects and gains;
  :mod:`.findings`: what it shows, in the paper's terms;
- :mod:`.loop_study`: the loop linearised along the move for the study's cases;
- :mod:`.montecarlo`: the Monte-Carlo study over parameters and gains;
- :mod:`.identification`: the search for the unreported conditions behind Table II.
"""

from .metrics import ExperimentMetrics, experiment_metrics
from .rig import PAPER_ENCODER, PAPER_FORCE_LIMIT, PAPER_PLANT_RATE, paper_controller
from .scenarios import PRESETS
from .trajectory import paper_move, quintic_move

__all__ = [
    "PAPER_ENCODER",
    "PAPER_FORCE_LIMIT",
    "PAPER_PLANT_RATE",
    "PRESETS",
    "ExperimentMetrics",
    "experiment_metrics",
    "paper_controller",
    "paper_move",
    "quintic_move",
]
