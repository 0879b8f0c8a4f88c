"""Via points from the map itself: rooms, doors, junctions and ends of the free space.

A ROS map as map_saver writes it names no via points. They are derived from the free space
that the robot's footprint leaves (:attr:`GridMap.blocked`), in its largest connected part,
by rules that are ratios of the local clearance ``D`` (the distance from a cell to the
nearest blocked cell), so they mean the same at 0.03 m and at 0.1 m per cell:

* **rooms and doors.** A watershed of ``-D`` cuts the free space into basins round the
  clearance peaks; two touching basins are merged while the widest place of their shared
  border (the *saddle*) is at least :data:`DOOR` x the lower of their two peaks, widest
  saddles first. What remains apart is joined by *doors*: narrow places between wider ones.
  Each region gets ``room-K`` at its widest place; each border piece between two regions
  gets ``door-A-B`` at its widest cell.
* **junctions and ends** of the pruned medial axis (:mod:`varauto.maps.topology.skeleton`)
  become ``junction-K`` and ``end-K``.
* **one place, one via point.** Doors first, then rooms, junctions and ends, a place is kept
  only if it lies outside the clearance disc of every via point kept before it (and it
  outside its own) and at least :data:`SEPARATION` robot radii from each.
* **ways round.** Where a large obstacle (a courtyard, a block of shelves) has no cycle of
  via points round it in their geodesic Voronoi graph (a ring of corridors with no
  junction on it), the skeleton cell round it furthest from every via point becomes
  ``way-K``, for up to three rounds.

Every via point is a free cell, so it is clear of the footprint. Names count in raster
order (top row first), so the same map and radius always give the same names and cells.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import shortest_path
from skimage.segmentation import watershed

from varauto.maps.grid import GridMap, ViaPoint
from varauto.maps.topology.skeleton import medial_axis, without_clutter
from varauto.maps.topology.voronoi import VoronoiPartition, cycle_rank, voronoi_of

DOOR = 0.4
"""Two regions stay apart (a door between them) when their saddle is narrower than this
fraction of the smaller of their widest places."""
SEPARATION = 6.0
"""Robot radii: two derived via points are at least this far apart (1.5 m for the wheeled
robot), so that each decision moves the robot somewhere else."""
_MAX_WAYS = 16
_ROUNDS = 3
Cell = tuple[int, int]
Saddle = tuple[float, Cell]


def derive_via_points(grid: GridMap) -> dict[str, ViaPoint]:
    """Named via points for ``grid`` (its own via points are ignored); empty when the free
    space has no room for any."""
    free = ~grid.blocked
    labels, count = ndimage.label(free)
    if count == 0:
        return {}
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    part = labels == int(np.argmax(sizes))
    rows, cols = np.nonzero(part.any(axis=1))[0], np.nonzero(part.any(axis=0))[0]
    box = (slice(max(rows[0] - 1, 0), rows[-1] + 2), slice(max(cols[0] - 1, 0), cols[-1] + 2))
    origin = np.array([box[0].start, box[1].start])
    separation = SEPARATION * grid.radius / grid.resolution
    places = _Places(part[box], separation)

    def partition(points: dict[str, Cell]) -> VoronoiPartition:
        whole = voronoi_of(_with(grid, points, origin))
        return replace(whole, labels=whole.labels[box], distance_m=whole.distance_m[box])

    places.add_ways_round(partition)
    return {
        n: ViaPoint(n, (int(r + origin[0]), int(c + origin[1])), derived=True)
        for n, (r, c) in places.points.items()
    }


class _Places:
    """The via points of one free space (module doc), placed in priority order."""

    def __init__(self, free: np.ndarray, separation: float) -> None:
        self.free, self.separation = free, separation
        self.open = without_clutter(free, ndimage.distance_transform_edt(free))
        self.clearance = ndimage.distance_transform_edt(self.open)
        self.points: dict[str, Cell] = {}
        regions, peaks = _regions(self.open, self.clearance)
        for (a, b, n), cell in _doors(regions, self.clearance).items():
            self.add(f"door-{a}-{b}" + (f"-{n}" if n > 1 else ""), cell)
        for k, cell in enumerate(peaks, start=1):
            self.add(f"room-{k}", cell)
        self.axis = medial_axis(self.open, self.clearance)
        junctions = [j[np.argmax(self.clearance[j[:, 0], j[:, 1]])] for j in self.axis.junctions]
        for kind, cells in (("junction", junctions), ("end", list(self.axis.ends))):
            k = 0
            for cell in sorted((int(r), int(c)) for r, c in cells):
                k += self.add(f"{kind}-{k + 1}", cell)

    def add(self, name: str, cell: Cell) -> bool:
        """Place ``name`` at ``cell`` (the nearest free cell) unless a via point is already
        within the larger clearance of the two, or within the separation: the same place."""
        r, c = cell
        for pr, pc in self.points.values():
            near = max(self.clearance[r, c], self.clearance[pr, pc], self.separation)
            if np.hypot(pr - r, pc - c) < near:
                return False
        self.points[name] = _snap(cell, self.free)
        return True

    def add_ways_round(self, partition: Callable[[dict[str, Cell]], VoronoiPartition]) -> None:
        """A ``way-K`` point on every way round a large obstacle that the via points' Voronoi
        graph does not go round yet: one per such obstacle and round, for at most
        :data:`_ROUNDS` rounds and :data:`_MAX_WAYS` points in all."""
        holes = _large_holes(self.open, self.separation)
        if not holes:
            return
        _, (near_r, near_c) = ndimage.distance_transform_edt(self.open, return_indices=True)
        nearest = ndimage.label(~self.open, structure=np.ones((3, 3)))[0][near_r, near_c]
        axis = np.argwhere(self.axis.pixels & self.free)
        rings = [(axis[nearest[axis[:, 0], axis[:, 1]] == hole], centre) for hole, centre in holes]
        rings = [(ring, centre) for ring, centre in rings if len(ring) >= 3]
        added = 0
        for _ in range(_ROUNDS):
            voronoi = partition(self.points)
            short = [
                ring for ring, centre in rings
                if not _goes_round(ring, voronoi.labels[ring[:, 0], ring[:, 1]], centre)
            ]
            for ring in short[: _MAX_WAYS - added]:
                far = voronoi.distance_m[ring[:, 0], ring[:, 1]]
                far = np.where(np.isfinite(far), far, -1.0)
                if far.max() > 0.0:
                    added += 1
                    r, c = ring[int(np.argmax(far))]
                    self.points[f"way-{added}"] = (int(r), int(c))
            if not short or added >= _MAX_WAYS:
                break


def _large_holes(open_space: np.ndarray, separation: float) -> list[tuple[int, np.ndarray]]:
    """Obstacles enclosed by the free space whose extent is at least ``3 x separation``
    (a courtyard, a block of shelves): their label among the 8-connected obstacles, and
    their centre."""
    labels, count = ndimage.label(~open_space, structure=np.ones((3, 3)))
    rows, cols = open_space.shape
    out = []
    for k, (rs, cs) in enumerate(ndimage.find_objects(labels), start=1):
        inside = rs.start > 0 and cs.start > 0 and rs.stop < rows and cs.stop < cols
        if inside and max(rs.stop - rs.start, cs.stop - cs.start) >= 3 * separation:
            out.append((k, np.array([(rs.start + rs.stop) / 2, (cs.start + cs.stop) / 2])))
    return out


def _goes_round(ring: np.ndarray, labels: np.ndarray, centre: np.ndarray) -> bool:
    """Whether the Voronoi regions met in turn along ``ring`` (skeleton cells round a hole,
    ordered by their angle about its centre) form a cycle of at least three via points."""
    order = np.argsort(np.arctan2(ring[:, 0] - centre[0], ring[:, 1] - centre[1]))
    seq = [int(x) for x in labels[order] if x > 0]
    pairs = {(str(a), str(b)) for a, b in zip(seq, seq[1:] + seq[:1], strict=True) if a != b}
    return cycle_rank(pairs) >= 1


def _with(grid: GridMap, points: dict[str, Cell], origin: np.ndarray) -> GridMap:
    """``grid`` with ``points`` (cells of the crop at ``origin``) as its via points."""
    r0, c0 = int(origin[0]), int(origin[1])
    vias = {n: ViaPoint(n, (int(r) + r0, int(c) + c0)) for n, (r, c) in points.items()}
    return replace(grid, via_points=vias, start=None, goal=None)


def with_topology(grid: GridMap) -> GridMap:
    """``grid`` ready for a task: via points derived from its free space when it gives none,
    and the default task (:func:`default_task`) for whatever of start and goal it does not
    name (:attr:`GridMap.task_derived` then says so)."""
    if not grid.via_points:
        grid = replace(grid, via_points=derive_via_points(grid), start=None, goal=None)
    if grid.start is not None and grid.goal is not None:
        return grid
    task = default_task(grid, grid.start or grid.goal)
    if task is None:
        return grid
    start, goal = task if grid.goal is None else (task[1], grid.goal)
    return replace(grid, start=start, goal=goal, task_derived=True)


def rederived(grid: GridMap) -> GridMap:
    """``grid`` with its derived via points placed anew for its current footprint (the
    radius they were derived for is the one of the map they came with); a map with any via
    point of its own is returned as it is."""
    if not grid.via_points or not all(v.derived for v in grid.via_points.values()):
        return grid
    task_given = not grid.task_derived
    out = with_topology(replace(grid, via_points={}, start=None, goal=None, task_derived=False))
    if task_given and grid.start in out.via_points and grid.goal in out.via_points:
        out = replace(out, start=grid.start, goal=grid.goal, task_derived=False)
    return out


def default_task(grid: GridMap, start: str | None = None) -> tuple[str, str] | None:
    """The two via points farthest apart along the free space (along the geodesic Voronoi
    graph, each edge as long as the straight line between its via points), the one first
    in raster order as the start; with ``start`` given, the via point farthest from it.
    ``None`` when no two via points are connected."""
    partition = voronoi_of(grid)
    names = list(partition.names)
    if len(names) < 2 or not partition.boundary:
        return None
    index = {n: k for k, n in enumerate(names)}
    cells = np.array([grid.via_points[n].cell for n in names], dtype=float)
    rows, cols = zip(*((index[a], index[b]) for a, b in partition.boundary), strict=True)
    length = np.hypot(*(cells[list(rows)] - cells[list(cols)]).T)
    adj = coo_matrix((length, (rows, cols)), shape=(len(names), len(names))).tocsr()
    far = shortest_path(adj, directed=False)
    far[~np.isfinite(far)] = -1.0
    if start is not None:
        goal = int(np.argmax(far[index[start]]))
        return (start, names[goal]) if far[index[start], goal] > 0 else None
    a, b = np.unravel_index(int(np.argmax(far)), far.shape)
    first, second = sorted((int(a), int(b)), key=lambda k: tuple(cells[k]))
    return names[first], names[second]


def _regions(open_space: np.ndarray, clearance: np.ndarray) -> tuple[np.ndarray, list[Cell]]:
    """Regions after merging basins across wide saddles (module doc), numbered 1.. in raster
    order of their widest cell; and that cell per region."""
    peaks = (clearance == ndimage.maximum_filter(clearance, size=3)) & open_space
    markers, _ = ndimage.label(peaks, structure=np.ones((3, 3)))
    basins = watershed(-clearance, markers, mask=open_space)
    n = int(basins.max())
    height = ndimage.maximum(clearance, basins, np.arange(n + 1))
    root = np.arange(n + 1)

    def find(k: int) -> int:
        while root[k] != k:
            root[k] = root[root[k]]
            k = root[k]
        return k

    saddles = _saddles(basins, clearance)
    for (a, b, _), (s, _) in sorted(saddles.items(), key=lambda kv: -kv[1][0]):
        ra, rb = find(a), find(b)
        if ra != rb and s >= DOOR * min(height[ra], height[rb]):
            root[rb] = ra
            height[ra] = max(height[ra], height[rb])
    merged = np.array([find(k) for k in range(n + 1)])[basins]
    merged[basins == 0] = 0
    ids = [k for k in np.unique(merged) if k]
    widest = {k: _argmax_in(clearance, merged == k) for k in ids}
    order = sorted(ids, key=lambda k: widest[k])
    renumber = np.zeros(n + 1, dtype=np.int32)
    for new, k in enumerate(order, start=1):
        renumber[k] = new
    return renumber[merged], [widest[k] for k in order]


def _argmax_in(values: np.ndarray, mask: np.ndarray) -> Cell:
    """The middle of the widest place of ``mask``: of the cells within one cell of the
    largest value, the one nearest to their centroid (a room's centre, not its corner of
    a plateau)."""
    cells = np.argwhere(mask)
    at = values[mask]
    top = cells[at >= at.max() - 1.0]
    r, c = top[int(np.argmin(np.hypot(*(top - top.mean(axis=0)).T)))]
    return (int(r), int(c))


def _saddles(
    labels: np.ndarray, clearance: np.ndarray, pieces: np.ndarray | None = None
) -> dict[tuple[int, int, int], Saddle]:
    """Touching label pairs -> the widest place of their border: the larger clearance that
    two side-by-side cells of ``a`` and ``b`` both have, and the wider of those two cells.

    Keys are ``(a, b, piece)`` with ``a < b`` and ``piece`` the label in ``pieces`` of the
    pair's first cell (0 without ``pieces``), so that separate doors stay separate.
    """
    parts: list[list[np.ndarray]] = [[] for _ in range(6)]
    for dr, dc in ((1, 0), (0, 1)):
        a, b = labels[: labels.shape[0] - dr, : labels.shape[1] - dc], labels[dr:, dc:]
        ra, ca = np.nonzero((a != b) & (a > 0) & (b > 0))
        rb, cb = ra + dr, ca + dc
        la, lb = labels[ra, ca], labels[rb, cb]
        da, db = clearance[ra, ca], clearance[rb, cb]
        piece = pieces[ra, ca] if pieces is not None else np.zeros_like(ra)
        wide = da >= db
        for out, value in zip(parts, (np.minimum(la, lb), np.maximum(la, lb), piece,
                                      np.minimum(da, db), np.where(wide, ra, rb),
                                      np.where(wide, ca, cb)), strict=True):
            out.append(value)
    lo, hi, piece, value, row, col = (np.concatenate(p) for p in parts)
    order = np.lexsort((col, row, -value, piece, hi, lo))
    key = np.stack([lo, hi, piece], axis=1)[order]
    first = order[np.r_[True, (np.diff(key, axis=0) != 0).any(axis=1)]] if len(order) else order
    return {
        (int(lo[k]), int(hi[k]), int(piece[k])): (float(value[k]), (int(row[k]), int(col[k])))
        for k in first
    }


def _doors(regions: np.ndarray, clearance: np.ndarray) -> dict[tuple[int, int, int], Cell]:
    """Each border piece between two regions (a door) -> its widest cell, keyed
    ``(a, b, n)``: regions ``a < b``, the ``n``-th door between them in raster order."""
    border = np.zeros(regions.shape, dtype=bool)
    for dr, dc in ((1, 0), (0, 1)):
        here, there = regions[: regions.shape[0] - dr, : regions.shape[1] - dc], regions[dr:, dc:]
        edge = (here != there) & (here > 0) & (there > 0)
        border[: regions.shape[0] - dr, : regions.shape[1] - dc] |= edge
        border[dr:, dc:] |= edge
    pieces, _ = ndimage.label(border, structure=np.ones((3, 3)))
    saddles = _saddles(regions, clearance, pieces)
    doors = sorted((a, b, cell) for (a, b, _), (_, cell) in saddles.items())
    out: dict[tuple[int, int, int], Cell] = {}
    for a, b, cell in doors:
        n = 1 + sum(1 for (x, y, _) in out if (x, y) == (a, b))
        out[(a, b, n)] = cell
    return out


def _snap(cell: Cell, free: np.ndarray) -> Cell:
    """``cell`` if free, else the nearest free cell (a place chosen in filled-in clutter)."""
    if free[cell]:
        return cell
    cells = np.argwhere(free)
    k = int(np.argmin(np.hypot(cells[:, 0] - cell[0], cells[:, 1] - cell[1])))
    return (int(cells[k, 0]), int(cells[k, 1]))
