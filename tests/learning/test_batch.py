"""A batch of autonomous learners applies the learner's own update to many seeds at once."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.learning import kernels
from varauto.learning.batch import BatchQLearner
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph, random_graph
from varauto.learning.user_reward import budget_factor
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
        learner.q, learner.tie_rank = batch.q[i].copy(), batch.tie_rank[i]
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


BATCH_SETTINGS = st.builds(
    LearnSettings,
    alpha=st.sampled_from([0.1, 0.5, 1.0]),
    margin=st.sampled_from([0.0, 0.001, 0.1]),
    bounds=st.booleans(),
    q_init=st.sampled_from([0.0, 1.0]),
    user_reward=st.sampled_from(["linear", "normalised", "share"]),
    max_decisions=st.sampled_from([None, 3]),
)


@given(st.integers(3, 10), st.integers(0, 10_000), BATCH_SETTINGS, st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_every_agent_of_a_batch_is_bit_equal_to_a_single_learner(n, graph_seed, lset, seed):
    """Agents fed the transitions of a single learner (and its bias) hold its Q, bit for bit."""
    graph = random_graph(n, graph_seed, extra_edges=0.5)
    rng = np.random.default_rng(seed)
    single, batch = QLearner(graph, lset, seed), BatchQLearner(graph, lset, agents=2)
    pairs = np.argwhere(graph.admissible)
    for _ in range(80):
        s, a = (int(x) for x in pairs[rng.integers(len(pairs))])
        if rng.random() < 0.2:
            single.record_command(s, a)
            batch.bias[:], batch.n_commands[:] = single.bias, single.counts.sum(axis=1)
        td = batch.update(np.array([s, s]), np.array([a, a]))
        record = single.update(s, a)
        assert td[0] == td[1] == record.td_error
        np.testing.assert_array_equal(batch.q[0], single.q)
        np.testing.assert_array_equal(batch.q[1], single.q)


def step_by_kernels(batch: BatchQLearner) -> None:
    """One decision of every agent, agent after agent per decision: the choice and the
    update as two compiled passes, the episode bookkeeping in numpy (``BatchQLearner.run``
    runs each agent's decisions at once)."""
    t, s, lset = batch.tables, batch.state, batch.settings
    eps = np.maximum(lset.epsilon_min, lset.epsilon * lset.epsilon_decay**batch.episodes)
    u = batch.rng.random(batch.agents)
    starts = batch._start(batch.agents)  # where each agent restarts if its episode ends
    a = kernels.batch_choose(batch.q, s, t.links, eps, u)
    batch.update(s, a)
    batch.decisions += 1
    done = (a == t.goal) | (batch.decisions >= lset.decisions_limit(batch.graph.n_states)) \
        | (t.n_actions[a] == 0)
    batch.episodes += done
    batch.decisions[done] = 0
    a[done] = starts[done]
    batch.state = a


@given(st.integers(3, 10), st.integers(0, 10_000), BATCH_SETTINGS, st.integers(0, 2**32 - 1),
       st.integers(1, 6), st.booleans())
@settings(max_examples=30, deadline=None)
def test_the_one_pass_step_equals_the_step_by_step_one(n, graph_seed, lset, seed, agents,
                                                       random_starts):
    graph = random_graph(n, graph_seed, extra_edges=0.5)
    if random_starts and not (graph.admissible.any(axis=1)).any():
        return
    fast = BatchQLearner(graph, lset, seed, agents, random_starts)
    slow = BatchQLearner(graph, lset, seed, agents, random_starts)
    for steps in (1, 7, 1, 16):  # one decision, and blocks of decisions run agent by agent
        fast.run(steps)
        for _ in range(steps):
            step_by_kernels(slow)
        np.testing.assert_array_equal(fast.q, slow.q)
        for name in ("state", "episodes", "decisions"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    assert fast.rng.bit_generator.state == slow.rng.bit_generator.state


def test_an_agent_of_a_batch_does_not_depend_on_the_others() -> None:
    """Each agent makes its decisions alone: an agent of a batch of 130 equals the same
    agent run in a batch of its own, given the same draws (tested through the kernel)."""
    graph = random_graph(9, 3, extra_edges=0.5)
    lset = LearnSettings(max_decisions=5)  # episodes that end in the goal and at the limit
    batch = BatchQLearner(graph, lset, seed=4, agents=130, random_starts=True)
    batch.run(3)
    u, starts = batch._draws(40)
    t, st = batch.tables, batch.settings
    epsilons = batch._epsilon(np.arange(int(batch.episodes.max()) + 41))
    alone = [(batch.q[i:i + 1].copy(), batch.state[i:i + 1].copy(),
              batch.episodes[i:i + 1].copy(), batch.decisions[i:i + 1].copy())
             for i in (0, 64, 129)]
    args = (t.links, t.n_actions, t.task_reward, t.discount, t.goal, st.alpha, st.margin,
            st.bounds, st.kappa, st.r_goal, kernels.user_reward_mode(st),
            budget_factor(st, t.task_time), epsilons)
    limit = st.decisions_limit(graph.n_states)
    kernels.batch_run(batch.q, batch.bias, batch.n_commands, batch.state, batch.episodes,
                      batch.decisions, *args, u, starts, -1, limit)
    for (q, state, episodes, decisions), i in zip(alone, (0, 64, 129), strict=True):
        kernels.batch_run(q, batch.bias[i:i + 1], batch.n_commands[i:i + 1], state, episodes,
                          decisions, *args, u[i:i + 1].copy(), starts[i:i + 1].copy(), -1,
                          limit)
        np.testing.assert_array_equal(q[0], batch.q[i])
        assert (state[0], episodes[0], decisions[0]) == (
            batch.state[i], batch.episodes[i], batch.decisions[i])
    assert batch.episodes.min() >= 1


def test_a_sequence_of_transitions_per_agent_equals_them_one_at_a_time() -> None:
    graph = random_graph(8, 6, extra_edges=0.5)
    rng = np.random.default_rng(3)
    pairs = np.argwhere(graph.admissible)
    picks = pairs[rng.integers(len(pairs), size=(70, 30))]  # 70 agents, 30 transitions
    many, one = BatchQLearner(graph, agents=70), BatchQLearner(graph, agents=70)
    td = many.update(picks[..., 0], picks[..., 1])
    for k in range(30):
        np.testing.assert_array_equal(one.update(picks[:, k, 0], picks[:, k, 1]), td[:, k])
    np.testing.assert_array_equal(many.q, one.q)
    with pytest.raises(ValueError, match=r"\(70,\) or \(70, k\)"):
        many.update(picks[:5, 0, 0], picks[:5, 0, 1])


def test_a_boltzmann_batch_learns_with_the_same_draws() -> None:
    """Boltzmann exploration runs the numpy policy per decision, from the same draws as the
    compiled epsilon-greedy run: one decision at a time or a block gives the same batch."""
    graph = grid_graph(3, 4, seed=2)
    lset = LearnSettings(exploration="boltzmann")
    block = BatchQLearner(graph, lset, seed=3, agents=32, random_starts=True)
    block.run(2000)
    stepped = BatchQLearner(graph, lset, seed=3, agents=32, random_starts=True)
    for _ in range(2000):
        stepped.step()
    np.testing.assert_array_equal(block.q, stepped.q)
    assert block.greedy_route_optimal().mean() >= 0.9
