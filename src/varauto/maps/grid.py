"""The occupancy grid, its via points and zones, and world <-> cell conversion.

This is the one place where world metres and grid cells meet (MAP_FORMAT.md, "Coordinates"):

* cell ``(row, col)`` counts rows from the top as in the file;
* world ``(x, y)`` is metres in the map frame, x right, y up, with the lower-left corner
  of the lower-left cell at ``origin``.

Safety margin (MODEL.md §5): a cell is *blocked* for a robot of radius ``r`` when it is
occupied, or when some point of the cell may lie closer than ``r`` to an occupied cell.
The exact rule is ``(d_c - sqrt(2)) * resolution < r`` with ``d_c`` the distance in cells
from the cell's centre to the nearest occupied cell's centre (the grid's outside counts as
occupied). Any point inside a free cell of the inflated grid therefore has a true clearance
of at least ``r``: the union of free inflated cells is a provably safe region.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

SQRT2 = float(np.sqrt(2.0))


@dataclass(frozen=True)
class ViaPoint:
    """A named decision point of the navigation task (a state of the SMDP)."""

    name: str
    cell: tuple[int, int]
    """``(row from the top, column from the left)``."""


@dataclass(frozen=True)
class Zone:
    """A named forbidden region that the robot must never enter while it is active."""

    name: str
    cells: tuple[int, int, int, int]
    """Inclusive cell rectangle ``(r0, c0, r1, c1)`` with ``r0 <= r1`` and ``c0 <= c1``."""
    active: bool = True
    """Whether the zone is enforced now; toggled at run time by the supervisor."""

    def contains(self, row: int, col: int) -> bool:
        r0, c0, r1, c1 = self.cells
        return r0 <= row <= r1 and c0 <= col <= c1


@dataclass(frozen=True, eq=False)
class GridMap:
    """An occupancy grid with via points, a default task and forbidden zones.

    Immutable: toggling a zone returns a new map (:meth:`with_zone`), so derived arrays
    (inflation, clearance) are cached per instance and never go stale.
    """

    name: str
    occupied: np.ndarray
    """``(rows, cols)`` bool array, row 0 is the top row of the file."""
    resolution: float
    """Metres per cell."""
    origin: tuple[float, float] = (0.0, 0.0)
    """World position of the lower-left corner of the lower-left cell."""
    via_points: Mapping[str, ViaPoint] = field(default_factory=dict)
    start: str | None = None
    goal: str | None = None
    robot_radius: float = 0.25
    """Metres; the map is inflated by this before planning."""
    zones: tuple[Zone, ...] = ()
    source: str = "<memory>"
    """Where the map came from (a file path or ``builtin:NAME``), for messages."""

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height in metres."""
        rows, cols = self.shape
        return (cols * self.resolution, rows * self.resolution)

    def cell_to_world(self, row: float, col: float) -> tuple[float, float]:
        """Centre of cell ``(row, col)`` in world metres (fractional cells allowed)."""
        rows = self.shape[0]
        x = self.origin[0] + (col + 0.5) * self.resolution
        y = self.origin[1] + (rows - row - 0.5) * self.resolution
        return (float(x), float(y))

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The cell that contains world point ``(x, y)`` (may lie outside the grid)."""
        rows = self.shape[0]
        col = int(np.floor((x - self.origin[0]) / self.resolution))
        row = rows - 1 - int(np.floor((y - self.origin[1]) / self.resolution))
        return (row, col)

    def world_to_cells(self, xy: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`world_to_cell`: ``(N, 2)`` metres -> ``(N, 2)`` int ``(row, col)``."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        row = self.shape[0] - 1 - np.floor((xy[:, 1] - self.origin[1]) / self.resolution)
        return np.stack([row.astype(np.int64), col], axis=1)

    def in_bounds(self, row: int, col: int) -> bool:
        rows, cols = self.shape
        return 0 <= row < rows and 0 <= col < cols

    def via_xy(self, name: str) -> tuple[float, float]:
        """World position (cell centre) of a via point."""
        row, col = self.via_points[name].cell
        return self.cell_to_world(row, col)

    # ------------------------------------------------------------ safety layers
    @cached_property
    def _center_distance(self) -> np.ndarray:
        """Distance in cells from each cell centre to the nearest occupied centre.

        The grid's outside is occupied: the array is padded by one occupied ring first.
        """
        free = np.pad(~self.occupied, 1, constant_values=False)
        return ndimage.distance_transform_edt(free)[1:-1, 1:-1]

    @cached_property
    def inflated(self) -> np.ndarray:
        """Cells blocked by obstacles for a robot of :attr:`robot_radius` (see module doc)."""
        margin_cells = self.robot_radius / self.resolution + SQRT2
        return self.occupied | (self._center_distance < margin_cells)

    def zone_mask(self, active_only: bool = True) -> np.ndarray:
        """Cells covered by forbidden zones (only the active ones by default)."""
        mask = np.zeros(self.shape, dtype=bool)
        for zone in self.zones:
            if zone.active or not active_only:
                r0, c0, r1, c1 = zone.cells
                mask[max(r0, 0) : r1 + 1, max(c0, 0) : c1 + 1] = True
        return mask

    @cached_property
    def blocked(self) -> np.ndarray:
        """Cells no motion may enter: the inflated obstacles and the active zones."""
        return self.inflated | self.zone_mask()

    def is_free_xy(self, x: float, y: float) -> bool:
        """Whether world point ``(x, y)`` lies in a cell that motion may enter."""
        row, col = self.world_to_cell(x, y)
        return self.in_bounds(row, col) and not bool(self.blocked[row, col])

    @cached_property
    def _obstacle_tree(self) -> tuple[cKDTree, np.ndarray]:
        """KD-tree over the centres of occupied cells bordering free space (and the border ring)."""
        occ = np.pad(self.occupied, 1, constant_values=True)
        interior = ndimage.binary_erosion(occ, structure=np.ones((3, 3)), border_value=1)
        edge_rc = np.argwhere(occ & ~interior) - 1  # back to unpadded indices
        rows = self.shape[0]
        centres = np.stack(
            [
                self.origin[0] + (edge_rc[:, 1] + 0.5) * self.resolution,
                self.origin[1] + (rows - edge_rc[:, 0] - 0.5) * self.resolution,
            ],
            axis=1,
        )
        return cKDTree(centres), centres

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Exact distance in metres from each world point to the nearest occupied cell square.

        ``xy`` is ``(N, 2)``; the result is ``(N,)``. Points inside an occupied cell give 0.
        """
        tree, centres = self._obstacle_tree
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        k = min(8, len(centres))
        _, idx = tree.query(xy, k=k)
        idx = np.asarray(idx).reshape(len(xy), k)
        offset = np.abs(xy[:, None, :] - centres[idx]) - 0.5 * self.resolution
        dist = np.linalg.norm(np.maximum(offset, 0.0), axis=2)
        return dist.min(axis=1)

    # ----------------------------------------------------------------- identity
    def with_zone(self, name: str, active: bool) -> GridMap:
        """A copy with zone ``name`` switched on or off.

        Raises:
            ValueError: naming the unknown zone and listing the map's zones.
        """
        names = [z.name for z in self.zones]
        if name not in names:
            raise ValueError(f"no forbidden zone {name!r} (zones: {', '.join(names) or 'none'})")
        zones = tuple(replace(z, active=active) if z.name == name else z for z in self.zones)
        return replace(self, zones=zones)

    def zones_containing(self, row: int, col: int, active_only: bool = True) -> list[str]:
        """Names of the (active) zones that cover cell ``(row, col)``."""
        return [
            z.name for z in self.zones if (z.active or not active_only) and z.contains(row, col)
        ]

    @cached_property
    def content_key(self) -> str:
        """A hash of everything the controllers depend on (grid, resolution, radius, zones)."""
        h = hashlib.sha256()
        h.update(np.packbits(self.occupied).tobytes())
        h.update(repr((self.shape, self.resolution, self.robot_radius)).encode())
        h.update(repr(sorted((z.cells, z.active) for z in self.zones)).encode())
        return h.hexdigest()[:24]
