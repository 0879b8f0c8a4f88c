"""Zones as arbitrary sets of cells (keepout masks): resampling, tiling and every zone query
exact against brute force (docs/maps.md, "Keepout masks"; docs/model.md §5.2)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from varauto.maps import GridMap, MapError, Zone, check_map, masks

TOL = 1e-8


def bool_masks(max_side: int = 10) -> st.SearchStrategy[np.ndarray]:
    return arrays(bool, st.tuples(st.integers(1, max_side), st.integers(1, max_side)))


@settings(max_examples=80, deadline=None)
@given(bool_masks())
def test_tiles_are_disjoint_and_cover_the_mask_exactly(mask):
    count = np.zeros(mask.shape, dtype=int)
    for r0, c0, r1, c1 in masks.tile(mask):
        assert r0 <= r1 and c0 <= c1
        count[r0 : r1 + 1, c0 : c1 + 1] += 1
    assert np.array_equal(count, mask.astype(int))


@settings(max_examples=80, deadline=None)
@given(bool_masks())
def test_the_outline_is_every_edge_between_a_zone_cell_and_another_once(mask):
    padded = np.pad(mask, 1)
    across = np.zeros((mask.shape[0] + 1, mask.shape[1]), dtype=int)
    down = np.zeros((mask.shape[0], mask.shape[1] + 1), dtype=int)
    for ra, ca, rb, cb in masks.outline(mask):
        assert (ra == rb) != (ca == cb)  # straight, not a point
        if ra == rb:
            across[ra, ca:cb] += 1
        else:
            down[ra:rb, ca] += 1
    assert np.array_equal(across, (padded[1:, 1:-1] != padded[:-1, 1:-1]).astype(int))
    assert np.array_equal(down, (padded[1:-1, 1:] != padded[1:-1, :-1]).astype(int))


# ------------------------------------------------------------------------- resampling
def overlap(lo_a, hi_a, lo_b, hi_b):
    return np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b)


def brute_resample(occupied, res_m, corner, shape, res):
    """Per map cell, the largest overlap (the smaller of its two sides) with any occupied
    mask cell: > 0 overlaps with area, < 0 is apart."""
    rows, cols = shape
    mr, mc = np.nonzero(occupied)
    mu0 = corner[0] + mc * res_m
    mv0 = corner[1] + (occupied.shape[0] - 1 - mr) * res_m
    best = np.full(shape, -np.inf)
    for r in range(rows):
        for c in range(cols):
            u = overlap(c * res, (c + 1) * res, mu0, mu0 + res_m)
            v = overlap((rows - 1 - r) * res, (rows - r) * res, mv0, mv0 + res_m)
            if len(u):
                best[r, c] = np.minimum(u, v).max()
    return best


@st.composite
def mask_layouts(draw):
    res = draw(st.sampled_from([0.1, 0.2, 0.25, 0.3]))
    mask_res = draw(st.sampled_from([0.05, 0.07, 0.1, 0.2, 0.25, 0.5, 0.6]))
    occupied = draw(bool_masks(12))
    corner = (draw(st.floats(-1.0, 2.0)), draw(st.floats(-1.0, 2.0)))
    shape = (draw(st.integers(2, 10)), draw(st.integers(2, 10)))
    return occupied, mask_res, corner, shape, res


@settings(max_examples=150, deadline=None)
@given(mask_layouts())
def test_a_map_cell_is_in_the_zone_iff_it_overlaps_an_occupied_mask_cell(layout):
    occupied, mask_res, corner, shape, res = layout
    zone = masks.resample(occupied, mask_res, corner, shape, res)
    best = brute_resample(occupied, mask_res, corner, shape, res)
    assert zone.shape == shape
    assert zone[best > TOL].all()  # overlaps with area: in the zone (conservative)
    assert not zone[best < -TOL].any()  # apart: not in it (a touch either way)


@settings(max_examples=100, deadline=None)
@given(mask_layouts(), st.lists(st.tuples(st.floats(0.001, 0.999), st.floats(0.001, 0.999)),
                                min_size=1, max_size=5))  # fmt: skip
def test_every_point_the_mask_keeps_out_lies_in_a_zone_cell(layout, fractions):
    occupied, mask_res, corner, shape, res = layout
    grid = GridMap("g", np.zeros(shape, dtype=bool), res)
    zone = masks.resample(occupied, mask_res, corner, shape, res)
    for mr, mc in np.argwhere(occupied):
        for fu, fv in fractions:
            u = corner[0] + (mc + fu) * mask_res
            v = corner[1] + (occupied.shape[0] - 1 - mr + fv) * mask_res
            row, col = grid.world_to_cell(u, v)
            if grid.in_bounds(row, col):
                assert zone[row, col], f"mask point ({u}, {v}) is in no zone cell"


def test_a_mask_on_the_maps_own_grid_gives_its_own_cells():
    occupied = np.random.default_rng(3).random((17, 23)) < 0.3
    assert np.array_equal(masks.resample(occupied, 0.05, (0.0, 0.0), (17, 23), 0.05), occupied)


def test_a_finer_aligned_mask_marks_the_coarse_cells_it_touches():
    fine = np.zeros((20, 20), dtype=bool)
    fine[0, 0] = fine[12, 7] = True  # 0.05 m cells on a 0.25 m map: 5 x 5 per coarse cell
    zone = masks.resample(fine, 0.05, (0.0, 0.0), (4, 4), 0.25)
    assert np.argwhere(zone).tolist() == [[0, 0], [2, 1]]
    # Shifted 0.125 m to the right, fine cell (12, 7) covers x 0.475..0.525 m: it straddles
    # coarse columns 1 and 2, and both are in the zone. Cell (0, 0) stays in column 0.
    shifted = masks.resample(fine, 0.05, (0.125, 0.0), (4, 4), 0.25)
    assert np.argwhere(shifted).tolist() == [[0, 0], [2, 1], [2, 2]]


def test_a_coarser_mask_cell_covers_every_map_cell_under_it():
    coarse = np.array([[True]])
    zone = masks.resample(coarse, 0.5, (0.1, 0.1), (6, 6), 0.2)
    # x, y 0.1..0.6: columns 0..2, rows from the bottom 0..2 (rows 3..5 from the top).
    assert np.argwhere(zone).tolist() == [[r, c] for r in (3, 4, 5) for c in (0, 1, 2)]


# -------------------------------------------------------------------- zone queries
@st.composite
def mask_zone_maps(draw):
    rows, cols = draw(st.integers(6, 14)), draw(st.integers(6, 14))
    res = draw(st.sampled_from([0.1, 0.25]))
    radius = draw(st.sampled_from([0.0, 0.1, 0.2, 0.3, 0.55]))
    mask = draw(arrays(bool, (draw(st.integers(1, 5)), draw(st.integers(1, 5)))))
    if not mask.any():
        mask[0, 0] = True
    r0, c0 = draw(st.integers(0, rows - mask.shape[0])), draw(st.integers(0, cols - mask.shape[1]))
    cells = (r0, c0, r0 + mask.shape[0] - 1, c0 + mask.shape[1] - 1)
    zones = (Zone("m", cells, True, mask), Zone("r", (0, 0, 1, 1), draw(st.booleans())))
    return GridMap("g", np.zeros((rows, cols), dtype=bool), res, robot_radius=radius, zones=zones)


@settings(max_examples=80, deadline=None)
@given(mask_zone_maps())
def test_every_zone_query_is_exact_for_a_mask_zone(grid):
    zone = grid.zones[0]
    cells = np.zeros(grid.shape, dtype=bool)
    r0, c0, r1, c1 = zone.cells
    cells[r0 : r1 + 1, c0 : c1 + 1] = zone.mask
    alone = grid.with_zone("r", False)
    assert np.array_equal(alone.zone_mask(), cells)
    # Blocked: the exact square-to-square rule of §5.1, by brute force over the zone's cells.
    zone_cells = np.argwhere(cells)
    for row, col in np.ndindex(grid.shape):
        d = np.hypot(*np.maximum(np.abs(zone_cells - (row, col)) - 1, 0).T).min()
        blocked = bool(cells[row, col]) or d * grid.resolution + 1e-9 < grid.radius
        assert alone.zone_blocked[row, col] == blocked
        assert ("m" in alone.zones_blocking(row, col)) == blocked
        assert ("m" in grid.zones_containing(row, col)) == bool(cells[row, col])


@settings(max_examples=60, deadline=None)
@given(mask_zone_maps(), st.lists(st.tuples(st.floats(0, 1.4), st.floats(0, 1.4)), min_size=1,
                                  max_size=20))  # fmt: skip
def test_the_body_overlaps_a_mask_zone_when_a_cell_of_it_is_closer_than_the_radius(grid, xy):
    alone = grid.with_zone("r", False)
    points = np.array(xy)
    rows, res = grid.shape[0], grid.resolution
    squares = [(c * res, (rows - 1 - r) * res, (c + 1) * res, (rows - r) * res)
               for r, c in np.argwhere(alone.zone_mask())]  # fmt: skip
    sq = np.array(squares)
    p = points[:, None]
    gap = np.maximum(np.maximum(sq[None, :, :2] - p, p - sq[None, :, 2:]), 0)
    distance = np.sqrt((gap**2).sum(axis=2)).min(axis=1)
    expected = distance + 1e-9 < grid.radius if grid.radius > 0 else distance <= 0
    assert alone.zone_overlap(points).tolist() == expected.tolist()


def test_mask_zones_compare_hash_and_key_by_their_cells():
    a = np.array([[True, False], [True, True]])
    b = np.array([[True, True], [False, True]])
    za, zb = Zone("k", (2, 2, 3, 3), True, a), Zone("k", (2, 2, 3, 3), True, b)
    assert za != zb and hash(za) != hash(zb) and repr(za) != repr(zb)
    assert za == Zone("k", (2, 2, 3, 3), True, a.copy()) and za != Zone("k", (2, 2, 3, 3))
    padded = Zone("k", (1, 2, 4, 4), True, np.pad(a, ((1, 1), (0, 1))))  # the same cells
    assert padded == za and padded.cells == (2, 2, 3, 3)
    occ = np.zeros((8, 8), dtype=bool)
    grids = [GridMap("g", occ, 0.25, zones=(z,)) for z in (za, zb, Zone("k", (2, 2, 3, 3)))]
    assert len({g.content_key for g in grids}) == 3
    assert not za.mask.flags.writeable  # frozen like the zone: a cache can never go stale
    off = grids[0].with_zone("k", False).zones[0]
    assert off.mask_digest == za.mask_digest and not off.active
    assert np.array_equal(off.mask, a)


def test_check_map_refuses_a_mask_of_the_wrong_shape_or_without_cells():
    occ = np.zeros((8, 8), dtype=bool)
    vias = {}
    for zone, words in [
        (Zone("k", (1, 1, 2, 2), True, np.ones((3, 2), dtype=bool)), "need (2, 2)"),
        (Zone("k", (1, 1, 2, 2), True, np.zeros((2, 2), dtype=bool)), "no area"),
    ]:
        with pytest.raises(MapError) as err:
            check_map(GridMap("g", occ, 0.25, via_points=vias, zones=(zone,)))
        assert [p.field for p in err.value.problems] == ["forbidden[0]"]
        assert words in err.value.problems[0].reason
