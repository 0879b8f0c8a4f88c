"""A leg is credited with the time it really took (docs/model.md §3): the tau seam."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph
from varauto.learning.timing import timed_update, with_tau


@settings(max_examples=40, deadline=None)
@given(n=st.integers(4, 10), seed=st.integers(0, 2**32 - 1), tau=st.floats(0.1, 60.0),
       commanded=st.booleans(), warm=st.integers(0, 30))
def test_a_timed_update_is_the_update_of_a_graph_whose_leg_took_that_long(
        n: int, seed: int, tau: float, commanded: bool, warm: int) -> None:
    graph = random_graph(n, seed)
    settings_ = LearnSettings(time_cost=0.1)
    learner = QLearner(graph, settings_, seed=seed)
    rng = np.random.default_rng(seed)
    pairs = np.argwhere(graph.admissible)
    for _ in range(warm):
        s, a = pairs[rng.integers(len(pairs))]
        learner.update(int(s), int(a), commanded=bool(rng.random() < 0.3))
    s, a = (int(v) for v in pairs[rng.integers(len(pairs))])
    twin = QLearner(with_tau(graph, {(s, a): tau}), settings_, seed=seed)
    twin.q, twin.bias, twin.counts = learner.q.copy(), learner.bias.copy(), learner.counts.copy()
    rec = timed_update(learner, s, a, tau, commanded=commanded)
    expected = twin.update(s, a, commanded=commanded)
    assert rec is not None and expected is not None
    assert rec.q_after == expected.q_after and rec.tau == tau
    assert np.array_equal(learner.q, twin.q) and np.array_equal(learner.bias, twin.bias)
    assert learner.graph is graph  # the planned times are back for the next update


def test_a_slower_leg_is_worth_less_than_the_planned_one() -> None:
    graph = random_graph(6, 4)
    s, a = (int(v) for v in np.argwhere(graph.admissible)[0])
    planned, slow = QLearner(graph, seed=1), QLearner(graph, seed=1)
    for learner in (planned, slow):
        learner.q[:] = np.where(graph.admissible, 50.0, 0.0)
    planned.update(s, a)
    timed_update(slow, s, a, float(graph.tau[s, a]) * 3.0)
    assert slow.q[s, a] < planned.q[s, a]


def test_with_tau_names_the_bad_transition() -> None:
    graph = random_graph(5, 2)
    s, a = (int(v) for v in np.argwhere(~graph.admissible & ~np.eye(5, dtype=bool))[0])
    with pytest.raises(ValueError, match="not admissible"):
        with_tau(graph, {(s, a): 1.0})
    s, a = (int(v) for v in np.argwhere(graph.admissible)[0])
    for bad in (0.0, -1.0, float("inf"), float("nan")):
        with pytest.raises(ValueError, match=f"{graph.names[s]} -> {graph.names[a]}"):
            with_tau(graph, {(s, a): bad})
    old = float(graph.tau[s, a])
    assert with_tau(graph, {(s, a): old + 7.5}).tau[s, a] == old + 7.5
    assert graph.tau[s, a] == old  # the original graph is not changed
