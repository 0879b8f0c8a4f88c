"""The order invariant holds after EVERY update, whatever the user commands (docs/model.md §4.3).

Random graphs, random command streams (loop, random and adversary users, and random
``q_init``/``alpha``/``user_reward``/``max_detour``), checked after each single update: no positive
``Q(p,s)`` above ``keep * V(s)``, no value above the goal reward (docs/model.md §4.2, the
bound into the goal), a positive ``V(start)`` never returns to 0, and whenever
``V(start) > 0`` the greedy route from the start reaches the goal without a revisit. The
batch learner, fed the same transitions and biases, stays bit-equal to the single one.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands.episodes import train
from varauto.commands.users import parse_user
from varauto.learning.batch import BatchQLearner
from varauto.learning.invariant import enforce_order, keep_factor, values, violations
from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph, with_two_way
from varauto.supervisor.graph import SMDPGraph


class Checked(QLearner):
    """A learner that checks the invariant, and a batch twin, after each of its updates."""

    def __init__(self, graph: SMDPGraph, s: LearnSettings, seed: int):
        super().__init__(graph, s, seed)
        self.twin = BatchQLearner(graph, s, seed=seed, agents=2)
        self.checked = 0
        self.start_positive = self.value(graph.start) > 0.0

    def _learn(self, s: int, a: int, raw: float, commanded: bool,
               extra: float = 0.0) -> UpdateRecord:
        self.twin.bias[:] = self.bias
        self.twin.n_commands[:] = self.counts.sum(axis=1)
        record = super()._learn(s, a, raw, commanded, extra)
        self.twin.update(np.array([s, s]), np.array([a, a]))
        assert np.array_equal(self.twin.q[0], self.q) and np.array_equal(self.twin.q[1], self.q)
        assert not violations(self.q, self.tables, keep_factor(self.settings)).any()
        assert self.q.max() <= self.settings.r_goal, "a value above the goal reward"
        start = self.graph.start
        if self.start_positive:
            assert self.value(start) > 0.0, "V(start) fell back to 0"
        self.start_positive = self.value(start) > 0.0
        if self.start_positive:
            route = self.greedy_route(start)
            assert route[-1] == self.graph.goal and len(set(route)) == len(route), route
        self.checked += 1
        return record


def two_way(graph: SMDPGraph, pick: int) -> tuple[SMDPGraph, str, str]:
    others = [s for s in range(graph.n_states) if s != graph.goal]
    a = others[pick % len(others)]
    b = others[(others.index(a) + 1 + pick % (len(others) - 1)) % len(others)]
    return with_two_way(graph, a, b), graph.names[a], graph.names[b]


streams = st.lists(st.tuples(st.sampled_from(["loop", "random", "adversary", "none"]),
                             st.integers(1, 6), st.floats(0.2, 1.0)), min_size=1, max_size=5)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(3, 12), graph_seed=st.integers(0, 2**32 - 1), pick=st.integers(0, 10**6),
       stream=streams, q_init=st.sampled_from([0.0, 1.0]), alpha=st.sampled_from([0.5, 1.0]),
       f=st.sampled_from(["linear", "normalised", "share"]),
       kappa=st.sampled_from([1.0, 5.0, 100.0]),
       max_detour=st.one_of(st.just(math.inf), st.just(1.0), st.floats(1.0, 10.0)))
def test_the_invariant_holds_after_every_update(n, graph_seed, pick, stream, q_init, alpha, f,
                                                kappa, max_detour) -> None:
    graph, a, b = two_way(random_graph(n, graph_seed), pick)
    s = LearnSettings(q_init=q_init, alpha=alpha, user_reward=f, kappa=kappa,
                      max_detour=max_detour)
    learner = Checked(graph, s, seed=pick)
    for kind, episodes, p in stream:
        spec = {"loop": f"loop:{a},{b}:50@0", "none": "random:0"}.get(kind, f"{kind}:{p}")
        train(learner, episodes, [parse_user(spec, graph, pick)], starts="random")
    assert learner.checked > 0


@settings(max_examples=40, deadline=None)
@given(n=st.integers(2, 10), graph_seed=st.integers(0, 2**32 - 1),
       q=st.lists(st.floats(-50.0, 100.0), min_size=100, max_size=100))
def test_enforce_order_is_the_largest_q_below_with_the_invariant(n, graph_seed, q) -> None:
    graph = random_graph(n, graph_seed)
    learner = QLearner(graph, LearnSettings(q_init=0.0))
    t, keep = learner.tables, keep_factor(learner.settings)
    raw = np.where(t.admissible, np.resize(np.array(q), (n, n)), 0.0)
    clipped = raw.copy()
    enforce_order(clipped, t, keep)
    assert not violations(clipped, t, keep).any()
    assert np.all(clipped <= raw)
    assert np.array_equal(clipped[raw <= 0.0], raw[raw <= 0.0])  # never touched
    assert np.array_equal(clipped[:, graph.goal], raw[:, graph.goal])
    again = clipped.copy()
    assert enforce_order(again, t, keep) == 0 and np.array_equal(again, clipped)
    # maximal: raising any clipped entry back towards its old value breaks the invariant
    v = values(clipped, t)
    for p, s in np.argwhere(clipped < raw):
        assert clipped[p, s] == 0.0 or np.isclose(clipped[p, s], keep * v[s])


def test_the_ablation_keeps_no_invariant() -> None:
    graph, a, b = two_way(random_graph(6, 1), 3)
    learner = QLearner(graph, LearnSettings(bounds=False))
    train(learner, 30, [parse_user(f"loop:{a},{b}:100@0", graph, 0)])
    assert violations(learner.q, learner.tables, keep_factor(learner.settings)).any()
