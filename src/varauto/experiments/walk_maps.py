"""Generated maps for the walking experiments: rooms on a ring, and a grid of rooms and doors.

The walking robot's patterns differ where corners are: a two-segment path exists only where
the straight line is blocked, and the harmonic path bends round every obstacle. These maps,
drawn from a seed at 0.25 m per cell, put via points in the rooms and in the doors, so that
legs round corners and routes of different lengths both exist. Doors are 5-7 cells (1.25 m
to 1.75 m) wide: the footprint's margin (``GridMap.inflated``) must leave the middle open.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from varauto.maps.grid import GridMap, ViaPoint

RESOLUTION = 0.25
"""Metres per cell of the generated maps."""
RADIUS = 0.2
"""The footprint the maps are checked for (the walking robot's)."""


def _free_cell(grid: GridMap, cell: tuple[int, int]) -> tuple[int, int]:
    """The free (not blocked) cell nearest to ``cell``."""
    free = np.argwhere(~grid.blocked)
    k = int(np.argmin(np.sum((free - np.asarray(cell)) ** 2, axis=1)))
    return int(free[k][0]), int(free[k][1])


def _with_vias(name: str, occ: np.ndarray, spots: dict[str, tuple[int, int]],
               start: str, goal: str) -> GridMap:
    bare = GridMap(name, occ, RESOLUTION, robot_radius=RADIUS)
    vias = {n: ViaPoint(n, _free_cell(bare, c)) for n, c in spots.items()}
    return GridMap(name, occ, RESOLUTION, via_points=vias, start=start, goal=goal,
                   robot_radius=RADIUS, source=f"<generated {name}>")


def ring_map(seed: int = 0) -> GridMap:
    """Four rooms round a central block, each wall between two of them with one door.

    A 12 m square; the block in the middle leaves a ring of rooms, so start (room 0) and goal
    (room 2) are joined both ways round, and the door positions (drawn from ``seed``) make
    one way shorter. Via points: the room centres and the doors.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 71]))
    n, mid = 48, 24
    occ = np.zeros((n, n), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    occ[17:31, 17:31] = True  # the central block
    occ[mid, :], occ[:, mid] = True, True  # walls between the four rooms
    spots = {f"room-{k}": c for k, c in enumerate([(9, 9), (9, 39), (39, 39), (39, 9)])}
    walls = {"door-01": ("v", 1, 17), "door-12": ("h", 31, n - 1),
             "door-23": ("v", 31, n - 1), "door-30": ("h", 1, 17)}
    for name, (axis, lo, hi) in walls.items():
        width = int(rng.integers(5, 8))
        at = int(rng.integers(lo + 1, hi - width))
        if axis == "v":  # a door in the vertical wall (column mid), rows at .. at + width
            occ[at : at + width, mid] = False
            spots[name] = (at + width // 2, mid)
        else:
            occ[mid, at : at + width] = False
            spots[name] = (mid, at + width // 2)
    return _with_vias(f"ring-{seed}", occ, spots, "room-0", "room-2")


def rooms_map(seed: int = 0, rooms: int = 3) -> GridMap:
    """A ``rooms x rooms`` grid of 4 m rooms with doors, and a table in some rooms.

    Every wall of a spanning tree of the rooms gets a door, and each other wall one with
    probability 1/2, at a random place along the wall; a table (a 1 m x 1.5 m block) stands
    in a random half of the rooms (taken out again, last first, while one shuts a door or a
    room off from the others). Start: the top-left room; goal: the bottom-right one.
    """
    rng = np.random.default_rng(np.random.SeedSequence([seed, 72]))
    size = 16
    n = rooms * size + 1
    occ = np.zeros((n, n), dtype=bool)
    for k in range(rooms + 1):
        occ[k * size, :] = occ[:, k * size] = True
    spots: dict[str, tuple[int, int]] = {}
    tables = []
    for r in range(rooms):
        for c in range(rooms):
            spots[f"room-{r}{c}"] = (r * size + size // 2, c * size + size // 2)
            if rng.random() < 0.5:
                tables.append((r * size + int(rng.integers(4, 9)),
                               c * size + int(rng.integers(4, 9))))
    walls = [((r, c), (r, c + 1)) for r in range(rooms) for c in range(rooms - 1)]
    walls += [((r, c), (r + 1, c)) for r in range(rooms - 1) for c in range(rooms)]
    order = rng.permutation(len(walls))
    parent = {(r, c): (r, c) for r in range(rooms) for c in range(rooms)}

    def root(x: tuple[int, int]) -> tuple[int, int]:
        while parent[x] != x:
            x = parent[x]
        return x

    for k in order:
        a, b = walls[k]
        tree = root(a) != root(b)
        if tree:
            parent[root(a)] = root(b)
        if tree or rng.random() < 0.5:
            spots[f"door-{a[0]}{a[1]}-{b[0]}{b[1]}"] = _door(occ, rng, a, b, size)
    while True:  # a table that shuts a door or a room off is taken out again
        furnished = occ.copy()
        for tr, tc in tables:
            furnished[tr : tr + 4, tc : tc + 6] = True
        for name, (r0, c0) in spots.items():
            if name.startswith("room-"):
                furnished[r0 - 1 : r0 + 2, c0 - 1 : c0 + 2] = False  # the centre stays clear
        grid = _with_vias(f"rooms-{seed}", furnished, spots, "room-00",
                          f"room-{rooms - 1}{rooms - 1}")
        if not tables or _connected(grid):
            return grid
        tables.pop()


def _connected(grid: GridMap) -> bool:
    """Every via point lies in the same free region of the footprint-inflated grid."""
    labels, _ = ndimage.label(~grid.blocked)
    return len({int(labels[v.cell]) for v in grid.via_points.values()}) == 1


def _door(occ: np.ndarray, rng: np.random.Generator, a: tuple[int, int], b: tuple[int, int],
          size: int) -> tuple[int, int]:
    """Open a door 5-7 cells wide in the wall between rooms ``a`` and ``b``; its centre."""
    width = int(rng.integers(5, 8))
    at = int(rng.integers(2, size - width - 1))
    if a[0] == b[0]:  # side by side: a vertical wall
        col, row = b[1] * size, a[0] * size + at
        occ[row : row + width, col] = False
        return row + width // 2, col
    row, col = b[0] * size, a[1] * size + at
    occ[row, col : col + width] = False
    return row, col + width // 2
