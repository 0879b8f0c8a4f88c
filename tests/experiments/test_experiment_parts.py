"""The pieces the experiments are built from: baselines, joystick steering, statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from varauto.commands.episodes import run_episode
from varauto.commands.users import parse_user
from varauto.experiments.baselines import AdviseLearner, AdviseSettings, ShapingLearner
from varauto.experiments.common import (
    BASE_SETTINGS,
    converge,
    is_optimal,
    mean_interval,
    optimal_duration,
    ratio_interval,
    wilson,
)
from varauto.experiments.speedup import first_optimal, make_learner
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph


@pytest.fixture
def graph():
    return grid_graph(3, 4, seed=1)


def test_shaping_without_commands_is_plain_q_learning(graph):
    settings = LearnSettings(q_init=0.0, mode="training")
    plain, shaped = QLearner(graph, settings, seed=3), ShapingLearner(graph, settings, seed=3)
    for _ in range(30):
        run_episode(plain)
        run_episode(shaped)
    np.testing.assert_allclose(shaped.q, plain.q)


def test_shaping_potential_rewards_moving_into_advised_states(graph):
    learner = ShapingLearner(graph, LearnSettings(q_init=0.0), seed=0)
    s, a = graph.start, int(graph.actions(graph.start)[0])
    record = learner.update(s, a, commanded=True)
    assert learner.potential(a) > 0.0 and learner.potential(s) == 0.0
    assert learner.potential(graph.goal) == 0.0
    g = learner.tables.discount[s, a]
    alpha = learner.settings.alpha
    assert record.q_after == pytest.approx(alpha * (g * learner.potential(a) + record.r_user))
    assert learner.bias.sum() == 0.0  # the baseline keeps no user reward of its own


def test_advise_follows_consistent_labels_when_q_cannot_tell(graph):
    learner = AdviseLearner(graph, LearnSettings(q_init=0.0), seed=0,
                            advise=AdviseSettings(consistency=0.8))
    s = graph.start
    acts = graph.actions(s)
    told = int(acts[-1])
    learner.update(s, told, commanded=True)
    learner.q[s, acts] = 0.0  # Q indifferent: the labels decide
    assert learner.greedy(s) == told
    p = learner.feedback(s)
    c = 0.8
    assert p[told] == pytest.approx(c / (c + (1 - c)))
    assert p[int(acts[0])] == pytest.approx((1 - c) / ((1 - c) + c))
    assert learner.combined(s)[acts].sum() == pytest.approx(1.0)


def test_every_method_learns_the_task_with_an_oracle(graph):
    best = optimal_duration(graph)
    for method in ("training", "full", "shaping", "advise"):
        learner = make_learner(method, graph, BASE_SETTINGS, seed=0)
        user = parse_user("oracle:0.5", graph, seed=1)
        for _ in range(150):
            run_episode(learner, [user])
        assert is_optimal(learner, best), method


def test_converged_learner_is_optimal_and_loop_free(graph):
    learner = QLearner(graph, BASE_SETTINGS, seed=0)
    converge(learner)
    assert is_optimal(learner, optimal_duration(graph))
    assert learner.loop_free()


def test_first_optimal_counts_from_one_and_caps_never():
    assert first_optimal(np.array([False, True, False])) == 2
    assert first_optimal(np.zeros(5, dtype=bool)) == 6


def test_intervals_contain_their_estimate():
    values = [1, 2, 2, 3, 50, 4, 2]
    mean, lo, hi = mean_interval(values)
    assert lo <= mean <= hi and lo >= min(values)
    ratio, rlo, rhi = ratio_interval([10, 20, 30, 40], [2, 3, 4, 5])
    assert rlo <= ratio <= rhi and ratio == pytest.approx(25 / 3.5)
    lo, hi = wilson(np.array([0, 5, 10]), 10)
    assert np.all(lo >= 0) and np.all(hi <= 1) and lo[1] < 0.5 < hi[1]
    assert not math.isnan(float(hi[0]))
