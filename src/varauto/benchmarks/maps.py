"""Maps the benchmarks generate: serpentine corridors and scaled-up built-in maps."""

from __future__ import annotations

import numpy as np

from varauto.maps.grid import GridMap, ViaPoint


def serpentine(
    size: int, width: int, *, resolution: float = 0.05, robot_radius: float = 0.0
) -> GridMap:
    """A ``size`` x ``size`` map of one corridor winding in lanes ``width`` cells apart.

    Walls are one cell thick; each lane is open at alternate ends. Via point ``start`` is
    at the first lane's closed end, ``goal`` at the last lane's, so the path between them
    runs the whole corridor: about ``size**2 / (width + 1)`` cells (840 m for 600 x 600,
    width 20, at 5 cm). The harmonic field along such a corridor decays by about
    ``exp(-pi / free width)`` per cell, far below float64's range at its end.

    Raises:
        ValueError: ``width`` is under 3 (no free cell after inflation) or the map has
            fewer than two lanes.
    """
    if width < 3 or size < 2 * (width + 1) + 1:
        raise ValueError(f"serpentine {size} x {size}, width {width}: need width >= 3, 2 lanes")
    occupied = np.zeros((size, size), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    walls = list(range(width + 1, size - width - 1, width + 1))
    for k, r in enumerate(walls):
        occupied[r, :] = True
        gap = slice(size - 1 - width, size - 1) if k % 2 == 0 else slice(1, 1 + width)
        occupied[r, gap] = False
    grid = GridMap(
        name=f"serpentine-{size}-w{width}",
        occupied=occupied,
        resolution=resolution,
        robot_radius=robot_radius,
    )
    last_row = (walls[-1] + size - 1) // 2
    last_col = 1 if (len(walls) - 1) % 2 == 0 else size - 2  # the last lane's closed end
    start = _nearest_free(grid, (walls[0] // 2, 1))
    goal = _nearest_free(grid, (last_row, last_col))
    via = {"start": ViaPoint("start", start), "goal": ViaPoint("goal", goal)}
    return GridMap(
        name=grid.name,
        occupied=occupied,
        resolution=resolution,
        robot_radius=robot_radius,
        via_points=via,
        start="start",
        goal="goal",
    )


def _nearest_free(grid: GridMap, cell: tuple[int, int]) -> tuple[int, int]:
    free = np.argwhere(~grid.blocked)
    k = int(np.argmin(np.abs(free - np.array(cell)).sum(axis=1)))
    return (int(free[k, 0]), int(free[k, 1]))


def scaled_map(grid: GridMap, scale: int) -> GridMap:
    """The same map at ``scale`` times the resolution (``scale**2`` times the cells)."""
    occupied = np.kron(grid.occupied, np.ones((scale, scale), dtype=bool))
    return GridMap(
        name=f"{grid.name}-x{scale}",
        occupied=occupied,
        resolution=grid.resolution / scale,
        robot_radius=grid.robot_radius,
    )
