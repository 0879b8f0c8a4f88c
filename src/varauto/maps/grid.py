"""The occupancy grid, its via points and zones, and world <-> cell conversion.

This is the one place where world metres and grid cells meet (MAP_FORMAT.md, "Coordinates"):

* cell ``(row, col)`` counts rows from the top as in the file;
* the *map frame* has its x axis along the rows (to the right), y up, and the lower-left
  corner of the lower-left cell at its origin;
* world ``(x, y)`` is metres, x right, y up; the map frame sits at ``origin`` turned by
  ``yaw`` radians counter-clockwise (ROS map_server: the pose of the lower-left pixel).

Footprint (docs/model.md §5.1, :mod:`varauto.maps.footprint`): a cell is *blocked* for a
robot of radius ``r`` iff some point of it is closer than ``r`` to an occupied cell (the
grid's outside counts as occupied), by the exact square-to-square distance. Active
forbidden zones (rectangles of cells, or any set of cells from a keepout mask) are
inflated the same way (§5.2). Every point of a free cell of :attr:`GridMap.blocked`
therefore keeps ``r`` from every obstacle and every active zone.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from varauto.maps import footprint, masks

DEFAULT_RADIUS = 0.25
"""Metres: the footprint of a map that gives no ``robot.radius`` until a robot is fitted to
it (:func:`varauto.control.robots.fit_robot` then uses the robot kind's radius)."""
FOOTPRINT_VERSION = "exact-square-v2"
"""Part of :attr:`GridMap.content_key`: bumped when the inflation rule changes, so no cached
field computed under an older rule is ever read."""


@dataclass(frozen=True)
class ViaPoint:
    """A named decision point of the navigation task (a state of the SMDP)."""

    name: str
    cell: tuple[int, int]
    """``(row from the top, column from the left)``."""
    derived: bool = False
    """Placed by :func:`varauto.maps.topology.derive_via_points` from the free space's
    topology, not given by the map file."""


@dataclass(frozen=True)
class Zone:
    """A named forbidden region that the robot must never enter while it is active.

    A rectangle of cells, or any set of cells (a nav2 keepout mask, :mod:`varauto.maps.masks`):
    then :attr:`mask` says which cells of the bounding box :attr:`cells` belong to it.
    """

    name: str
    cells: tuple[int, int, int, int]
    """Inclusive cell rectangle ``(r0, c0, r1, c1)`` with ``r0 <= r1`` and ``c0 <= c1``; of a
    mask zone, the bounding box of its cells."""
    active: bool = True
    """Whether the zone is enforced now; toggled at run time by the supervisor."""
    mask: np.ndarray | None = field(default=None, compare=False, repr=False)
    """``None`` for a rectangle; else ``(r1 - r0 + 1, c1 - c0 + 1)`` bools, the cells of the
    box that belong to the zone (kept as a read-only copy, and the box cut down to the
    cells' bounding box: zones of the same cells are equal)."""
    mask_digest: str = field(init=False, default="")
    """A hash of :attr:`mask` (``""`` for a rectangle): equality, hashing and ``repr`` see
    the mask's cells through it, so no cache keyed by zones goes stale."""

    def __post_init__(self) -> None:
        if self.mask is not None:
            mask = np.array(self.mask, dtype=bool)
            r0, c0, r1, c1 = self.cells
            tight = masks.crop(mask) if mask.shape == (r1 - r0 + 1, c1 - c0 + 1) else None
            if tight is not None:  # else check_map reports the mask's shape or emptiness
                (a, b, c, d), mask = tight
                object.__setattr__(self, "cells", (r0 + a, c0 + b, r0 + c, c0 + d))
            mask.setflags(write=False)
            object.__setattr__(self, "mask", mask)
            object.__setattr__(self, "mask_digest", masks.digest(mask))

    def contains(self, row: int, col: int) -> bool:
        r0, c0, r1, c1 = self.cells
        inside = r0 <= row <= r1 and c0 <= col <= c1
        return inside and (self.mask is None or bool(self.mask[row - r0, col - c0]))

    @cached_property
    def rects(self) -> np.ndarray:
        """Disjoint inclusive cell rectangles ``(K, 4)`` whose union is the zone (one for a
        rectangle): exact distances to the zone are distances to the nearest of them."""
        if self.mask is None:
            return np.array([self.cells], dtype=np.int64)
        return masks.tile(self.mask) + np.array(self.cells[:2] * 2, dtype=np.int64)

    def paint(self, target: np.ndarray) -> None:
        """Set the zone's cells in ``target`` (the grid's shape; cells beyond it are cut)."""
        r0, c0, r1, c1 = self.cells
        ra, ca = max(r0, 0), max(c0, 0)
        rb, cb = min(r1 + 1, target.shape[0]), min(c1 + 1, target.shape[1])
        if ra >= rb or ca >= cb:
            return
        if self.mask is None:
            target[ra:rb, ca:cb] = True
        else:
            target[ra:rb, ca:cb] |= self.mask[ra - r0 : rb - r0, ca - c0 : cb - c0]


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
    robot_radius: float | None = None
    """Metres: the footprint every command uses on this map (``robot.radius`` of the file);
    ``None`` when the map gives none (then the robot kind's radius, see :attr:`radius`)."""
    zones: tuple[Zone, ...] = ()
    source: str = "<memory>"
    """Where the map came from (a file path or ``builtin:NAME``), for messages."""
    yaw: float = 0.0
    """Radians, counter-clockwise: how the map frame is turned in the world (ROS origin yaw)."""
    task_derived: bool = False
    """Start and goal were chosen by :func:`varauto.maps.topology.default_task`, not given."""
    fine: GridMap | None = field(default=None, compare=False, repr=False)
    """The map at its file's resolution when this one is that map coarsened for its
    footprint (:func:`varauto.maps.coarsen.coarsened`); ``None`` otherwise."""

    # ----------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height in metres."""
        rows, cols = self.shape
        return (cols * self.resolution, rows * self.resolution)

    @property
    def radius(self) -> float:
        """The footprint radius in metres: :attr:`robot_radius`, or :data:`DEFAULT_RADIUS`."""
        return DEFAULT_RADIUS if self.robot_radius is None else float(self.robot_radius)

    def to_map_frame(self, xy: np.ndarray) -> np.ndarray:
        """World metres ``(N, 2)`` -> map-frame metres (the grid's axes, its corner at 0)."""
        d = np.asarray(xy, dtype=float).reshape(-1, 2) - np.asarray(self.origin, dtype=float)
        if self.yaw == 0.0:
            return d
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.stack([c * d[:, 0] + s * d[:, 1], c * d[:, 1] - s * d[:, 0]], axis=1)

    def from_map_frame(self, uv: np.ndarray) -> np.ndarray:
        """Map-frame metres ``(N, 2)`` -> world metres (inverse of :meth:`to_map_frame`)."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        if self.yaw != 0.0:
            c, s = np.cos(self.yaw), np.sin(self.yaw)
            uv = np.stack([c * uv[:, 0] - s * uv[:, 1], s * uv[:, 0] + c * uv[:, 1]], axis=1)
        return uv + np.asarray(self.origin, dtype=float)

    def cell_to_world(self, row: float, col: float) -> tuple[float, float]:
        """Centre of cell ``(row, col)`` in world metres (fractional cells allowed)."""
        rows = self.shape[0]
        uv = np.array([[(col + 0.5) * self.resolution, (rows - row - 0.5) * self.resolution]])
        x, y = self.from_map_frame(uv)[0]
        return (float(x), float(y))

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The cell that contains world point ``(x, y)`` (may lie outside the grid)."""
        row, col = self.world_to_cells(np.array([[x, y]]))[0]
        return (int(row), int(col))

    def world_to_cells(self, xy: np.ndarray) -> np.ndarray:
        """Vectorised :meth:`world_to_cell`: ``(N, 2)`` metres -> ``(N, 2)`` int ``(row, col)``."""
        uv = self.to_map_frame(xy)
        col = np.floor(uv[:, 0] / self.resolution).astype(np.int64)
        row = self.shape[0] - 1 - np.floor(uv[:, 1] / self.resolution)
        return np.stack([row.astype(np.int64), col], axis=1)

    def in_bounds(self, row: int, col: int) -> bool:
        rows, cols = self.shape
        return 0 <= row < rows and 0 <= col < cols

    def via_xy(self, name: str) -> tuple[float, float]:
        """World position (cell centre) of a via point."""
        if name not in self._via_world:
            raise KeyError(name)
        return self._via_world[name]

    @cached_property
    def _via_world(self) -> dict[str, tuple[float, float]]:
        """:meth:`via_xy` of every via point, computed once (a live session asks at every
        joystick sample whether the robot has arrived at one)."""
        return {name: self.cell_to_world(*via.cell) for name, via in self.via_points.items()}

    # ------------------------------------------------------------ safety layers
    @cached_property
    def _obstacle_cells(self) -> np.ndarray:
        """:attr:`obstacle_distance` in cells."""
        return footprint.square_distance_cells(self.occupied, outside=True)

    @cached_property
    def obstacle_distance(self) -> np.ndarray:
        """Exact distance in metres from each cell's square to the nearest occupied square
        (the grid's outside is occupied): the largest radius for which the cell is free."""
        return self._obstacle_cells * self.resolution

    @cached_property
    def inflated(self) -> np.ndarray:
        """Cells blocked by obstacles for a robot of :attr:`radius` (see module doc)."""
        return footprint.blocked_cells(
            self.occupied, self._obstacle_cells, self.resolution, self.radius
        )

    def zone_mask(self, active_only: bool = True) -> np.ndarray:
        """Cells covered by forbidden zones (only the active ones by default)."""
        mask = np.zeros(self.shape, dtype=bool)
        for zone in self.zones:
            if zone.active or not active_only:
                zone.paint(mask)
        return mask

    @cached_property
    def zone_blocked(self) -> np.ndarray:
        """Cells the robot's body would overlap an active zone from: the zones inflated by
        the footprint exactly like obstacles (docs/model.md §5.2)."""
        mask = self.zone_mask()
        if not mask.any():
            return mask
        distance = footprint.square_distance_cells(mask, outside=False)
        return footprint.blocked_cells(mask, distance, self.resolution, self.radius)

    @cached_property
    def blocked(self) -> np.ndarray:
        """Cells no motion may enter: the inflated obstacles and the inflated active zones."""
        return self.inflated | self.zone_blocked

    def zone_rects(self, active_only: bool = True) -> list[tuple[str, tuple[float, ...]]]:
        """Each (active) zone's name and rectangle ``(u0, v0, u1, v1)`` in map-frame metres; a
        mask zone gives one entry per rectangle of :attr:`Zone.rects`, which tile it."""
        rows, res = self.shape[0], self.resolution
        return [
            (z.name, (c0 * res, (rows - 1 - r1) * res, (c1 + 1) * res, (rows - r0) * res))
            for z in self.zones
            if z.active or not active_only
            for r0, c0, r1, c1 in z.rects.tolist()
        ]

    def zone_overlap(self, xy: np.ndarray) -> np.ndarray:
        """Whether a disc of :attr:`radius` at each world point ``(N, 2)`` overlaps an active
        zone (exact distance to the nearest of the zones' rectangles below the radius;
        inside counts)."""
        rects = [rect for _, rect in self.zone_rects()]
        distance = footprint.distance_to_rects(self.to_map_frame(xy), np.array(rects))
        return distance + footprint.TOLERANCE_M < self.radius if self.radius > 0 else distance <= 0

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
        rows, res = self.shape[0], self.resolution
        u, v = (edge_rc[:, 1] + 0.5) * res, (rows - edge_rc[:, 0] - 0.5) * res
        centres = np.stack([u, v], axis=1)  # in the map frame
        return cKDTree(centres), centres

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Exact distance in metres from each world point to the nearest occupied cell square.

        ``xy`` is ``(N, 2)``; the result is ``(N,)``. Points inside an occupied cell give 0.
        The ``k`` nearest square centres are searched; a square whose centre is ``c`` away
        is at least ``c - resolution / sqrt 2`` away, so where the ``k``-th centre is not
        that far beyond the best square found, ``k`` doubles until it is (exact, not a bound).
        """
        tree, centres = self._obstacle_tree
        xy = self.to_map_frame(xy)
        out = np.empty(len(xy))
        todo = np.arange(len(xy))
        k = 8
        while len(todo):
            k = min(k, len(centres))
            far, idx = tree.query(xy[todo], k=k)
            far, idx = np.asarray(far).reshape(len(todo), k), np.asarray(idx).reshape(len(todo), k)
            offset = np.abs(xy[todo, None, :] - centres[idx]) - 0.5 * self.resolution
            best = np.linalg.norm(np.maximum(offset, 0.0), axis=2).min(axis=1)
            sure = (k == len(centres)) | (far[:, -1] - self.resolution / np.sqrt(2.0) >= best)
            out[todo[sure]] = best[sure]
            todo, k = todo[~sure], 2 * k
        return out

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

    def zones_blocking(self, row: int, col: int) -> list[str]:
        """Names of the active zones that a robot centred in cell ``(row, col)`` could
        overlap: the zones whose inflation (:attr:`zone_blocked`) covers the cell."""
        out = []
        for zone in self.zones:
            r0, c0, r1, c1 = zone.rects.T
            gap_r = np.maximum(np.maximum(r0 - row - 1, row - r1 - 1), 0)
            gap_c = np.maximum(np.maximum(c0 - col - 1, col - c1 - 1), 0)
            gap = float(np.hypot(gap_r, gap_c).min())
            inside = zone.contains(row, col)
            near = gap * self.resolution + footprint.TOLERANCE_M < self.radius
            if zone.active and (inside or near):
                out.append(zone.name)
        return out

    @cached_property
    def content_key(self) -> str:
        """A hash of everything the controllers depend on (grid, resolution, radius, zones,
        and the footprint rule's version)."""
        h = hashlib.sha256()
        h.update(np.packbits(self.occupied).tobytes())
        h.update(repr((FOOTPRINT_VERSION, self.shape, self.resolution, self.radius)).encode())
        h.update(repr(sorted(_zone_key(z) for z in self.zones)).encode())
        return h.hexdigest()[:24]


def _zone_key(zone: Zone) -> tuple[object, ...]:
    """What :attr:`GridMap.content_key` knows of a zone: its cells and whether it is on."""
    if zone.mask is None:
        return (zone.cells, zone.active)
    return (zone.cells, zone.active, zone.mask_digest)
