"""The compiled runs with a budgeted or a loop user equal the Python loop bit for bit.

For plain learners and both baselines (shaping, Advise).

Reference: ``run_episode(learner, users)`` episode by episode, then the greedy route from
the start read with ``QLearner`` (as the experiments read it before). Random graphs,
settings, users and seeds (hypothesis); Q, bias, counts, the command log, the episode
counter, both generators' states, the user's budget and every per-episode flag must match.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands.episodes import has_revisit, run_episode
from varauto.commands.users import parse_user
from varauto.experiments.baselines import (
    AdviseLearner,
    AdviseSettings,
    ShapingLearner,
    ShapingSettings,
)
from varauto.experiments.common import optimal_duration, route_duration, user_seed
from varauto.experiments.compiled_runs import applies, numpy_sum, run_episodes
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph

SETTINGS = st.builds(
    LearnSettings,
    q_init=st.sampled_from([0.0, 1.0]),
    margin=st.sampled_from([0.0, 0.001]),
    bounds=st.booleans(),
    user_reward=st.sampled_from(["linear", "normalised", "share"]),
    kappa=st.sampled_from([1.0, 5.0]),
    mode=st.sampled_from(["full", "training", "guidance"]),
    epsilon=st.sampled_from([0.05, 0.3, 1.0]),
    guide_exploration=st.booleans(),
    max_detour=st.sampled_from([1.0, 2.0, 3.5, float("inf")]),
)
USERS = st.sampled_from(["oracle:0.1", "random:0.3", "adversary:0.3", "random:1.0",
                         "adversary:1.0:7", "oracle:0.5:3", "loop:{a},{b}:5",
                         "loop:{a},{b}:40@0", "loop:{a},{b}:9@3", None])


def loop_spec(spec: str | None, graph) -> str | None:
    """A loop spec on a pair with controllers both ways (``None`` if the graph has none)."""
    if spec is None or not spec.startswith("loop"):
        return spec
    pairs = [(a, b) for a in range(graph.n_states) for b in range(graph.n_states)
             if a != b and graph.goal not in (a, b) and graph.admissible[a, b]
             and graph.admissible[b, a]]
    if not pairs:
        return None
    a, b = pairs[0]
    return spec.format(a=graph.names[a], b=graph.names[b])


def python_run(learner: QLearner, users: list, episodes: int, best: float,
               random_starts: bool = False, watch: int = -1) -> dict:
    rows: dict[str, list] = {k: [] for k in ("reached_goal", "run_time", "commands", "optimal",
                                             "revisit", "reaches_goal", "v_start", "loop_free",
                                             "passes")}
    start = learner.graph.start
    for _ in range(episodes):
        log = run_episode(learner, users,
                          start=learner.random_start() if random_starts else None)
        route = learner.greedy_route(start)
        rows["passes"].append(watch in route)
        rows["reached_goal"].append(log.reached_goal)
        rows["run_time"].append(log.duration)
        rows["commands"].append(len(log.commands))
        rows["optimal"].append(route_duration(learner.graph, route) <= best + 1e-9)
        rows["revisit"].append(has_revisit(route))
        rows["reaches_goal"].append(route[-1] == learner.graph.goal)
        rows["v_start"].append(learner.value(start))
        rows["loop_free"].append(learner.loop_free())
    return rows


def state(learner: QLearner, users: list) -> tuple:
    user = users[0] if users else None
    if user is not None and hasattr(user, "active"):
        return (user.remaining, user.active, *state(learner, []))
    peer = getattr(learner, "advised_into", getattr(learner, "delta", None))
    return (None if peer is None else peer.tobytes(), learner.q.tobytes(),
            learner.bias.tobytes(), learner.counts.tobytes(),
            list(learner.command_log), learner.episodes, learner.rng.bit_generator.state,
            None if user is None else (user.remaining, user.rng.bit_generator.state))


@given(n=st.integers(3, 10), graph_seed=st.integers(0, 10_000),
       extra=st.floats(0.0, 0.6), lset=SETTINGS, spec=USERS, seed=st.integers(0, 1000),
       episodes=st.integers(1, 25),
       peer=st.sampled_from([None, ("shaping", 1.0), ("shaping", 25.0), ("advise", 0.6),
                             ("advise", 0.95)]),
       random_starts=st.booleans(), watch=st.integers(-1, 9))
@settings(max_examples=80, deadline=None)
def test_compiled_run_equals_the_python_loop(n, graph_seed, extra, lset, spec, seed,
                                             episodes, peer, random_starts, watch) -> None:
    graph = random_graph(n, graph_seed, extra_edges=extra)
    best = optimal_duration(graph)
    spec = loop_spec(spec, graph)
    runs = []
    for _ in range(2):
        if peer is None:
            learner = QLearner(graph, lset, seed)
        elif peer[0] == "shaping":
            learner = ShapingLearner(graph, lset, seed, ShapingSettings(peer[1]))
        else:
            learner = AdviseLearner(graph, lset, seed, AdviseSettings(peer[1]))
        users = [] if spec is None else [parse_user(spec, graph, user_seed(seed))]
        runs.append((learner, users))
    (py, py_users), (jit, jit_users) = runs
    assert applies(jit, jit_users)
    expected = python_run(py, py_users, episodes, best, random_starts, watch)
    got = run_episodes(jit, jit_users, episodes, best, check_all=True,
                       random_starts=random_starts, watch=watch)
    for key, values in expected.items():
        if key == "run_time":  # the same tau in the same order, summed apart
            assert getattr(got, key).tolist() == pytest.approx(values, rel=1e-12), key
        else:
            assert getattr(got, key).tolist() == values, key
    assert state(jit, jit_users) == state(py, py_users)


def test_the_python_loop_is_kept_where_the_kernel_does_not_apply() -> None:
    graph = random_graph(6, 3, extra_edges=0.5)
    plain = QLearner(graph, replace(LearnSettings(), exploration="boltzmann"))
    assert not applies(plain, [])
    assert not applies(AdviseLearner(graph, replace(LearnSettings(), exploration="boltzmann")),
                       [])
    learner = QLearner(graph)
    loop = parse_user(f"subgoal:{graph.names[1]}@0", graph)  # subgoal users: Python
    assert not applies(learner, [loop])
    with pytest.raises(ValueError, match="Python loop"):
        run_episodes(learner, [loop], 3, optimal_duration(graph))


@given(st.lists(st.floats(0.0, 1e3), min_size=0, max_size=1100))
@settings(max_examples=60, deadline=None)
def test_numpy_sum_is_numpys_own_summation(values) -> None:
    x = np.array(values, dtype=float)
    assert numpy_sum(x, 0, len(x)) == x.sum()
