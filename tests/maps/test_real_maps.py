"""Real SLAM maps as their ROS packages ship them: derived via points, a controller graph that
keeps the building's loops, and loop-free learning (skipped where the maps are absent)."""

from __future__ import annotations

import pytest
from real_maps import OFFICE, SMALL, WAREHOUSE, require

from varauto.commands.episodes import run_episodes_compiled
from varauto.commands.subgoals import simple_route_through
from varauto.control.domains import passes_through
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps import check_map, load_map
from varauto.maps.coarsen import factor_of, ways
from varauto.maps.topology import voronoi_of
from varauto.maps.topology.voronoi import cycle_rank
from varauto.smdp.world import make_world


@pytest.fixture(scope="module", params=[OFFICE, SMALL])
def world(request):
    return make_world(load_map(require(request.param)), cache=False)


def test_a_bare_ros_map_gets_named_free_via_points_and_a_task(world):
    grid = world.grid
    assert len(grid.via_points) >= 4 and grid.task_derived
    assert all(v.derived and not grid.blocked[v.cell] for v in grid.via_points.values())


def test_the_controller_graph_keeps_the_buildings_ways_round(world):
    grid, motions = world.grid, world.supervisor.motions
    natural = {tuple(sorted(p)) for p in voronoi_of(grid).boundary}
    undirected = {tuple(sorted(p)) for p in motions}
    assert len(undirected & natural) >= 0.8 * len(natural)
    assert cycle_rank(undirected) >= cycle_rank(natural) - 2  # less only by shortcut triangles
    for (u, v), by in motions.items():
        path = next(iter(by.values())).path
        assert passes_through(path, grid, u, v) is None


def test_learning_on_the_building_reaches_the_goal_without_a_greedy_loop(world):
    graph = world.task()
    learner = QLearner(graph, LearnSettings(), seed=0)
    run_episodes_compiled(learner, 300)
    route = learner.greedy_route(graph.start)
    assert route[-1] == graph.goal and len(set(route)) == len(route)


def test_a_subgoal_across_the_office_has_a_route_that_never_comes_back():
    graph = make_world(load_map(require(OFFICE)), cache=False).task()
    kept = [v for v in range(len(graph.names))
            if simple_route_through(graph, graph.start, v) is not None]
    assert len(kept) >= len(graph.names) // 3


@pytest.mark.slow
def test_the_warehouse_of_a_million_and_a_half_cells_loads_and_plans():
    grid = load_map(require(WAREHOUSE))
    assert grid.fine.occupied.size > 1_500_000 and len(grid.via_points) >= 10
    assert factor_of(grid) == 3  # 0.03 m cells merged to 0.09 m for the 0.25 m robot
    assert ways(grid) == (1, 12) and ways(grid.fine) == (1, 15)
    [warning] = [w for w in check_map(grid) if "coarsened" in w]  # and it says what it closed
    assert "less than 0.06 m to spare" in warning
    world = make_world(grid, cache=False)
    assert cycle_rank({tuple(sorted(p)) for p in world.supervisor.motions}) >= 5
