"""Via points from the map itself, and the geodesic Voronoi neighbours the controllers use."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest
from control_testmaps import random_maps
from hypothesis import given, settings
from topology_testmaps import corridor_ring, courtyard, dead_end_corridor

from varauto.experiments.generated_maps import random_rooms_map, ring_map
from varauto.maps.grid import GridMap, ViaPoint
from varauto.maps.topology import (
    default_task,
    derive_via_points,
    geodesic_voronoi,
    rederived,
    with_topology,
)
from varauto.maps.topology.voronoi import cycle_rank

NAME = re.compile(r"^(room-\d+|door-\d+-\d+(-\d+)?|junction-\d+|end-\d+|way-\d+)$")


def bare(grid: GridMap) -> GridMap:
    return replace(grid, via_points={}, start=None, goal=None)


@pytest.mark.parametrize("res", [0.03, 0.05, 0.1])
def test_the_same_building_gives_the_same_named_places_at_every_resolution(res):
    names = sorted(derive_via_points(courtyard(res)))
    assert names == sorted(derive_via_points(courtyard(0.1)))
    rooms = [n for n in names if n.startswith("room-")]
    doors = [n for n in names if n.startswith("door-")]
    assert len(rooms) == 5 and len(doors) == 4  # the corridor and four rooms, four doors


@pytest.mark.parametrize("res", [0.03, 0.1])
def test_a_ring_of_corridors_without_junctions_still_gets_its_way_round(res):
    grid = with_topology(corridor_ring(res))
    assert len(grid.via_points) >= 3
    assert cycle_rank(geodesic_voronoi(grid).boundary) >= 1


def test_a_dead_end_corridor_gets_its_ends():
    names = set(derive_via_points(dead_end_corridor()))
    assert {"end-1", "end-2", "end-3"} <= names  # both ends of the corridor, the dead end


@pytest.mark.parametrize("make", [lambda: ring_map(3, 4), lambda: random_rooms_map(3, 3, 7)])
def test_generated_rooms_and_doors_are_found_where_they_were_drawn(make):
    drawn = make()
    derived = with_topology(bare(drawn))
    rooms = [derived.via_points[n].cell for n in derived.via_points if n.startswith("room-")]
    centres = [v.cell for n, v in drawn.via_points.items() if not n.startswith("door")]
    # every drawn room has a derived room point inside it (rooms are 4 m, 40 cells)
    for r, c in centres:
        assert min(max(abs(r - a), abs(c - b)) for a, b in rooms) <= 20
    drawn_rank = cycle_rank(geodesic_voronoi(drawn).boundary)
    assert cycle_rank(geodesic_voronoi(derived).boundary) >= min(drawn_rank, 1)


@settings(max_examples=25, deadline=None)
@given(random_maps())
def test_derived_via_points_are_free_named_and_stable(grid):
    vias = derive_via_points(grid)
    assert vias == derive_via_points(grid)  # the same map always gives the same points
    for name, via in vias.items():
        assert NAME.match(name), name
        assert via.derived and not grid.blocked[via.cell]  # clear of the footprint


def test_with_topology_chooses_the_farthest_pair_as_the_default_task():
    grid = with_topology(courtyard())
    assert grid.task_derived and grid.start != grid.goal
    start, goal = default_task(grid)
    assert (start, goal) == (grid.start, grid.goal)
    given = replace(grid, goal=None)
    assert default_task(given, grid.start)[1] == grid.goal


def test_rederived_fits_the_points_to_a_new_footprint():
    grid = with_topology(courtyard())
    wide = rederived(replace(grid, robot_radius=0.4))
    assert all(not wide.blocked[v.cell] for v in wide.via_points.values())
    own = replace(grid, via_points={"a": ViaPoint("a", grid.via_points["room-1"].cell)})
    assert rederived(own) is own  # a map with via points of its own is left alone


def test_voronoi_regions_follow_the_free_space_not_the_straight_line():
    grid = with_topology(courtyard())
    part = geodesic_voronoi(grid)
    free = ~grid.blocked
    assert (part.labels[free] > 0).all() and (part.labels[~free] == 0).all()
    for name, via in grid.via_points.items():
        assert part.labels[via.cell] == part.names.index(name) + 1
        assert part.distance_m[via.cell] == 0.0
    # a room's only neighbours are the corridor's places it opens onto through its door
    doors = {n for n in grid.via_points if n.startswith("door-")}
    for a, b in part.boundary:
        if a.startswith("room-") and b.startswith("room-"):
            assert "room-1" in (a, b), (a, b)  # rooms touch only the corridor (room-1)
    assert doors


def test_cycle_rank_counts_independent_cycles():
    assert cycle_rank([("a", "b"), ("b", "c"), ("c", "a")]) == 1
    assert cycle_rank([("a", "b"), ("b", "a"), ("b", "c")]) == 0
    assert cycle_rank([("a", "b"), ("b", "c"), ("c", "d"), ("d", "a"), ("a", "c")]) == 2
    assert cycle_rank([]) == 0


def test_a_free_space_too_small_for_two_points_is_said_so(tmp_path):
    grid = GridMap("box", np.pad(np.zeros((4, 4), dtype=bool), 1, constant_values=True), 0.1)
    assert len(derive_via_points(grid)) < 2
