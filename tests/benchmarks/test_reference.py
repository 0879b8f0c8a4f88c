"""The plain-Python reference does exactly the learner's bounded update (so the ratio is fair)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.benchmarks.reference import PlainLearner, _transitions, reference_rates
from varauto.learning.batch import BatchQLearner
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import random_graph


@given(st.integers(3, 10), st.integers(0, 5000), st.sampled_from([0.0, 0.001, 0.1]))
@settings(max_examples=30, deadline=None)
def test_the_plain_python_update_is_bit_equal_to_qlearner(n, seed, margin):
    graph = random_graph(n, seed)
    lset = LearnSettings(margin=margin)
    plain, learner = PlainLearner(graph, lset), QLearner(graph, lset)
    for s, a in _transitions(graph, 200):
        assert plain.update(s, a) == learner.update(s, a).q_after
    np.testing.assert_array_equal(np.array(plain.q), learner.q)


def test_reference_rates_reports_every_rate_and_its_ratio_to_the_standard_update():
    rates = reference_rates(random_graph(6, 1), seconds=0.05, agents=16, steps=3)
    names = ("standard_python", "standard_numba", "standard_numpy", "qlearner",
             "qlearner_record", "bounded_python", "batch")
    assert set(rates) >= {f"{name}_updates_per_s" for name in names}
    assert rates["qlearner_vs_standard"] == (rates["qlearner_updates_per_s"]
                                             / rates["standard_python_updates_per_s"])
    assert all(v > 0 for k, v in rates.items() if k != "load_average")


def test_every_agent_of_the_benchmarked_batch_learns_what_the_reference_learns():
    """The batch's figure is like for like: each agent learns the reference's transitions,
    in its order, and ends with the reference's Q, bit for bit."""
    graph = random_graph(8, 2, extra_edges=0.4)
    picks = _transitions(graph, 300)
    plain = PlainLearner(graph)
    for s, a in picks:
        plain.update(s, a)
    batch = BatchQLearner(graph, agents=3)
    batch.update(np.array([[s for s, _ in picks]] * 3), np.array([[a for _, a in picks]] * 3))
    for i in range(3):
        np.testing.assert_array_equal(batch.q[i], np.array(plain.q))
