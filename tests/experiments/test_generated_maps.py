"""Generated maps: rooms on a ring and random rooms and doors, as the studies use them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands.subgoals import dead_end_note, simple_route_through
from varauto.experiments.generated_maps import ROOM, random_rooms_map, ring_map
from varauto.smdp.world import make_world
from varauto.supervisor.plans import cost_to_go


@settings(max_examples=20, deadline=None)
@given(rows=st.integers(1, 4), cols=st.integers(2, 4), seed=st.integers(0, 10**6))
def test_random_rooms_have_doors_of_real_widths_and_via_points_on_free_cells(rows, cols,
                                                                             seed) -> None:
    grid = random_rooms_map(rows, cols, seed)
    rooms = [name for name in grid.via_points if name.startswith("room-")]
    doors = [name for name in grid.via_points if name.startswith("door-")]
    assert len(rooms) == rows * cols and len(doors) >= rows * cols - 1  # a spanning tree
    for via in grid.via_points.values():
        assert not grid.occupied[via.cell]
    for name in doors:
        r, c = grid.via_points[name].cell
        line = grid.occupied[r, :] if r % (ROOM + 1) == 0 else grid.occupied[:, c]
        pos = c if r % (ROOM + 1) == 0 else r
        lo = hi = pos
        while not line[lo - 1]:
            lo -= 1
        while not line[hi + 1]:
            hi += 1
        assert 0.8 <= (hi - lo + 1) * grid.resolution <= 1.2 + 1e-9
    assert grid.start != grid.goal


@pytest.mark.parametrize("grid", [ring_map(3, 0), random_rooms_map(3, 3, 0)],
                         ids=lambda g: g.name)
def test_the_robot_can_reach_the_goal_from_every_via_point(grid) -> None:
    graph = make_world(grid).task()
    assert np.all(np.isfinite(cost_to_go(graph, graph.goal)))


def test_the_ring_has_two_ways_round_and_no_dead_end() -> None:
    graph = make_world(ring_map(3, 0)).task()
    for v in range(graph.n_states):
        if v not in (graph.start, graph.goal):
            assert simple_route_through(graph, graph.start, v) is not None
            assert dead_end_note(graph, graph.start, v) is None
