"""The geodesic Voronoi partition of the free space by the via points.

Every free cell (of :attr:`GridMap.blocked`) belongs to the via point it is nearest to
*along the free space* (8-connected moves of length 1 and sqrt 2 cells, so walls are never
crossed); two via points are **neighbours** when their regions touch. That relation means
the same on a 50 x 50 map at 0.1 m and on a warehouse at 0.03 m: it depends on where the
walls are, never on a length in metres. The controllers' domains (docs/control.md,
"Domains") and the derived via points (:mod:`varauto.maps.topology.derive`) rest on it.

The distances come from scikit-image's minimum-cost-path search from all via points at once;
the regions from a watershed of those distances seeded at the via points, so each cell takes
the label of the neighbour it is reached from first: the nearest via point, up to one cell
at the regions' borders.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from skimage.graph import MCP_Geometric
from skimage.segmentation import watershed

from varauto.maps.grid import GridMap


@dataclass(frozen=True, eq=False)
class VoronoiPartition:
    """Which via point each free cell is nearest to, and which via points touch."""

    names: tuple[str, ...]
    labels: np.ndarray
    """``int32`` per cell: ``k + 1`` for ``names[k]``, 0 where blocked or cut off."""
    distance_m: np.ndarray
    """Metres along the free space to the nearest via point (``inf`` where none)."""
    boundary: dict[tuple[str, str], int]
    """Each touching pair ``(a, b)`` (``a < b`` in :attr:`names` order) -> shared border cells."""

    def neighbours(self) -> set[tuple[str, str]]:
        """The touching pairs, both orders."""
        return {p for a, b in self.boundary for p in ((a, b), (b, a))}


def geodesic_voronoi(grid: GridMap) -> VoronoiPartition:
    """The partition of the cells motion may enter by ``grid``'s via points.

    Via points on blocked cells or outside the grid get no region.
    """
    free = ~grid.blocked
    names = tuple(grid.via_points)
    seeds = [grid.via_points[n].cell for n in names]
    ok = [k for k, (r, c) in enumerate(seeds) if grid.in_bounds(r, c) and free[r, c]]
    labels = np.zeros(free.shape, dtype=np.int32)
    distance = np.full(free.shape, np.inf)
    if ok:
        box = _box(free, [seeds[k] for k in ok])
        sub = free[box]
        local = [(seeds[k][0] - box[0].start, seeds[k][1] - box[1].start) for k in ok]
        cost, _ = MCP_Geometric(np.where(sub, 1.0, np.inf), fully_connected=True).find_costs(local)
        reached = np.isfinite(cost)
        markers = np.zeros(sub.shape, dtype=np.int32)
        for k, (r, c) in zip(ok, local, strict=True):
            markers[r, c] = k + 1
        labels[box] = watershed(np.where(reached, cost, 0.0), markers, mask=reached)
        distance[box] = np.where(reached, cost * grid.resolution, np.inf)
    return VoronoiPartition(names, labels, distance, _touching(labels, names))


_CACHE: dict[tuple, VoronoiPartition] = {}
_CACHE_SIZE = 2


def voronoi_of(grid: GridMap) -> VoronoiPartition:
    """:func:`geodesic_voronoi` of the cells motion may enter, kept for the last two
    (grid, via points) asked: by content (:attr:`GridMap.content_key` and the via points'
    names and cells), so the copies that fitting a robot or dropping a zone make share it."""
    key = (grid.content_key, tuple((n, v.cell) for n, v in grid.via_points.items()))
    if key not in _CACHE:
        while len(_CACHE) >= _CACHE_SIZE:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = geodesic_voronoi(grid)
    return _CACHE[key]


def _box(free: np.ndarray, seeds: list[tuple[int, int]]) -> tuple[slice, slice]:
    """The bounding box of the free components that hold a seed (all the search can reach)."""
    comp, _ = ndimage.label(free, structure=np.ones((3, 3)))
    keep = np.isin(comp, [comp[s] for s in seeds])
    rows, cols = np.nonzero(keep.any(axis=1))[0], np.nonzero(keep.any(axis=0))[0]
    return (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))


def _touching(labels: np.ndarray, names: tuple[str, ...]) -> dict[tuple[str, str], int]:
    """Pairs of labels side by side (4-connectivity), with the number of such cell pairs."""
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        hit = (a != b) & (a > 0) & (b > 0)
        lo, hi = np.minimum(a[hit], b[hit]), np.maximum(a[hit], b[hit])
        pairs.append(np.stack([lo, hi], axis=1))
    found, counts = np.unique(np.concatenate(pairs), axis=0, return_counts=True)
    return {
        (names[lo - 1], names[hi - 1]): int(n) for (lo, hi), n in zip(found, counts, strict=True)
    }


def cycle_rank(edges: Iterable[tuple[str, str]]) -> int:
    """Independent cycles of an undirected graph, ``E - V + components``, over the nodes that
    the edges name (either order of a pair, repeats counted once)."""
    undirected = {(min(a, b), max(a, b)) for a, b in edges if a != b}
    index = {n: k for k, n in enumerate(sorted({n for e in undirected for n in e}))}
    if not index:
        return 0
    rows, cols = zip(*((index[a], index[b]) for a, b in undirected), strict=True)
    adj = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(index), len(index)))
    n_comp, _ = connected_components(adj, directed=False)
    return len(undirected) - len(index) + int(n_comp)
