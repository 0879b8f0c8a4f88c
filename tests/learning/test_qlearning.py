"""SMDP Q-learning over the graph (docs/model.md §2) and the learner's policy queries."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import optimal_actions

graphs = st.builds(random_graph, st.integers(4, 12), st.integers(0, 2**32 - 1))


def tiny() -> SMDPGraph:
    """0 -> 1 (2 s), 0 -> 2 (1 s), 1 -> 2 (1 s), 1 -> 0 (1 s); the goal is 2."""
    edges = {(0, 1): 2.0, (0, 2): 1.0, (1, 2): 1.0, (1, 0): 1.0}
    return SMDPGraph.from_edges(["a", "b", "c"], edges, start=0, goal=2)


def run(learner: QLearner, episodes: int, random_starts: bool = False) -> None:
    for _ in range(episodes):
        s = learner.random_start() if random_starts else learner.graph.start
        for _ in range(learner.settings.decisions_limit(learner.graph.n_states)):
            if s == learner.graph.goal:
                break
            a = learner.choose(s)
            learner.update(s, a)
            s = a
        learner.end_episode()


def is_optimal(graph: SMDPGraph, route: list[int]) -> bool:
    best = optimal_actions(graph, graph.goal)
    return route[-1] == graph.goal and all(
        v in best[u] for u, v in zip(route, route[1:], strict=False))


def test_update_follows_the_formula_by_hand() -> None:
    learner = QLearner(tiny(), LearnSettings(alpha=0.5, q_init=0.0, max_detour=math.inf))
    # into the goal: r_T = 100 * 0.95**1 on arrival, max Q(goal) = 0, upper bound r_u <= 0
    rec = learner.update(0, 2)
    assert math.isclose(rec.r_task, 95.0) and rec.upper == 0.0
    assert math.isclose(learner.q[0, 2], 47.5)
    learner.update(1, 2)
    learner.q[1, 1] = 1000.0  # not admissible: never part of max Q(1, .)
    rec = learner.update(0, 1)
    g = 0.95**2
    # no user: raw r_u = 0 lies inside [lower, (1 - g) * 0] and is left alone; the lower
    # bound is the tighter of -V(s) = -47.5 and -keep * (r_T + g V(s')) (docs/model.md §4.2)
    assert rec.r_user == 0.0 and math.isclose(rec.lower, -0.999 * g * 47.5)
    assert math.isclose(rec.td_error, g * 47.5)
    assert math.isclose(learner.q[0, 1], 0.5 * g * 47.5)


def test_step_discounting_uses_one_step_per_decision() -> None:
    learner = QLearner(tiny(), LearnSettings(alpha=1.0, q_init=0.0, discount="step"))
    learner.update(0, 2)
    assert math.isclose(learner.q[0, 2], 95.0)  # 0.95 ** 1 whatever the run time
    learner.update(1, 2)
    learner.update(0, 1)
    assert math.isclose(learner.q[0, 1], 0.95 * 95.0)


def test_time_cost_is_charged_per_second() -> None:
    learner = QLearner(tiny(), LearnSettings(time_cost=2.0, discount_goal_reward=False))
    assert math.isclose(learner.update(0, 1).r_task, -4.0)
    assert math.isclose(learner.update(1, 2).r_task, 100.0 - 2.0)


def test_inadmissible_transitions_are_refused() -> None:
    with pytest.raises(ValueError, match="go to c is not admissible from c"):
        QLearner(tiny()).update(2, 2)


@pytest.mark.parametrize("mode", ["guidance", "training", "full"])
def test_modes_decide_what_a_commanded_transition_teaches(mode: str) -> None:
    learner = QLearner(tiny(), LearnSettings(mode=mode, q_init=0.0, kappa=1.0,
                                             user_reward="linear"))
    learner.update(1, 2)
    rec = learner.update(0, 2, commanded=True)
    if mode == "guidance":
        assert rec is None and learner.q[0, 2] == 0.0
    else:
        assert rec is not None and learner.q[0, 2] > 0.0
    assert learner.n_commands == (1 if mode == "full" else 0)
    if mode == "full":
        assert rec.r_user_raw == 1.0  # kappa * (n - 1) with n = 2
        assert learner.command_log == [(0, 0, 2)]


def test_greedy_route_stops_on_a_revisit_and_loop_free_sees_it() -> None:
    learner = QLearner(tiny(), LearnSettings(q_init=0.0))
    learner.q[0, 1], learner.q[1, 0], learner.q[1, 2], learner.q[0, 2] = 10.0, 10.0, 1.0, 1.0
    assert learner.greedy_route(0) == [0, 1, 0]
    assert not learner.loop_free()
    learner.q[1, 2] = 20.0
    assert learner.greedy_route(0) == [0, 1, 2] and learner.loop_free()
    assert learner.greedy_policy() == {0: 1, 1: 2}


def test_exploration_only_picks_admissible_actions_and_breaks_ties_at_random() -> None:
    graph = random_graph(8, 3, extra_edges=0.6)
    s = int(np.argmax(graph.admissible.sum(axis=1)))
    greedy = QLearner(graph, LearnSettings(epsilon=0.0, epsilon_min=0.0), seed=1)
    greedy.q[s, graph.actions(s)] = 50.0
    picks = {greedy.choose(s) for _ in range(300)}
    assert picks == set(graph.actions(s).tolist())  # all tie
    greedy.q[s, graph.actions(s)[-1]] += 1.0
    assert {greedy.choose(s) for _ in range(50)} == {int(graph.actions(s)[-1])}
    soft = QLearner(graph, LearnSettings(exploration="boltzmann", temperature=0.5), seed=2)
    soft.q[s, graph.actions(s)[0]] += 2.0
    draws = [soft.choose(s) for _ in range(400)]
    assert set(draws) <= set(graph.actions(s).tolist())
    assert max(set(draws), key=draws.count) == int(graph.actions(s)[0])


@settings(max_examples=20, deadline=None)
@given(graph=graphs, seed=st.integers(0, 1000))
def test_without_a_user_learning_finds_the_fastest_route(graph: SMDPGraph, seed: int) -> None:
    learner = QLearner(graph, LearnSettings(), seed)
    run(learner, 300)
    assert is_optimal(graph, learner.greedy_route(graph.start))


@settings(max_examples=15, deadline=None)
@given(graph=graphs, seed=st.integers(0, 1000))
def test_without_a_user_the_policy_is_loop_free_from_everywhere(graph, seed) -> None:
    learner = QLearner(graph, LearnSettings(), seed)
    run(learner, 300, random_starts=True)
    assert learner.loop_free()


def test_the_same_seed_learns_the_same_values() -> None:
    graph = random_graph(10, 5)
    a, b = QLearner(graph, seed=9), QLearner(graph, seed=9)
    run(a, 40, random_starts=True)
    run(b, 40, random_starts=True)
    assert np.array_equal(a.q, b.q) and a.episodes == b.episodes == 40


def test_set_graph_keeps_what_is_still_admissible() -> None:
    graph = tiny()
    learner = QLearner(graph, LearnSettings(q_init=0.5))
    learner.q[0, 1], learner.q[0, 2] = 7.0, 9.0
    learner.record_command(0, 1)
    learner.record_command(0, 1)
    closed = graph.admissible.copy()
    closed[0, 1] = False  # a zone closes the controller a -> b
    learner.set_graph(SMDPGraph(graph.names, closed, graph.tau, graph.length, 0, 2))
    assert learner.q[0, 2] == 9.0 and learner.q[0, 1] == 0.0
    assert learner.bias[0].sum() == 0.0 and learner.counts[0, 1] == 0
    learner.set_graph(graph)  # it opens again: a fresh, optimistic start, kept below V(b)
    assert learner.q[0, 1] == 50.0 * (1.0 - learner.settings.margin) and learner.q[0, 2] == 9.0
    with pytest.raises(ValueError, match="same via points"):
        learner.set_graph(SMDPGraph.from_edges(["x", "y", "z"], {(0, 2): 1.0}, 0, 2))


class Hooked(QLearner):
    """Hooks ``_learn`` without changing it: ``update`` then takes the step-by-step route
    (``_check``, ``user_reward``, ``kernels.learn``) instead of ``kernels.update_one``."""

    def _learn(self, s, a, raw, commanded, extra=0.0):  # type: ignore[no-untyped-def]
        return super()._learn(s, a, raw, commanded, extra)


@given(graphs, st.integers(0, 2**32 - 1), st.sampled_from(["full", "training", "guidance"]),
       st.booleans(), st.sampled_from(["linear", "normalised", "share"]))
@settings(max_examples=40, deadline=None)
def test_the_one_call_update_equals_the_step_by_step_one(graph, seed, mode, bounds,
                                                         user_reward) -> None:
    """``QLearner.update`` (one compiled call) returns the same records, Q, bias and errors
    as the step-by-step route, for autonomous and commanded transitions, valid or not."""
    lset = LearnSettings(mode=mode, bounds=bounds, user_reward=user_reward, kappa=0.7)
    fast, slow = QLearner(graph, lset, seed), Hooked(graph, lset, seed)
    rng, n = np.random.default_rng(seed), graph.n_states
    for _ in range(60):
        s, a = (int(x) for x in rng.integers(-1, n + 1, size=2))
        commanded = bool(rng.random() < 0.3)
        if not (0 <= s < n and 0 <= a < n and graph.admissible[s, a]) and rng.random() < 0.8:
            s = int(rng.integers(n))  # mostly admissible transitions
            a = int(rng.choice(np.flatnonzero(graph.admissible[s]))) \
                if graph.admissible[s].any() else a
        try:
            want = slow.update(s, a, commanded=commanded)
        except ValueError as err:
            with pytest.raises(ValueError, match=str(err)):
                fast.update(s, a, commanded=commanded)
            continue
        assert fast.update(s, a, commanded=commanded) == want
        np.testing.assert_array_equal(fast.q, slow.q)
        np.testing.assert_array_equal(fast.bias, slow.bias)


@given(graphs, st.integers(0, 2**32 - 1), st.sampled_from(["full", "training"]))
@settings(max_examples=30, deadline=None)
def test_an_update_without_its_record_learns_the_same(graph, seed, mode) -> None:
    """``update(record=False)`` skips only the record: the same Q, bias and counts, bit for
    bit, as the update that returns it, commanded transitions included."""
    lset = LearnSettings(mode=mode)
    with_record, quiet = QLearner(graph, lset, seed), QLearner(graph, lset, seed)
    rng = np.random.default_rng(seed)
    pairs = np.argwhere(graph.admissible)
    for _ in range(60):
        s, a = (int(x) for x in pairs[rng.integers(len(pairs))])
        commanded = bool(rng.random() < 0.2)
        assert with_record.update(s, a, commanded=commanded) is not None
        assert quiet.update(s, a, commanded=commanded, record=False) is None
        np.testing.assert_array_equal(quiet.q, with_record.q)
    np.testing.assert_array_equal(quiet.bias, with_record.bias)
    np.testing.assert_array_equal(quiet.counts, with_record.counts)


def test_new_settings_reach_the_compiled_update() -> None:
    """Setting ``learner.settings`` changes what the next update does (the pack is rebuilt):
    the learner then updates as one made with those settings."""
    changed = LearnSettings(alpha=1.0, user_reward="linear", kappa=0.5)
    learner, fresh = QLearner(tiny()), QLearner(tiny(), changed)
    learner.settings = changed
    for learning in (learner, fresh):
        learning.record_command(0, 1)
    for s, a in ((1, 2), (0, 1), (0, 2), (1, 0)):
        assert learner.update(s, a) == fresh.update(s, a)
    np.testing.assert_array_equal(learner.q, fresh.q)


def test_the_update_takes_integers_and_arrays_of_its_shape_only() -> None:
    """A transition of non-integers raises TypeError (never a truncated 1.5); Q, the bias
    and the counts take any array of the graph's shape, converted to what the compiled
    update reads, and refuse another shape naming it."""
    learner = QLearner(tiny())
    assert learner.update(np.int64(0), np.uint8(1)).state == 0
    for s, a in ((1.5, 2), (1, "2"), (None, 2)):
        with pytest.raises(TypeError):
            learner.update(s, a)
    learner.bias = [[0, 1, 0], [0, 0, 0], [0, 0, 0]]
    learner.counts = np.ones((3, 3), dtype=np.int8)
    assert learner.bias.dtype == np.float64 and learner.counts.dtype == np.int64
    assert learner.update(0, 1).r_user_raw == learner.user_reward(0, 1)
    with pytest.raises(ValueError, match=r"QLearner.counts must have shape \(3, 3\)"):
        learner.counts = np.zeros((2, 2), dtype=np.int64)
    with pytest.raises(ValueError, match=r"QLearner.q must have shape"):
        learner.q = np.zeros(9)
