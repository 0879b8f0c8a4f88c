"""Guided exploration (learning/policy.py): a prior from the commands on exploration only.

Properties over random graphs and command streams: the guided distribution is a
distribution over the admissible actions; a state without commands is explored exactly as
without guidance; the prior leans towards the commanded action only on the exploratory
share and on ties; and guidance never touches Q except through the executed transitions'
ordinary bounded updates.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands.episodes import train
from varauto.commands.users import parse_user
from varauto.learning.policy import action_probabilities, command_prior
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph

rows = st.integers(2, 8).flatmap(lambda n: st.tuples(
    st.lists(st.floats(-50, 100), min_size=n, max_size=n),
    st.lists(st.booleans(), min_size=n, max_size=n).filter(any),
    st.lists(st.integers(0, 6), min_size=n, max_size=n),
    st.floats(0, 1),
    st.sampled_from(["epsilon", "boltzmann"]),
))


@given(row=rows)
@settings(deadline=None)
def test_guided_probabilities_are_a_distribution_over_the_admissible_actions(row) -> None:
    q, adm, counts, eps, rule = row
    q, adm = np.array([q]), np.array([adm])
    counts = np.where(adm, np.array([counts]), 0)
    p = action_probabilities(q, adm, eps, LearnSettings(exploration=rule), counts)
    assert np.all(p >= 0.0)
    assert np.all(p[~adm] == 0.0)
    assert np.isclose(p.sum(), 1.0)


@given(row=rows)
@settings(deadline=None)
def test_a_state_without_commands_is_explored_exactly_as_without_guidance(row) -> None:
    q, adm, _, eps, rule = row
    q, adm = np.array([q]), np.array([adm])
    settings_ = LearnSettings(exploration=rule)
    guided = action_probabilities(q, adm, eps, settings_, np.zeros_like(q))
    assert np.array_equal(guided, action_probabilities(q, adm, eps, settings_))


def test_the_prior_leans_on_exploration_and_ties_but_never_on_a_unique_greedy_action() -> None:
    adm = np.ones((1, 3), dtype=bool)
    counts = np.array([[0, 0, 2]])  # the user said "c" twice
    unique = action_probabilities(np.array([[5.0, 1.0, 1.0]]), adm, 0.3, LearnSettings(),
                                  counts)[0]
    assert np.isclose(unique[0], 0.7 + 0.3 * command_prior(counts)[0, 0] /
                      command_prior(counts)[0].sum())
    assert unique[2] > unique[1]
    tied = action_probabilities(np.array([[1.0, 1.0, 1.0]]), adm, 0.3, LearnSettings(),
                                counts)[0]
    assert np.isclose(tied[2], 16 / 18)  # priors 1/17, 1/17, 16/17 renormalised


def test_the_prior_is_advises_estimate_from_rights_and_wrongs() -> None:
    prior = command_prior(np.array([[3, 1, 0], [0, 0, 0]]))
    # Delta = 2 N(s,a) - N(s): 2, -2, -4 with C = 0.8 -> C^D / (C^D + (1 - C)^D)
    expected = [16 / 17, 1 / 17, 1 / 257]
    assert np.allclose(prior[0], expected)
    assert np.allclose(prior[1], 0.5)


class Recording(QLearner):
    """A learner that checks, before every choice, that Q has not changed since the update."""

    def update(self, s, a, *, commanded=False):
        record = super().update(s, a, commanded=commanded)
        self.after_update = self.q.copy()
        return record

    def choose(self, s):
        if hasattr(self, "after_update"):
            assert np.array_equal(self.q, self.after_update)
        return super().choose(s)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(4, 9), graph_seed=st.integers(0, 2**32 - 1), seed=st.integers(0, 10**6),
       kind=st.sampled_from(["oracle", "random", "adversary"]))
def test_guidance_changes_which_transitions_run_never_how_q_is_updated(
        n, graph_seed, seed, kind) -> None:
    graph = random_graph(n, graph_seed)
    on = Recording(graph, LearnSettings(guide_exploration=True), seed)
    train(on, 15, [parse_user(f"{kind}:0.5", graph, seed)], starts="random")
    assert on.n_commands > 0 or kind == "oracle"
    # Replaying the guided run's transitions through an unguided learner's update gives the
    # same Q: exploration picked them, the ordinary bounded update learned from them.
    replay = QLearner(graph, replace(on.settings, guide_exploration=False), seed)
    again = Recording(graph, on.settings, seed)
    log = train(again, 15, [parse_user(f"{kind}:0.5", graph, seed)], starts="random")
    for episode in log.episodes:
        for record in episode.updates:
            replay.update(record.state, record.action, commanded=record.commanded)
        replay.end_episode()
    assert np.array_equal(replay.q, again.q)
    assert np.array_equal(on.q, again.q)


def test_greedy_ties_follow_a_random_order_from_the_seed_never_the_index() -> None:
    graph = random_graph(8, 4, extra_edges=0.6)
    zero = replace(LearnSettings(), q_init=0.0)
    s = max(range(graph.n_states), key=lambda u: len(graph.actions(u)))
    acts = graph.actions(s)
    picks = {QLearner(graph, zero, seed).greedy(s) for seed in range(40)}
    assert len(acts) >= 3 and len(picks) >= 3  # all tied at 0: not always the lowest index
    assert picks <= set(int(a) for a in acts)
    a, b = QLearner(graph, zero, 7), QLearner(graph, zero, 7)
    assert [a.greedy(u) for u in range(8)] == [b.greedy(u) for u in range(8)]
    learner = QLearner(graph, zero, 3)
    top = int(acts[0])
    learner.q[s, top] = 0.5  # a value above the ties decides, whatever the order
    assert learner.greedy(s) == top


def test_the_tie_order_leaves_the_learners_own_draws_as_they_were() -> None:
    graph = random_graph(6, 1, extra_edges=0.5)
    learner = QLearner(graph, LearnSettings(), 11)
    fresh = np.random.default_rng(np.random.SeedSequence(11))
    assert learner.rng.random() == fresh.random()
    assert sorted(learner.tie_rank.tolist()) == list(range(graph.n_states))
