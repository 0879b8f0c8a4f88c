"""The free space's medial axis: its junctions and its ends, after clutter and spurs.

scikit-image thins the free space to its skeleton (a line one cell wide half way between the
walls). Two things on a real SLAM map are not topology and are removed first, each by a
ratio to the local clearance ``D`` (the distance to the nearest blocked cell), so the rule
means the same at every resolution and building size:

* **clutter**: an obstacle whose extent is below :data:`CLUTTER` x the clearance around it
  (a chair, a pillar in a hall, a speck of scan noise) is filled in for the skeleton only,
  so that it adds no spurious way round;
* **spurs**: an end branch shorter than :data:`SPUR` x the clearance at its junction (the
  hairs a medial axis grows into every corner of a room) is pruned, repeatedly, until none
  is left. A dead-end corridor longer than that is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.morphology import skeletonize

CLUTTER = 2.0
"""An obstacle smaller than this many times the clearance around it is clutter."""
SPUR = 2.0
"""An end branch shorter than this many times the clearance at its junction is a spur."""
_EIGHT = np.ones((3, 3), dtype=bool)
_RING = np.array([[1, 1, 1], [1, 0, 1], [1, 1, 1]], dtype=np.uint8)
_MAX_PASSES = 64


@dataclass(frozen=True, eq=False)
class MedialAxis:
    """The pruned skeleton of a free space."""

    pixels: np.ndarray
    """Bool per cell: on the pruned skeleton."""
    junctions: list[np.ndarray]
    """Each junction's cells ``(N, 2)`` (a junction of a thinned line is a small cluster)."""
    ends: np.ndarray
    """``(N, 2)`` cells where a branch ends (a dead end)."""


def without_clutter(free: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """``free`` with every clutter obstacle (see module doc) filled in."""
    labels, count = ndimage.label(~free, structure=_EIGHT)
    if count == 0:
        return free
    ring = np.where(free, ndimage.grey_dilation(labels, footprint=_EIGHT), 0)
    around = ndimage.maximum(clearance, ring, index=np.arange(1, count + 1))
    rows, cols = free.shape
    filled = np.zeros(count + 1, dtype=bool)
    for k, (rs, cs) in enumerate(ndimage.find_objects(labels), start=1):
        on_edge = rs.start == 0 or cs.start == 0 or rs.stop == rows or cs.stop == cols
        extent = max(rs.stop - rs.start, cs.stop - cs.start)
        filled[k] = not on_edge and extent < CLUTTER * around[k - 1]
    return free | filled[labels]


def medial_axis(open_space: np.ndarray, clearance: np.ndarray) -> MedialAxis:
    """The pruned medial axis of ``open_space`` (bool cells, clutter already filled in by
    :func:`without_clutter`), whose clearance in cells is ``clearance``."""
    skel = skeletonize(open_space)
    for _ in range(_MAX_PASSES):
        parts = _Parts(skel)
        spurs = parts.spurs(clearance)
        if not spurs:
            break
        skel = skel & ~np.isin(parts.branch_labels, spurs)
    parts = _Parts(skel)
    junctions = [np.argwhere(parts.junction_labels == k) for k in range(1, parts.n_junctions + 1)]
    return MedialAxis(skel, junctions, np.argwhere(parts.degree == 1))


class _Parts:
    """A skeleton cut into junction clusters (degree >= 3) and the branches between them."""

    def __init__(self, skel: np.ndarray) -> None:
        self.degree = ndimage.convolve(skel.astype(np.uint8), _RING, mode="constant") * skel
        junction = skel & (self.degree >= 3)
        self.junction_labels, self.n_junctions = ndimage.label(junction, structure=_EIGHT)
        self.branch_labels, self.n_branches = ndimage.label(skel & ~junction, structure=_EIGHT)
        self.touches = self._touches()
        self.length = ndimage.sum(skel, self.branch_labels, np.arange(1, self.n_branches + 1))
        ends = self.branch_labels[self.degree == 1]
        self.ends_per_branch = np.bincount(ends, minlength=self.n_branches + 1)

    def _touches(self) -> dict[int, set[int]]:
        """Branch -> the junction clusters next to it (8-connectivity)."""
        out: dict[int, set[int]] = {}
        b, j = np.pad(self.branch_labels, 1), np.pad(self.junction_labels, 1)
        rows, cols = b.shape
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                shifted = j[1 + dr : rows - 1 + dr, 1 + dc : cols - 1 + dc]
                inner = b[1:-1, 1:-1]
                hit = (inner > 0) & (shifted > 0)
                for br, jn in set(zip(inner[hit].tolist(), shifted[hit].tolist(), strict=True)):
                    out.setdefault(br, set()).add(jn)
        return out

    def spurs(self, clearance: np.ndarray) -> list[int]:
        """End branches shorter than :data:`SPUR` x the clearance at their junction."""
        if not self.n_junctions:
            return []
        at = ndimage.maximum(clearance, self.junction_labels, np.arange(1, self.n_junctions + 1))
        return [
            b
            for b, js in self.touches.items()
            if len(js) == 1 and self.ends_per_branch[b] >= 1
            and self.length[b - 1] < SPUR * at[next(iter(js)) - 1]
        ]
