"""Maps the project does not ship, generated from a seed: rooms on a ring, random rooms and doors.

Both are grids of square rooms (walls one cell thick, doors of real widths, 0.8-1.2 m) with a
via point in the middle of every room and in every door, so the SMDP has the dead ends,
detours and two-way corridors of real buildings. The loop-freedom and task-modification
studies (and branch ``peers``' speed-up study) use them beside the built-in maps.

* ``ring_map(rooms_per_side, seed)``: the rooms around a solid core, each with a door to the
  next, so there are two ways round from the start (a corner) to the goal (the opposite one).
* ``long_ring_map(rows, cols, goal_steps, seed)``: the rooms round a rectangle, the goal
  ``goal_steps`` rooms from the start, so the longer way round is a detour of a chosen factor.
* ``random_rooms_map(rows, cols, seed)``: a random spanning tree of doors between
  neighbouring rooms (so every room is reachable, and leaves are dead ends) plus a few
  extra doors that close cycles; start and goal are two rooms far apart.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np

from varauto.maps.grid import GridMap, ViaPoint

RESOLUTION = 0.1
"""Metres per cell of the generated maps."""
ROOM = 40
"""Inner room side in cells (4 m)."""
ROBOT_RADIUS = 0.25
"""Radius of the robot the maps are made for, metres (the wheeled robot's)."""

Room = tuple[int, int]


def _frame(rows: int, cols: int) -> np.ndarray:
    """Occupancy of ``rows x cols`` closed rooms: every wall one cell thick, no doors yet."""
    occ = np.zeros((rows * (ROOM + 1) + 1, cols * (ROOM + 1) + 1), dtype=bool)
    occ[:: ROOM + 1, :] = True
    occ[:, :: ROOM + 1] = True
    return occ


def _centre(room: Room) -> tuple[int, int]:
    r, c = room
    return (r * (ROOM + 1) + 1 + ROOM // 2, c * (ROOM + 1) + 1 + ROOM // 2)


def _door(occ: np.ndarray, a: Room, b: Room, width_cells: int) -> tuple[int, int]:
    """Open a door of ``width_cells`` in the wall between neighbouring rooms; its centre cell."""
    (ra, ca), (rb, cb) = sorted((a, b))
    half = width_cells // 2
    if ra == rb:  # side by side: a vertical wall at column (cb) * (ROOM + 1)
        col = cb * (ROOM + 1)
        row = _centre(a)[0]
        occ[row - half: row - half + width_cells, col] = False
        return (row, col)
    row = rb * (ROOM + 1)
    col = _centre(a)[1]
    occ[row, col - half: col - half + width_cells] = False
    return (row, col)


def _build(name: str, rows: int, cols: int, rooms: list[Room], doors: list[tuple[Room, Room]],
           start: Room, goal: Room, rng: np.random.Generator) -> GridMap:
    occ = _frame(rows, cols)
    for r in range(rows):
        for c in range(cols):
            if (r, c) not in rooms:
                r0, c0 = r * (ROOM + 1), c * (ROOM + 1)
                occ[r0: r0 + ROOM + 2, c0: c0 + ROOM + 2] = True
    via = {f"room-{r}{c}": ViaPoint(f"room-{r}{c}", _centre((r, c))) for r, c in rooms}
    for a, b in doors:
        width = int(rng.integers(8, 13))  # 0.8-1.2 m
        cell = _door(occ, a, b, width)
        (ra, ca), (rb, cb) = sorted((a, b))
        name_door = f"door-{ra}{ca}-{rb}{cb}"
        via[name_door] = ViaPoint(name_door, cell)
    return GridMap(name=name, occupied=occ, resolution=RESOLUTION, via_points=via,
                   start=f"room-{start[0]}{start[1]}", goal=f"room-{goal[0]}{goal[1]}",
                   robot_radius=ROBOT_RADIUS, source=f"generated:{name}")


def ring_map(rooms_per_side: int = 3, seed: int = 0) -> GridMap:
    """Rooms around a solid core of a ``rooms_per_side`` square, each with a door to the next.

    Start is the top-left room, goal the bottom-right one: two ways round through the same
    number of rooms; the doors' random widths make their run times differ.
    """
    if rooms_per_side < 2:
        raise ValueError(f"ring_map: rooms_per_side = {rooms_per_side} must be >= 2")
    k = rooms_per_side
    ring = ([(0, c) for c in range(k)] + [(r, k - 1) for r in range(1, k)]
            + [(k - 1, c) for c in range(k - 2, -1, -1)] + [(r, 0) for r in range(k - 2, 0, -1)])
    doors = list(pairwise(ring)) + [(ring[-1], ring[0])]
    rng = np.random.default_rng(seed)
    return _build(f"ring-{k}-{seed}", k, k, ring, doors, (0, 0), (k - 1, k - 1), rng)


def long_ring_map(rows: int, cols: int, goal_steps: int, seed: int = 0) -> GridMap:
    """Rooms round the border of a ``rows x cols`` grid, each with a door to the next, the
    goal ``goal_steps`` rooms from the start (the top-left room) going clockwise.

    The two ways round take about ``goal_steps`` and ``2 (rows + cols) - 4 - goal_steps``
    rooms, so every via point on the longer way is a detour of about their ratio: detours
    of a chosen factor (the command-cost study, docs/learning.md).
    """
    if rows < 2 or cols < 2:
        raise ValueError(f"long_ring_map: a {rows} x {cols} ring needs at least 2 x 2 rooms")
    ring = ([(0, c) for c in range(cols)] + [(r, cols - 1) for r in range(1, rows)]
            + [(rows - 1, c) for c in range(cols - 2, -1, -1)]
            + [(r, 0) for r in range(rows - 2, 0, -1)])
    if not 1 <= goal_steps < len(ring):
        raise ValueError(f"long_ring_map: goal_steps = {goal_steps} must be in "
                         f"1..{len(ring) - 1}")
    doors = list(pairwise(ring)) + [(ring[-1], ring[0])]
    rng = np.random.default_rng(seed)
    return _build(f"ring-{rows}x{cols}-{goal_steps}-{seed}", rows, cols, ring, doors, ring[0],
                  ring[goal_steps], rng)


def random_rooms_map(rows: int = 3, cols: int = 3, seed: int = 0,
                     extra_doors: float = 0.25) -> GridMap:
    """A ``rows x cols`` grid of rooms joined by a random spanning tree of doors plus extras.

    Every neighbouring pair not in the tree gets a door with probability ``extra_doors``;
    start and goal are the two rooms farthest apart in doors (ties by seed).
    """
    if rows * cols < 2:
        raise ValueError(f"random_rooms_map: a {rows} x {cols} grid needs at least 2 rooms")
    rng = np.random.default_rng(seed)
    rooms = [(r, c) for r in range(rows) for c in range(cols)]
    pairs = [((r, c), (r + dr, c + dc)) for r, c in rooms for dr, dc in ((0, 1), (1, 0))
             if r + dr < rows and c + dc < cols]
    order = rng.permutation(len(pairs))
    parent = {room: room for room in rooms}

    def root(x: Room) -> Room:
        while parent[x] != x:
            x = parent[x]
        return x

    doors = []
    for i in order:  # Kruskal with random weights: a random spanning tree
        a, b = pairs[i]
        if root(a) != root(b):
            parent[root(a)] = root(b)
            doors.append((a, b))
        elif rng.random() < extra_doors:
            doors.append((a, b))
    start, goal = _farthest_pair(rooms, doors)
    return _build(f"rooms-{rows}x{cols}-{seed}", rows, cols, rooms, doors, start, goal, rng)


def _farthest_pair(rooms: list[Room], doors: list[tuple[Room, Room]]) -> tuple[Room, Room]:
    """Two rooms with the most doors between them (breadth-first search from every room)."""
    nbrs: dict[Room, list[Room]] = {room: [] for room in rooms}
    for a, b in doors:
        nbrs[a].append(b)
        nbrs[b].append(a)
    best = (-1, rooms[0], rooms[-1])
    for src in rooms:
        dist, frontier = {src: 0}, [src]
        while frontier:
            nxt = []
            for u in frontier:
                for v in nbrs[u]:
                    if v not in dist:
                        dist[v] = dist[u] + 1
                        nxt.append(v)
            frontier = nxt
        far = max(dist, key=lambda room: (dist[room], room))
        if dist[far] > best[0]:
            best = (dist[far], src, far)
    return best[1], best[2]


HELD_OUT_SEEDS = (1000, 1001, 1002, 1003, 1004)
"""Seeds of the held-out maps (:func:`held_out_maps`; docs/experiments.md, "Held-out
maps"). The rule: seeds from 1000 on, above every seed used while the project was built,
picked once on 2026-12-21 before any method ran on them. They are never re-picked, and no
setting is tuned on them."""


def held_out_maps() -> dict[str, GridMap]:
    """Ten maps nobody tuned for: a ring of 8 rooms and a random 3 x 3 building per seed of
    :data:`HELD_OUT_SEEDS` (``reproduce speedup --held-out``)."""
    maps = [m for seed in HELD_OUT_SEEDS for m in (ring_map(3, seed),
                                                   random_rooms_map(3, 3, seed))]
    return {m.name: m for m in maps}


def generated_maps(seed: int = 0) -> dict[str, GridMap]:
    """The generated maps the studies use: a ring of 8 rooms and two random 3 x 3 buildings."""
    maps = [ring_map(3, seed), random_rooms_map(3, 3, seed), random_rooms_map(3, 3, seed + 1)]
    return {m.name: m for m in maps}
