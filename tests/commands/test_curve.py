"""The learning curve in bounded memory: however many episodes, a bounded store, and the
page's curve as from every duration."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands import curve as curves
from varauto.commands import views
from varauto.commands.curve import Curve


@given(durations=st.lists(st.floats(0.0, 1e3), max_size=3000), points=st.integers(1, 300),
       cap=st.sampled_from([4, 8, 64]))
@settings(deadline=None, max_examples=80)
def test_a_thinned_curve_draws_the_curve_of_every_duration(durations, points, cap):
    c = Curve()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(curves, "MAX_VALUES", cap)
        c.extend(durations)
    assert c.episodes == len(durations) and len(c.values) < cap
    drawn, exact = views.learning_curve(c, points), views.learning_curve(durations, points)
    assert drawn["episodes"] == exact["episodes"] and len(drawn["durations"]) <= points
    # each point is the mean of the episodes it stands for, whatever the thinning
    k = drawn["stride"]
    for i, v in enumerate(drawn["durations"]):
        part = durations[i * k:(i + 1) * k]
        assert v == pytest.approx(sum(part) / len(part), abs=2e-3, rel=1e-9)


def test_a_curve_of_few_episodes_is_their_durations_and_draws_as_before():
    c = Curve()
    c.extend([1.0, 2.5, 4.0])
    assert c.values == [1.0, 2.5, 4.0] and c.stride == 1
    assert views.learning_curve(c) == views.learning_curve([1.0, 2.5, 4.0])


def test_a_million_episodes_keep_a_bounded_store_and_a_snapshot_round_trips():
    c = Curve()
    c.extend(float(i % 50) for i in range(1_000_003))
    assert c.episodes == 1_000_003 and len(c.values) < curves.MAX_VALUES
    assert Curve.from_snapshot({"curve": c.to_dict()}) == c
    old = Curve.from_snapshot({"episode_durations": [3.0, 4.0]})  # a snapshot of before
    assert old.values == [3.0, 4.0] and old.episodes == 2
    with pytest.raises(ValueError, match="not a curve"):
        Curve.from_snapshot({"curve": {"values": [], "stride": 0, "pending": [0, 0]}})
