"""Potential-based reward shaping from user commands (Ng, Harada & Russell 1999).

The shaped reward of a transition ``s -> s'`` that lasted tau seconds is

    ``F(s, s') = gamma**tau * Phi(s') - Phi(s)``,   with ``Phi(goal) = 0``,

added to the task reward. A static potential leaves the optimal policy unchanged (Ng et al.,
Theorem 1); here Phi is built from the user's commands as they arrive (a dynamic potential,
Devlin & Kudenko 2012, evaluated at the time of each update):

    ``Phi(v) = scale * N_in(v) / (N_in(v) + 1)``,

where ``N_in(v)`` counts the commands whose action leads *into* v. A via point the user has
sent the robot to is "good"; the potential saturates at ``scale``, so repeated commands do
not grow it without limit. What the baseline sees is exactly our method's information
stream: the (state, action) of each command, when it is given; it gets no cost-to-go.

Everything else is our learner in mode ``"training"``: a commanded transition is executed
and learned from, the exploration and the Q update are the same, and the user reward is
zero (its bounded form, like every learner here, still keeps the margin m inside the upper
bound, a cost of at most m per decision while Q is near zero).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.learning.settings import LearnSettings
from varauto.supervisor.graph import SMDPGraph


@dataclass(frozen=True)
class ShapingSettings:
    """How the potential is built from the commands."""

    scale: float = 5.0
    """Potential of a via point commands have led into, at saturation (reward units); the
    default equals the user reward's kappa, so both methods get the same reward scale."""

    def __post_init__(self) -> None:
        if not self.scale >= 0.0:
            raise ValueError(f"ShapingSettings.scale = {self.scale!r}: must be >= 0")


class ShapingLearner(QLearner):
    """Q-learning on ``r_T + F`` with a potential from the user's commands."""

    def __init__(self, graph: SMDPGraph, settings: LearnSettings | None = None, seed: int = 0,
                 shaping: ShapingSettings | None = None):
        super().__init__(graph, replace(settings or LearnSettings(), mode="training",
                                             guide_exploration=False), seed)
        self.shaping = shaping or ShapingSettings()
        self.advised_into = np.zeros(graph.n_states)

    def potential(self, s: int) -> float:
        """``Phi(s) = scale * N_in(s) / (N_in(s) + 1)``; 0 for the goal (terminal)."""
        if s == self.tables.goal:
            return 0.0
        n = float(self.advised_into[s])
        return self.shaping.scale * n / (n + 1.0)

    def update(self, s: int, a: int, *, commanded: bool = False,
               record: bool = True) -> UpdateRecord | None:
        """The SMDP Q update with the shaped reward ``r_T + F`` (commands counted first);
        ``record=False`` returns ``None`` instead of the record, as ``QLearner.update``."""
        self._check(s, a)
        if commanded:
            self.advised_into[a] += 1
        shaped = float(self.tables.discount[s, a]) * self.potential(a) - self.potential(s)
        done = self._learn(s, a, 0.0, commanded, extra=shaped)
        return done if record else None
