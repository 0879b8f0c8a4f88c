"""The time a leg really takes, as the route learner sees it (docs/model.md §3).

The route learner reads a transition's duration from its graph's ``tau``: the harmonic
controller's run time. Two things make a leg take another time. A leg the user steered took
as long as the user took; and the walking robot runs a leg with its learned movement
pattern, whose motion time is not the harmonic one. Both reach the learner through one
seam: a graph whose ``tau`` is overridden (:func:`with_tau`), adopted with the public
:meth:`QLearner.set_graph`, which keeps Q, the bias and the command counts unchanged when
the admissible sets are the same. Nothing here reaches into the learner's update.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.supervisor.graph import SMDPGraph


def with_tau(graph: SMDPGraph, taus: Mapping[tuple[int, int], float]) -> SMDPGraph:
    """The graph with ``tau[s, a]`` replaced for each ``(s, a)`` in ``taus``.

    Raises:
        ValueError: naming the transition that is not admissible or whose time is not a
            finite number > 0.
    """
    tau = np.array(graph.tau, dtype=float)
    for (s, a), t in taus.items():
        if not (0 <= s < graph.n_states and 0 <= a < graph.n_states and graph.admissible[s, a]):
            raise ValueError(f"with_tau: transition ({s}, {a}) is not admissible")
        if not (isinstance(t, int | float | np.floating) and math.isfinite(t) and t > 0):
            raise ValueError(f"with_tau: tau of {graph.names[s]} -> {graph.names[a]} = {t!r}: "
                             "must be a finite number of seconds > 0")
        tau[s, a] = float(t)
    return SMDPGraph(graph.names, graph.admissible, tau, graph.length, graph.start, graph.goal)


def timed_update(learner: QLearner, s: int, a: int, tau: float, *,
                 commanded: bool = False) -> UpdateRecord | None:
    """``learner.update(s, a)`` for a transition that took ``tau`` seconds.

    The learner's graph is overridden for this one update and restored afterwards, so the
    task reward ``-c tau``, the discount ``gamma ** tau`` and the bounds of the update are
    those of the time the leg really took (docs/model.md §3: "tau = elapsed time").
    """
    graph = learner.graph
    if float(graph.tau[s, a]) == float(tau):
        return learner.update(s, a, commanded=commanded)
    learner.set_graph(with_tau(graph, {(s, a): tau}))
    try:
        return learner.update(s, a, commanded=commanded)
    finally:
        learner.set_graph(graph)
