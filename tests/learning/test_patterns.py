"""The walking robot learns the movement pattern closest to the user's steering
(docs/model.md §3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from varauto.learning.patterns import (
    PATTERNS,
    PatternLearner,
    PatternSettings,
    path_difference,
    resample,
)

PAIR = ("via-001", "via-005")
STRAIGHT = np.array([[0.0, 0.0], [4.0, 0.0]])
ARC = np.column_stack([np.linspace(0, 4, 30), np.sin(np.linspace(0, np.pi, 30))])
CORNER = np.array([[0.0, 0.0], [2.0, 0.5], [4.0, 0.0]])  # flatter than the arc

paths = arrays(float, st.tuples(st.integers(1, 12), st.just(2)),
               elements=st.floats(-10, 10, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(a=paths, b=paths)
def test_path_difference_is_a_symmetric_non_negative_distance(a, b) -> None:
    assert path_difference(a, a) == pytest.approx(0.0, abs=1e-9)
    assert path_difference(a, b) == pytest.approx(path_difference(b, a))
    assert path_difference(a, b) >= 0.0
    shift = a + np.array([3.0, 0.0])
    assert path_difference(a, shift) <= 3.0 + 1e-9


def test_difference_does_not_depend_on_how_densely_a_path_is_sampled() -> None:
    dense = resample(STRAIGHT, 200)
    assert path_difference(STRAIGHT, dense) == pytest.approx(0.0, abs=1e-9)
    assert path_difference(STRAIGHT, ARC) > path_difference(STRAIGHT, dense) + 0.3


def test_steering_teaches_the_pattern_nearest_to_the_users_path() -> None:
    learner = PatternLearner(seed=0)
    assert learner.greedy(PAIR) == "harmonic"  # before feedback: the first pattern
    planned = {"harmonic": ARC, "straight": STRAIGHT, "two-segment": CORNER}
    rng = np.random.default_rng(1)
    for _ in range(5):  # the user flattens the path, a little unsteadily
        steered = STRAIGHT + rng.normal(0.0, 0.05, size=(2, 2))
        rewards = learner.learn_from_steering(PAIR, planned, steered)
        assert max(rewards, key=rewards.get) == "straight"
    assert learner.greedy(PAIR) == "straight"
    assert learner.greedy(("via-002", "via-003")) == "harmonic"  # other pairs unaffected
    assert learner.greedy(PAIR, available=["harmonic", "two-segment"]) == "two-segment"


def test_exploration_tries_every_available_pattern() -> None:
    learner = PatternLearner(PatternSettings(epsilon=1.0), seed=2)
    assert {learner.choose(PAIR) for _ in range(60)} == set(PATTERNS)
    assert {learner.choose(PAIR, available=["straight"]) for _ in range(10)} == {"straight"}
    with pytest.raises(ValueError, match="no movement pattern"):
        learner.choose(PAIR, available=[])


def test_the_control_layers_pattern_enum_is_accepted() -> None:
    patterns = pytest.importorskip("varauto.control.patterns")
    learner = PatternLearner()
    learner.update(PAIR, patterns.Pattern.TWO_SEGMENT, -0.1)
    learner.update(PAIR, "straight", -0.5)
    assert learner.value(PAIR, "two-segment") == pytest.approx(-0.05)
    assert learner.greedy(PAIR, available=list(patterns.Pattern)) == "harmonic"
    learner.update(PAIR, "harmonic", -1.0)
    assert learner.greedy(PAIR, available=list(patterns.Pattern)) == "two-segment"


@pytest.mark.parametrize(("field", "value"), [("alpha", 0.0), ("epsilon", 2.0), ("samples", 1)])
def test_bad_settings_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"PatternSettings\.{field}"):
        PatternSettings(**{field: value})
