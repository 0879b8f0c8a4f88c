"""write_ros: ROS map_server files that load back exactly, written atomically."""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from varauto.maps import GridMap, MapError, ViaPoint, Zone, load_map, masks, write_ros


@st.composite
def maps(draw) -> GridMap:
    """Random grids with via points on free cells and zones that leave them free."""
    rows, cols = draw(st.integers(8, 24)), draw(st.integers(8, 24))
    seed = draw(st.integers(0, 2**32 - 1))
    occupied = np.random.default_rng(seed).random((rows, cols)) < draw(st.floats(0.0, 0.25))
    frame = GridMap(
        "frame",
        occupied,
        resolution=draw(st.sampled_from([0.05, 0.1, 0.25, 1.0])),
        origin=(draw(st.floats(-50, 50)), draw(st.floats(-50, 50))),
        robot_radius=0.0,
    )
    free = np.argwhere(~frame.inflated)
    if len(free) < 2:
        occupied[:] = False
        frame = GridMap("frame", occupied, frame.resolution, frame.origin, robot_radius=0.0)
        free = np.argwhere(~frame.inflated)
    picks = draw(st.lists(st.integers(0, len(free) - 1), min_size=2, max_size=6, unique=True))
    cells = [(int(free[k][0]), int(free[k][1])) for k in picks]
    vias = {f"v{i}": ViaPoint(f"v{i}", cell) for i, cell in enumerate(cells)}
    zones = []
    for i in range(draw(st.integers(0, 3))):
        r0, r1 = sorted(draw(st.lists(st.integers(0, rows - 1), min_size=2, max_size=2)))
        c0, c1 = sorted(draw(st.lists(st.integers(0, cols - 1), min_size=2, max_size=2)))
        zone = Zone(f"z{i}", (r0, c0, r1, c1))
        if draw(st.booleans()):  # a keepout mask: any cells, cut to their bounding box
            cells = np.random.default_rng(seed + i).random((r1 - r0 + 1, c1 - c0 + 1)) < 0.5
            cells[draw(st.integers(0, r1 - r0)), draw(st.integers(0, c1 - c0))] = True
            (a, b, c, d), inside = masks.crop(cells)
            zone = Zone(f"z{i}", (r0 + a, c0 + b, r0 + c, c0 + d), True, inside)
        covers = any(zone.contains(*v.cell) for v in vias.values())
        zones.append(replace(zone, active=not covers and draw(st.booleans())))
    names = list(vias)
    return GridMap(
        draw(st.sampled_from(["lab", "floor 2", "yes"])),
        occupied,
        frame.resolution,
        frame.origin,
        via_points=vias,
        start=names[0],
        goal=draw(st.sampled_from([None, names[-1]])),
        robot_radius=0.0,
        zones=tuple(zones),
    )


@settings(max_examples=40, deadline=None)
@given(maps())
def test_write_then_load_gives_the_same_map(grid):
    with tempfile.TemporaryDirectory() as folder:
        back = load_map(write_ros(grid, Path(folder) / "out.yaml"))
    assert np.array_equal(back.occupied, grid.occupied)
    assert back.name == grid.name
    assert back.resolution == grid.resolution and back.origin == grid.origin
    assert back.robot_radius == grid.robot_radius
    assert dict(back.via_points) == dict(grid.via_points)
    assert back.start == grid.start
    if grid.goal is not None:
        assert back.goal == grid.goal and not back.task_derived
    else:  # a start alone: the via point farthest from it becomes the goal, if any
        assert back.goal is None or (back.task_derived and back.goal != back.start)
    assert back.zones == grid.zones
    assert back.content_key == grid.content_key


def test_builtin_map_round_trips_with_its_radius(tmp_path):
    office = load_map("office")
    back = load_map(write_ros(office, tmp_path / "office.yaml"))
    assert back.robot_radius == 0.25 and back.zones == office.zones
    assert np.array_equal(back.blocked, office.blocked)


def test_files_are_in_ros_map_server_form(tmp_path):
    write_ros(load_map("loop"), tmp_path / "loop.yaml")
    doc = yaml.safe_load((tmp_path / "loop.yaml").read_text())
    assert doc["image"] == "loop.pgm" and doc["negate"] == 0
    assert {"resolution", "origin", "occupied_thresh", "free_thresh"} <= set(doc)
    assert (tmp_path / "loop.pgm").read_bytes().startswith(b"P5")


def test_invalid_map_is_not_written(tmp_path):
    grid = load_map("loop")
    bad = GridMap("bad", grid.occupied, grid.resolution, via_points={"a": ViaPoint("a", (0, 0))})
    with pytest.raises(MapError):
        write_ros(bad, tmp_path / "bad.yaml")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_write_leaves_the_old_files_and_no_temporary_file(tmp_path, monkeypatch):
    target = write_ros(load_map("loop"), tmp_path / "map.yaml")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr("varauto.outputs.os.replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        write_ros(load_map("office"), target)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_missing_folders_are_created_as_in_the_docs(tmp_path):
    # docs/maps.md: write_ros(grid, "out/office.yaml") in a folder without out/.
    path = write_ros(load_map("office"), tmp_path / "out" / "office.yaml")
    assert sorted(p.name for p in path.parent.iterdir()) == ["office.pgm", "office.yaml"]
    assert load_map(path).via_points == load_map("office").via_points


def test_a_mask_zone_is_written_as_a_nav2_keepout_mask_on_the_maps_grid(tmp_path):
    occ = np.zeros((6, 8), dtype=bool)
    cells = np.array([[True, False, False], [True, True, False]])
    vias = {"a": ViaPoint("a", (0, 0)), "b": ViaPoint("b", (5, 7))}
    zones = (Zone("box", (0, 6, 0, 7)), Zone("bench", (2, 3, 3, 5), False, cells))
    grid = GridMap("lab", occ, 0.5, (1.0, 2.0), vias, "a", "b", 0.0, zones, yaw=0.25)
    doc = yaml.safe_load(write_ros(grid, tmp_path / "lab.yaml").read_text())
    assert doc["forbidden"][1] == {"name": "bench", "mask": "lab-keepout-1.yaml", "active": False}
    header = yaml.safe_load((tmp_path / "lab-keepout-1.yaml").read_text())
    assert header == {"image": "lab-keepout-1.pgm", "resolution": 0.5, "origin": [1.0, 2.0, 0.25],
                      "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196,
                      "mode": "trinary"}  # fmt: skip
    pixels = np.asarray(Image.open(tmp_path / "lab-keepout-1.pgm"))
    assert pixels.shape == (6, 8) and set(np.unique(pixels)) == {0, 254}
    assert np.array_equal(pixels[2:4, 3:6] == 0, cells) and (pixels == 0).sum() == 3
    back = load_map(tmp_path / "lab.yaml")
    assert back.zones == grid.zones and back.content_key == grid.content_key
