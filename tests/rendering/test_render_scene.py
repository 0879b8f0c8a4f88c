"""Scenes are plain JSON and carry everything a renderer needs (STYLE.md)."""

from __future__ import annotations

import json
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from varauto.maps import GridMap, ViaPoint, Zone, load_map
from varauto.rendering import decode_mask, encode_mask, map_scene
from varauto.rendering.scene import zone_rect


def small() -> GridMap:
    occupied = np.zeros((10, 12), dtype=bool)
    occupied[0, :] = occupied[:, 0] = True
    vias = {"a": ViaPoint("a", (4, 4)), "b": ViaPoint("b", (6, 8))}
    zones = (Zone("stairs", (1, 2, 3, 5), active=False),)
    return GridMap("small", occupied, 0.5, (2.0, -1.0), vias, "a", "b", 0.25, zones, "test")


def test_scene_is_plain_json():
    grid = small()
    scene = map_scene(
        grid,
        field=np.linspace(0, 1, 120).reshape(10, 12),
        paths=[np.array([[3.0, 1.0], [4.0, 2.0]])],
        arrows=[("a", "b")],
        robot=(3.0, 1.0, np.float64(0.5)),
        trail=[[3.0, 1.0], [3.1, 1.1]],
        highlight=["b"],
    )
    assert json.loads(json.dumps(scene, allow_nan=False)) == scene


def test_masks_decode_to_the_grid_and_its_margin():
    grid = load_map("office")
    scene = map_scene(grid)
    rows, cols = scene["size"]["rows"], scene["size"]["cols"]
    assert np.array_equal(decode_mask(scene["occupancy"], rows, cols), grid.occupied)
    margin = decode_mask(scene["margin"], rows, cols)
    assert np.array_equal(margin, grid.inflated & ~grid.occupied)


def test_large_map_scene_is_compact():
    scene = map_scene(load_map("building"))
    assert len(json.dumps(scene)) < 200_000  # a million cells, run-length encoded


@settings(max_examples=50, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_run_length_encoding_round_trips(mask):
    encoded = encode_mask(mask)
    assert sum(encoded["runs"]) == mask.size
    assert np.array_equal(decode_mask(encoded, *mask.shape), mask)


def test_zones_and_via_points_in_world_metres():
    scene = map_scene(small(), highlight=["b"])
    # Rows 1..3, cols 2..5 of a 10-row grid at 0.5 m from (2, -1): x 3..5, y 2..3.5.
    assert scene["zones"] == [
        {"name": "stairs", "active": False, "cells": [1, 2, 3, 5], "rect": [3.0, 2.0, 5.0, 3.5],
         "mask": False, "rects": [[3.0, 2.0, 5.0, 3.5]],
         "outline": [[3.0, 3.5, 5.0, 3.5], [3.0, 2.0, 5.0, 2.0], [3.0, 3.5, 3.0, 2.0],
                     [5.0, 3.5, 5.0, 2.0]]}
    ]  # fmt: skip
    a, b = scene["via_points"]
    assert (a["name"], a["x"], a["y"], a["start"], a["goal"]) == ("a", 4.25, 1.75, True, False)
    assert b["goal"] and b["highlight"] and not a["highlight"]
    assert scene["origin"] == [2.0, -1.0] and scene["resolution"] == 0.5


def test_paths_arrows_and_robot_are_normalised():
    grid = small()
    path_obj = SimpleNamespace(points=np.array([[3.0, 1.0], [3.5, 1.25]]))
    scene = map_scene(
        grid,
        paths=[path_obj, {"points": [[3, 1], [4, 1]], "style": "executed"}],
        arrows=[{"from": "b", "to": "a"}],
        robot={"x": 3.0, "y": 1.0},
    )
    assert scene["paths"] == [
        {"points": [[3.0, 1.0], [3.5, 1.25]], "style": "path"},
        {"points": [[3.0, 1.0], [4.0, 1.0]], "style": "executed"},
    ]
    arrow = scene["arrows"][0]
    assert arrow["from_xy"] == list(grid.via_xy("b")) and arrow["to_xy"] == list(grid.via_xy("a"))
    assert scene["robot"] == {"x": 3.0, "y": 1.0, "theta": 0.0, "radius": 0.25}


@pytest.mark.parametrize(
    "kwargs", [{"arrows": [("a", "sofa")]}, {"highlight": ["sofa"]}], ids=["arrow", "highlight"]
)
def test_unknown_via_points_are_named(kwargs):
    with pytest.raises(ValueError, match="no via point named sofa"):
        map_scene(small(), **kwargs)


def test_field_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match="shape"):
        map_scene(small(), field=np.zeros((3, 3)))


def test_field_non_finite_values_become_zero():
    field = np.ones((10, 12))
    field[0, 0] = np.nan
    scene = map_scene(small(), field=field)
    assert scene["field"]["values"][0][0] == 0.0 and scene["field"]["max"] == 1.0


def _painted(scene, rows, cols, key):
    """Rasterise a zone's ``rects`` (cell counts) or ``outline`` (unit edges) back to cells."""
    res, (ox, oy) = scene["resolution"], scene["origin"]
    to_col = lambda x: round((x - ox) / res)  # noqa: E731
    to_row = lambda y: rows - round((y - oy) / res)  # noqa: E731 - a corner row from the top
    zone = scene["zones"][0]
    if key == "rects":
        out = np.zeros((rows, cols), dtype=int)
        for x0, y0, x1, y1 in zone["rects"]:
            out[to_row(y1) : to_row(y0), to_col(x0) : to_col(x1)] += 1
        return out
    edges = set()
    for xa, ya, xb, yb in zone["outline"]:
        ra, ca, rb, cb = to_row(ya), to_col(xa), to_row(yb), to_col(xb)
        for k in range(abs(rb - ra) + abs(cb - ca)):
            step = (min(ra, rb) + k, ca) if ca == cb else (ra, min(ca, cb) + k)
            edges.add((step, ca == cb))
    return edges


@settings(max_examples=40, deadline=None)
@given(arrays(bool, (6, 7)))
def test_a_mask_zone_is_drawn_as_rectangles_that_tile_it_and_its_outline(cells):
    cells[2, 3] = True
    grid = replace(small(), zones=(Zone("keepout", (2, 3, 7, 9), True, cells),))
    scene = map_scene(grid)
    zone = scene["zones"][0]
    assert zone["mask"] and zone["active"]
    expected = grid.zone_mask()
    assert np.array_equal(_painted(scene, 10, 12, "rects"), expected.astype(int))
    padded = np.pad(expected, 1)
    across = np.argwhere(padded[1:, 1:-1] != padded[:-1, 1:-1])  # horizontal unit edges
    down = np.argwhere(padded[1:-1, 1:] != padded[1:-1, :-1])  # vertical unit edges
    want = {((int(r), int(c)), False) for r, c in across}
    want |= {((int(r), int(c)), True) for r, c in down}
    assert _painted(scene, 10, 12, "outline") == want
    assert zone["rect"] == zone_rect(grid, grid.zones[0])


def test_a_keepout_polygon_on_a_large_map_keeps_the_scene_small():
    grid = load_map("building")
    rows, cols = grid.shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    polygon = (xx - 300) ** 2 / 200**2 + (yy - 400) ** 2 / 120**2 < 1  # a 20 m x 12 m ellipse
    zone = Zone("keepout", (0, 0, rows - 1, cols - 1), False, polygon)
    scene = map_scene(replace(grid, zones=(*grid.zones, zone)))
    assert len(json.dumps(scene["zones"][-1])) < 40_000
    assert len(json.dumps(scene)) < 200_000
