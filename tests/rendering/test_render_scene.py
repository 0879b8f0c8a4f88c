"""Scenes are plain JSON and carry everything a renderer needs (STYLE.md)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from varauto.maps import GridMap, ViaPoint, Zone, load_map
from varauto.rendering import decode_mask, encode_mask, map_scene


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
        {"name": "stairs", "active": False, "cells": [1, 2, 3, 5], "rect": [3.0, 2.0, 5.0, 3.5]}
    ]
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
