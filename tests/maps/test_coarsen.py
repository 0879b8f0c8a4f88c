"""Fine maps on a grid no finer than the footprint needs (docs/model.md §5.3): the coarse
grid is safe for the file's obstacles, keeps every place and every way round with room to
spare, and gives the file's grid back when written."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import ndimage
from topology_testmaps import courtyard, two_rooms

from varauto.control.robots import LeggedRobot, WheeledRobot, fit_robot
from varauto.maps import GridMap, ViaPoint, Zone, check_map, load_map, write_ros
from varauto.maps.coarsen import (
    at_file_resolution,
    block_any,
    coarsened,
    factor_for,
    factor_of,
    merged,
    ways,
)
from varauto.maps.topology import with_topology


def file_cells(coarse: GridMap, fine: GridMap, k: int, mask: np.ndarray) -> np.ndarray:
    """``mask`` of the coarse grid, as the file's cells it covers."""
    top = (-fine.shape[0]) % k
    grown = np.kron(mask, np.ones((k, k), dtype=bool))
    return grown[top : top + fine.shape[0], : fine.shape[1]]


@st.composite
def fine_maps(draw) -> GridMap:
    rows, cols = draw(st.integers(30, 80)), draw(st.integers(30, 80))
    occ = np.zeros((rows, cols), dtype=bool)
    for _ in range(draw(st.integers(0, 10))):
        r, c = draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1))
        occ[r : r + draw(st.integers(1, 12)), c : c + draw(st.integers(1, 12))] = True
    zones = []
    if draw(st.booleans()):
        r, c = draw(st.integers(0, rows - 2)), draw(st.integers(0, cols - 2))
        mask = np.array(draw(st.lists(st.booleans(), min_size=4, max_size=4))).reshape(2, 2)
        if mask.any():
            zones.append(Zone("keepout", (r, c, r + 1, c + 1), True, mask))
    return GridMap("fine", occ, 0.03, robot_radius=draw(st.sampled_from([0.1, 0.2, 0.25])),
                   zones=tuple(zones))


@settings(max_examples=40, deadline=None)
@given(fine_maps(), st.integers(2, 4))
def test_every_free_cell_of_a_merged_grid_keeps_the_radius_from_the_files_obstacles(fine, k):
    coarse = merged(fine, k)
    assert coarse.resolution == pytest.approx(k * fine.resolution)
    # the coarse obstacles and zones cover the file's, so a coarse free cell lies in free
    # file cells: every point of it keeps the radius from every obstacle of the file
    assert not (fine.occupied & ~file_cells(coarse, fine, k, coarse.occupied)).any()
    assert not (fine.zone_mask() & ~file_cells(coarse, fine, k, coarse.zone_mask())).any()
    assert not (fine.blocked & file_cells(coarse, fine, k, ~coarse.blocked)).any()
    # the world frame is the same: a cell's centre falls inside the block that holds it
    for row, col in [(0, 0), (fine.shape[0] - 1, fine.shape[1] - 1), (fine.shape[0] // 2, 3)]:
        x, y = fine.cell_to_world(row, col)
        r, c = coarse.world_to_cell(x, y)
        assert file_cells(coarse, fine, k, np.eye(1, coarse.occupied.size, r * coarse.shape[1]
                                                  + c, dtype=bool).reshape(coarse.shape))[row, col]


def test_blocks_are_set_when_any_cell_is_and_the_grid_is_padded_at_the_top_and_right():
    mask = np.zeros((5, 4), dtype=bool)
    mask[4, 0] = True  # the lower-left cell: the origin's block
    out = block_any(mask, 2, pad=True)
    assert out.shape == (3, 2)
    assert out[2, 0] and out[0].all()  # the top row of blocks sticks out of the grid
    assert not out[1:, 1].any()


def test_the_factor_keeps_the_radius_over_two_and_a_half_cells():
    assert factor_for(0.03, 0.25) == 3 and factor_for(0.05, 0.25) == 2
    assert factor_for(0.1, 0.25) == 1 and factor_for(0.25, 0.25) == 1
    assert factor_for(0.02, 0.2) == 4


def test_a_fine_building_is_coarsened_and_keeps_its_places_and_ways_round():
    fine = courtyard(0.03)
    coarse = coarsened(fine)
    assert factor_of(coarse) == 3 and coarse.resolution == pytest.approx(0.09)
    assert ways(coarse) == ways(fine) == (1, 1)  # one floor, one way round the courtyard
    derived = with_topology(coarse)
    assert len(derived.via_points) == len(with_topology(courtyard(0.1)).via_points)


def test_a_door_with_two_centimetres_to_spare_stays_open():
    vias = {"west": ViaPoint("west", (70, 80)), "east": ViaPoint("east", (70, 260))}
    fine = replace(two_rooms(0.03, door=0.57), via_points=vias)
    labels, _ = ndimage.label(~fine.blocked)
    assert labels[70, 80] == labels[70, 260] > 0  # the robot fits through the door
    coarse = coarsened(fine)
    labels, _ = ndimage.label(~coarse.blocked)
    assert labels[coarse.via_points["west"].cell] == labels[coarse.via_points["east"].cell] > 0
    bare = coarsened(two_rooms(0.03, door=0.57))
    assert ways(bare)[0] == ways(two_rooms(0.03, door=0.57))[0] == 1  # no room cut off


def test_a_way_round_with_less_room_than_a_coarse_cell_is_closed_with_a_warning(tmp_path):
    fine = two_rooms(0.03, door=1.0, pillars=0.57)  # 2 cm to spare between the pillars
    assert ways(fine) == (1, 2)
    path = write_ros(with_topology(fine), tmp_path / "rooms.yaml")
    grid = load_map(path)
    assert factor_of(grid) == 3 and ways(grid) == (1, 1)
    [warning] = [w for w in check_map(grid) if "coarsened" in w]
    assert "coarsened 3x (0.03 m -> 0.09 m cells)" in warning
    assert "less than 0.06 m to spare" in warning and "2 holes" in warning
    wide = write_ros(with_topology(two_rooms(0.03, door=1.0, pillars=0.9)), tmp_path / "w.yaml")
    assert ways(load_map(wide)) == (1, 2)  # with room to spare the way round is kept


def test_a_coarsened_map_is_written_on_the_files_grid_and_loads_back_the_same(tmp_path):
    fine = with_topology(two_rooms(0.03, door=1.0))
    mask = np.ones((7, 5), dtype=bool)
    fine = replace(fine, zones=(Zone("shelf", (20, 30, 26, 34), True, mask),
                                Zone("dock", (90, 200, 100, 230), False)))
    first = load_map(write_ros(fine, tmp_path / "a.yaml"))
    assert factor_of(first) == 3
    again = write_ros(first, tmp_path / "b.yaml")
    back = load_map(again)
    assert load_map(again).fine.resolution == 0.03  # the file keeps its 0.03 m cells
    assert np.array_equal(back.occupied, first.occupied)
    assert {n: v.cell for n, v in back.via_points.items()} == \
        {n: v.cell for n, v in first.via_points.items()}
    assert [(z.name, z.cells, z.active) for z in back.zones] == \
        [(z.name, z.cells, z.active) for z in first.zones]
    assert not (fine.zone_mask(False) & ~file_cells(first, fine, 3, first.zone_mask(False))).any()
    assert at_file_resolution(first).shape == fine.shape


def test_a_smaller_robot_gets_the_grid_its_own_footprint_needs(tmp_path):
    grid = load_map(write_ros(replace(with_topology(courtyard(0.03)), robot_radius=None),
                              tmp_path / "c.yaml"))
    wheeled, _ = fit_robot(grid, WheeledRobot())
    legged, _ = fit_robot(grid, LeggedRobot())  # radius 0.2 m: 0.06 m cells
    assert factor_of(wheeled) == 3 and factor_of(legged) == 2
    assert legged.resolution == pytest.approx(0.06) and legged.radius == 0.2
    assert all(not legged.blocked[v.cell] for v in legged.via_points.values())
    assert fit_robot(legged, WheeledRobot(), radius=0.25)[0].resolution == pytest.approx(0.09)
