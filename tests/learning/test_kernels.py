"""The compiled kernels are bit-equal to the numpy formulas they speed up.

The reference here is the numpy composition the learners ran before the kernels:
``raw_user_reward``, ``bounded_user_reward``, ``smdp_update`` and the order invariant
(``invariant.enforce_order`` / ``restore_after_update``), on random graphs, Q tables, biases
and transitions (hypothesis).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.learning import invariant, kernels
from varauto.learning.batch import BatchQLearner
from varauto.learning.qlearning import QLearner, smdp_update
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph, with_two_way
from varauto.learning.tables import TransitionTables
from varauto.learning.user_reward import bounded_user_reward, budget_factor, raw_user_reward

SETTINGS = st.builds(
    LearnSettings,
    margin=st.sampled_from([0.0, 0.001, 0.1]),
    bounds=st.booleans(),
    user_reward=st.sampled_from(["linear", "normalised", "share"]),
    alpha=st.sampled_from([0.1, 0.5, 1.0]),
    mode=st.sampled_from(["full", "training"]),
    max_detour=st.sampled_from([1.0, 1.5, 2.0, 5.0, math.inf]),
)


def numpy_batch_update(q, bias, n_commands, s, a, t: TransitionTables, lset: LearnSettings):
    """``BatchQLearner.update`` as it was written with the numpy functions."""
    ar = np.arange(len(q))
    terminal = a == t.goal
    q_s = np.where(t.admissible[s], q[ar, s], -np.inf)
    q_next = np.where(t.admissible[a], q[ar, a], -np.inf).max(axis=1)
    v_next = np.where(terminal | (t.n_actions[a] == 0), 0.0, q_next)
    q_sa, r_task, g = q[ar, s, a], t.task_reward[s, a], t.discount[s, a]
    raw = raw_user_reward(bias[ar, s, a], t.n_actions[s], n_commands[ar, s], lset)
    r_u, _, _ = bounded_user_reward(raw, q_sa, q_s.max(axis=1), r_task, g, terminal, lset,
                                    v_next, t.task_time)
    q_new, td = smdp_update(q_sa, r_task + r_u, g, v_next, lset.alpha)
    q[ar, s, a] = q_new
    invariant.restore_after_update(q, t, s, a, lset)
    return td


@st.composite
def cases(draw):
    n = draw(st.integers(3, 9))
    graph = random_graph(n, draw(st.integers(0, 10_000)), extra_edges=draw(st.floats(0, 0.6)))
    lset = draw(SETTINGS)
    rng = np.random.default_rng(draw(st.integers(0, 10_000)))
    return graph, lset, rng


@given(cases())
@settings(max_examples=60, deadline=None)
def test_enforce_order_kernel_equals_numpy(case):
    graph, lset, rng = case
    t = TransitionTables.from_graph(graph, lset)
    q = np.where(t.admissible, rng.normal(50.0, 40.0, t.admissible.shape), 0.0)
    keep = invariant.keep_factor(lset)
    expected, got = q.copy(), q.copy()
    n_numpy = invariant.enforce_order(expected, t, keep)
    n_kernel = kernels.enforce_order(got, t.links, t.goal, keep)
    np.testing.assert_array_equal(got, expected)
    assert n_kernel == n_numpy


@given(cases(), st.integers(1, 6), st.integers(1, 30))
@settings(max_examples=40, deadline=None)
def test_batch_update_kernel_equals_the_numpy_update(case, agents, steps):
    graph, lset, rng = case
    t = TransitionTables.from_graph(graph, lset)
    q = np.repeat(np.where(t.admissible, lset.q_init_abs, 0.0)[None], agents, axis=0)
    if lset.bounds:
        for qi in q:
            invariant.enforce_order(qi, t, invariant.keep_factor(lset))
    bias = rng.integers(-3, 4, size=q.shape).astype(float)
    n_commands = rng.integers(0, 4, size=q.shape[:2]).astype(float)
    pairs = np.argwhere(t.admissible)
    pairs = pairs[pairs[:, 0] != t.goal]
    expected, got = q.copy(), q.copy()
    for _ in range(steps):
        pick = pairs[rng.integers(len(pairs), size=agents)]
        s, a = pick[:, 0].copy(), pick[:, 1].copy()
        td_numpy = numpy_batch_update(expected, bias, n_commands, s, a, t, lset)
        td_kernel = kernels.batch_update(
            got, bias, n_commands, s[:, None], a[:, None], t.links, t.n_actions, t.task_reward,
            t.discount, t.goal, lset.alpha, lset.margin, lset.bounds, lset.kappa, lset.r_goal,
            kernels.user_reward_mode(lset), budget_factor(lset, t.task_time))[:, 0]
        np.testing.assert_array_equal(td_kernel, td_numpy)
        np.testing.assert_array_equal(got, expected)


@given(cases(), st.integers(1, 40))
@settings(max_examples=30, deadline=None)
def test_one_learner_records_what_the_numpy_formulas_give(case, steps):
    graph, lset, rng = case
    learner = QLearner(graph, lset, seed=0)
    t = learner.tables
    pairs = np.argwhere(t.admissible)
    for _ in range(steps):
        s, a = (int(x) for x in pairs[rng.integers(len(pairs))])
        commanded = bool(rng.random() < 0.3)
        q = learner.q.copy()
        record = learner.update(s, a, commanded=commanded)
        if record is None:
            continue
        raw = record.r_user_raw
        if lset.mode == "full":
            expected_raw = raw_user_reward(learner.bias[s, a], t.n_actions[s],
                                           learner.counts[s].sum(), lset)
            assert raw == float(expected_raw)
        terminal = a == t.goal
        v_next = 0.0 if terminal else learner_value(q, t, a)
        r_u, lower, upper = bounded_user_reward(raw, q[s, a], learner_value(q, t, s),
                                                float(t.task_reward[s, a]),
                                                float(t.discount[s, a]), terminal, lset, v_next,
                                                t.task_time)
        q_new, td = smdp_update(q[s, a], float(t.task_reward[s, a]) + r_u,
                                float(t.discount[s, a]), v_next, lset.alpha)
        q[s, a] = q_new
        clipped = invariant.restore_after_update(q[None], t, np.array([s]), np.array([a]), lset)
        assert (record.r_user, record.lower, record.upper) == (r_u, lower, upper)
        assert (record.td_error, record.q_after, record.clipped) == (td, q_new, clipped[0])
        if commanded and lset.mode == "full" and math.isfinite(lset.max_detour):
            for b in t.actions[s]:  # the command's other actions (QLearner._learn_others)
                if b != a:
                    numpy_update(q, t, lset, s, int(b), raw_user_reward(
                        learner.bias[s, b], t.n_actions[s], learner.counts[s].sum(), lset))
        np.testing.assert_array_equal(learner.q, q)


def numpy_update(q, t: TransitionTables, lset: LearnSettings, s: int, a: int, raw) -> None:
    """One bounded update of ``s -> a`` with the numpy formulas, in place."""
    terminal = a == t.goal
    v_next = 0.0 if terminal else learner_value(q, t, a)
    r_u, _, _ = bounded_user_reward(raw, q[s, a], learner_value(q, t, s),
                                    float(t.task_reward[s, a]), float(t.discount[s, a]),
                                    terminal, lset, v_next, t.task_time)
    q[s, a] = smdp_update(q[s, a], float(t.task_reward[s, a]) + r_u, float(t.discount[s, a]),
                          v_next, lset.alpha)[0]
    invariant.restore_after_update(q[None], t, np.array([s]), np.array([a]), lset)


def learner_value(q, t: TransitionTables, s: int) -> float:
    acts = t.actions[s]
    return 0.0 if s == t.goal or len(acts) == 0 else float(q[s, acts].max())


def test_the_batch_keeps_the_invariant_and_learns_with_the_kernels():
    graph = random_graph(8, 3)
    batch = BatchQLearner(graph, agents=64, random_starts=True)
    batch.run(200)
    t, keep = batch.tables, invariant.keep_factor(batch.settings)
    assert not invariant.violations(batch.q, t, keep).any()
    assert batch.greedy_route_optimal().mean() > 0.5


@given(cases(), st.floats(0.0, 1.0), st.integers(1, 50))
@settings(max_examples=40, deadline=None)
def test_epsilon_greedy_choice_kernel_equals_numpy(case, epsilon, draws):
    from varauto.learning.policy import action_probabilities, sample_actions

    graph, lset, rng = case
    t = TransitionTables.from_graph(graph, lset)
    q = np.where(t.admissible, rng.integers(0, 4, t.admissible.shape) * 10.0, 0.0)  # ties
    for _ in range(draws):
        s = int(rng.integers(graph.n_states))
        if not t.n_actions[s]:
            continue
        u = rng.random(1)
        p = action_probabilities(q[s][None], t.admissible[s][None], epsilon, lset)
        expected = int(sample_actions(p, u)[0])
        assert kernels.choose_epsilon(q[s], t.actions[s], epsilon, u[0]) == expected


@given(st.floats(-50, 50), st.floats(-10, 110), st.floats(0, 110), st.floats(-5, 100),
       st.floats(0.5, 1.0), st.booleans(), st.floats(-10, 110), SETTINGS,
       st.sampled_from([0.0, 3.0, 27.9, 150.0, math.inf]))
@settings(max_examples=300, deadline=None)
def test_bounded_user_reward_kernel_equals_numpy(raw, q_sa, v_s, r_task, g, terminal, v_next,
                                                 lset, task_time):
    expected = bounded_user_reward(raw, q_sa, v_s, r_task, g, terminal, lset, v_next,
                                   task_time)
    got = kernels.bounded_user_reward(raw, q_sa, v_s, r_task, g, terminal, lset.margin,
                                      lset.bounds, v_next, budget_factor(lset, task_time))
    assert got == tuple(float(x) for x in expected)


@given(cases(), st.integers(1, 64))
@settings(max_examples=40, deadline=None)
def test_the_batch_choice_kernel_equals_numpy(case, agents):
    from varauto.learning.policy import action_probabilities, sample_actions

    graph, lset, rng = case
    t = TransitionTables.from_graph(graph, lset)
    q = np.where(t.admissible[None], rng.integers(0, 4, (agents, *t.admissible.shape)) * 10.0,
                 0.0)
    s = rng.choice(np.flatnonzero(t.n_actions > 0), size=agents)
    eps, u = rng.random(agents), rng.random(agents)
    p = action_probabilities(q[np.arange(agents), s], t.admissible[s], eps, lset)
    expected = sample_actions(p, u)
    np.testing.assert_array_equal(kernels.batch_choose(q, s, t.links, eps, u), expected)


@given(cases(), st.integers(1, 12), st.floats(-1.5, 1.5), st.floats(0.0, 1.0))
@settings(max_examples=150, deadline=None)
def test_the_local_restore_equals_the_whole_sweep(case, updates, scale, tie):
    """``kernels.restore_after_update`` clips locally (the affected states only); after
    any change of one entry of a Q that satisfied the invariant it gives the Q and count
    of ``invariant.restore_after_update``, which sweeps the whole graph."""
    graph, lset, rng = case
    lset = replace(lset, bounds=True)
    others = [v for v in range(graph.n_states) if v != graph.goal]
    for _ in range(2):  # two-way controllers: cycles whose values chase each other down
        x, y = (int(v) for v in rng.choice(others, size=2, replace=False))
        graph = with_two_way(graph, x, y)
    t = TransitionTables.from_graph(graph, lset)
    keep = invariant.keep_factor(lset)
    q = np.where(t.admissible, rng.normal(50.0, 40.0, t.admissible.shape), 0.0)
    invariant.enforce_order(q, t, keep)
    pairs = np.argwhere(t.admissible)
    for _ in range(updates):
        s, a = (int(x) for x in pairs[rng.integers(len(pairs))])
        # a new value up or down, or exactly another entry's (ties are common in Q)
        q[s, a] = q[s, a] * (1.0 + scale) if rng.random() > tie else q.flat[
            rng.integers(q.size)]
        expected = q.copy()
        n_numpy = invariant.restore_after_update(expected[None], t, np.array([s]),
                                                 np.array([a]), lset)
        n_kernel = kernels.restore_after_update(q, t.links, t.goal, s, a,
                                                keep)
        np.testing.assert_array_equal(q, expected)
        assert n_kernel == n_numpy[0]
