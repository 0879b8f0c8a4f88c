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
from varauto.experiments.speedup_runs import (
    Config,
    configurations,
    first_optimal,
    learning_run,
    loop_after_first_reach,
    loop_pair,
    stays_optimal_from,
)
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph
from varauto.smdp.world import make_world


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


def test_advise_with_every_label_hopelessly_wrong_falls_back_on_its_q_policy(graph):
    from varauto.experiments.compiled_policy import advise_row

    learner = AdviseLearner(graph, LearnSettings(q_init=0.0), seed=0,
                            advise=AdviseSettings(consistency=0.8))
    s = graph.start
    acts = graph.actions(s)
    learner.delta[s, acts] = -2000.0  # expit underflows to 0 for every action
    p = learner.combined(s)
    assert np.isfinite(p).all() and p[acts].sum() == pytest.approx(1.0)
    out = np.zeros(len(graph.names))
    advise_row(learner.q, learner.tables.admissible, learner.tables.links, s, learner.epsilon,
               learner.delta, math.log(0.8 / 0.2), out)
    np.testing.assert_array_equal(out, p)  # the compiled row is the same


def test_every_method_learns_the_task_with_an_oracle(graph):
    best = optimal_duration(graph)
    grid = configurations(BASE_SETTINGS)
    for method in ("training", "full", "shaping", "advise"):
        learner = grid[method][0].learner(graph, seed=0)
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


def test_loops_count_only_from_the_first_greedy_route_to_the_goal():
    loop = [True, True, False, True, False]
    reaches = [False, False, True, False, True]
    assert loop_after_first_reach(loop, reaches) == 1
    assert loop_after_first_reach(loop, [False] * 5) == 0


def test_grid_tunes_the_peers_and_the_autonomous_start_and_nothing_of_ours():
    grid = configurations(LearnSettings())
    assert {c.settings.q_init for c in grid["autonomous"]} == {0.0, 0.25, 1.0}
    for peer in ("shaping", "advise"):
        assert len(grid[peer]) == 9 and len({c.label for c in grid[peer]}) == 9
    for ours in ("training", "full", "full_alt", "full_zero", "unbounded"):
        assert len(grid[ours]) == 1
    assert grid["full"][0].settings == LearnSettings()
    assert grid["full_alt"][0].settings.guide_exploration != LearnSettings().guide_exploration
    assert grid["unbounded"][0].settings.bounds is False


@pytest.mark.parametrize("name", ["office", "loop", "mavhome-lab", "building"])
def test_the_loop_pair_is_two_way_and_starts_on_the_fastest_route(name):
    g = make_world(name).task()
    a, b = loop_pair(g)
    ia, ib = g.index(a), g.index(b)
    assert g.admissible[ia, ib] and g.admissible[ib, ia] and ib != g.goal


def test_a_run_reports_what_the_greedy_route_did_after_every_episode(graph):
    run = learning_run(Config("full", LearnSettings()), graph, "oracle:0.3", 0, 30, 10)
    assert len(run.optimal) == 40 and run.commands > 0
    assert run.episodes_to_optimal == first_optimal(run.optimal)
    assert run.episodes_to_stay_optimal == stays_optimal_from(run.optimal)
    assert run.episodes_to_optimal <= run.episodes_to_stay_optimal
    assert run.final_success and run.total_time > 0
    silent = learning_run(Config("autonomous", LearnSettings()), graph, None, 0, 5, 0)
    assert silent.commands == 0


def test_intervals_contain_their_estimate():
    values = [1, 2, 2, 3, 50, 4, 2]
    mean, lo, hi = mean_interval(values)
    assert lo <= mean <= hi and lo >= min(values)
    ratio, rlo, rhi = ratio_interval([10, 20, 30, 40], [2, 3, 4, 5])
    assert rlo <= ratio <= rhi and ratio == pytest.approx(25 / 3.5)
    lo, hi = wilson(np.array([0, 5, 10]), 10)
    assert np.all(lo >= 0) and np.all(hi <= 1) and lo[1] < 0.5 < hi[1]
    assert not math.isnan(float(hi[0]))


def test_the_full_speedup_run_covers_the_built_in_and_two_generated_maps():
    from varauto.experiments.generated_maps import generated_maps
    from varauto.experiments.speedup import MAPS, task_graphs

    names = list(task_graphs(quick=False))
    generated = set(generated_maps(0))
    assert names[:len(MAPS)] == list(MAPS)
    assert len(set(names) & generated) >= 2
    assert list(task_graphs(quick=True)) == ["office"]


def test_staying_optimal_counts_from_the_last_miss():
    assert stays_optimal_from([True, True, True]) == 1
    assert stays_optimal_from([False, True, False, True, True]) == 4
    assert stays_optimal_from([True, True, False]) == 4  # never stayed: cap + 1
    assert first_optimal([False, True, False, True, True]) == 2


def test_the_held_out_maps_are_ten_maps_from_seeds_no_study_uses():
    from varauto.experiments.generated_maps import HELD_OUT_SEEDS, held_out_maps
    from varauto.experiments.speedup import GENERATED_SEED, map_sources

    held = held_out_maps()
    assert len(held) == 10 and all(int(name.rsplit("-", 1)[1]) in HELD_OUT_SEEDS
                                   for name in held)
    assert min(HELD_OUT_SEEDS) > GENERATED_SEED + 2  # generated_maps(seed) uses seed, seed + 1
    plain, with_held = map_sources(False), map_sources(False, held_out=True)
    assert not set(plain) & set(held)
    assert list(with_held) == [*plain, *held]
