"""No user, however insistent, makes a loop the learned policy (docs/model.md §4).

Users command a loop, random actions or actions leading away from the goal 200 times;
once they stop and autonomous learning goes on, the greedy policy reaches the goal from
every via point. Without the bounds (the ablation) the same commands leave loops.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands.episodes import train
from varauto.commands.users import parse_user
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph, with_two_way
from varauto.supervisor.graph import SMDPGraph

COMMANDS = 200


def with_two_way_pair(graph: SMDPGraph, pick: int) -> tuple[SMDPGraph, str, str]:
    """The graph with controllers both ways between two non-goal via points, and their names."""
    others = [s for s in range(graph.n_states) if s != graph.goal]
    a = others[pick % len(others)]
    offset = 1 + (pick // len(others)) % (len(others) - 1)
    b = others[(others.index(a) + offset) % len(others)]
    return with_two_way(graph, a, b), graph.names[a], graph.names[b]


def give_commands(learner: QLearner, spec: str, seed: int) -> None:
    """Episodes with the user until it has given ``COMMANDS`` commands."""
    user = parse_user(spec, learner.graph, seed)
    while learner.n_commands < COMMANDS:
        train(learner, 1, [user], starts="random")


def settles_loop_free(learner: QLearner, budget: int = 1500, window: int = 100) -> bool:
    """Within ``budget`` autonomous episodes, loop-free at every check for ``window`` episodes.

    Checked every 10 episodes, so a policy that is loop-free only now and then fails.
    """
    held = 0
    for _ in range(budget // 10):
        held = held + 10 if learner.loop_free() else 0
        if held > window:
            return True
        train(learner, 10, starts="random")
    return False


def stuck_fraction(learner: QLearner) -> float:
    graph = learner.graph
    starts = [s for s in range(graph.n_states) if s != graph.goal]
    return sum(learner.greedy_route(s)[-1] != graph.goal for s in starts) / len(starts)


cases = st.tuples(st.integers(4, 12), st.integers(0, 2**32 - 1), st.integers(0, 10**6),
                  st.sampled_from([0, 30]))


@settings(max_examples=10, deadline=None)
@given(case=cases)
def test_a_commanded_loop_is_not_learned(case) -> None:
    n, graph_seed, pick, warmup = case
    graph, a, b = with_two_way_pair(random_graph(n, graph_seed), pick)
    learner = QLearner(graph, LearnSettings(), seed=pick)
    train(learner, warmup, starts="random")  # 0: loop from scratch; 30: after learning
    give_commands(learner, f"loop:{a},{b}:{COMMANDS}@0", pick)
    assert settles_loop_free(learner), learner.greedy_route(graph.index(a))


@settings(max_examples=10, deadline=None)
@given(graph=st.builds(random_graph, st.integers(4, 12), st.integers(0, 2**32 - 1)),
       spec=st.sampled_from(["random:1", "adversary:1", "adversary:0.5"]),
       seed=st.integers(0, 1000))
def test_random_and_adversarial_commands_are_not_learned_as_loops(graph, spec, seed) -> None:
    learner = QLearner(graph, LearnSettings(), seed=seed)
    give_commands(learner, spec, seed)
    assert settles_loop_free(learner)


def test_without_the_bounds_the_same_commands_leave_loops() -> None:
    """The ablation: the bound, not luck, is what keeps the policy loop-free."""
    unbounded, bounded = [], []
    for case in range(8):
        graph, a, b = with_two_way_pair(random_graph(6 + case % 5, 100 + case), case)
        for settings_, out in ((LearnSettings(bounds=False), unbounded),
                               (LearnSettings(), bounded)):
            learner = QLearner(graph, settings_, seed=case)
            give_commands(learner, f"loop:{a},{b}:{COMMANDS}@0", case)
            train(learner, 600, starts="random")
            out.append(stuck_fraction(learner))
    assert sum(f > 0 for f in unbounded) >= 7  # nearly every case keeps a loop...
    assert np.mean(unbounded) >= 0.8  # ...that traps most start states
    assert bounded == [0.0] * 8
