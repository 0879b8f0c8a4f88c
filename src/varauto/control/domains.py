"""Controller domains: from which via points each via point's controller is applicable.

The paper's controllers "are only applicable from a limited number of states, making it
necessary to construct navigation strategies as a sequence of via points". The rule here
(docs/control.md, "Domains"; docs/model.md §1) depends on where the walls and the via points
are, never on a length in metres, so it means the same on a 50 x 50 map at 0.1 m and on a
warehouse of two million cells at 0.03 m:

1. the controller to ``v`` is applicable from ``u`` when ``u`` and ``v`` are **neighbours**
   (their regions of the free space's geodesic Voronoi partition touch,
   :mod:`varauto.maps.topology.voronoi`) and the harmonic path ``u -> v`` reaches ``v``
   **without passing through another via point** (coming within the robot's radius, or one
   cell, of it: the robot would be there, and that is a decision point). Optional settings
   add a longest path (``max_path_m``) and a free straight segment (``line_of_sight``);
2. if, among via points that are mutually reachable on the grid, this graph is not
   strongly connected, the cheapest missing connections are added in both directions:
   the minimum spanning tree, over the strongly connected components, of the undirected
   graph weighted by ``max(len(u -> v), len(v -> u))``.

Step 2 uses lazy Kruskal: pairs wait in a heap keyed by their straight-line distance (a
lower bound of any path length) and get their two descents computed only when they reach
the top, so a large map does not pay for all ``k^2`` long descents.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from varauto.control.geometry import segment_free
from varauto.control.paths import Path, densify, descend
from varauto.maps.grid import GridMap
from varauto.maps.topology import voronoi_of


@dataclass(frozen=True)
class DomainSettings:
    """Which controllers apply where (docs/model.md §1: "controllers ... limited number of
    states")."""

    max_path_m: float | None = None
    """Longest harmonic path (metres) of an applicable controller; ``None``: no limit (the
    neighbour rule alone decides)."""
    line_of_sight: bool = False
    """Also require a free straight segment between the two via points."""
    connect: bool = True
    """Add the cheapest missing controllers so mutually reachable via points stay connected."""


Pair = tuple[str, str]


def _descent(grid: GridMap, fields: dict[str, np.ndarray], u: str, v: str, limit: float | None):
    return descend(grid, fields[v], grid.via_xy(u), grid.via_points[v].cell, max_length_m=limit)


def passes_through(path: Path, grid: GridMap, u: str, v: str) -> str | None:
    """The first other via point that the path ``u -> v`` comes within the robot's radius
    (at least one cell) of, or ``None``. Via points that close to ``u`` or ``v`` themselves
    are not counted: the path cannot avoid them."""
    reach = max(grid.radius, grid.resolution)
    ends = np.array([grid.via_xy(u), grid.via_xy(v)])
    others = [
        n for n in grid.via_points
        if n not in (u, v) and np.hypot(*(ends - grid.via_xy(n)).T).min() >= reach
    ]
    if not others or len(path.points) == 0:
        return None
    tree = cKDTree(np.array([grid.via_xy(n) for n in others]))
    samples = densify(path.points, grid.resolution / 2)
    hits = tree.query_ball_point(samples, reach)
    first = next((h for h in hits if h), None)
    return None if first is None else others[min(first)]


def applicable(path: Path, grid: GridMap, u: str, v: str, settings: DomainSettings) -> bool:
    """Rule 1 for the harmonic path ``u -> v`` of two neighbours."""
    if not path.reached or passes_through(path, grid, u, v) is not None:
        return False
    if settings.max_path_m is not None and path.length_m > settings.max_path_m:
        return False
    return not settings.line_of_sight or segment_free(grid, grid.via_xy(u), grid.via_xy(v))


def limited_paths(
    grid: GridMap, fields: dict[str, np.ndarray], settings: DomainSettings
) -> dict[Pair, Path]:
    """Rule 1: every applicable pair of neighbours."""
    out: dict[Pair, Path] = {}
    limit = settings.max_path_m
    for u, v in sorted(voronoi_of(grid).neighbours()):
        if limit is not None and _distance(grid, u, v) > limit:
            continue  # a path is never shorter than the straight line
        path = _descent(grid, fields, u, v, limit)
        if applicable(path, grid, u, v, settings):
            out[(u, v)] = path
    return out


def _distance(grid: GridMap, u: str, v: str) -> float:
    (ux, uy), (vx, vy) = grid.via_xy(u), grid.via_xy(v)
    return math.hypot(ux - vx, uy - vy)


def _components(grid: GridMap, names: list[str]) -> list[int]:
    """The free-space component of each via point (0 for a blocked via point)."""
    labels, _ = ndimage.label(~grid.blocked)
    return [int(labels[grid.via_points[n].cell]) for n in names]


def _strong_components(names: list[str], pairs: dict[Pair, Path]) -> list[int]:
    pos = {n: k for k, n in enumerate(names)}
    adj = np.zeros((len(names), len(names)))
    for u, v in pairs:
        adj[pos[u], pos[v]] = 1.0
    _, labels = connected_components(csr_matrix(adj), directed=True, connection="strong")
    return [int(x) for x in labels]


class _UnionFind:
    def __init__(self, labels: list[int]) -> None:
        self.parent = list(labels)
        self.root = {lab: lab for lab in labels}

    def find(self, k: int) -> int:
        lab = self.parent[k]
        while self.root[lab] != lab:
            lab = self.root[lab]
        return lab

    def union(self, a: int, b: int) -> None:
        self.root[self.find(a)] = self.find(b)


def connecting_paths(
    grid: GridMap, fields: dict[str, np.ndarray], pairs: dict[Pair, Path]
) -> dict[Pair, Path]:
    """Rule 2: the minimum-spanning-tree controllers (both directions) to add to ``pairs``.

    Neighbours come first (any tree over them keeps every path inside two Voronoi regions);
    other pairs only where neighbours cannot connect the graph.
    """
    names = list(grid.via_points)
    comp = _components(grid, names)
    sets = _UnionFind(_strong_components(names, pairs))
    near = voronoi_of(grid).neighbours()
    heap: list[tuple[int, float, int, int, int]] = []  # (tier, weight, exact?, a, b)
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            if comp[a] and comp[a] == comp[b] and sets.find(a) != sets.find(b):
                tier = 0 if (names[a], names[b]) in near else 1
                heap.append((tier, _distance(grid, names[a], names[b]), 0, a, b))
    heapq.heapify(heap)
    measured: dict[tuple[int, int], tuple[Path, Path]] = {}
    added: dict[Pair, Path] = {}
    while heap:
        tier, _, exact, a, b = heapq.heappop(heap)
        if sets.find(a) == sets.find(b):
            continue
        u, v = names[a], names[b]
        if exact:
            sets.union(a, b)
            added[(u, v)], added[(v, u)] = measured[(a, b)]
            continue
        there = pairs.get((u, v)) or _descent(grid, fields, u, v, None)
        back = pairs.get((v, u)) or _descent(grid, fields, v, u, None)
        if there.reached and back.reached:
            measured[(a, b)] = (there, back)
            heapq.heappush(heap, (tier, max(there.length_m, back.length_m), 1, a, b))
    return added


def controller_paths(
    grid: GridMap, fields: dict[str, np.ndarray], settings: DomainSettings | None = None
) -> dict[Pair, Path]:
    """``(from, to) -> harmonic path`` for every applicable controller (``from != to``).

    ``fields`` are the controllers' fields (:func:`~varauto.control.harmonic.controller_fields`).
    """
    settings = settings or DomainSettings()
    pairs = limited_paths(grid, fields, settings)
    if settings.connect:
        pairs.update(connecting_paths(grid, fields, pairs))
    return pairs
