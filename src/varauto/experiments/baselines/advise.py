"""Policy shaping, "Advise" (Griffith, Subramanian, Scholz, Isbell & Thomaz, NIPS 2013).

Feedback is a label on an action: right or wrong. With ``Delta(s,a)`` the number of "right"
minus the number of "wrong" labels, and C the assumed consistency of the feedback, Advise
estimates

    ``P(a is optimal | feedback) = C**Delta / (C**Delta + (1 - C)**Delta)``

and acts by the product of this and the Q-learner's action distribution, renormalised. A
command "go to a" in s is read as the label "right" on a and "wrong" on every other
admissible action of s: the same information our bias records (docs/model.md §4), nothing more.

The Q-learner is ours in mode ``"training"`` (commanded transitions are executed and learned
from with the task reward), with our exploration distribution (epsilon-greedy) as the Q
policy. The robot's greedy policy, used for every evaluation, is the argmax of the combined
distribution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.special import expit

from varauto.learning.policy import action_probabilities, greedy_among
from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.learning.settings import LearnSettings
from varauto.supervisor.graph import SMDPGraph


@dataclass(frozen=True)
class AdviseSettings:
    """How much Advise trusts a label."""

    consistency: float = 0.8
    """C, the assumed probability that a label is right, in (0.5, 1). Fixed, not tuned to
    the user (Griffith et al. study C from 0.55 to 1; 0.8 is in the middle)."""

    def __post_init__(self) -> None:
        if not 0.5 < self.consistency < 1.0:
            raise ValueError(f"AdviseSettings.consistency = {self.consistency!r}: "
                             "must be in (0.5, 1)")


class AdviseLearner(QLearner):
    """Q-learning whose action choice is multiplied by the feedback's optimality estimate."""

    def __init__(self, graph: SMDPGraph, settings: LearnSettings | None = None, seed: int = 0,
                 advise: AdviseSettings | None = None):
        super().__init__(graph, replace(settings or LearnSettings(), mode="training",
                                             guide_exploration=False), seed)
        self.advise = advise or AdviseSettings()
        self.delta = np.zeros((graph.n_states, graph.n_states))

    def feedback(self, s: int) -> np.ndarray:
        """``P(a optimal | feedback)`` for every action of s (0.5 where nothing was said)."""
        c = self.advise.consistency
        return expit(self.delta[s] * math.log(c / (1.0 - c)))  # no overflow at large Delta

    def combined(self, s: int) -> np.ndarray:
        """The Q policy times the feedback policy, renormalised over the admissible actions."""
        adm = self.tables.admissible[s]
        p_q = action_probabilities(self.q[s][None], adm[None], self.epsilon, self.settings)[0]
        p = p_q * self.feedback(s) * adm
        total = p.sum()
        if total <= 0.0:  # every label so wrong that expit underflowed: the Q policy alone
            p, total = p_q * adm, (p_q * adm).sum()
        return p / total

    def choose(self, s: int) -> int:
        acts = self._actions(s)
        p = self.combined(s)[acts]
        return int(acts[np.searchsorted(np.cumsum(p), self.rng.random() * p.sum(), "right")
                        .clip(0, len(acts) - 1)])

    def greedy(self, s: int) -> int:
        return greedy_among(self.combined(s), self._actions(s), self.tie_rank)

    def update(self, s: int, a: int, *, commanded: bool = False,
               record: bool = True) -> UpdateRecord | None:
        """Labels from a command (a right, the others wrong), then our training update."""
        self._check(s, a)
        if commanded:
            acts = self.tables.actions[s]
            self.delta[s, acts] -= 1.0
            self.delta[s, a] += 2.0
        return super().update(s, a, commanded=commanded, record=record)
