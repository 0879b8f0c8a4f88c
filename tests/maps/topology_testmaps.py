"""Buildings the project does not ship, drawn in metres at any resolution, with no via points.

Walls are 0.2 m thick, doors and corridors have real widths, so the same building can be
rasterised at 0.03, 0.05 or 0.1 m per cell and must give the same topology.
"""

from __future__ import annotations

import numpy as np

from varauto.maps.grid import GridMap

WALL = 0.2


def _raster(width: float, height: float, res: float) -> tuple[np.ndarray, callable]:
    rows, cols = int(round(height / res)), int(round(width / res))
    occ = np.zeros((rows, cols), dtype=bool)

    def box(x0: float, y0: float, x1: float, y1: float, value: bool = True) -> None:
        """Fill the rectangle of metres (x right, y up from the lower-left corner)."""
        c0, c1 = int(round(x0 / res)), int(round(x1 / res))
        r0, r1 = rows - int(round(y1 / res)), rows - int(round(y0 / res))
        occ[max(r0, 0) : r1, max(c0, 0) : c1] = value

    return occ, box


def courtyard(res: float = 0.1, corridor: float = 1.8, door: float = 0.9) -> GridMap:
    """A 24 m x 16 m floor: a ring corridor round a solid courtyard, and four rooms along
    the outside, each with one door of ``door`` metres onto the corridor."""
    occ, box = _raster(24.0, 16.0, res)
    box(0, 0, 24, WALL), box(0, 16 - WALL, 24, 16), box(0, 0, WALL, 16), box(24 - WALL, 0, 24, 16)
    inner = 4.0 + corridor  # the rooms are 4 m deep, then the corridor
    box(inner, inner, 24 - inner, 16 - inner)  # the courtyard block
    box(0, 4.0, 24, 4.0 + WALL)  # the rooms' wall onto the south corridor
    for x in (6.0, 12.0, 18.0):
        box(x, 0, x + WALL, 4.0)  # walls between the southern rooms
    for x0 in (0.0, 6.0, 12.0, 18.0):
        box(x0 + 2.0, 4.0, x0 + 2.0 + door, 4.0 + WALL, value=False)  # each room's door
    return GridMap("courtyard", occ, res, robot_radius=0.25)


def corridor_ring(res: float = 0.05, width: float = 1.5) -> GridMap:
    """A bare ring of corridor ``width`` metres wide round a 10 m x 6 m block: no junction
    anywhere, still one way round."""
    occ, box = _raster(14.0, 10.0, res)
    occ[:] = True
    box(WALL, WALL, 14 - WALL, 10 - WALL, value=False)
    box(WALL + width, WALL + width, 14 - WALL - width, 10 - WALL - width)
    return GridMap("corridor-ring", occ, res, robot_radius=0.25)


def dead_end_corridor(res: float = 0.1) -> GridMap:
    """A T of corridors 1.6 m wide: a 20 m corridor with a 6 m dead end off its middle."""
    occ, box = _raster(20.0, 10.0, res)
    occ[:] = True
    box(WALL, 4.0, 20 - WALL, 5.6, value=False)
    box(9.2, 5.6, 10.8, 9.8, value=False)
    return GridMap("tee", occ, res, robot_radius=0.25)


def two_rooms(res: float = 0.03, door: float = 0.9, pillars: float | None = None) -> GridMap:
    """Two 5 m x 4 m rooms joined by one door of ``door`` metres; with ``pillars``, the west
    room has two 1 m pillars that far apart (a way round between them)."""
    occ, box = _raster(10.0 + 3 * WALL, 4.0 + 2 * WALL, res)
    box(0, 0, 11, WALL), box(0, 4 + WALL, 11, 5), box(0, 0, WALL, 5)
    box(10 + 2 * WALL, 0, 11, 5)
    middle = 5.0 + WALL
    box(middle, 0, middle + WALL, 5)
    box(middle, 2.0 - door / 2, middle + WALL, 2.0 + door / 2, value=False)
    if pillars is not None:
        box(1.5, 1.5, 2.5, 2.5), box(2.5 + pillars, 1.5, 3.5 + pillars, 2.5)
    return GridMap("two-rooms", occ, res, robot_radius=0.25)
