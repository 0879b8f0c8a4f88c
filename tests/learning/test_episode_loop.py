"""The compiled episode loop is bit-equal to the Python loop of ``commands.episodes``.

``PythonLoop`` is a ``QLearner`` subclass that overrides nothing: a subclass always keeps
the Python loop (``compiled_loop_applies``), so it is the reference the compiled loop of a
plain ``QLearner`` is compared with on random graphs, settings, seeds and starts
(hypothesis): same Q, episode counter, generator stream afterwards, states, durations and
update records.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from varauto.commands.episodes import run_episode, run_episodes_compiled, train
from varauto.commands.users import parse_user
from varauto.learning.episode_loop import CompiledRecords, compiled_loop_applies
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph, random_graph


class PythonLoop(QLearner):
    """A plain ``QLearner`` in all but its type, so episodes run the Python loop."""


SETTINGS = st.builds(
    LearnSettings,
    alpha=st.sampled_from([0.1, 0.5, 1.0]),
    margin=st.sampled_from([0.0, 0.001, 0.1]),
    bounds=st.booleans(),
    mode=st.sampled_from(["guidance", "training", "full"]),
    user_reward=st.sampled_from(["linear", "normalised", "share"]),
    q_init=st.sampled_from([0.0, 0.5, 1.0]),
    time_cost=st.sampled_from([0.0, 0.5]),
    discount=st.sampled_from(["smdp", "step"]),
    epsilon=st.sampled_from([0.0, 0.3, 1.0]),
    epsilon_decay=st.sampled_from([0.9, 1.0]),
    epsilon_min=st.just(0.0),
    max_decisions=st.sampled_from([None, 1, 7]),
)


@st.composite
def learners(draw):
    """Twin learners (compiled, Python) on a random graph, with the same commanded past."""
    n = draw(st.integers(2, 10))
    graph = random_graph(n, draw(st.integers(0, 10_000)), extra_edges=draw(st.floats(0, 0.7)))
    lset, seed = draw(SETTINGS), draw(st.integers(0, 2**32 - 1))
    twins = QLearner(graph, lset, seed), PythonLoop(graph, lset, seed)
    commands = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)),
                             max_size=6))
    for learner in twins:  # a bias and counts from earlier commands (the raw user reward)
        for s, a in commands:
            if learner.tables.admissible[s, a]:
                learner.record_command(s, a)
    return twins


def assert_same(compiled: QLearner, python: QLearner, logs_c, logs_p) -> None:
    np.testing.assert_array_equal(compiled.q, python.q)
    assert compiled.episodes == python.episodes
    assert [log.states for log in logs_c] == [log.states for log in logs_p]
    assert [log.duration for log in logs_c] == [log.duration for log in logs_p]
    assert [log.reached_goal for log in logs_c] == [log.reached_goal for log in logs_p]
    assert [log.episode for log in logs_c] == [log.episode for log in logs_p]
    assert [list(log.updates) for log in logs_c] == [list(log.updates) for log in logs_p]
    assert logs_c == logs_p  # the dataclasses, updates included
    assert compiled.rng.bit_generator.state == python.rng.bit_generator.state


@given(learners(), st.integers(0, 25), st.sampled_from([None, "random", 0, 1]))
@settings(max_examples=80, deadline=None)
def test_compiled_train_equals_the_python_loop(twins, episodes, starts) -> None:
    compiled, python = twins
    assert compiled_loop_applies(compiled) and not compiled_loop_applies(python)
    if starts == "random" and len(compiled.start_pool()) == 0:
        for learner in twins:
            with pytest.raises(ValueError, match="no via point"):
                train(learner, max(episodes, 1), starts=starts)
        return
    done: list[int] = []
    logs_c = train(compiled, episodes, starts=starts)
    logs_p = train(python, episodes, starts=starts, progress=lambda i, _n: done.append(i))
    assert done == list(range(1, episodes + 1))
    assert_same(compiled, python, logs_c.episodes, logs_p.episodes)


@given(learners(), st.integers(1, 6))
@settings(max_examples=30, deadline=None)
def test_compiled_run_episode_and_progress_equal_the_python_loop(twins, episodes) -> None:
    compiled, python = twins
    logs_c, logs_p = [], []
    for _ in range(episodes):
        logs_c.append(run_episode(compiled))
        logs_p.append(run_episode(python))
    seen: list[float] = []  # train with progress: one compiled episode per call
    log = train(compiled, episodes, progress=lambda _i, _n: seen.append(compiled.q.sum()))
    logs_c += log.episodes
    logs_p += train(python, episodes).episodes
    assert len(seen) == episodes
    assert_same(compiled, python, logs_c, logs_p)


@njit
def _draws(rng: np.random.Generator, k: int, count: int) -> np.ndarray:
    out = np.empty((count, 2))
    for i in range(count):
        out[i, 0], out[i, 1] = rng.random(), rng.integers(0, k)
    return out


@given(st.integers(0, 2**63), st.integers(1, 50))
@settings(max_examples=30, deadline=None)
def test_numba_draws_equal_numpys(seed: int, k: int) -> None:
    """The kernel's draws (``random()``, ``integers(0, k)``) advance the learner's generator
    as ``QLearner.choose`` and ``random_start`` do."""
    a, b = np.random.default_rng(seed), np.random.default_rng(seed)
    got = _draws(a, k, 20)
    pool = np.arange(k) * 3
    want = [(b.random(1)[0], int(b.choice(pool)) // 3) for _ in range(20)]
    np.testing.assert_array_equal(got, np.array(want, dtype=float))
    assert a.bit_generator.state == b.bit_generator.state


def test_learners_that_need_the_python_loop_keep_it() -> None:
    graph = grid_graph(3, 4, seed=0)
    assert compiled_loop_applies(QLearner(graph))
    assert not compiled_loop_applies(QLearner(graph, LearnSettings(exploration="boltzmann")))
    guided = QLearner(graph, LearnSettings(guide_exploration=True))
    assert compiled_loop_applies(guided)  # no command yet: choose is the unguided kernel
    guided.record_command(0, int(guided.tables.actions[0][0]))
    assert not compiled_loop_applies(guided)

    class Chooser(QLearner):
        def choose(self, s: int) -> int:
            return int(self.tables.actions[s][-1])

    chooser = Chooser(graph)
    log = train(chooser, 3)
    assert all(b == chooser.tables.actions[a][-1] for ep in log.episodes
               for a, b in zip(ep.states, ep.states[1:], strict=False))
    with pytest.raises(ValueError, match="Chooser with these settings needs the Python loop"):
        run_episodes_compiled(chooser, 1)


def test_episodes_with_users_run_the_python_loop() -> None:
    graph = grid_graph(3, 4, seed=0)
    learner = QLearner(graph)
    user = parse_user("oracle:1.0", graph, 0)
    log = train(learner, 2, [user])
    assert isinstance(log.episodes[0].updates, list) and log.commands > 0
    assert isinstance(train(learner, 1).episodes[0].updates, CompiledRecords)


def test_a_start_outside_the_graph_is_refused() -> None:
    learner = QLearner(grid_graph(3, 4, seed=0))
    with pytest.raises(ValueError, match="start 12 outside 0..11"):
        run_episode(learner, start=12)
    with pytest.raises(ValueError, match="must be None, a state index or 'random'"):
        run_episodes_compiled(learner, 1, "anywhere")
    assert learner.episodes == 0


def test_compiled_records_read_like_a_list() -> None:
    learner = QLearner(grid_graph(3, 4, seed=0), seed=4)
    log = run_episode(learner)
    records = log.updates
    assert isinstance(records, CompiledRecords) and len(records) == log.decisions > 0
    assert records[0] == list(records)[0] and records[-1].action == log.states[-1]
    assert records[1:] == list(records)[1:]
    assert [r.state for r in records] == log.states[:-1]
    assert not any(r.commanded for r in records)
