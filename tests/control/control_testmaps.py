"""Test maps for the control layer, built as ``GridMap`` (ASCII rows, random rectangles)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import strategies as st

from varauto.maps.grid import GridMap, ViaPoint

# '#' obstacle, '.' free, a letter a via point named ``via-<letter>`` (on a free cell).
OFFICE = [
    "########################################",
    "#..............#.......................#",
    "#..............#.......................#",
    "#..a...........#...............b.......#",
    "#..............#.......................#",
    "#..............#.......................#",
    "#..............#.......................#",
    "#..............................#########",
    "#..............................#.......#",
    "#..............#...............#...g...#",
    "#..............#...............#.......#",
    "#########.....##########.....###.......#",
    "#..............#.......................#",
    "#..............#.......................#",
    "#...d..........#.........c.............#",
    "#..............#.......................#",
    "#..............#.......................#",
    "#..............#########.....###########",
    "#......................................#",
    "#......................................#",
    "#......e...........................f...#",
    "#......................................#",
    "#......................................#",
    "########################################",
]


def ascii_map(
    rows: list[str], *, resolution: float = 0.25, robot_radius: float = 0.1, name: str = "test"
) -> GridMap:
    """A ``GridMap`` from ASCII rows; letters become via points ``via-<letter>``."""
    occupied = np.array([[ch == "#" for ch in row] for row in rows], dtype=bool)
    via = {
        f"via-{ch}": ViaPoint(f"via-{ch}", (r, c))
        for r, row in enumerate(rows)
        for c, ch in enumerate(row)
        if ch.isalpha()
    }
    return GridMap(
        name=name,
        occupied=occupied,
        resolution=resolution,
        via_points=via,
        robot_radius=robot_radius,
    )


def rect_map(
    rows: int, cols: int, rects: list[tuple[int, int, int, int]], *, resolution: float = 0.25
) -> GridMap:
    """A bordered grid with occupied rectangles ``(r, c, height, width)``; no via points."""
    occupied = np.zeros((rows, cols), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    for r, c, h, w in rects:
        occupied[r : r + h, c : c + w] = True
    return GridMap(name="random", occupied=occupied, resolution=resolution, robot_radius=0.1)


@st.composite
def random_maps(draw, min_size: int = 10, max_size: int = 28) -> GridMap:
    """Random rectangles of obstacles on a random grid (at least one free cell)."""
    rows = draw(st.integers(min_size, max_size))
    cols = draw(st.integers(min_size, max_size))
    rect = st.tuples(
        st.integers(0, rows - 1), st.integers(0, cols - 1), st.integers(1, 6), st.integers(1, 6)
    )
    grid = rect_map(rows, cols, draw(st.lists(rect, max_size=8)))
    if grid.blocked.all():
        grid = rect_map(rows, cols, [])
    return grid


@st.composite
def maps_with_vias(draw, n_vias: int = 4) -> GridMap:
    """A random map with ``n_vias`` via points on distinct free cells."""
    grid = draw(random_maps())
    free = [tuple(int(x) for x in rc) for rc in np.argwhere(~grid.blocked)]
    picks = draw(st.lists(st.sampled_from(free), min_size=1, max_size=n_vias, unique=True))
    via = {f"v{k}": ViaPoint(f"v{k}", cell) for k, cell in enumerate(picks)}
    return GridMap(
        name=grid.name,
        occupied=grid.occupied,
        resolution=grid.resolution,
        via_points=via,
        robot_radius=grid.robot_radius,
    )


def serpentine_map(lanes: int = 7, length: int = 13) -> GridMap:
    """A 1-cell-wide corridor (after inflation) winding through ``lanes`` lanes.

    The field decays by a factor of about 0.27 per corridor cell, so the far end's value is
    far below 1e-100: the test of tiny far-field values. Via point ``far`` is at the end,
    ``near`` at the start.
    """
    size = 2 * lanes + 1
    pattern = np.ones((size, length + 2), dtype=bool)
    for k in range(lanes):
        pattern[2 * k + 1, 1 : length + 1] = False
        if k + 1 < lanes:
            pattern[2 * k + 2, length if k % 2 == 0 else 1] = False
    occupied = np.kron(pattern, np.ones((3, 3), dtype=bool))  # 3-wide -> 1 free after inflation
    grid = GridMap(name="serpentine", occupied=occupied, resolution=0.1, robot_radius=0.05)
    free = np.argwhere(~grid.blocked)
    near = tuple(int(x) for x in free[np.lexsort((free[:, 1], free[:, 0]))[0]])
    last_row = free[free[:, 0] == free[:, 0].max()]
    far_col = last_row[:, 1].max() if lanes % 2 == 1 else last_row[:, 1].min()
    far = (int(last_row[0, 0]), int(far_col))
    via = {"near": ViaPoint("near", near), "far": ViaPoint("far", far)}
    return replace(grid, via_points=via)
