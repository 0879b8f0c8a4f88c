"""The supervisor's own check of a motion, independent of how it was produced (docs/model.md §5).

Harmonic controllers are safe by construction, yet every executed motion, autonomous,
commanded or steered with the joystick, is checked again here before it runs.
"""

from __future__ import annotations

import numpy as np

from varauto.control.geometry import segment_cells, world_to_ij
from varauto.maps.grid import GridMap


def first_unsafe_cell(grid: GridMap, points: np.ndarray) -> tuple[int, int] | None:
    """The first cell the polyline ``points`` ((N, 2) world metres) touches that motion may not
    enter (an inflated obstacle, an active zone, or outside the grid), or ``None`` if safe."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    i, j = world_to_ij(grid, pts[:, 0], pts[:, 1])
    ij = np.column_stack([i, j]).tolist()
    rows, cols = grid.shape
    blocked = grid.blocked
    for a, b in zip(ij, ij[1:] or ij, strict=False):
        for r, c in segment_cells(a[0], a[1], b[0], b[1]):
            if not (0 <= r < rows and 0 <= c < cols) or blocked.item(r, c):
                return (r, c)
    return None
