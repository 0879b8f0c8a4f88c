"""Controller domains: from which via points each via point's controller is applicable.

The paper's controllers "are only applicable from a limited number of states, making it
necessary to construct navigation strategies as a sequence of via points". The rule here
(docs/control.md, "Domains"):

1. the controller to ``v`` is applicable from ``u`` when its harmonic path ``u -> v``
   reaches ``v`` with a length of at most ``max_path_m`` (and, if ``line_of_sight``, the
   straight segment ``u -> v`` is free as well);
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

from varauto.control.geometry import segment_free
from varauto.control.paths import Path, descend
from varauto.maps.grid import GridMap


@dataclass(frozen=True)
class DomainSettings:
    """Which controllers apply where (docs/model.md §1: "controllers ... limited number of
    states")."""

    max_path_m: float = 5.0
    """Longest harmonic path (metres) of an applicable controller; on the 12.5 m built-in
    maps a typical route then takes 3-5 decisions."""
    line_of_sight: bool = False
    """Also require a free straight segment between the two via points."""
    connect: bool = True
    """Add the cheapest missing controllers so mutually reachable via points stay connected."""


Pair = tuple[str, str]


def _descent(grid: GridMap, fields: dict[str, np.ndarray], u: str, v: str, limit: float | None):
    return descend(grid, fields[v], grid.via_xy(u), grid.via_points[v].cell, max_length_m=limit)


def applicable(path: Path, grid: GridMap, u: str, v: str, settings: DomainSettings) -> bool:
    """Rule 1 for one harmonic path ``u -> v``."""
    if not path.reached or path.length_m > settings.max_path_m:
        return False
    return not settings.line_of_sight or segment_free(grid, grid.via_xy(u), grid.via_xy(v))


def limited_paths(
    grid: GridMap, fields: dict[str, np.ndarray], settings: DomainSettings
) -> dict[Pair, Path]:
    """Rule 1: every applicable pair within ``max_path_m``."""
    names = list(grid.via_points)
    out: dict[Pair, Path] = {}
    for u in names:
        for v in names:
            if u == v or _distance(grid, u, v) > settings.max_path_m:
                continue  # a path is never shorter than the straight line
            path = _descent(grid, fields, u, v, settings.max_path_m)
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
    """Rule 2: the minimum-spanning-tree controllers (both directions) to add to ``pairs``."""
    names = list(grid.via_points)
    comp = _components(grid, names)
    sets = _UnionFind(_strong_components(names, pairs))
    heap: list[tuple[float, int, int, int]] = []  # (weight, exact?, a, b)
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            if comp[a] and comp[a] == comp[b] and sets.find(a) != sets.find(b):
                heap.append((_distance(grid, names[a], names[b]), 0, a, b))
    heapq.heapify(heap)
    measured: dict[tuple[int, int], tuple[Path, Path]] = {}
    added: dict[Pair, Path] = {}
    while heap:
        _, exact, a, b = heapq.heappop(heap)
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
            heapq.heappush(heap, (max(there.length_m, back.length_m), 1, a, b))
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
