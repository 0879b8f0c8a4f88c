"""The built-in maps are valid, connected, and shaped like the paper's maps."""

from __future__ import annotations

import numpy as np
import pytest

from varauto.maps import builtin_names, check_map, load_map
from varauto.maps.check import components


def crosses_wall(grid, a: str, b: str) -> bool:
    """Whether the straight segment between two via points passes an occupied cell."""
    (ax, ay), (bx, by) = grid.via_xy(a), grid.via_xy(b)
    t = np.linspace(0.0, 1.0, 400)[:, None]
    cells = grid.world_to_cells(np.hstack([ax + t * (bx - ax), ay + t * (by - ay)]))
    return bool(grid.occupied[cells[:, 0], cells[:, 1]].any())


def test_the_builtins_are_there():
    assert {"office", "loop", "mavhome-lab", "building"} <= set(builtin_names())


@pytest.mark.parametrize("name", builtin_names())
def test_builtin_passes_the_checker_without_warnings(name):
    grid = load_map(name)
    assert check_map(grid) == []
    assert grid.start in grid.via_points and grid.goal in grid.via_points
    assert grid.robot_radius == 0.25


@pytest.mark.parametrize("name", builtin_names())
def test_all_via_points_are_mutually_reachable(name):
    grid = load_map(name)
    comp = components(grid)
    assert set(comp) == set(grid.via_points)
    assert len(set(comp.values())) == 1


@pytest.mark.parametrize("name", ["office", "loop", "mavhome-lab"])
def test_small_maps_are_the_papers_grid(name):
    grid = load_map(name)
    assert grid.shape == (50, 50) and grid.resolution == 0.25
    assert 6 <= len(grid.via_points) <= 14


def test_office_has_a_via_point_hidden_behind_the_cubicle():
    office = load_map("office")
    x, y = office.via_xy("cubicle")
    assert x < 6.25 and y < 6.25  # the bottom-left room
    assert crosses_wall(office, "room-sw", "cubicle")  # the cubicle hides it from the door
    assert [z.name for z in office.zones] == ["kitchen-stove"]


def test_mavhome_lab_matches_figure_9():
    lab = load_map("mavhome-lab")
    assert sorted(lab.via_points) == ["start"] + [f"via-00{i}" for i in range(1, 6)]
    assert (lab.start, lab.goal) == ("start", "via-005")
    assert crosses_wall(lab, "start", "via-005")
    xy = np.array([lab.via_xy(n) for n in lab.via_points])
    clearance = dict(zip(lab.via_points, lab.clearance(xy), strict=True))
    assert min(clearance, key=clearance.get) == "via-003"


def test_loop_side_room_is_off_the_direct_route():
    loop = load_map("loop")
    hall_y = loop.via_xy("hall-mid")[1]
    side = [n for n in loop.via_points if loop.via_xy(n)[1] > hall_y + 2.0]
    assert len(side) >= 2 and loop.start not in side and loop.goal not in side


def test_building_is_large_and_in_ros_form():
    building = load_map("building")
    rows, cols = building.fine.shape  # the file's grid; the footprint needs 0.1 m cells
    assert rows >= 1000 and cols >= 1000 and building.fine.resolution == 0.05
    assert building.shape == (500, 500) and building.resolution == 0.1
    assert 10 <= len(building.via_points) <= 20
    assert building.origin == (-25.0, -25.0)
    assert (~building.blocked).mean() > 0.5  # room for random goals
