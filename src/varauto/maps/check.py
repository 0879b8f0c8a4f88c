"""The public map checker (PettingZoo-style, STYLE.md) and a one-paragraph summary.

Anyone who builds a :class:`~varauto.maps.grid.GridMap` (by hand, from a file, from a
robot's scan) can run :func:`check_map` on it; the loader and the test suite run it too.
Errors (the map cannot be used safely) raise :class:`~varauto.maps.errors.MapError`;
warnings (the map works but probably not as meant) are returned.
"""

from __future__ import annotations

import re

import numpy as np
from scipy import ndimage

from varauto.maps.coarsen import factor_of, ways
from varauto.maps.errors import MapProblem, ProblemList
from varauto.maps.grid import GridMap

_MAX_LISTED = 12
"""Name lists in messages are cut after this many names."""


def check_map(grid: GridMap) -> list[str]:
    """Check a map for everything that would make it unusable or unsafe.

    Errors: a malformed grid, a resolution or robot radius out of range, fewer than two via
    points, via point names that differ only by case or separators, a start or goal naming
    no via point, a via point outside the grid, in an obstacle, in the inflated margin of
    an obstacle (``GridMap.inflated``, with the clearance it would need) or in an active
    forbidden zone or its margin, a zone outside the grid, zone names used twice.

    Returns:
        Warnings, one line each (``FILE: FIELD: reason``): via points that no other via
        point can reach, a goal that cannot be reached from the start, and via points that
        share a cell (:func:`map_warnings`).

    Raises:
        MapError: listing every error found.
    """
    problems = ProblemList(grid.source)
    _check_frame(grid, problems)
    _check_zone_masks(grid, problems)
    problems.raise_if_any()
    zone_names = [z.name for z in grid.zones]
    problems.extend(
        name_problems(grid.source, list(grid.via_points), grid.start, grid.goal, zone_names)
    )
    if not grid.via_points:
        problems.add("via_points", "the map has none (a map file that gives none gets them "
                                   "from varauto.maps.topology.with_topology)")
    _check_via_cells(grid, problems)
    _check_zones(grid, problems)
    problems.raise_if_any()
    return map_warnings(grid)


def _check_frame(grid: GridMap, problems: ProblemList) -> None:
    occ = grid.occupied
    if not isinstance(occ, np.ndarray) or occ.ndim != 2 or occ.dtype != bool or 0 in occ.shape:
        problems.add("grid", "occupied must be a non-empty 2-D bool array")
    if not (np.isfinite(grid.resolution) and grid.resolution > 0):
        problems.add("resolution", f"must be a positive number of metres, got {grid.resolution}")
    radius = grid.robot_radius
    if radius is not None and not (np.isfinite(radius) and radius >= 0):
        problems.add("robot.radius", f"must be >= 0 metres, got {radius}")


def _check_zone_masks(grid: GridMap, problems: ProblemList) -> None:
    """A mask zone's mask fills its bounding box's shape and has a cell (else it has no area)."""
    for i, zone in enumerate(grid.zones):
        if zone.mask is None:
            continue
        r0, c0, r1, c1 = zone.cells
        box = (r1 - r0 + 1, c1 - c0 + 1)
        if zone.mask.ndim != 2 or zone.mask.shape != box:
            problems.add(f"forbidden[{i}]", f"zone {zone.name!r}: its mask has shape "
                         f"{zone.mask.shape}, its cells {zone.cells} need {box}")
        elif not zone.mask.any():
            problems.add(f"forbidden[{i}]", f"zone {zone.name!r} has no area: its mask is empty")


def name_key(name: str) -> str:
    """Names that differ only by case, spaces, ``-`` or ``_`` are the same name."""
    return re.sub(r"[\s_\-]+", "-", name.strip().casefold())


def name_problems(
    file: str, vias: list[str], start: str | None, goal: str | None, zones: list[str]
) -> list[MapProblem]:
    """The checks that need only names (so they run even when the grid is broken)."""
    out = ProblemList(file)
    if len(vias) == 1:
        out.add("via_points", "needs at least two via points (or none, to derive them from "
                              "the map's free space), found 1")
    first: dict[str, str] = {}
    for name in vias:
        if not name.strip() or name != name.strip():
            out.add(f"via_points.{name!r}", "names must not be empty or start/end with spaces")
        other = first.setdefault(name_key(name), name)
        if other != name:
            out.add(
                f"via_points.{name}",
                f"is too similar to {other!r}: names must differ by more than case, "
                "spaces, '-' and '_'",
            )
    for field, value in (("start", start), ("goal", goal)):
        if value is not None and value not in vias:
            out.add(field, f"names no via point: {value!r} (via points: {_listing(vias)})")
    if start is not None and start == goal:
        out.add("goal", f"is the same via point as start ({start!r})")
    seen: set[str] = set()
    for i, zone in enumerate(zones):
        if not zone.strip():
            out.add(f"forbidden[{i}].name", "must not be empty")
        elif zone in seen:
            out.add(f"forbidden[{i}].name", f"zone name {zone!r} is used more than once")
        seen.add(zone)
    return out.items


def _check_via_cells(grid: GridMap, problems: ProblemList) -> None:
    for name, via in grid.via_points.items():
        field = f"via_points.{name}"
        row, col = via.cell
        if via.name != name:
            problems.add(field, f"ViaPoint.name {via.name!r} differs from its key")
        if not grid.in_bounds(row, col):
            problems.add(field, f"cell ({row}, {col}) is outside the grid ({_extent(grid)})")
            continue
        x, y = grid.cell_to_world(row, col)
        where = f"cell ({row}, {col}), x {x:.2f} m, y {y:.2f} m"
        zones = grid.zones_containing(row, col)
        if grid.occupied[row, col]:
            problems.add(field, f"is inside an obstacle ({where})")
        elif grid.inflated[row, col]:
            problems.add(field, _margin_reason(grid, row, col, where))
        elif zones:
            problems.add(field, f"is inside active forbidden zone {zones[0]!r} ({where})")
        elif grid.zone_blocked[row, col]:
            problems.add(
                field,
                f"is too close to an active forbidden zone for a robot of radius "
                f"{grid.radius:g} m ({where}): its body would overlap the zone",
            )


def _margin_reason(grid: GridMap, row: int, col: int, where: str) -> str:
    """Why a via point's cell is in the obstacle margin, and what clearance it needs."""
    keeps = float(grid.obstacle_distance[row, col])
    return (
        f"is too close to an obstacle for a robot of radius {grid.radius:g} m ({where}): "
        f"every point of its cell must keep {grid.radius:.2f} m from the nearest occupied "
        f"cell, the cell keeps only {keeps:.2f} m; move it at least "
        f"{grid.radius - keeps:.2f} m further from the obstacle, or use a radius of at most "
        f"{keeps:.2f} m"
    )


def _check_zones(grid: GridMap, problems: ProblemList) -> None:
    rows, cols = grid.shape
    for i, zone in enumerate(grid.zones):
        r0, c0, r1, c1 = zone.cells
        field = f"forbidden[{i}]"
        if r0 > r1 or c0 > c1:
            problems.add(field, f"zone {zone.name!r} cells {zone.cells} need r0 <= r1, c0 <= c1")
        elif r0 < 0 or c0 < 0 or r1 >= rows or c1 >= cols:
            problems.add(
                field,
                f"zone {zone.name!r} covers cells ({r0}, {c0})..({r1}, {c1}), which reach "
                f"outside the grid ({_extent(grid)})",
            )


def _extent(grid: GridMap) -> str:
    rows, cols = grid.shape
    (x0, y0), (w, h) = grid.origin, grid.size_m
    return f"{rows} rows x {cols} columns, x {x0:g}..{x0 + w:g} m, y {y0:g}..{y0 + h:g} m"


def _listing(names: list[str], limit: int = _MAX_LISTED) -> str:
    head = ", ".join(names[:limit])
    return head + (f", ... ({len(names)} in all)" if len(names) > limit else "")


# ---------------------------------------------------------------------- reachability
def components(grid: GridMap) -> dict[str, int]:
    """Connected component (4-connectivity of free cells of ``GridMap.blocked``) per via point.

    Via points outside the grid or on blocked cells are left out.
    """
    labels, _ = ndimage.label(~grid.blocked)
    out: dict[str, int] = {}
    for name, via in grid.via_points.items():
        if grid.in_bounds(*via.cell) and labels[via.cell] > 0:
            out[name] = int(labels[via.cell])
    return out


def reachability_warnings(grid: GridMap) -> list[str]:
    """Via points that no other via point can reach, and a goal cut off from the start."""
    comp = components(grid)
    sizes: dict[int, int] = {}
    for label in comp.values():
        sizes[label] = sizes.get(label, 0) + 1
    out = [
        f"{grid.source}: via_points.{name}: no other via point can reach it "
        "(walls, the safety margin or active zones cut it off)"
        for name, label in comp.items()
        if sizes[label] == 1 and len(comp) > 1
    ]
    start, goal = grid.start, grid.goal
    if start in comp and goal in comp and comp[start] != comp[goal]:
        out.append(f"{grid.source}: goal: {goal!r} cannot be reached from start {start!r}")
    return out


def shared_cell_warnings(grid: GridMap) -> list[str]:
    """Via points in the cell of an earlier one: two states joined by a zero-time motion."""
    first_at: dict[tuple[int, ...], str] = {}
    out = []
    for name, via in grid.via_points.items():
        other = first_at.setdefault(tuple(via.cell), name)
        if other != name:
            out.append(
                f"{grid.source}: via_points.{name}: shares cell {tuple(via.cell)} with via point "
                f"{other!r} (a motion between them takes no time)"
            )
    return out


def coarsening_warnings(grid: GridMap) -> list[str]:
    """A coarsened map whose free space lost gaps of the file's grid (pieces or holes), with
    how little room those gaps leave (:mod:`varauto.maps.coarsen`)."""
    if grid.fine is None:
        return []
    k = factor_of(grid)
    (pieces, holes), (was_pieces, was_holes) = ways(grid), ways(grid.fine, grid.radius)
    if (pieces, holes) == (was_pieces, was_holes):
        return []
    room = (k - 1) * grid.fine.resolution
    return [f"{grid.source}: resolution: coarsened {k}x ({grid.fine.resolution:g} m -> "
            f"{grid.resolution:g} m cells): gaps that leave the robot less than {room:g} m to "
            f"spare on a side are closed (free space of {_ways(was_pieces, was_holes)} at the "
            f"file's resolution, of {_ways(pieces, holes)} here)"]


def _ways(pieces: int, holes: int) -> str:
    return (f"{pieces} piece{'' if pieces == 1 else 's'} with "
            f"{holes} hole{'' if holes == 1 else 's'}")


def map_warnings(grid: GridMap) -> list[str]:
    """Every warning of :func:`check_map`: reachability, shared cells, then coarsening."""
    return reachability_warnings(grid) + shared_cell_warnings(grid) + coarsening_warnings(grid)


# ------------------------------------------------------------------------- summary
def summarize(grid: GridMap) -> str:
    """One paragraph about a map: size, resolution, free space, via points, task, zones."""
    rows, cols = grid.shape
    w, h = grid.size_m
    free = 100.0 * float((~grid.occupied).mean())
    usable = 100.0 * float((~grid.inflated).mean())
    task = f"start {grid.start or '-'}, goal {grid.goal or '-'}"
    if grid.task_derived:
        task += " (the map names no task: the two via points farthest apart)"
    kinds: dict[str, int] = {}
    for name, via in grid.via_points.items():
        if via.derived:
            kind = name.split("-")[0]
            kinds[kind] = kinds.get(kind, 0) + 1
    derived = (
        " derived from the free space (" + ", ".join(f"{n} {k}" for k, n in kinds.items()) + ")"
        if kinds else ""
    )
    zones = ", ".join(f"{z.name} ({'active' if z.active else 'inactive'})" for z in grid.zones)
    warnings = map_warnings(grid)
    radius_from = "" if grid.robot_radius is not None else (
        " (the map gives no robot.radius: each command uses its robot kind's radius)"
    )
    coarse = "" if grid.fine is None else (
        f" (the file's {grid.fine.resolution:g} m cells merged {factor_of(grid)} x "
        f"{factor_of(grid)}: the footprint needs none finer)"
    )
    return (
        f"{grid.name} ({grid.source}): {rows} x {cols} cells ({w:g} m x {h:g} m) at "
        f"{grid.resolution:g} m per cell{coarse}, origin ({grid.origin[0]:g}, {grid.origin[1]:g})"
        f"{f', yaw {grid.yaw:g} rad' if grid.yaw else ''}; "
        f"{free:.0f}% free, {usable:.0f}% free after inflating by the robot radius "
        f"{grid.radius:g} m{radius_from}. {len(grid.via_points)} via points{derived}: "
        f"{_listing(list(grid.via_points), limit=3 * _MAX_LISTED)}; {task}. "
        f"Forbidden zones: {zones or 'none'}. "
        f"{len(warnings) or 'No'} warning{'' if len(warnings) == 1 else 's'}."
    )
