"""The exact footprint (docs/model.md §5.1): checked against an independent brute-force
distance between squares, on random maps, for cells, doors and executed motions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from varauto.control.robots import WheeledRobot
from varauto.maps.grid import GridMap, ViaPoint, Zone
from varauto.maps.reach import connected, narrowest_cell, passage_cells, widest_radius
from varauto.supervisor.deds import Supervisor

TOL = 1e-9


def obstacle_squares(grid: GridMap) -> np.ndarray:
    """Lower-left corners (map frame, metres) of every occupied square and of the ring of
    outside cells around the grid (the outside counts as occupied)."""
    occ = np.pad(grid.occupied, 1, constant_values=True)
    rc = np.argwhere(occ) - 1
    rows, res = grid.shape[0], grid.resolution
    return np.stack([rc[:, 1] * res, (rows - 1 - rc[:, 0]) * res], axis=1)


def brute_distance(points_uv: np.ndarray, squares: np.ndarray, res: float) -> np.ndarray:
    """Exact distance from map-frame points to the nearest of the squares, by brute force."""
    gap = np.maximum(np.maximum(squares[None] - points_uv[:, None], points_uv[:, None] - (
        squares[None] + res)), 0.0)
    return np.sqrt((gap**2).sum(axis=2)).min(axis=1)


def square_to_square(grid: GridMap) -> np.ndarray:
    """Each cell's exact distance to the nearest obstacle square (by brute force)."""
    squares = obstacle_squares(grid)
    rows, cols = grid.shape
    res = grid.resolution
    out = np.zeros(grid.shape)
    for r in range(rows):
        for c in range(cols):
            lo = np.array([c * res, (rows - 1 - r) * res])
            gap = np.maximum(np.maximum(squares - (lo + res), lo - (squares + res)), 0.0)
            out[r, c] = np.sqrt((gap**2).sum(axis=1)).min()
    return out


@st.composite
def random_grids(draw: st.DrawFn) -> GridMap:
    rows, cols = draw(st.integers(4, 14)), draw(st.integers(4, 14))
    occ = np.array(draw(st.lists(st.booleans(), min_size=rows * cols, max_size=rows * cols)))
    occ = occ.reshape(rows, cols) & (np.arange(rows * cols).reshape(rows, cols) % 3 == 0)
    res = draw(st.sampled_from([0.05, 0.1, 0.2, 0.25]))
    radius = draw(st.sampled_from([0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.45]))
    return GridMap("random", occ, res, robot_radius=radius)


@settings(max_examples=60, deadline=None)
@given(grid=random_grids())
def test_a_cell_is_blocked_iff_its_square_is_closer_than_the_radius(grid):
    exact = square_to_square(grid)
    np.testing.assert_allclose(grid.obstacle_distance, exact, atol=1e-12)
    expected = grid.occupied | (exact < grid.radius - TOL) if grid.radius > 0 else grid.occupied
    np.testing.assert_array_equal(grid.inflated, expected)


@settings(max_examples=40, deadline=None)
@given(grid=random_grids(), seed=st.integers(0, 2**16))
def test_every_point_of_a_free_cell_keeps_the_radius(grid, seed):
    free = np.argwhere(~grid.inflated)
    if not len(free):
        return
    rng = np.random.default_rng(seed)
    rc = free[rng.integers(0, len(free), 200)] + rng.uniform(-0.5, 0.5, (200, 2))
    rows, res = grid.shape[0], grid.resolution
    uv = np.stack([(rc[:, 1] + 0.5) * res, (rows - rc[:, 0] - 0.5) * res], axis=1)
    dist = brute_distance(uv, obstacle_squares(grid), res)
    assert dist.min() >= grid.radius - TOL
    np.testing.assert_allclose(grid.clearance(grid.from_map_frame(uv)), dist, atol=1e-9)


def wall_with_door(door_m: float, res: float = 0.2, radius: float = 0.2) -> GridMap:
    """Two rooms 3 m deep either side of a wall, joined by a door ``door_m`` wide."""
    rows, cols = 21, 31
    occ = np.zeros((rows, cols), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    occ[:, 15] = True
    n = int(round(door_m / res))
    occ[8 : 8 + n, 15] = False
    return GridMap("door", occ, res, robot_radius=radius)


@pytest.mark.parametrize("door_m", [0.6, 0.8])
def test_doors_of_60_and_80_cm_at_20_cm_per_cell_are_open_to_a_20_cm_robot(door_m):
    grid = wall_with_door(door_m)
    assert connected(~grid.blocked, (10, 5), (10, 25))
    assert passage_cells(grid, 0.2) == 3  # 2r + one cell = 0.6 m


@pytest.mark.parametrize("door_m", [0.2, 0.4])
def test_a_door_not_wider_than_2r_plus_a_cell_is_closed(door_m):
    grid = wall_with_door(door_m)
    assert not connected(~grid.blocked, (10, 5), (10, 25))
    assert connected(~grid.occupied, (10, 5), (10, 25))


@st.composite
def worlds(draw: st.DrawFn) -> GridMap:
    """Rooms at 0.2 m per cell with a door of a real width, boxes, via points and a zone."""
    res, radius = 0.2, draw(st.sampled_from([0.1, 0.2, 0.3]))
    rows, cols = 22, 30
    occ = np.zeros((rows, cols), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    wall = draw(st.integers(10, 18))
    occ[:, wall] = True
    door, top = draw(st.integers(3, 6)), draw(st.integers(2, rows - 9))
    occ[top : top + door, wall] = False
    for _ in range(draw(st.integers(0, 3))):
        r, c = draw(st.integers(2, rows - 5)), draw(st.integers(2, cols - 5))
        occ[r : r + draw(st.integers(1, 3)), c : c + draw(st.integers(1, 3))] = True
    probe = GridMap("probe", occ, res, robot_radius=radius)
    free = np.argwhere(~probe.blocked)
    if len(free) < 4:
        occ[1:-1, 1:-1] = False
        free = np.argwhere(~GridMap("probe", occ, res, robot_radius=radius).blocked)
    picks = draw(st.lists(st.integers(0, len(free) - 1), min_size=3, max_size=4, unique=True))
    vias = {f"v{i}": ViaPoint(f"v{i}", tuple(int(x) for x in free[k])) for i, k in enumerate(picks)}
    r0, c0 = draw(st.integers(1, rows - 4)), draw(st.integers(1, cols - 4))
    zone = Zone("zone", (r0, c0, r0 + draw(st.integers(0, 3)), c0 + draw(st.integers(0, 3))))
    cells = [v.cell for v in vias.values()]
    grid = GridMap("world", occ, res, via_points=vias, robot_radius=radius, zones=(zone,))
    if any(grid.zone_blocked[c] for c in cells):
        grid = grid.with_zone("zone", False)
    return grid


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid=worlds())
def test_every_executed_motion_keeps_the_radius_from_walls_and_active_zones(grid):
    sup = Supervisor(grid, WheeledRobot(), cache=False)
    squares = obstacle_squares(sup.grid)
    rects = np.array([rect for _, rect in sup.grid.zone_rects()]).reshape(-1, 4)
    for by_pattern in sup.motions.values():
        for motion in by_pattern.values():
            for xy in (motion.path.points, motion.trajectory.poses[:, :2]):
                uv = sup.grid.to_map_frame(_dense(xy, grid.resolution / 8))
                assert brute_distance(uv, squares, grid.resolution).min() >= grid.radius - TOL
                if len(rects):
                    lo, hi = rects[None, :, :2], rects[None, :, 2:]
                    gap = np.maximum(np.maximum(lo - uv[:, None], uv[:, None] - hi), 0.0)
                    assert np.sqrt((gap**2).sum(axis=2)).min() >= grid.radius - TOL
                assert not sup.grid.zone_overlap(_dense(xy, grid.resolution / 8)).any()


def _dense(points: np.ndarray, spacing: float) -> np.ndarray:
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


@settings(max_examples=40, deadline=None)
@given(grid=random_grids(), picks=st.tuples(st.integers(0, 10**6), st.integers(0, 10**6)))
def test_the_widest_radius_connects_and_nothing_wider_does(grid, picks):
    free = np.argwhere(~grid.occupied)
    if len(free) < 2:
        return
    a, b = (tuple(int(x) for x in free[k % len(free)]) for k in picks)
    widest = widest_radius(grid, a, b)
    clear = grid.obstacle_distance
    if widest > 0:
        assert connected(clear >= widest, a, b)
        cell = narrowest_cell(grid, a, b, widest)
        assert clear[cell] == pytest.approx(widest)
    wider = clear[clear > widest]
    if len(wider) and connected(~grid.occupied, a, b):
        assert not connected(clear >= wider.min(), a, b)


def test_the_body_overlaps_a_zone_when_the_distance_is_below_the_radius():
    occ = np.zeros((10, 10), dtype=bool)
    grid = GridMap("room", occ, 0.2, robot_radius=0.2, zones=(Zone("pit", (4, 4, 5, 5)),))
    # The zone covers x 0.8..1.2 m, y 0.8..1.2 m (rows 4-5 of 10 from the top).
    points = np.array([[1.0, 1.0], [1.3, 1.0], [1.39, 1.0], [1.4, 1.0], [1.5, 1.5]])
    assert grid.zone_overlap(points).tolist() == [True, True, True, False, False]
    assert not grid.with_zone("pit", False).zone_overlap(points).any()
    # Every free cell of the inflated zone keeps the radius: cell (4, 7) is 0.2 m away.
    assert grid.zone_blocked[4, 6] and not grid.zone_blocked[4, 7]
