"""A zone toggle takes over the motions it cannot have changed, and gives exactly the
supervisor a fresh build of the toggled map gives (``Supervisor._kept``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.control.robots import robot_named
from varauto.experiments.generated_maps import random_rooms_map
from varauto.maps import load_map
from varauto.maps.grid import Zone
from varauto.supervisor.deds import Supervisor


def same(a: Supervisor, b: Supervisor) -> None:
    assert a.graph.names == b.graph.names
    assert np.array_equal(a.graph.admissible, b.graph.admissible)
    assert np.array_equal(a.graph.tau, b.graph.tau)
    assert a.motions.keys() == b.motions.keys()
    for key, by_pattern in a.motions.items():
        assert by_pattern.keys() == b.motions[key].keys()
        for pattern, motion in by_pattern.items():
            other = b.motions[key][pattern]
            assert np.array_equal(motion.path.points, other.path.points), key
            assert np.array_equal(motion.trajectory.poses, other.trajectory.poses), key
            assert motion.trajectory == other.trajectory or (
                motion.trajectory.duration_s == other.trajectory.duration_s
                and motion.trajectory.min_clearance_m == other.trajectory.min_clearance_m)


@pytest.mark.parametrize(("name", "robot"), [("building", "wheeled"), ("office", "legged")])
def test_a_toggle_both_ways_equals_a_fresh_build_and_keeps_far_motions(name, robot) -> None:
    grid = load_map(name)
    sup = Supervisor(grid, robot_named(robot))
    zone = grid.zones[0]
    on = sup.with_zone(zone.name, not zone.active)
    same(on, Supervisor(on.grid, robot_named(robot)))
    back = on.with_zone(zone.name, zone.active)
    same(back, sup)
    if name == "building":  # a big map: most motions are far from the stairs
        kept = sum(on.motions[k][p].trajectory is m.trajectory
                   for k, by in sup.motions.items() if k in on.motions
                   for p, m in by.items() if p in on.motions[k])
        assert kept > len(sup.motions) // 2


@given(seed=st.integers(0, 200), r0=st.integers(1, 100), c0=st.integers(1, 100),
       h=st.integers(2, 30), w=st.integers(2, 30))
@settings(max_examples=6, deadline=None)
def test_a_random_zone_on_a_generated_building_toggles_like_a_fresh_build(seed, r0, c0, h,
                                                                         w) -> None:
    grid = random_rooms_map(2, 3, seed)
    rows, cols = grid.shape
    box = (min(r0, rows - 2), min(c0, cols - 2), min(r0 + h, rows - 1), min(c0 + w, cols - 1))
    grid = replace(grid, zones=(Zone("z", box, active=False),))
    robot = robot_named("wheeled")
    sup = Supervisor(grid, robot, cache=False)
    on = sup.with_zone("z", True)
    same(on, Supervisor(on.grid, robot, cache=False))
    sup.set_zone("z", True)  # in place, the same rule
    same(sup, on)
