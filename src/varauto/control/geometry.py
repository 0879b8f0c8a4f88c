"""Exact segment checks against the blocked cells of a grid, in continuous cell coordinates.

Continuous *cell coordinates* ``(i, j)`` are fractional ``(row, col)``: the centre of cell
``(r, c)`` is the point ``(r, c)`` and the cell is the closed square
``[r - 1/2, r + 1/2] x [c - 1/2, c + 1/2]``. Every motion in :mod:`varauto.control` is a chain
of straight segments, and a segment is *free* when no closed square of a blocked cell
touches it (a supercover test: touching a corner counts). Every point of a free cell of
``GridMap.blocked`` keeps at least the robot radius from every obstacle square and every
active zone, by the exact square-to-square rule (``maps/footprint.py``, docs/model.md
§5.1); a free segment lies in the union of free cells, so every point of it keeps the
radius too: a free segment is a provably safe motion.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numba import njit

from varauto.maps.grid import GridMap


@overload
def world_to_ij(grid: GridMap, x: float, y: float) -> tuple[float, float]: ...
@overload
def world_to_ij(grid: GridMap, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
def world_to_ij(
    grid: GridMap, x: float | np.ndarray, y: float | np.ndarray
) -> tuple[float, float] | tuple[np.ndarray, np.ndarray]:
    """World metres -> continuous cell coordinates (inverse of ``GridMap.cell_to_world``).

    ``x`` and ``y`` may be arrays of equal shape; the map frame's yaw is applied.
    """
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    uv = grid.to_map_frame(np.stack([xa.ravel(), ya.ravel()], axis=1))
    j = uv[:, 0] / grid.resolution - 0.5
    i = grid.shape[0] - 0.5 - uv[:, 1] / grid.resolution
    if xa.ndim == 0:
        return (float(i[0]), float(j[0]))
    return (i.reshape(xa.shape), j.reshape(xa.shape))


def ij_to_world(grid: GridMap, ij: np.ndarray) -> np.ndarray:
    """Vectorised continuous cell coordinates ``(N, 2)`` -> world metres ``(N, 2)``."""
    ij = np.asarray(ij, dtype=float).reshape(-1, 2)
    u = (ij[:, 1] + 0.5) * grid.resolution
    v = (grid.shape[0] - ij[:, 0] - 0.5) * grid.resolution
    return grid.from_map_frame(np.stack([u, v], axis=1))


EDGE_EPS = 1e-9
"""Cells closer than this (in cells) to a segment count as touched (rounding errs safe)."""


def segment_cells(i0: float, j0: float, i1: float, j1: float) -> list[tuple[int, int]]:
    """Every cell whose closed square touches the segment ``(i0, j0) -> (i1, j1)``.

    Row strip by row strip: the part of the segment inside the closed strip of row ``r``
    spans an interval of columns, and the closed squares meeting it are read off its ends
    (widened by :data:`EDGE_EPS`, so rounding can only add cells, never drop one).
    """
    # Shift to corner coordinates, where cell r covers [r, r + 1].
    u0, v0, u1, v1 = i0 + 0.5, j0 + 0.5, i1 + 0.5, j1 + 0.5
    umin, umax = min(u0, u1), max(u0, u1)

    def v_at(u: float) -> float:
        if u == u0:
            return v0
        if u == u1:
            return v1
        return v0 + (u - u0) * (v1 - v0) / (u1 - u0)

    cells: list[tuple[int, int]] = []
    for r in range(math.ceil(umin - EDGE_EPS) - 1, math.floor(umax + EDGE_EPS) + 1):
        lo, hi = max(umin, r), min(umax, r + 1)
        if lo > hi:  # the strip is only within EDGE_EPS of the segment
            lo = hi = umax if r >= umax else umin
        va, vb = (v0, v1) if u1 == u0 else (v_at(lo), v_at(hi))
        vlo, vhi = min(va, vb) - EDGE_EPS, max(va, vb) + EDGE_EPS
        cells.extend((r, c) for c in range(math.ceil(vlo) - 1, math.floor(vhi) + 1))
    return cells


def segment_free_ij(blocked: np.ndarray, i0: float, j0: float, i1: float, j1: float) -> bool:
    """Whether the segment touches no blocked cell and stays inside the grid (the cells of
    :func:`segment_cells`, tested in one compiled pass: :func:`_segment_free_ij`)."""
    return bool(_segment_free_ij(blocked, float(i0), float(j0), float(i1), float(j1)))


@njit(cache=True, nogil=True)
def _segment_free_ij(blocked: np.ndarray, i0: float, j0: float, i1: float,
                     j1: float) -> bool:  # pragma: no cover - compiled
    """:func:`segment_cells` and the blocked test of each cell, stopping at the first one;
    the same arithmetic, so the same cells (tested against the Python function)."""
    rows, cols = blocked.shape
    u0, v0, u1, v1 = i0 + 0.5, j0 + 0.5, i1 + 0.5, j1 + 0.5
    umin, umax = min(u0, u1), max(u0, u1)
    for r in range(int(math.ceil(umin - EDGE_EPS)) - 1, int(math.floor(umax + EDGE_EPS)) + 1):
        lo, hi = max(umin, float(r)), min(umax, float(r + 1))
        if lo > hi:
            lo = hi = umax if r >= umax else umin
        if u1 == u0:
            va, vb = v0, v1
        else:
            va = v0 if lo == u0 else (v1 if lo == u1 else v0 + (lo - u0) * (v1 - v0) / (u1 - u0))
            vb = v0 if hi == u0 else (v1 if hi == u1 else v0 + (hi - u0) * (v1 - v0) / (u1 - u0))
        vlo, vhi = min(va, vb) - EDGE_EPS, max(va, vb) + EDGE_EPS
        for c in range(int(math.ceil(vlo)) - 1, int(math.floor(vhi)) + 1):
            if r < 0 or c < 0 or r >= rows or c >= cols or blocked[r, c]:
                return False
    return True


def segment_free(grid: GridMap, a_xy: tuple[float, float], b_xy: tuple[float, float]) -> bool:
    """Whether the straight motion from ``a_xy`` to ``b_xy`` (world metres) is safe.

    Safe means it touches no cell of ``grid.blocked`` (inflated obstacles, active zones),
    so its clearance is at least ``grid.robot_radius`` everywhere (docs/model.md §5). The
    supervisor uses this to check joystick motion.
    """
    ia, ja = _point_ij(grid, *a_xy)
    ib, jb = _point_ij(grid, *b_xy)
    return segment_free_ij(grid.blocked, ia, ja, ib, jb)


def _point_ij(grid: GridMap, x: float, y: float) -> tuple[float, float]:
    """:func:`world_to_ij` of one point, in plain floats when the map is not turned (the
    same operations as the array path, without its per-call cost)."""
    if grid.yaw != 0.0:
        return world_to_ij(grid, x, y)
    u, v = float(x) - grid.origin[0], float(y) - grid.origin[1]
    return (grid.shape[0] - 0.5 - v / grid.resolution, u / grid.resolution - 0.5)


def polyline_free(grid: GridMap, points: np.ndarray) -> bool:
    """Whether every segment of a world-metre polyline ``(N, 2)`` is safe."""
    ij = np.column_stack(world_to_ij(grid, points[:, 0], points[:, 1]))
    if len(ij) == 1:
        return segment_free_ij(grid.blocked, ij[0, 0], ij[0, 1], ij[0, 0], ij[0, 1])
    return all(
        segment_free_ij(grid.blocked, a[0], a[1], b[0], b[1])
        for a, b in zip(ij[:-1].tolist(), ij[1:].tolist(), strict=True)
    )


def samples_free(blocked: np.ndarray, a_ij: np.ndarray, b_ij: np.ndarray, n: int) -> np.ndarray:
    """Vectorised *necessary* test: ``n + 1`` samples of each segment lie in free cells.

    ``a_ij`` and ``b_ij`` are ``(M, 2)``; returns ``(M,)`` bool. A ``False`` is exact (a
    sample of the segment is in a blocked cell); a ``True`` must still be confirmed with
    :func:`segment_free_ij`, which also catches corners clipped between samples.
    """
    t = np.linspace(0.0, 1.0, n + 1)
    pts = a_ij[:, None, :] + t[None, :, None] * (b_ij - a_ij)[:, None, :]
    cells = np.floor(pts + 0.5).astype(np.int64)
    rows, cols = blocked.shape
    inside = (cells[..., 0] >= 0) & (cells[..., 0] < rows) & (cells[..., 1] >= 0)
    inside &= cells[..., 1] < cols
    r = np.clip(cells[..., 0], 0, rows - 1)
    c = np.clip(cells[..., 1], 0, cols - 1)
    return np.all(inside & ~blocked[r, c], axis=1)
