"""Paths: gradient ascent on a harmonic field in continuous coordinates, with a safe fallback.

A controller's motion (Connolly & Grupen 1993) follows the field's gradient. Here the
field, known at cell centres, is interpolated bilinearly and ascended in steps of
``step_cells``. A step is taken only if it increases the interpolated value and its segment
touches no blocked cell (:mod:`varauto.control.geometry`). Otherwise the path falls back to
*discrete steepest ascent*: to the centre of the current cell, then to the best allowed
8-neighbour (diagonals only when both side cells are free) until the value exceeds the best
value reached so far. A discrete harmonic function has no local maximum off the goal (each
free cell is the mean of its 4 neighbours, so some neighbour is strictly larger), hence
every fallback step strictly increases the value and the path reaches the goal from every
cell connected to it. Only values are compared, so tiny far-field values (1e-200) work.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from varauto.control.geometry import ij_to_world, segment_free_ij, world_to_ij
from varauto.maps.grid import GridMap

NEIGHBOURS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


@dataclass(frozen=True, eq=False)
class Path:
    """A collision-free motion as a polyline in world metres."""

    points: np.ndarray
    """``(N, 2)`` world metres, first point the start, last the goal if reached."""
    reached: bool
    """Whether the path ends at its goal."""
    length_m: float
    """Total length of the polyline in metres."""
    min_clearance_m: float = math.inf
    """Smallest exact clearance (``GridMap.clearance``) along the path, sampled at least
    every quarter cell (so within ``resolution / 8`` of the true minimum)."""

    @classmethod
    def from_points(cls, grid: GridMap, points: np.ndarray, reached: bool) -> Path:
        """A path over world-metre ``points``, with its length and clearance measured."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        samples = densify(points, grid.resolution / 4)
        clearance = float(grid.clearance(samples).min()) if len(points) else math.inf
        return cls(points=points, reached=reached, length_m=length, min_clearance_m=clearance)


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline's vertices plus points on each segment at most ``spacing`` apart."""
    if len(points) < 2:
        return points
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    counts = np.maximum(1, np.ceil(seg / spacing).astype(np.int64))
    starts = np.repeat(points[:-1], counts, axis=0)
    steps = np.repeat(np.diff(points, axis=0) / counts[:, None], counts, axis=0)
    offsets = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.vstack([starts + offsets[:, None] * steps, points[-1:]])


@njit(cache=True, nogil=True)
def _at(field: np.ndarray, r: int, c: int) -> float:
    rows, cols = field.shape
    return field[r, c] if 0 <= r < rows and 0 <= c < cols else 0.0


@njit(cache=True, nogil=True)
def _value(field: np.ndarray, i: float, j: float) -> float:
    """Bilinear interpolation of the cell-centre values at continuous ``(i, j)`` (0 outside).

    Compiled (numba, no fast-math: the same IEEE operations as its ``py_func``, tested)."""
    i0, j0 = math.floor(i), math.floor(j)
    ti, tj = i - i0, j - j0
    top = _at(field, i0, j0) + tj * (_at(field, i0, j0 + 1) - _at(field, i0, j0))
    bottom = _at(field, i0 + 1, j0) + tj * (_at(field, i0 + 1, j0 + 1) - _at(field, i0 + 1, j0))
    return top + ti * (bottom - top)


@njit(cache=True, nogil=True)
def _gradient(field: np.ndarray, i: float, j: float) -> tuple[float, float]:
    """Ascent direction at ``(i, j)``: central-difference gradients at the four surrounding
    centres, interpolated bilinearly. Unlike the gradient of the bilinear value it is
    continuous across cell edges, so the ascent does not zigzag along ridges. Compiled
    like :func:`_value`."""
    i0, j0 = math.floor(i), math.floor(j)
    ti, tj = i - i0, j - j0
    gi = gj = 0.0
    for r, c, weight in (
        (i0, j0, (1 - ti) * (1 - tj)),
        (i0, j0 + 1, (1 - ti) * tj),
        (i0 + 1, j0, ti * (1 - tj)),
        (i0 + 1, j0 + 1, ti * tj),
    ):
        gi += weight * (_at(field, r + 1, c) - _at(field, r - 1, c))
        gj += weight * (_at(field, r, c + 1) - _at(field, r, c - 1))
    return gi, gj


def ascent_direction(
    grid: GridMap, field: np.ndarray, xy: tuple[float, float]
) -> tuple[float, float] | None:
    """The controller's velocity direction at world point ``xy``: the unit ascent direction
    of the field in world axes (x right, y up), or ``None`` where the field is flat.

    "Each harmonic controller generates velocity vectors that describe the path" (paper):
    scale it by a speed to get the velocity field; :func:`descend` integrates it safely.
    """
    i, j = world_to_ij(grid, *xy)
    di, dj = _gradient(field, i, j)
    norm = math.hypot(di, dj)
    if not (norm > 0.0 and math.isfinite(norm)):
        return None
    return (dj / norm, -di / norm)  # rows grow downwards, y grows upwards


def best_neighbour(field: np.ndarray, blocked: np.ndarray, r: int, c: int) -> tuple[int, int]:
    """The allowed 8-neighbour of cell ``(r, c)`` with the largest value (itself if none).

    A move is allowed into a free cell; a diagonal move also needs both side cells free,
    so the segment between the two centres touches free cells only.
    """
    rows, cols = blocked.shape
    best, best_value = (r, c), field.item(r, c)
    for dr, dc in NEIGHBOURS:
        nr, nc = r + dr, c + dc
        if not (0 <= nr < rows and 0 <= nc < cols) or blocked.item(nr, nc):
            continue
        if dr and dc and (blocked.item(r, nc) or blocked.item(nr, c)):
            continue
        value = field.item(nr, nc)
        if value > best_value:
            best, best_value = (nr, nc), value
    return best


class _Ascent:
    """The mutable state of one descent; :func:`descend` is its only user."""

    def __init__(self, grid: GridMap, field: np.ndarray, goal: tuple[int, int]) -> None:
        self.field, self.blocked, self.goal = field, grid.blocked, goal
        self.points: list[tuple[float, float]] = []
        self.length = 0.0

    def move(self, i: float, j: float) -> None:
        if self.points:
            pi, pj = self.points[-1]
            self.length += math.hypot(i - pi, j - pj)
        self.points.append((i, j))

    def free(self, i: float, j: float) -> bool:
        pi, pj = self.points[-1]
        return segment_free_ij(self.blocked, pi, pj, i, j)

    def continuous_step(self, step: float) -> bool:
        """One gradient step, taken only if it is safe and increases the value."""
        i, j = self.points[-1]
        di, dj = _gradient(self.field, i, j)
        norm = math.hypot(di, dj)
        if not (norm > 0.0 and math.isfinite(norm)):
            return False
        value = _value(self.field, i, j)
        for length in (step, step / 2, step / 4):
            ni, nj = i + length * di / norm, j + length * dj / norm
            if _value(self.field, ni, nj) > value and self.free(ni, nj):
                self.move(ni, nj)
                return True
        return False

    def discrete_until(self, record: float) -> bool:
        """Snap to the cell centre, then steepest steps until the value exceeds ``record``."""
        i, j = self.points[-1]
        r, c = math.floor(i + 0.5), math.floor(j + 0.5)
        if (i, j) != (r, c):
            self.move(float(r), float(c))
        while True:
            nr, nc = best_neighbour(self.field, self.blocked, r, c)
            if (nr, nc) == (r, c):
                return False  # no larger neighbour: only possible through rounding
            r, c = nr, nc
            self.move(float(r), float(c))
            if (r, c) == self.goal or self.field.item(r, c) > record:
                return True


def descend(
    grid: GridMap,
    field: np.ndarray,
    start_xy: tuple[float, float],
    goal_cell: tuple[int, int],
    *,
    step_cells: float = 0.5,
    capture_cells: float = 0.75,
    max_length_m: float | None = None,
) -> Path:
    """The harmonic controller's path from ``start_xy`` (world metres) to ``goal_cell``.

    Ends with the goal cell's centre when it comes within ``capture_cells`` of it (and the
    last segment is free). Stops unreached when the start is blocked or not connected to
    the goal, or, if given, when the length exceeds ``max_length_m``. Every segment is
    checked with the supercover test, so the path never touches a blocked cell.
    """
    goal = (int(goal_cell[0]), int(goal_cell[1]))
    run = _Ascent(grid, field, goal)
    si, sj = world_to_ij(grid, *start_xy)
    run.move(si, sj)
    cell = (math.floor(si + 0.5), math.floor(sj + 0.5))
    touches_blocked = not segment_free_ij(grid.blocked, si, sj, si, sj)
    if touches_blocked or field[cell] <= 0.0:
        return _finish(grid, run, reached=False)
    limit = math.inf if max_length_m is None else max_length_m / grid.resolution
    # Past this length the continuous steps are abandoned (pure discrete ascent terminates).
    budget = 4.0 * grid.blocked.size + 100.0
    gi, gj = float(goal[0]), float(goal[1])
    while run.length <= limit:
        i, j = run.points[-1]
        if math.hypot(i - gi, j - gj) <= capture_cells and run.free(gi, gj):
            if (i, j) != (gi, gj):
                run.move(gi, gj)
            return _finish(grid, run, reached=run.length <= limit)
        if run.length < budget and run.continuous_step(step_cells):
            continue
        if not run.discrete_until(_value(field, i, j)):
            break
    return _finish(grid, run, reached=False)


def _finish(grid: GridMap, run: _Ascent, reached: bool) -> Path:
    return Path.from_points(grid, ij_to_world(grid, np.array(run.points)), reached)


def discrete_ascent_reaches(
    values: np.ndarray, blocked: np.ndarray, goal: tuple[int, int]
) -> np.ndarray:
    """Cells from which discrete steepest ascent on ``values`` ends at ``goal`` (vectorised).

    Each free cell moves to its allowed 8-neighbour of largest value if that is strictly
    larger, else stays (stuck). Pointer doubling follows all chains at once. Used by the
    benchmark to check *every* cell of large maps; pass ``-phi`` to descend a field ``phi``.
    """
    rows, cols = values.shape
    succ = np.arange(rows * cols).reshape(rows, cols)
    pad_v = np.pad(np.where(blocked, -np.inf, values), 1, constant_values=-np.inf)
    pad_b = np.pad(blocked, 1, constant_values=True)
    best = np.where(blocked, np.inf, values)  # blocked cells never move
    for dr, dc in NEIGHBOURS:
        nv = pad_v[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
        ok = ~pad_b[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols] & ~blocked
        if dr and dc:
            ok &= ~pad_b[1 + dr : 1 + dr + rows, 1 : 1 + cols]
            ok &= ~pad_b[1 : 1 + rows, 1 + dc : 1 + dc + cols]
        better = ok & (nv > best)
        best = np.where(better, nv, best)
        target = (np.arange(rows)[:, None] + dr) * cols + (np.arange(cols)[None, :] + dc)
        succ = np.where(better, target, succ)
    flat = succ.ravel()
    for _ in range(int(math.ceil(math.log2(max(rows * cols, 2)))) + 1):
        flat = flat[flat]
    return (flat == goal[0] * cols + goal[1]).reshape(rows, cols) & ~blocked
