"""Why a goal cannot be reached: walls, the safety margin or a forbidden zone, and where.

docs/model.md §5.1. The robot moves through the free cells of ``GridMap.blocked``; two cells
are connected when a chain of 4-neighbouring free cells joins them (a diagonal step needs
both side cells free, so 8-moves connect nothing more). When the goal's cell is not in the
start's component, :func:`unreachable_reason` says which layer cuts it off:

1. **walls**: not even a point robot gets through (the occupied cells alone separate them);
2. **the safety margin**: a smaller robot would get through. The *narrowest passage* is
   where the widest way from start to goal is tightest: the largest radius that still
   connects them is ``r* = max over ways of min over their cells of the cell's clearance``
   (``GridMap.obstacle_distance``), found by bisection over the clearance values, and the
   passage is the tightest cell on the shortest way at ``r*``;
3. **a forbidden zone**: the grid connects them without the active zones (each zone that
   alone cuts the way is named).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from varauto.maps.grid import GridMap

Cell = tuple[int, int]


def connected(free: np.ndarray, a: Cell, b: Cell) -> bool:
    """Whether cells ``a`` and ``b`` are free and 4-connected through free cells."""
    if not (free[a] and free[b]):
        return False
    labels, _ = ndimage.label(free)
    return bool(labels[a] == labels[b])


def widest_radius(grid: GridMap, a: Cell, b: Cell) -> float:
    """The largest robot radius for which ``a`` and ``b`` are connected, ignoring zones
    (0 if only walls separate them, or one of them touches a wall)."""
    clearance = grid.obstacle_distance
    if grid.occupied[a] or grid.occupied[b] or not connected(~grid.occupied, a, b):
        return 0.0
    values = np.unique(clearance[clearance > 0])
    values = values[values <= min(clearance[a], clearance[b])]
    lo, hi = -1, len(values) - 1  # connected at values[lo] (or at radius 0), unknown above
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if connected(clearance >= values[mid], a, b):
            lo = mid
        else:
            hi = mid - 1
    return float(values[lo]) if lo >= 0 else 0.0


def narrowest_cell(grid: GridMap, a: Cell, b: Cell, radius: float) -> Cell:
    """The tightest cell on the shortest 4-connected way from ``a`` to ``b`` through cells
    keeping at least ``radius`` (one of the way's bottlenecks)."""
    free = (grid.obstacle_distance >= radius) & ~grid.occupied
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    rows, cols = [], []
    for dr, dc in ((0, 1), (1, 0)):
        u, v = index[: index.shape[0] - dr, : index.shape[1] - dc], index[dr:, dc:]
        both = (u >= 0) & (v >= 0)
        rows += [u[both], v[both]]
        cols += [v[both], u[both]]
    n = int(free.sum())
    r, c = np.concatenate(rows), np.concatenate(cols)
    graph = csr_matrix((np.ones(len(r)), (r, c)), shape=(n, n))
    _, pred = dijkstra(graph, indices=int(index[a]), return_predecessors=True, unweighted=True)
    cells = np.argwhere(free)
    k, way = int(index[b]), []
    while k >= 0:
        way.append(k)
        k = int(pred[k])
    # Among the tightest cells, the one where the space around is tightest too (in the door).
    d = grid.obstacle_distance
    near = [ndimage.maximum_filter(d, size=k, mode="constant", cval=0.0) for k in (3, 5, 7)]
    tight = min(way, key=lambda i: (d[tuple(cells[i])], *(m[tuple(cells[i])] for m in near)))
    return (int(cells[tight][0]), int(cells[tight][1]))


def _where(grid: GridMap, cell: Cell) -> str:
    x, y = grid.cell_to_world(*cell)
    return f"x {x:.2f} m, y {y:.2f} m (cell {cell[0]}, {cell[1]})"


def passage_cells(grid: GridMap, radius: float) -> int:
    """Free cells across a straight passage that a robot of ``radius`` needs: one lane, and
    on each side the cells within ``radius`` of the wall (``2 ceil(r / res) + 1``)."""
    side = max(0, int(np.ceil((radius - 1e-9) / grid.resolution)))
    return 2 * side + 1


def _margin_reason(grid: GridMap, a: Cell, b: Cell) -> str:
    widest = widest_radius(grid, a, b)
    cell = narrowest_cell(grid, a, b, widest)
    cells = passage_cells(grid, grid.radius)
    return (
        f"the safety margin cuts it off: the narrowest passage on the way, at "
        f"{_where(grid, cell)}, lets through a robot of radius at most {widest:.2f} m; this "
        f"one has {grid.radius:g} m and needs a passage {cells} cells "
        f"({cells * grid.resolution:.2f} m) across"
    )


def _zone_reason(grid: GridMap, a: Cell, b: Cell) -> str:
    active = [z.name for z in grid.zones if z.active]
    alone = [n for n in active if connected(~grid.with_zone(n, False).blocked, a, b)]
    names = alone or active
    which = ", ".join(repr(n) for n in names)
    plural = "s" if len(names) > 1 else ""
    return f"the active forbidden zone{plural} {which} cut{'' if plural else 's'} it off"


def cell_reason(grid: GridMap, cell: Cell, what: str) -> str | None:
    """Why ``cell`` itself cannot hold the robot (``what`` names it), or ``None``."""
    if grid.occupied[cell]:
        return f"{what} is inside a wall"
    if grid.inflated[cell]:
        keeps = float(grid.obstacle_distance[cell])
        return (
            f"{what} is inside the safety margin: its cell keeps {keeps:.2f} m from the "
            f"walls, a robot of radius {grid.radius:g} m needs {grid.radius:.2f} m"
        )
    zones = grid.zones_blocking(*cell)
    if zones:
        return f"{what} is in or too close to the active forbidden zone {zones[0]!r}"
    return None


def unreachable_reason(grid: GridMap, start: Cell, goal: Cell) -> str | None:
    """Why the robot cannot get from cell ``start`` to cell ``goal``, or ``None`` if it can.

    The sentence names what cuts the goal off (walls, the safety margin with the narrowest
    passage and the clearance it needs, or the active zones).
    """
    for cell, what in ((start, "the start"), (goal, "the goal")):
        reason = cell_reason(grid, cell, what)
        if reason is not None:
            return reason
    if connected(~grid.blocked, start, goal):
        return None
    if not connected(~grid.occupied, start, goal):
        return "walls cut it off: no free cells join them, whatever the robot's size"
    if not connected(~grid.inflated, start, goal):
        return _margin_reason(grid, start, goal)
    return _zone_reason(grid, start, goal)


def task_reason(grid: GridMap, start: str, goal: str) -> str | None:
    """:func:`unreachable_reason` for two via points, as one sentence naming the goal."""
    reason = unreachable_reason(grid, grid.via_points[start].cell, grid.via_points[goal].cell)
    if reason is None:
        return None
    return f"the goal {goal} cannot be reached from the start {start}: {reason}"
