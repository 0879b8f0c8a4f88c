"""check_map and summarize on maps built in code (the public checker, STYLE.md)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from varauto.maps import GridMap, MapError, ViaPoint, Zone, check_map, load_map, summarize


def room(**kw) -> GridMap:
    occupied = np.zeros((12, 20), dtype=bool)
    occupied[:, 10] = kw.pop("split", False)
    vias = {n: ViaPoint(n, c) for n, c in kw.pop("vias", {"a": (5, 4), "b": (5, 15)}).items()}
    return GridMap("room", occupied, 0.25, via_points=vias, start="a", goal="b", **kw)


def fields_of(grid: GridMap) -> list[str]:
    with pytest.raises(MapError) as err:
        check_map(grid)
    return [p.field for p in err.value.problems]


def test_a_good_map_has_no_warnings():
    assert check_map(room()) == []


def test_via_points_in_walls_margins_and_zones_are_errors():
    vias = {"a": (5, 4), "b": (5, 15), "wall": (5, 10), "edge": (0, 3), "zoned": (8, 6)}
    grid = room(split=True, vias=vias, zones=(Zone("z", (7, 5, 9, 7)),))
    assert fields_of(grid) == ["via_points.wall", "via_points.edge", "via_points.zoned"]


def test_toggling_a_zone_off_makes_the_via_point_valid():
    grid = room(vias={"a": (5, 4), "b": (5, 15)}, zones=(Zone("z", (4, 3, 6, 5)),))
    assert fields_of(grid) == ["via_points.a"]
    assert check_map(grid.with_zone("z", False)) == []


def test_bad_frame_is_reported_before_anything_else():
    grid = replace(room(), resolution=0.0, robot_radius=-1.0)
    assert fields_of(grid) == ["resolution", "robot.radius"]


def test_zone_outside_and_duplicate_names():
    zones = (Zone("z", (0, 0, 1, 1), False), Zone("z", (10, 18, 12, 19), False))
    assert fields_of(room(zones=zones)) == ["forbidden[1].name", "forbidden[1]"]


def test_start_equal_to_goal_is_an_error():
    assert fields_of(replace(room(), goal="a")) == ["goal"]


def test_cut_off_via_points_are_warnings():
    grid = room(split=True, vias={"a": (5, 4), "c": (8, 4), "b": (5, 15)})
    warnings = check_map(grid)
    assert len(warnings) == 2
    assert warnings[0].startswith("<memory>: via_points.b: no other via point can reach it")
    assert "'b' cannot be reached from start 'a'" in warnings[1]


def test_summary_names_what_a_user_needs():
    text = summarize(load_map("office"))
    for words in (
        "office (builtin:office)",
        "50 x 50 cells (12.5 m x 12.5 m)",
        "0.25 m per cell",
        "free after inflating",
        "12 via points: room-nw,",
        "start room-nw, goal room-se",
        "kitchen-stove (inactive)",
        "No warnings",
    ):
        assert words in text
    assert "\n" not in text


def test_summary_counts_warnings():
    grid = room(split=True)  # a and b each cut off, and the goal unreachable: 3 warnings
    assert len(check_map(grid)) == 3
    assert summarize(grid).endswith("3 warnings.")


def test_two_via_points_in_one_cell_are_a_warning():
    # Two SMDP states joined by a motion of zero time: almost certainly a typo in the map.
    grid = room(vias={"a": (5, 4), "b": (5, 15), "also-a": (5, 4)})
    assert check_map(grid) == [
        "<memory>: via_points.also-a: shares cell (5, 4) with via point 'a' "
        "(a motion between them takes no time)"
    ]
    assert summarize(grid).endswith("1 warning.")
