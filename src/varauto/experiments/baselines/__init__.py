"""Peer methods fed by the same simulated user as ours, for the speed-up comparison.

* :mod:`~varauto.experiments.baselines.shaping`: potential-based reward shaping
  (Ng, Harada & Russell 1999) with a potential built from the user's commands.
* :mod:`~varauto.experiments.baselines.advise`: policy shaping, "Advise"
  (Griffith et al. 2013), the commands read as labels on actions.

Both are :class:`~varauto.learning.qlearning.QLearner` subclasses, so the same episodes,
users, supervisor checks and evaluation drive them; they see exactly the information our
method sees (each command's state and action, when it is given) and nothing else.
"""

from __future__ import annotations

from varauto.experiments.baselines.advise import AdviseLearner, AdviseSettings
from varauto.experiments.baselines.shaping import ShapingLearner, ShapingSettings

__all__ = ["AdviseLearner", "AdviseSettings", "ShapingLearner", "ShapingSettings"]
