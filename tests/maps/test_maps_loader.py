"""Loading inline-grid maps: coordinates, points, zones, defaults (MAP_FORMAT.md)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from maps_testfiles import ROOM, room_doc

from varauto.maps import GridMap, MapError, load_map


def test_inline_grid_rows_are_read_top_first(map_file):
    grid = load_map(map_file(room_doc()))
    assert grid.shape == (10, 16)
    expected = np.array([[ch == "#" for ch in row] for row in ROOM])
    assert np.array_equal(grid.occupied, expected)


def test_xy_and_cell_name_the_same_cell(map_file):
    # Cell (3, 3) of a 10-row grid at 0.25 m with origin (1, -2): centre x 1.875, y -0.375.
    doc = room_doc(origin=[1.0, -2.0, 0.0])
    doc["via_points"] = {"by-cell": {"cell": [3, 3]}, "by-xy": {"xy": [1.8, -0.4]}}
    doc.update(start="by-cell", goal="by-xy")
    grid = load_map(map_file(doc))
    assert grid.via_points["by-xy"].cell == grid.via_points["by-cell"].cell == (3, 3)
    assert grid.via_xy("by-cell") == pytest.approx((1.875, -0.375))
    assert grid.origin == (1.0, -2.0)


def test_defaults_name_source_radius_and_task(map_file):
    doc = room_doc()
    del doc["name"], doc["start"], doc["goal"]
    path = map_file(doc, name="my-lab.yaml")
    grid = load_map(path)
    assert grid.name == "my-lab"
    assert grid.source == str(path)
    assert grid.robot_radius is None  # no robot.radius: the robot kind's radius is used
    assert grid.radius == 0.25
    # no task named: the two via points farthest apart (here the only two), and it says so
    assert grid.task_derived and (grid.start, grid.goal) == ("a", "b")
    assert list(grid.via_points) == ["a", "b"]


def test_robot_radius_is_read_and_changes_the_inflation(map_file):
    grid = load_map(map_file(room_doc(robot={"radius": 0.0})))
    assert grid.robot_radius == 0.0
    # Radius 0: only the occupied cells are blocked (a point robot may touch a wall).
    assert np.array_equal(grid.blocked, grid.occupied)
    # 0.3 m at 0.25 m per cell: the cell touching the wall (0 m) and the next (0.25 m away).
    wider = load_map(map_file(room_doc(robot={"radius": 0.3})))
    assert wider.blocked[1, 5] and wider.blocked[2, 5] and not wider.blocked[3, 5]


def test_zone_in_metres_covers_the_cells_it_overlaps(map_file):
    # x 1.0..1.6 overlaps columns 4, 5, 6; y 0.5..1.0 overlaps rows 6, 7 (10 rows of 0.25 m).
    zone = {"name": "rug", "rect": {"xy": [[1.6, 1.0], [1.0, 0.5]]}, "active": False}
    grid = load_map(map_file(room_doc(forbidden=[zone])))
    assert grid.zones[0].name == "rug"
    assert grid.zones[0].cells == (6, 4, 7, 6)
    assert grid.zones[0].active is False


def test_zone_in_cells_takes_corners_in_any_order_and_is_active_by_default(map_file):
    zones = [
        {"name": "stairs", "rect": {"cell": [[8, 14], [8, 13]]}},
        {"name": "short", "cell": [[1, 2], [1, 1]]},
    ]
    grid = load_map(map_file(room_doc(forbidden=zones)))
    assert grid.zones[0].cells == (8, 13, 8, 14)
    assert grid.zones[0].active is True
    assert grid.zones[1].cells == (1, 1, 1, 2)


def test_active_zone_blocks_motion(map_file):
    zone = {"name": "wet-floor", "rect": {"cell": [[4, 6], [5, 8]]}}
    grid = load_map(map_file(room_doc(forbidden=[zone])))
    assert grid.blocked[4, 6] and grid.blocked[5, 8]
    assert not grid.with_zone("wet-floor", False).blocked[4, 6]


def test_builtin_by_name_and_by_prefix():
    assert load_map("office").source == "builtin:office"
    assert load_map("builtin:office").name == "office"


def test_unknown_source_lists_the_builtins():
    with pytest.raises(MapError) as err:
        load_map("offfice")
    assert "no such file" in str(err.value) and "office" in str(err.value)


def test_a_loaded_map_is_a_gridmap_with_string_names(map_file):
    grid = load_map(map_file(room_doc()))
    assert isinstance(grid, GridMap)
    assert all(name == via.name for name, via in grid.via_points.items())


def test_numbers_with_an_exponent_and_no_dot_are_numbers(map_file):
    # PyYAML (YAML 1.1) reads 5e-2 as the string '5e-2'; a map file means the number.
    text = yaml.safe_dump(room_doc(), sort_keys=False)
    text = text.replace("resolution: 0.25", "resolution: 25e-2")
    grid = load_map(map_file(text + "robot:\n  radius: 2E-1\n"))
    assert (grid.resolution, grid.robot_radius) == (0.25, 0.2)


def test_a_quoted_exponent_is_still_text(map_file):
    text = yaml.safe_dump(room_doc(), sort_keys=False).replace("0.25", "'25e-2'")
    with pytest.raises(MapError) as err:
        load_map(map_file(text))
    assert [p.field for p in err.value.problems] == ["resolution"]
