"""Joystick-only teaching of the wheeled robot: the simulated person, the runs, the result."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.experiments.common import Context
from varauto.experiments.joystick_teaching import (
    METHODS,
    JoystickTeaching,
    StickUser,
    TeachingResult,
    run,
    teach,
    unsafe_steps,
)
from varauto.smdp.world import make_world
from varauto.supervisor.plans import optimal_actions
from varauto.supervisor.safety import first_unsafe_cell


@pytest.fixture(scope="module")
def office():
    return make_world("office", "wheeled")


def tally() -> dict:
    return {"moved": 0, "slid": 0, "stopped": 0, "unsafe": 0, "legs": 0, "released": 0,
            "ratios": []}


def test_the_person_drives_along_the_fastest_route_at_the_given_rate(office) -> None:
    user = StickUser(office, np.random.default_rng(0), JoystickTeaching(rate=0.3))
    graph = office.task()
    best = optimal_actions(graph, graph.goal)
    here = graph.names[graph.start]
    picks = [user.target(here) for _ in range(2000)]
    driven = [p for p in picks if p is not None]
    assert 0.25 < len(driven) / len(picks) < 0.35
    assert {graph.index(p) for p in driven} <= best[graph.start]
    assert user.target(graph.names[graph.goal]) is None


def test_steered_legs_are_credited_and_no_executed_step_enters_a_blocked_cell(office) -> None:
    cfg = JoystickTeaching(episodes=12, rate=0.5, noise_rad=0.8)
    counts = tally()
    optimal = teach(office, cfg, seed=1, rate=cfg.rate, tally=counts)
    assert len(optimal) == cfg.episodes
    assert counts["legs"] > 5 and counts["unsafe"] == 0
    assert counts["moved"] > 0
    assert all(ratio > 0.5 for ratio in counts["ratios"])
    none = tally()
    teach(office, cfg, seed=1, rate=0.0, tally=none)
    assert none["legs"] == 0 and none["moved"] == 0


def test_the_result_has_cis_that_contain_the_means_and_a_figure(tmp_path, office) -> None:
    ctx = Context(out=tmp_path, seeds=2)
    result = run(ctx, JoystickTeaching(episodes=8, rate=0.3))
    r = result.results
    assert set(r["stays"]) == set(r["firsts"]) == set(METHODS) == set(r["methods"])
    for m in METHODS:
        assert len(r["stays"][m]) == len(r["firsts"][m]) == 2
        assert all(1 <= f <= e <= 9 for f, e in zip(r["firsts"][m], r["stays"][m], strict=True))
        stats = r["methods"][m]
        for key in ("stay", "first"):
            lo, hi = stats[f"{key}_ci95"]
            assert lo <= stats[f"{key}_mean"] <= hi
    autos = [m for m, (_, person) in METHODS.items() if not person]
    assert r["baseline"] in autos  # the tuned one: the fewest episodes to stay optimal
    assert r["autonomous_mean"] == min(r["methods"][m]["stay_mean"] for m in autos)
    assert r["collisions"] == 0 and (tmp_path / "joystick_teaching.png").stat().st_size > 0
    assert "episodes to stay optimal" in result.markdown
    assert set(TeachingResult.__dataclass_fields__) <= set(r)


@given(walk=st.lists(st.tuples(st.floats(-0.4, 0.4), st.floats(-0.4, 0.4)), min_size=0,
                     max_size=40),
       start=st.tuples(st.floats(0.0, 12.0), st.floats(0.0, 9.0)), broken=st.booleans())
@settings(max_examples=60, deadline=None)
def test_unsafe_steps_counts_each_unsafe_step_like_the_check_of_each_step(office, walk, start,
                                                                         broken) -> None:
    points = [start]
    for dx, dy in walk:
        points.append((points[-1][0] + dx, points[-1][1] + dy))
    steps = list(zip(points, points[1:], strict=False))
    if broken and steps:  # one step that does not start where the last ended
        (x, y), end = steps[-1]
        steps[-1] = ((x + 0.05, y), end)
    expected = sum(first_unsafe_cell(office.grid, np.array(step)) is not None
                   for step in steps)
    assert unsafe_steps(office.grid, steps) == expected
