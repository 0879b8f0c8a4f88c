"""Cell masks of forbidden zones: a keepout mask resampled onto the grid, and its shapes.

A zone given as a nav2 keepout mask (docs/maps.md, "Keepout masks") is an arbitrary set of
the map's cells. Three pure functions serve it:

* :func:`resample` puts the mask's occupied cells onto the map's grid, conservatively: a
  map cell belongs to the zone iff its square overlaps an occupied mask cell's square with
  positive area, whatever the two resolutions and origins are. So every point of space the
  mask keeps out lies in a zone cell, and a mask drawn on the map's own grid gives exactly
  its own cells back.
* :func:`tile` cuts a mask into disjoint cell rectangles (runs of a row, merged with the
  same run of the next rows): the exact distance to a zone is the distance to the nearest
  of them, and the renderers fill them.
* :func:`outline` is the zone's boundary as straight segments between cell corners.

Rows count from the top, as everywhere in :mod:`varauto.maps`.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

_OVERLAP_EPS = 1e-9
"""Fraction of the finer cell below which an overlap counts as touching only (rounding)."""
_CHUNK = 1 << 22
"""Cells of the running sums :func:`resample` holds at once (memory stays bounded)."""


def digest(mask: np.ndarray) -> str:
    """A short hash of a bool mask's shape and cells (equality, caches, content keys)."""
    mask = np.asarray(mask, dtype=bool)
    h = hashlib.sha256(repr(mask.shape).encode())
    h.update(np.packbits(mask).tobytes())
    return h.hexdigest()[:24]


def crop(mask: np.ndarray) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
    """The bounding box ``(r0, c0, r1, c1)`` of a mask's set cells and the mask inside it,
    or ``None`` when no cell is set."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if not len(rows):
        return None
    r0, r1, c0, c1 = int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1])
    return (r0, c0, r1, c1), mask[r0 : r1 + 1, c0 : c1 + 1].copy()


def _runs(lines: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs of set cells along each row of ``lines``: ``(line, start, stop)``, stop
    exclusive, in row-major order."""
    step = np.diff(np.pad(lines.astype(np.int8), ((0, 0), (1, 1))), axis=1)
    line, start = np.nonzero(step == 1)
    _, stop = np.nonzero(step == -1)
    return line, start, stop


def tile(mask: np.ndarray) -> np.ndarray:
    """Disjoint inclusive cell rectangles ``(K, 4)`` ``(r0, c0, r1, c1)`` whose union is the
    mask's set cells: each row's runs, a run merged with the same run in the rows below.
    Sorted by top row, then left column."""
    row, start, stop = _runs(np.asarray(mask, dtype=bool))
    if not len(row):
        return np.zeros((0, 4), dtype=np.int64)
    order = np.lexsort((row, stop, start))
    row, start, stop = row[order], start[order], stop[order]
    new = np.ones(len(row), dtype=bool)
    new[1:] = (start[1:] != start[:-1]) | (stop[1:] != stop[:-1]) | (row[1:] != row[:-1] + 1)
    first = np.flatnonzero(new)
    last = np.append(first[1:], len(row)) - 1
    rects = np.stack([row[first], start[first], row[last], stop[first] - 1], axis=1)
    return rects[np.lexsort((rects[:, 1], rects[:, 0]))].astype(np.int64)


def outline(mask: np.ndarray) -> np.ndarray:
    """The boundary of the mask's set cells as segments ``(K, 4)`` between cell corners,
    ``(row_a, col_a, row_b, col_b)``: corner ``(i, j)`` is the top-left corner of cell
    ``(i, j)``. Collinear edges in a row (or column) are merged into one segment."""
    padded = np.pad(np.asarray(mask, dtype=bool), 1)
    across = padded[1:, 1:-1] != padded[:-1, 1:-1]  # (rows + 1, cols): edges on corner rows
    down = padded[1:-1, 1:] != padded[1:-1, :-1]  # (rows, cols + 1): edges on corner columns
    i, a, b = _runs(across)
    j, c, d = _runs(down.T)
    flat = np.stack([i, a, i, b], axis=1)
    upright = np.stack([c, j, d, j], axis=1)
    return np.concatenate([flat, upright]).astype(np.int64)


def resample(
    occupied: np.ndarray,
    resolution: float,
    corner: tuple[float, float],
    shape: tuple[int, int],
    grid_resolution: float,
) -> np.ndarray:
    """The cells of a grid that overlap an occupied cell of a mask with positive area.

    Both grids share their axes (the mask's frame is the map frame shifted). Args:
        occupied: The mask's occupied cells, ``(R, C)`` bool, row 0 at the top.
        resolution: The mask's metres per cell.
        corner: The lower-left corner of the mask in the map frame, metres.
        shape: The map's ``(rows, cols)``.
        grid_resolution: The map's metres per cell.

    Returns:
        ``shape`` bool: the map cells of the zone.
    """
    out = np.zeros(shape, dtype=bool)
    box = crop(occupied)
    if box is None:
        return out
    (r0, c0, r1, c1), inside = box
    mask_rows = occupied.shape[0]
    eps = _OVERLAP_EPS * min(resolution, grid_resolution)
    # Columns count from the left in both grids; rows are taken from the bottom (the frame's
    # v axis), then turned back.
    cols = _covering(shape[1], grid_resolution, corner[0], resolution, (c0, c1), eps)
    ups = _covering(shape[0], grid_resolution, corner[1], resolution,
                    (mask_rows - 1 - r1, mask_rows - 1 - r0), eps)  # fmt: skip
    if cols is None or ups is None:
        return out
    (col_lo, col_hi, col_first), (up_lo, up_hi, up_first) = cols, ups
    bottom_up = inside[::-1]
    merged = _any_between(bottom_up, col_lo, col_hi)  # (mask rows, map cols)
    merged = _any_between(merged.T, up_lo, up_hi).T  # (map rows from the bottom, map cols)
    rows_from_bottom = slice(up_first, up_first + merged.shape[0])
    out[::-1][rows_from_bottom, col_first : col_first + merged.shape[1]] = merged
    return out


def _covering(
    n: int, size: float, corner: float, mask_size: float, span: tuple[int, int], eps: float
) -> tuple[np.ndarray, np.ndarray, int] | None:
    """For the map cells ``0..n-1`` along one axis, the range of mask cells (within
    ``span``, given relative to it) that each overlaps with more than ``eps`` metres.

    Map cell ``k`` covers ``[k size, (k + 1) size]``, mask cell ``m`` covers
    ``[corner + m mask_size, corner + (m + 1) mask_size]``. Returns ``(lo, hi, first)`` for
    the map cells ``first, first + 1, ...`` whose range is not empty, or ``None``.
    """
    a, b = span
    first = max(0, math.floor((corner + a * mask_size + eps) / size))
    last = min(n - 1, math.ceil((corner + (b + 1) * mask_size - eps) / size) - 1)
    if last < first:
        return None
    k = np.arange(first, last + 1, dtype=np.float64)
    lo = np.floor((k * size - corner + eps) / mask_size).astype(np.int64)
    hi = np.ceil(((k + 1) * size - corner - eps) / mask_size).astype(np.int64) - 1
    return np.clip(lo, a, b) - a, np.clip(hi, a - 1, b) - a, first


def _any_between(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``out[:, k] = values[:, lo[k] : hi[k] + 1].any(axis=1)`` (``False`` where the range
    is empty), by running sums over row chunks."""
    out = np.zeros((values.shape[0], len(lo)), dtype=bool)
    valid = lo <= hi
    if not valid.any():
        return out
    step = max(1, _CHUNK // (values.shape[1] + 1))
    for top in range(0, values.shape[0], step):
        part = values[top : top + step]
        sums = np.zeros((part.shape[0], part.shape[1] + 1), dtype=np.int32)
        np.cumsum(part, axis=1, out=sums[:, 1:])
        out[top : top + step, valid] = sums[:, hi[valid] + 1] > sums[:, lo[valid]]
    return out
