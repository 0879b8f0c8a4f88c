"""The standard update's three versions learn the same Q, so their rates compare like with like."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.benchmarks.reference import _transitions
from varauto.benchmarks.standard import (
    StandardLearner,
    numba_loop,
    numba_rate,
    numpy_batch,
    numpy_rate,
    tables,
)
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph


@given(st.integers(3, 10), st.integers(0, 5000), st.sampled_from(["smdp", "step"]))
@settings(max_examples=30, deadline=None)
def test_the_plain_python_numba_and_numpy_standard_updates_agree_bit_for_bit(n, seed, discount):
    graph = random_graph(n, seed)
    plain = StandardLearner(graph, LearnSettings(discount=discount))
    q, links, reward, tau = tables(plain)
    picks = _transitions(graph, 200)
    s, a = np.array([p[0] for p in picks]), np.array([p[1] for p in picks])
    batch = np.repeat(q[None], 3, axis=0)
    numpy_batch(batch, [np.array(row, dtype=np.int64) for row in plain.acts], reward, tau, s, a,
                plain.alpha, plain.gamma, plain.goal)
    numba_loop(q, links, reward, tau, s, a, plain.alpha, plain.gamma, plain.goal)
    for si, ai in picks:
        plain.update(si, ai)
    np.testing.assert_array_equal(q, np.array(plain.q))
    for i in range(3):
        np.testing.assert_array_equal(batch[i], np.array(plain.q))


def test_the_standard_update_is_the_textbook_one():
    """One update by hand: ``Q + alpha (r_T + gamma**tau V(s') - Q)``, no user reward."""
    graph = random_graph(5, 3)
    plain = StandardLearner(graph)
    s, a = _transitions(graph, 1)[0]
    q_sa, v = plain.q[s][a], max([plain.q[a][b] for b in plain.acts[a]] or [0.0])
    v = 0.0 if a == graph.goal else v
    want = q_sa + 0.5 * (plain.reward[s][a] + 0.95 ** float(graph.tau[s, a]) * v - q_sa)
    assert plain.update(s, a) == want


def test_the_rates_are_measured():
    graph = random_graph(6, 1)
    picks = _transitions(graph, 50)
    assert numba_rate(StandardLearner(graph), picks, 0.01) > 0
    assert numpy_rate(StandardLearner(graph), picks, 0.01, agents=4) > 0
