"""A grid no finer than the footprint needs: conservative coarsening of fine maps.

docs/model.md §5.3. A SLAM map at 0.03 m has nine times the cells of the same building at
0.09 m, and every cost of the control substrate (the factorisation, the fields, the
derivation of via points) grows with the cells. A robot of radius ``r`` needs no grid finer
than ``r / CELLS_PER_RADIUS`` (0.1 m for a 0.25 m robot: the resolution of the SLAM maps ROS
ships for such robots, and 2.5 times finer than the paper's own maps). :func:`coarsened`
therefore merges ``k x k`` blocks of cells, ``k`` the largest factor that stays that fine:

* **a block is occupied when any of its cells is** (the grid's outside counts as occupied,
  so the blocks that cross the top or right edge are occupied too). The coarse obstacles
  cover the file's obstacles, so every point of a coarse free cell keeps ``r`` from every
  obstacle *of the file*: the footprint stays exact with respect to the map as given, and
  every coarse free cell lies inside free cells of the file's grid;
* **no place is cut off, no way round of real room is lost:** the free space of the
  footprint has as many pieces (each of at least a footprint's area) as at the file's
  resolution, as many holes as the file's grid has for a footprint ``k - 1`` file cells
  larger (only gaps that leave the robot less than that to spare on a side may close), and
  the via points the map gives are free, and reach each other, as on the file's grid.
  Where a factor fails, the next smaller one is tried, down to 1 (the file's own grid);
* zones are covered the same way (a block belongs to a zone when any of its cells does).

The harmonic fields are exact on the coarse grid (docs/control.md); what it loses is
free space within ``k - 1`` file cells of an obstacle, and :func:`varauto.maps.check.
check_map` warns when that closed a gap. The map at the file's resolution is kept
(:attr:`GridMap.fine`): a new footprint radius coarsens it again (:func:`refitted`), and
:func:`at_file_resolution` gives it back with the coarse map's via points, so a file
written from a coarsened map keeps the file's grid.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy import ndimage

from varauto.maps.grid import GridMap, ViaPoint, Zone

CELLS_PER_RADIUS = 2.5
"""The footprint's radius spans at least this many cells of a coarsened grid."""

_EIGHT = np.ones((3, 3), dtype=bool)


def factor_for(resolution: float, radius: float) -> int:
    """The largest merge factor whose cells stay within ``radius / CELLS_PER_RADIUS``."""
    if resolution <= 0 or radius <= 0:
        return 1
    return max(1, math.floor(radius / (CELLS_PER_RADIUS * resolution) + 1e-9))


def block_any(mask: np.ndarray, k: int, pad: bool) -> np.ndarray:
    """``k x k`` blocks of ``mask``, each set when any of its cells is; the grid is padded
    with ``pad`` at the top and on the right to a multiple of ``k`` (the map frame's origin,
    the lower-left corner, stays where it is)."""
    rows, cols = mask.shape
    top, right = (-rows) % k, (-cols) % k
    padded = np.pad(np.asarray(mask, dtype=bool), ((top, 0), (0, right)), constant_values=pad)
    return np.asarray(padded.reshape(padded.shape[0] // k, k, padded.shape[1] // k, k)
                      .any(axis=(1, 3)))


def coarsened(grid: GridMap) -> GridMap:
    """``grid`` on the coarsest grid that its footprint needs and that keeps its topology
    (module doc); ``grid`` itself when no factor above 1 qualifies. Via points are carried
    to the block that holds them."""
    if grid.fine is not None:
        return grid
    fine = grid
    for k in range(factor_for(fine.resolution, fine.radius), 1, -1):
        coarse = merged(fine, k)
        if _keeps_ways(fine, coarse, k):
            return coarse
    return fine


def refitted(grid: GridMap, radius: float) -> GridMap:
    """``grid`` for a footprint of ``radius``: coarsened again from the file's grid when it
    was coarsened (its via points and zone states carried over), else ``grid`` with the new
    radius."""
    if grid.fine is None:
        return replace(grid, robot_radius=radius)
    return coarsened(replace(at_file_resolution(grid), robot_radius=radius))


def factor_of(grid: GridMap) -> int:
    """How many file cells each side of ``grid``'s cells spans (1 when not coarsened)."""
    return 1 if grid.fine is None else round(grid.resolution / grid.fine.resolution)


def at_file_resolution(grid: GridMap) -> GridMap:
    """``grid`` at its file's resolution: the file's occupancy and zones (in their current
    state), the via points the file gives as given, and each derived via point in the file
    cell at the centre of its block (free, since a coarse free cell lies inside free file
    cells). ``grid`` itself when it is not coarsened."""
    if grid.fine is None:
        return grid
    fine, k = grid.fine, factor_of(grid)
    top = (-fine.shape[0]) % k
    vias = {}
    for name, via in grid.via_points.items():
        if name in fine.via_points and not via.derived:
            vias[name] = fine.via_points[name]
        else:
            r, c = via.cell
            cell = (min(max(r * k + k // 2 - top, 0), fine.shape[0] - 1),
                    min(c * k + k // 2, fine.shape[1] - 1))
            vias[name] = ViaPoint(name, cell, derived=via.derived)
    state = {z.name: z.active for z in grid.zones}
    zones = tuple(replace(z, active=state.get(z.name, z.active)) for z in fine.zones)
    return replace(fine, via_points=vias, zones=zones, start=grid.start, goal=grid.goal,
                   robot_radius=grid.robot_radius, task_derived=grid.task_derived, name=grid.name)


# ------------------------------------------------------------------ the merge
def merged(fine: GridMap, k: int) -> GridMap:
    """``fine`` with ``k x k`` blocks of cells merged, a block occupied (or in a zone) when
    any of its cells is, via points in the block that holds them; no topology test."""
    top = (-fine.shape[0]) % k
    vias = {n: replace(v, cell=((v.cell[0] + top) // k, v.cell[1] // k))
            for n, v in fine.via_points.items()}
    return replace(
        fine,
        occupied=block_any(fine.occupied, k, pad=True),
        resolution=fine.resolution * k,
        via_points=vias,
        zones=tuple(_zone(z, k, top) for z in fine.zones),
        fine=fine,
    )


def _zone(zone: Zone, k: int, top: int) -> Zone:
    r0, c0, r1, c1 = zone.cells
    box = ((r0 + top) // k, c0 // k, (r1 + top) // k, c1 // k)
    if zone.mask is None:
        return replace(zone, cells=box)
    # The mask on a canvas aligned to the blocks (a whole number of them), merged like the
    # occupancy.
    canvas = np.zeros(((box[2] - box[0] + 1) * k, (box[3] - box[1] + 1) * k), dtype=bool)
    dr, dc = r0 + top - box[0] * k, c0 - box[1] * k
    canvas[dr : dr + zone.mask.shape[0], dc : dc + zone.mask.shape[1]] = zone.mask
    return Zone(zone.name, box, zone.active, block_any(canvas, k, pad=False))


# --------------------------------------------------------------- the topology
def _keeps_ways(fine: GridMap, coarse: GridMap, k: int) -> bool:
    """Whether the coarse free space keeps the file's grid's pieces (no place is cut off),
    its holes but those of gaps that leave under ``k - 1`` file cells to spare (the holes of
    the file's grid for a footprint that much larger), and the via points the map gives
    (free at both grids or at neither, and reachable from the same ones; module doc)."""
    given = [n for n, v in fine.via_points.items() if not v.derived]
    fine_labels, _ = ndimage.label(~fine.blocked)
    coarse_labels, _ = ndimage.label(~coarse.blocked)
    at_fine = [int(fine_labels[fine.via_points[n].cell]) for n in given]
    at_coarse = [int(coarse_labels[coarse.via_points[n].cell]) for n in given]
    if [a > 0 for a in at_fine] != [b > 0 for b in at_coarse]:
        return False
    if len(set(zip(at_fine, at_coarse, strict=True))) != len(set(at_fine)):
        return False  # two via points that reach each other no longer do
    wider = replace(fine, robot_radius=fine.radius + (k - 1) * fine.resolution)
    pieces, holes = ways(coarse, fine.radius)
    return pieces == ways(fine)[0] and holes == ways(wider, fine.radius)[1]


def ways(grid: GridMap, radius: float | None = None) -> tuple[int, int]:
    """How many separate places and how many ways round ``grid``'s free space has: its
    pieces (4-connected, as motion between cells) of at least the area of a footprint of
    ``radius`` (default: the grid's), and the holes of their union."""
    labels, count = ndimage.label(~grid.blocked)
    radius = grid.radius if radius is None else radius
    area = np.bincount(labels.ravel(), minlength=count + 1) * grid.resolution**2
    keep = area >= math.pi * radius**2
    keep[0] = False
    outside = np.pad(~keep[labels], 1, constant_values=True)
    _, parts = ndimage.label(outside, structure=_EIGHT)  # the outside and every hole
    return int(keep.sum()), parts - 1
