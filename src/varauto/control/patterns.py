"""Movement patterns of the walking robot between two via points (paper, "Multi-Level User Input").

Astro can walk straight (where the line is free), follow the harmonic path, or take a
two-segment path around a corner (where the line is blocked), so no two patterns plan the
same path. Each pattern yields a :class:`~varauto.control.paths.Path` when it is safe (every
segment free of ``grid.blocked``) and ``None`` when it is not.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from varauto.control.geometry import samples_free, segment_free_ij, world_to_ij
from varauto.control.paths import Path, descend
from varauto.maps.grid import GridMap

SAMPLE_BUDGET = 2_000_000
"""Segment samples held in memory at once by the vectorised corner test."""


class Pattern(StrEnum):
    """How the walking robot moves between two via points."""

    HARMONIC = "harmonic"
    STRAIGHT = "straight"
    TWO_SEGMENT = "two-segment"


def straight_path(
    grid: GridMap, a_xy: tuple[float, float], b_xy: tuple[float, float]
) -> Path | None:
    """The straight segment ``a -> b``, or ``None`` if it touches a blocked cell."""
    (ia, ja), (ib, jb) = world_to_ij(grid, *a_xy), world_to_ij(grid, *b_xy)
    if not segment_free_ij(grid.blocked, ia, ja, ib, jb):
        return None
    return Path.from_points(grid, np.array([a_xy, b_xy], dtype=float), reached=True)


def _sample_count(a: np.ndarray, b: np.ndarray) -> int:
    """Samples for the necessary test: four per cell of the longest segment."""
    return max(2, int(np.ceil(4.0 * np.max(np.linalg.norm(b - a, axis=1), initial=0.0))))


def two_segment_path(
    grid: GridMap,
    a_xy: tuple[float, float],
    b_xy: tuple[float, float],
    *,
    max_length_m: float | None = None,
) -> Path | None:
    """The shortest safe ``a -> c -> b`` around a corner ``c`` at a free cell centre.

    A two-segment path is the way round a corner where the straight line is blocked: when
    the line ``a -> b`` is free, ``None`` (the best corner would lie on the line, and the
    pattern would be :func:`straight_path` by another name). Candidates are sorted by
    ``|a c| + |c b|`` and tested in vectorised batches: a sampled (necessary) test discards
    most, and the exact supercover test confirms the first survivor, which is then the
    shortest. ``None`` when no corner works (or none within ``max_length_m``).
    """
    a = np.array(world_to_ij(grid, *a_xy))
    b = np.array(world_to_ij(grid, *b_xy))
    if segment_free_ij(grid.blocked, a[0], a[1], b[0], b[1]):
        return None
    corners = np.argwhere(~grid.blocked).astype(float)
    dist_a = np.linalg.norm(corners - a, axis=1)
    dist_b = np.linalg.norm(corners - b, axis=1)
    total = dist_a + dist_b
    order = np.argsort(total, kind="stable")
    order = order[(dist_a[order] > 0.5) & (dist_b[order] > 0.5)]  # a true corner, not a or b
    if max_length_m is not None:
        order = order[total[order] * grid.resolution <= max_length_m]
    longest = float(total[order[-1]]) if len(order) else 0.0  # bounds both segments
    chunk = max(16, SAMPLE_BUDGET // max(2, int(np.ceil(4.0 * longest))))
    for start in range(0, len(order), chunk):
        batch = corners[order[start : start + chunk]]
        corner = _first_free_corner(grid.blocked, a, b, batch)
        if corner is not None:
            points = np.array([a_xy, grid.cell_to_world(*corner), b_xy], dtype=float)
            return Path.from_points(grid, points, reached=True)
    straight = float(np.linalg.norm(b - a)) * grid.resolution
    fits = max_length_m is None or straight <= max_length_m
    if fits and segment_free_ij(grid.blocked, a[0], a[1], b[0], b[1]):  # no centre in between
        mid = (np.asarray(a_xy, dtype=float) + np.asarray(b_xy, dtype=float)) / 2.0
        return Path.from_points(grid, np.array([a_xy, mid, b_xy], dtype=float), reached=True)
    return None


def _first_free_corner(
    blocked: np.ndarray, a: np.ndarray, b: np.ndarray, batch: np.ndarray
) -> tuple[float, float] | None:
    m = len(batch)
    from_a = samples_free(blocked, np.broadcast_to(a, (m, 2)), batch, _sample_count(a, batch))
    ok = np.flatnonzero(from_a)
    if len(ok):
        to_b = samples_free(
            blocked, batch[ok], np.broadcast_to(b, (len(ok), 2)), _sample_count(b, batch[ok])
        )
        ok = ok[to_b]
    for k in ok:
        ci, cj = batch[k]
        if segment_free_ij(blocked, a[0], a[1], ci, cj) and segment_free_ij(
            blocked, ci, cj, b[0], b[1]
        ):
            return (float(ci), float(cj))
    return None


def pattern_path(
    grid: GridMap, fields: dict[str, np.ndarray], pattern: Pattern | str, src: str, dst: str
) -> Path | None:
    """The path of ``pattern`` from via point ``src`` to via point ``dst`` (``None`` if unsafe)."""
    pattern = Pattern(pattern)
    a_xy, b_xy = grid.via_xy(src), grid.via_xy(dst)
    if pattern is Pattern.STRAIGHT:
        return straight_path(grid, a_xy, b_xy)
    if pattern is Pattern.TWO_SEGMENT:
        return two_segment_path(grid, a_xy, b_xy)
    path = descend(grid, fields[dst], a_xy, grid.via_points[dst].cell)
    return path if path.reached else None
