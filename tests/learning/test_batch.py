"""A batch of autonomous learners applies the learner's own update to many seeds at once."""

from __future__ import annotations

import numpy as np
import pytest

from varauto.learning.batch import BatchQLearner
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph, random_graph
from varauto.supervisor.plans import optimal_actions


@pytest.mark.parametrize("settings", [LearnSettings(), LearnSettings(alpha=0.3, q_init=0.0,
                                                                     discount="step")])
def test_batch_updates_equal_the_learners(settings: LearnSettings) -> None:
    graph = random_graph(9, 4, extra_edges=0.4)
    rng = np.random.default_rng(0)
    single = QLearner(graph, settings)
    batch = BatchQLearner(graph, settings, agents=3)
    for _ in range(400):
        s = int(rng.integers(graph.n_states))
        acts = graph.actions(s)
        if s == graph.goal or not len(acts):
            continue
        a = int(rng.choice(acts))
        single.update(s, a)
        batch.update(np.full(3, s), np.full(3, a))
    for i in range(3):
        assert np.allclose(batch.q[i], single.q, rtol=1e-12, atol=1e-12)


def test_a_batch_learns_the_fastest_route_and_checks_it_like_the_learner() -> None:
    graph = grid_graph(3, 4, seed=2)
    batch = BatchQLearner(graph, agents=64, seed=1, random_starts=True)
    batch.run(1200)
    ok = batch.greedy_route_optimal()
    assert ok.mean() >= 0.95
    best = optimal_actions(graph, graph.goal)
    for i in range(8):
        learner = QLearner(graph)
        learner.q = batch.q[i].copy()
        route = learner.greedy_route(graph.start)
        expect = route[-1] == graph.goal and all(
            v in best[u] for u, v in zip(route, route[1:], strict=False))
        assert ok[i] == expect


def test_a_batch_is_deterministic_for_its_seed_and_counts_episodes() -> None:
    graph = random_graph(7, 8)
    a, b = BatchQLearner(graph, agents=16, seed=5), BatchQLearner(graph, agents=16, seed=5)
    a.run(50)
    b.run(50)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.episodes, b.episodes)
    assert a.episodes.min() >= 1
    with pytest.raises(ValueError, match="agents"):
        BatchQLearner(graph, agents=0)
