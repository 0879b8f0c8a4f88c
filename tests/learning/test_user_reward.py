"""Bias, f and the loop bounds of the user reward (docs/model.md §4)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph
from varauto.learning.user_reward import bounded_user_reward, raw_user_reward

graphs = st.builds(random_graph, st.integers(4, 12), st.integers(0, 2**32 - 1))


@settings(max_examples=40, deadline=None)
@given(graph=graphs, picks=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 10**6)),
                                    max_size=60))
def test_biases_of_a_state_sum_to_zero_and_follow_the_closed_form(graph, picks) -> None:
    learner = QLearner(graph)
    commanding = [s for s in range(graph.n_states) if len(graph.actions(s))]
    for i, j in picks:
        s = commanding[i % len(commanding)]
        acts = graph.actions(s)
        learner.record_command(s, int(acts[j % len(acts)]))
    assert np.all(learner.bias.sum(axis=1) == 0)
    n = graph.admissible.sum(axis=1, keepdims=True)
    closed = n * learner.counts - learner.counts.sum(axis=1, keepdims=True)
    assert np.array_equal(np.where(graph.admissible, learner.bias, 0), np.where(
        graph.admissible, closed, 0))
    assert learner.n_commands == len(picks)


def test_linear_and_normalised_f() -> None:
    lin = LearnSettings(kappa=2.0, user_reward="linear")
    norm = LearnSettings(kappa=2.0, user_reward="normalised")
    assert raw_user_reward(6.0, 4, 3, lin) == 12.0
    # always the same action: bias = (n-1) N, the normalised reward is kappa
    assert raw_user_reward(9.0, 4, 3, norm) == 2.0
    assert raw_user_reward(-3.0, 4, 3, norm) == -2.0 / 3.0
    assert raw_user_reward(0.0, 4, 0, norm) == 0.0


def _clip(raw, q_sa=50.0, v_s=60.0, r_task=0.0, g=0.9, terminal=False, v_next=0.0,
          task_time=None, **kw):
    """The paper's bounds (``max_detour = inf``) unless ``max_detour`` is given."""
    lset = LearnSettings(**{"max_detour": math.inf, **kw})
    r_u, lo, hi = bounded_user_reward(raw, q_sa, v_s, r_task, g, terminal, lset, v_next,
                                      task_time)
    return float(r_u), float(lo), float(hi)


def test_bounds_follow_the_formula_and_keep_a_relative_margin_inside() -> None:
    # -max_b Q(s,b) - r_T = -60 ; (1 - g) Q(s,a) - r_T = 5 ; margin 0.001 of each
    assert np.allclose(_clip(1.0), (1.0, -60.0, 5.0))
    assert math.isclose(_clip(1000.0)[0], 0.1 * (50.0 - 0.05))
    assert math.isclose(_clip(-1000.0)[0], -60.0 + 0.06)
    assert math.isclose(_clip(1000.0, margin=0.0)[0], 5.0)


def test_a_penalty_leaves_a_positive_target_positive() -> None:
    # worth without the user r_T + g V(s') = 54: at most keep = 0.999 of it is taken away
    r_u, lo, _ = _clip(-1000.0, v_next=60.0)
    assert math.isclose(lo, -0.999 * 54.0) and math.isclose(r_u, lo)
    assert 0.0 < r_u + 0.9 * 60.0 < 0.06
    assert _clip(-1000.0, v_next=60.0, bounds=False)[0] == -1000.0


def test_into_the_goal_a_command_can_lower_the_reward_but_never_raise_it() -> None:
    # docs/model.md §4.2: upper bound r_u <= 0 into the goal (the first version had none, and
    # one command into the goal added (n - 1) kappa R_goal to every later update)
    r_u, lo, hi = _clip(1000.0, q_sa=0.0, v_s=0.0, r_task=100.0, terminal=True)
    assert (r_u, hi) == (0.0, 0.0)
    assert _clip(1000.0, q_sa=0.0, v_s=0.0, r_task=100.0, terminal=True, bounds=False)[0] == 1000.0
    assert math.isclose(_clip(-1000.0, q_sa=0.0, v_s=0.0, r_task=100.0, terminal=True)[0], -99.9)


def test_without_a_user_the_clip_changes_nothing() -> None:
    for q_sa, v_s in ((0.0, 0.0), (50.0, 60.0), (3.0, 3.0)):
        assert _clip(0.0, q_sa=q_sa, v_s=v_s, v_next=v_s)[0] == 0.0


def test_when_the_interval_is_empty_the_upper_bound_wins() -> None:
    # Q(s,a) = -100 (a penalised action): upper 0.1 * -100.1 lies below the lower -4.995
    assert math.isclose(_clip(7.0, q_sa=-100.0, v_s=5.0)[0], 0.1 * -100.1)


def test_the_ablation_switch_turns_the_clip_off() -> None:
    assert _clip(1000.0, bounds=False)[0] == 1000.0
    assert _clip(-1000.0, bounds=False)[0] == -1000.0


def test_bounds_work_elementwise_on_arrays() -> None:
    raw = np.array([1000.0, 1.0, -1000.0])
    r_u, _, _ = bounded_user_reward(raw, 50.0, 60.0, 0.0, 0.9, np.array([True, False, False]),
                                    LearnSettings(max_detour=math.inf))
    assert np.allclose(r_u, [0.0, 1.0, -59.94])


def test_share_f_is_the_centred_share_of_the_commands_scaled_to_r_goal() -> None:
    share = LearnSettings(kappa=0.5, user_reward="share")
    # n = 4, 3 commands in s, 2 of them a: bias = 4 * 2 - 3 = 5, share = 2/3
    assert math.isclose(raw_user_reward(5.0, 4, 3, share), 0.5 * 100.0 * (4 * 2 / 3 - 1))
    assert math.isclose(raw_user_reward(-1.0, 3, 1, share), -50.0)  # one command elsewhere
    assert raw_user_reward(0.0, 4, 0, share) == 0.0
