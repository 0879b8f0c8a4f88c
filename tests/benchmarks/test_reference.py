"""The plain-Python reference does exactly the learner's bounded update (so the ratio is fair)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.benchmarks.reference import PlainLearner, _transitions, reference_rates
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


def test_reference_rates_reports_the_three_rates():
    rates = reference_rates(random_graph(6, 1), seconds=0.05, agents=16, steps=3)
    assert set(rates) >= {"python_updates_per_s", "qlearner_updates_per_s", "batch_updates_per_s"}
    assert all(v > 0 for v in rates.values())
