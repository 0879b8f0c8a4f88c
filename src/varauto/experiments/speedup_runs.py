"""The speed-up experiment's parts: the methods with their parameter grids, and one seed's run.

A *configuration* is one method with one setting of its parameters. Every method is run on
the library's :class:`LearnSettings` defaults (our method exactly as ``varauto train`` runs
it); the peers and the autonomous learner are also run over a small grid of their own
parameters, and the experiment reports each at its best (:mod:`~varauto.experiments.speedup`).

One seed's run lasts ``episodes`` episodes with the user, then ``after`` episodes without
it. After every episode the greedy route from the start (``QLearner.greedy_route``; a peer's
own greedy rule) is read: optimal or not (by run time), a loop (it revisits a via point) or
not, reaching the goal or not. Three measures of learning speed come from a run
(docs/experiments.md, "Metrics"):

* **episodes to stay optimal** (the primary one): the episode after which the greedy route
  is optimal and stays optimal to the end of the run (:func:`stays_optimal_from`);
* **total run time**: the area under the learning curve, the seconds of every episode of
  the run added up (the user's commanded steps included);
* **episodes to first optimal**: the first episode after which the greedy route is optimal
  (:func:`first_optimal`), a lucky tie or a passing value can make it early.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.episodes import run_episode
from varauto.commands.users import parse_user
from varauto.experiments import compiled_runs
from varauto.experiments.baselines import (
    AdviseLearner,
    AdviseSettings,
    ShapingLearner,
    ShapingSettings,
)
from varauto.experiments.common import optimal_duration, route_duration, user_seed
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route

FAMILIES: dict[str, str] = {
    "autonomous": "Q-learning alone, no user; best of q_init 0 (zero start) and 1 (optimistic)",
    "training": "commands executed and learned from with r_T only (mode training)",
    "full": "our method at the library defaults: training + bounded user reward (mode full)",
    "full_alt": "our method with guide_exploration switched from its default",
    "full_zero": "our method from a zero start (q_init 0): no hop-count prior (ablation)",
    "unbounded": "our method with the bounds off (ablation)",
    "shaping": "peer: potential-based shaping from the commands (Ng et al. 1999), tuned",
    "advise": "peer: policy shaping, Advise (Griffith et al. 2013), tuned",
}
"""The methods, by the key results.json uses."""
PEERS = ("shaping", "advise")
Q_STARTS = (0.0, 0.25, 1.0)
"""The ``q_init`` grid of the autonomous learner and the peers: a zero start, a quarter of
``r_goal`` (faster with the oracle on the development maps, but not optimistic on short
tasks: docs/learning.md, "Defaults") and the library's default, ``r_goal``."""
SHAPING_SCALES = (1.0, 5.0, 25.0)
ADVISE_CONSISTENCIES = (0.6, 0.8, 0.95)


@dataclass(frozen=True)
class Config:
    """One method with one setting of its parameters."""

    family: str
    """A key of :data:`FAMILIES`."""
    settings: LearnSettings
    """The learner's settings (the peers set their mode themselves)."""
    param: float | None = None
    """Shaping's scale or Advise's consistency C; ``None`` for the other methods."""

    @property
    def label(self) -> str:
        """Short name for tables, e.g. ``advise C=0.8 q_init=0``."""
        parts = [self.family]
        if self.family == "shaping":
            parts.append(f"scale={self.param:g}")
        if self.family == "advise":
            parts.append(f"C={self.param:g}")
        if self.family in ("autonomous", *PEERS):
            parts.append(f"q_init={self.settings.q_init:g}")
        if self.family in ("full", "full_alt", "full_zero"):
            default = LearnSettings()
            parts += [f"{k}={v}" for k, v in (("q_init", self.settings.q_init),
                                              ("guide_exploration",
                                               self.settings.guide_exploration))
                      if getattr(default, k) != v or self.family != "full"]
        return " ".join(parts)

    def _param(self) -> float:
        if self.param is None:  # as float(None) would
            raise TypeError(f"the {self.family} family needs a parameter")
        return float(self.param)

    def learner(self, graph: SMDPGraph, seed: int) -> QLearner:
        """A fresh learner of this configuration."""
        if self.family == "shaping":
            return ShapingLearner(graph, self.settings, seed, ShapingSettings(self._param()))
        if self.family == "advise":
            return AdviseLearner(graph, self.settings, seed, AdviseSettings(self._param()))
        return QLearner(graph, self.settings, seed)

    def describe(self) -> dict[str, Any]:
        """JSON-able: family, parameter and the settings that differ from the defaults."""
        default = LearnSettings().to_dict()
        changed = {k: v for k, v in self.settings.to_dict().items() if default[k] != v}
        return {"label": self.label, "family": self.family, "param": self.param,
                "settings_changed": changed}


def configurations(defaults: LearnSettings, quick: bool = False) -> dict[str, list[Config]]:
    """Every family's configurations (the grid; ``quick`` keeps the peers' default parameter)."""
    full = replace(defaults, mode="full")
    scales = (ShapingSettings().scale,) if quick else SHAPING_SCALES
    consistencies = (AdviseSettings().consistency,) if quick else ADVISE_CONSISTENCIES
    return {
        "autonomous": [Config("autonomous", replace(defaults, q_init=q)) for q in Q_STARTS],
        "training": [Config("training", replace(defaults, mode="training"))],
        "full": [Config("full", full)],
        "full_alt": [Config("full_alt", replace(full, guide_exploration=not
                                                full.guide_exploration))],
        "full_zero": [Config("full_zero", replace(full, q_init=0.0))],
        "unbounded": [Config("unbounded", replace(full, bounds=False))],
        "shaping": [Config("shaping", replace(defaults, q_init=q), c)
                    for c in scales for q in Q_STARTS],
        "advise": [Config("advise", replace(defaults, q_init=q), c)
                   for c in consistencies for q in Q_STARTS],
    }


def guide_study(defaults: LearnSettings) -> list[Config]:
    """Our method with guided exploration off and on, from a zero and an optimistic start."""
    full = replace(defaults, mode="full")
    return [Config("full", replace(full, q_init=q, guide_exploration=g))
            for q in Q_STARTS for g in (False, True)]


def loop_pair(graph: SMDPGraph) -> tuple[str, str]:
    """Two via points a loop user can command: A on the fastest route, B that leads back to A.

    The first A along the route (from the start) that has such a B off the route; failing
    that, the first A with any such B (never the goal). ``ValueError`` if there is none.
    """
    route = shortest_route(graph, graph.start, graph.goal) or []
    pairs = [(a, int(b)) for a in route[:-1] for b in graph.actions(a)
             if b != graph.goal and graph.admissible[b, a]]
    if not pairs:
        raise ValueError(f"no two via points on the route to {graph.names[graph.goal]} "
                         "lead to each other")
    a, b = min(pairs, key=lambda p: (p[1] in route, route.index(p[0]), p[1]))
    return graph.names[a], graph.names[b]


@dataclass(frozen=True)
class RunResult:
    """One seed of one configuration under one user."""

    episodes_to_stay_optimal: int
    """1-based episode after which the greedy route is optimal to the end (cap + 1 if the
    last one is not)."""
    episodes_to_optimal: int
    """1-based episode after which the greedy route was first optimal (cap + 1 if never)."""
    total_time: float
    """Seconds of run time of every episode of the run (the area under the learning curve)."""
    loop_episodes: int
    """Episode boundaries, from the first whose greedy route reaches the goal, with a loop."""
    final_success: bool
    """At the end the greedy route reaches the goal and the last episode reached it."""
    commands: int
    """Commands the user gave."""
    optimal: np.ndarray
    """Per episode: greedy route optimal."""


def learning_run(config: Config, graph: SMDPGraph, user: str | None, seed: int,
                 episodes: int, after: int) -> RunResult:
    """One seed: ``episodes`` with the user (``None``: no user), then ``after`` without."""
    learner = config.learner(graph, seed)
    users = [] if user is None else [parse_user(user, graph, user_seed(seed))]
    best = optimal_duration(graph)
    if compiled_runs.applies(learner, users):
        return _compiled_run(learner, users, best, episodes, after)
    total = episodes + after
    optimal, loop, reaches = (np.zeros(total, dtype=bool) for _ in range(3))
    commands, reached, run_time = 0, False, 0.0
    for e in range(total):
        log = run_episode(learner, users if e < episodes else ())
        commands, reached = commands + len(log.commands), log.reached_goal
        run_time += log.duration
        route = learner.greedy_route(graph.start)
        optimal[e] = route_duration(graph, route) <= best + 1e-9
        loop[e] = route[-1] in route[:-1]
        reaches[e] = route[-1] == graph.goal
    return _result(optimal, loop, reaches, reached, commands, run_time)


def _compiled_run(learner: QLearner, users: list[Any], best: float, episodes: int,
                  after: int) -> RunResult:
    """:func:`learning_run` in the compiled loop (``compiled_runs``), the same result."""
    parts = [compiled_runs.run_episodes(learner, users, episodes, best)]
    if after:
        parts.append(compiled_runs.run_episodes(learner, [], after, best))
    optimal, loop, reaches = (np.concatenate([getattr(p, name) for p in parts])
                              for name in ("optimal", "revisit", "reaches_goal"))
    reached = bool(parts[-1].reached_goal[-1]) if len(optimal) else False
    commands = int(sum(int(p.commands.sum()) for p in parts))
    run_time = float(sum(p.run_time.sum() for p in parts))
    return _result(optimal, loop, reaches, reached, commands, run_time)


def _result(optimal: np.ndarray, loop: np.ndarray, reaches: np.ndarray, reached: bool,
            commands: int, run_time: float) -> RunResult:
    return RunResult(stays_optimal_from(optimal), first_optimal(optimal), run_time,
                     loop_after_first_reach(loop, reaches), bool(reaches[-1] and reached),
                     commands, optimal)


def stays_optimal_from(optimal: Sequence[bool] | np.ndarray) -> int:
    """1-based episode after which the greedy route is optimal to the end of the run
    (``len + 1`` when the last one is not: it never stayed)."""
    flags = np.asarray(optimal, dtype=bool)
    misses = np.flatnonzero(~flags)
    return int(misses[-1]) + 2 if len(misses) else 1


def first_optimal(optimal: Sequence[bool] | np.ndarray) -> int:
    """1-based episode after which the greedy route was first optimal (``len + 1`` if never)."""
    hits = np.flatnonzero(np.asarray(optimal, dtype=bool))
    return int(hits[0]) + 1 if len(hits) else len(optimal) + 1


def loop_after_first_reach(
    loop: Sequence[bool] | np.ndarray, reaches: Sequence[bool] | np.ndarray
) -> int:
    """Episode boundaries with a greedy loop from the first whose greedy route reaches the goal.

    Before that, a loop among untouched (tied) values is no user's doing (issue 13 §1).
    """
    hits = np.flatnonzero(np.asarray(reaches, dtype=bool))
    return 0 if not len(hits) else int(np.asarray(loop, dtype=bool)[hits[0]:].sum())
