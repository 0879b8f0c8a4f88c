"""What a command may cost: the budget of ``LearnSettings.max_detour`` (docs/model.md §4.4).

With a finite ``max_detour = m`` a command never raises a value, and a penalty scales the
worth of an action it speaks against down to at most ``rho = gamma ** ((m - 1) T_task)``
of it. At the fixed point a route the user commanded from the start is therefore kept iff
it takes less than ``m`` times the task's fastest time ``T_task``, wherever its detour lies,
and ignored otherwise; contradictory commands cancel. The paper's bounds (``m = inf``) keep
a detour whose extra time lies in the commanded legs, whatever it costs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.user_reward import bounded_user_reward, budget_factor
from varauto.supervisor.graph import SMDPGraph

T_OPT = 10.0
"""The fastest time of the test task: start -> a -> goal, 5 s each."""


def detour_graph(factor: float, near_goal: bool) -> SMDPGraph:
    """start -> a -> goal (10 s) and start -> b -> goal taking ``factor`` times as long, with
    the extra time in the first leg (``near_goal``: b lies next to the goal) or in the
    second (b lies next to the start); every controller runs both ways."""
    long = factor * T_OPT
    first, second = (long - 1.0, 1.0) if near_goal else (1.0, long - 1.0)
    one_way = {(0, 1): 5.0, (1, 3): 5.0, (0, 2): first, (2, 3): second}
    edges = {**one_way, **{(v, s): t for (s, v), t in one_way.items() if v != 3}}
    return SMDPGraph.from_edges(["start", "a", "b", "goal"], edges, start=0, goal=3)


def converged(learner: QLearner, sweeps: int = 3000) -> QLearner:
    """The learner's own update swept over every transition until Q stops changing."""
    pairs = [(s, int(a)) for s in range(learner.graph.n_states) if s != learner.graph.goal
             for a in learner.tables.actions[s]]
    for _ in range(sweeps):
        before = learner.q.copy()
        for s, a in pairs:
            learner.update(s, a, record=False)
        if np.max(np.abs(learner.q - before)) < 1e-12:
            return learner
    raise AssertionError("Q did not converge")


def kept(factor: float, near_goal: bool, max_detour: float, commands: tuple[int, ...] = (2,),
         q_init: float = 1.0) -> bool:
    """One command "go to b" (or ``commands``) at the start, then the fixed point: is b the
    greedy action of the start?"""
    learner = QLearner(detour_graph(factor, near_goal),
                       LearnSettings(max_detour=max_detour, q_init=q_init))
    for a in commands:
        learner.record_command(0, a)
    return converged(learner).greedy(0) == 2


@pytest.mark.parametrize("near_goal", [False, True])
@pytest.mark.parametrize("max_detour", [1.5, 2.0, 3.0])
def test_a_detour_is_kept_iff_it_costs_less_than_max_detour_times_the_fastest(
        near_goal: bool, max_detour: float) -> None:
    assert kept(0.95 * max_detour, near_goal, max_detour)
    assert not kept(1.05 * max_detour, near_goal, max_detour)
    assert kept(0.95 * max_detour, near_goal, max_detour, q_init=0.0)
    assert not kept(1.05 * max_detour, near_goal, max_detour, q_init=0.0)


def test_at_max_detour_1_a_command_buys_nothing() -> None:
    assert not kept(1.05, near_goal=False, max_detour=1.0)
    assert not kept(1.05, near_goal=True, max_detour=1.0)


def test_the_default_ignores_a_3x_detour_that_the_papers_bounds_keep() -> None:
    # The paper's upper bound lets a commanded leg cost nothing (Q(s,a) up to V(s')): with the
    # detour in the commanded leg, no cost is too high (issue 18 §3).
    assert LearnSettings().max_detour == 2.0
    assert not kept(3.0, near_goal=True, max_detour=LearnSettings().max_detour)
    assert kept(3.0, near_goal=True, max_detour=math.inf)
    assert kept(5.0, near_goal=True, max_detour=math.inf)


def overridden(factor: float, max_detour: float, most: int = 30) -> tuple[int, bool]:
    """The robot has learned the task; each time it would take start -> a, the user commands
    start -> b instead (a is never executed again): how many commands until b is greedy by
    itself (``most`` if never), and is it then?"""
    learner = converged(QLearner(detour_graph(factor, near_goal=False),
                                 LearnSettings(max_detour=max_detour)))
    assert learner.greedy(0) == 1
    for n in range(most):
        if learner.greedy(0) == 2:
            return n, True
        learner.update(0, 2, commanded=True)
        learner.update(2, 3)
    return most, learner.greedy(0) == 2


def test_an_overridden_action_learns_the_commands_penalty_without_being_executed() -> None:
    # QLearner._learn_others: the command's other actions are updated at once
    commands, kept = overridden(1.5, 2.0)
    assert kept and commands <= 3
    assert overridden(2.5, 2.0) == (30, False)  # beyond the budget: it is never taken over
    # the paper's bounds lift the commanded leg only up to V(b) = R gamma**14, below the
    # never-updated Q(start, a) = R gamma**10: the override teaches nothing
    assert overridden(1.5, math.inf) == (30, False)


def test_the_papers_bounds_keep_by_where_the_detour_lies_not_by_its_cost() -> None:
    # detour in the commanded leg: the leg looks instantaneous, any cost is kept; detour
    # after the subgoal: kept while that part is under 10 s + ln 2 / ln(1/0.95) = 23.5 s
    assert all(kept(d, near_goal=True, max_detour=math.inf) for d in (3.0, 5.0, 8.0))
    assert kept(2.4, near_goal=False, max_detour=math.inf)
    assert not kept(2.5, near_goal=False, max_detour=math.inf)


def test_contradictory_commands_cancel() -> None:
    # a 1.5x detour would be kept after one command; "go to a" once more cancels it
    assert kept(1.5, near_goal=False, max_detour=2.0)
    assert not kept(1.5, near_goal=False, max_detour=2.0, commands=(2, 1))
    assert kept(1.5, near_goal=False, max_detour=2.0, commands=(2, 1, 2))


def test_however_large_max_detour_a_penalty_keeps_a_thousandth_of_the_worth() -> None:
    # keep = 1 - margin: a command buys at most ln(1/margin) / ln(1/gamma) = 134.7 s
    most = math.log(1.0 / 0.001) / math.log(1.0 / 0.95)
    assert math.isclose(most, 134.67, abs_tol=0.01)
    assert kept(1.0 + (most - 5.0) / T_OPT, near_goal=False, max_detour=30.0)
    assert not kept(1.0 + (most + 5.0) / T_OPT, near_goal=False, max_detour=30.0)


def test_budget_factor() -> None:
    gamma = 0.95
    assert budget_factor(LearnSettings(max_detour=math.inf), 27.9) == -1.0
    assert budget_factor(LearnSettings(max_detour=1.0), math.inf) == 1.0
    assert budget_factor(LearnSettings(max_detour=2.0), 0.0) == 1.0
    assert budget_factor(LearnSettings(max_detour=2.0), math.inf) == 0.0
    assert math.isclose(budget_factor(LearnSettings(max_detour=2.5), 10.0), gamma ** 15.0)
    assert QLearner(detour_graph(2.0, False)).budget_factor == gamma ** T_OPT


def _clip(raw, q_sa=50.0, v_s=60.0, r_task=0.0, g=0.9, terminal=False, v_next=60.0,
          task_time=10.0, **kw):
    lset = LearnSettings(**{"max_detour": 2.0, **kw})
    r_u, lo, hi = bounded_user_reward(raw, q_sa, v_s, r_task, g, terminal, lset, v_next,
                                      task_time)
    return float(r_u), float(lo), float(hi)


def test_the_budgets_bounds_follow_the_formula() -> None:
    # worth r_T + g V(s') = 54; rho = 0.95 ** 10 = 0.599: at most 40.1% of it is taken away
    rho = 0.95**10
    r_u, lo, hi = _clip(-1000.0)
    assert math.isclose(lo, (rho - 1.0) * 54.0) and r_u == lo and hi == 0.0
    assert math.isclose(r_u + 54.0, rho * 54.0)
    assert _clip(-10.0) == (-10.0, lo, 0.0)  # inside: left alone
    assert _clip(1000.0)[0] == 0.0  # a command never raises a value
    assert _clip(1000.0, q_sa=0.0, v_s=0.0, r_task=95.0, terminal=True) == (0.0, (rho - 1.0)
                                                                            * 95.0, 0.0)
    # the floor: however far the budget reaches, the target keeps (1 - keep) of the worth
    assert math.isclose(_clip(-1000.0, task_time=1e4)[0], -0.999 * 54.0)
    assert _clip(-1000.0, bounds=False)[0] == -1000.0


def test_where_a_transition_is_worth_nothing_the_budget_takes_nothing() -> None:
    assert _clip(-1000.0, v_next=0.0) == (0.0, 0.0, 0.0)
    # a negative value: the paper's upper bound (1 - g) Q - r_T < 0 still wins
    assert math.isclose(_clip(-1000.0, q_sa=-10.0, v_next=0.0)[0], 0.1 * -10.01)


def test_without_a_user_the_budget_changes_nothing() -> None:
    for q_sa, v_s, v_next in ((0.0, 0.0, 0.0), (50.0, 60.0, 60.0), (3.0, 3.0, 3.0)):
        assert _clip(0.0, q_sa=q_sa, v_s=v_s, v_next=v_next)[0] == 0.0


def test_a_finite_budget_needs_the_task_time() -> None:
    with pytest.raises(ValueError, match="task_time"):
        bounded_user_reward(-1.0, 1.0, 1.0, 0.0, 0.9, False, LearnSettings(), 1.0)


@settings(max_examples=300, deadline=None)
@given(raw=st.floats(-1e4, 1e4), q_sa=st.floats(-10, 100), v_s=st.floats(0, 100),
       r_task=st.floats(0, 100), g=st.floats(0.01, 1.0), terminal=st.booleans(),
       v_next=st.floats(-10, 100), task_time=st.floats(0.0, 500.0),
       max_detour=st.one_of(st.just(math.inf), st.floats(1.0, 20.0)))
def test_a_budgeted_reward_stays_inside_the_papers_bounds_and_keeps_the_target_positive(
        raw, q_sa, v_s, r_task, g, terminal, v_next, task_time, max_detour) -> None:
    lset = LearnSettings(max_detour=max_detour)
    r_u, lower, upper = (float(x) for x in bounded_user_reward(
        raw, q_sa, v_s, r_task, g, terminal, lset, v_next, task_time))
    natural = r_task + g * (0.0 if terminal else v_next)
    paper_upper = 0.0 if terminal else (1.0 - g) * (q_sa - 0.001 * abs(q_sa)) - r_task
    assert r_u <= paper_upper + 1e-12  # the paper's upper bound, whatever the budget
    if natural > 0.0 and r_u > paper_upper - 1e-9 * (1.0 + abs(paper_upper)):
        return  # an empty interval: the upper bound won
    if natural > 0.0:
        assert r_u + natural >= 0.001 * natural * (1.0 - 1e-9)  # the target stays positive
    if math.isfinite(max_detour):
        assert r_u <= 0.0  # a command never raises a value
        rho = budget_factor(lset, task_time)
        if natural > 0.0:
            assert r_u + natural >= max(rho, 0.001) * natural * (1.0 - 1e-9)
