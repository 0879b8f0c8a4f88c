"""The robot's footprint on the grid: which cells a disc of radius ``r`` may be centred in.

docs/model.md §5.1. A cell is *blocked* for a robot of radius ``r`` iff some point of the
cell's square is closer than ``r`` to some point of an occupied (or unknown) cell's square:
the exact distance between the two squares, not a bound through their centres. Hence

* every point of a free cell keeps at least ``r`` from every obstacle, so any motion that
  stays inside the union of free cells (the supercover segment test of
  :mod:`varauto.control.geometry`) keeps the radius everywhere;
* a straight passage at least ``2 r`` plus one cell wide keeps a lane of free cells (a
  0.8 m door at 0.2 m per cell is open to a robot of radius 0.2 m; one narrower than
  ``2 r`` is closed).

**The distance between two cell squares.** Squares whose centres are ``(dr, dc)`` cells
apart are ``sqrt(max(|dr| - 1, 0)^2 + max(|dc| - 1, 0)^2)`` cells apart. That is the
Euclidean distance from one centre to the nearest centre of the other square grown by
one cell in each direction (its 3 x 3 dilation), so one Euclidean distance transform of
the dilated mask gives it exactly for every cell at once.

Comparisons allow :data:`TOLERANCE_M`: a cell exactly ``r`` away counts as free, and
rounding of ``d * resolution`` can never close a passage that is exactly wide enough.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

TOLERANCE_M = 1e-9
"""A clearance this much below the radius (a nanometre) still counts as keeping it."""

_SQUARE = np.ones((3, 3), dtype=bool)
_PAIRS = 1 << 20
"""Point-rectangle pairs :func:`distance_to_rects` measures at once."""


def square_distance_cells(mask: np.ndarray, *, outside: bool) -> np.ndarray:
    """Exact distance, in cells, from each cell's square to the nearest square of ``mask``.

    ``outside`` says whether the cells beyond the grid count as set (obstacles: yes, the
    grid's outside is occupied; zones: no). Cells of ``mask`` and cells touching one (also
    at a corner) are 0. Where nothing is set the distance is ``inf``.
    """
    mask = np.asarray(mask, dtype=bool)
    padded = np.pad(mask, 1, constant_values=outside)
    if not padded.any():
        return np.full(mask.shape, np.inf)
    grown = ndimage.binary_dilation(padded, structure=_SQUARE)
    return ndimage.distance_transform_edt(~grown)[1:-1, 1:-1]


def blocked_cells(
    mask: np.ndarray, distance_cells: np.ndarray, resolution: float, radius: float
) -> np.ndarray:
    """The cells of ``mask`` and those whose square lies closer than ``radius`` metres to it.

    ``distance_cells`` is :func:`square_distance_cells` of ``mask`` (the rule above).
    """
    if radius <= 0.0:
        return np.array(mask, dtype=bool)
    return mask | (distance_cells * resolution + TOLERANCE_M < radius)


def distance_to_rects(points: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Exact distance from each point ``(N, 2)`` to the nearest axis-aligned rectangle of
    ``rects`` ``(M, 4)`` given as ``(x0, y0, x1, y1)`` with ``x0 <= x1``, ``y0 <= y1``
    (0 inside one; ``inf`` when there is none)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(rects) == 0:
        return np.full(len(points), np.inf)
    rects = np.asarray(rects, dtype=float).reshape(-1, 4)
    out = np.empty(len(points))
    step = max(1, _PAIRS // len(rects))  # a mask zone has many rectangles: bound the memory
    for first in range(0, len(points), step):
        p = points[first : first + step, None, :]
        gap = np.maximum(np.maximum(rects[None, :, :2] - p, p - rects[None, :, 2:]), 0.0)
        out[first : first + step] = np.sqrt((gap**2).sum(axis=2)).min(axis=1)
    return out
