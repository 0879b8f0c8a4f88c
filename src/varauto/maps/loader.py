"""Read a map file (MAP_FORMAT.md) into a :class:`~varauto.maps.grid.GridMap`.

Every problem is collected and raised together as one
:class:`~varauto.maps.errors.MapError`; nothing in a bad file leads to a traceback.
Three stages: YAML text -> document (syntax, duplicate keys, size:
:mod:`varauto.maps.yaml_text`), document -> spec (structure, :mod:`varauto.maps.schema`),
spec -> map (grid, image, points, zones), then the semantic checks of
:func:`varauto.maps.check.check_map`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, cast

import numpy as np

from varauto.maps import masks, ros
from varauto.maps.budget import image_problem
from varauto.maps.builtin import builtin_names, builtin_path
from varauto.maps.check import check_map, name_problems
from varauto.maps.coarsen import coarsened, factor_for
from varauto.maps.errors import MapError, MapProblem, ProblemList
from varauto.maps.grid import DEFAULT_RADIUS, GridMap, ViaPoint, Zone
from varauto.maps.schema import (
    IMAGE_KEYS,
    MapSpec,
    MaskSpec,
    PointSpec,
    RectSpec,
    ZoneSpec,
    parse_mask,
    parse_spec,
)
from varauto.maps.topology import with_topology
from varauto.maps.yaml_text import read_yaml

_MAX_GRID_PROBLEMS = 5
"""At most this many bad rows are listed one by one; the rest are counted."""
_EPS = 1e-9


def load_map(source: str | Path, *, big: bool = False) -> GridMap:
    """Load a built-in map by name (``office``, ``builtin:office``) or a YAML file.

    An image (the map's or a keepout mask's) too big for the memory budget is refused from
    its header, before it is decoded (:func:`varauto.maps.budget.image_problem`), unless
    ``big`` (``--allow-big-map``).

    Raises:
        MapError: listing every problem of the file, each with the file and field at fault.
    """
    path, label = resolve_source(source)
    problems = ProblemList(label)
    doc = read_yaml(path, problems)
    spec, structural = parse_spec(doc, label)
    problems.extend(structural)
    problems.extend(_presence_problems(doc, label))
    if spec is None:
        _salvage(doc, problems)
        raise MapError(problems.items)
    occupied = _occupancy(spec, path, problems, big)
    if occupied is None:
        names = [z.name for z in spec.forbidden]
        problems.extend(name_problems(label, list(spec.via_points), spec.start, spec.goal, names))
        raise MapError(problems.items)  # _occupancy or _presence_problems said why
    return _build(spec, occupied, path, problems, big)


def resolve_source(source: str | Path) -> tuple[Path, str]:
    """The file behind ``source`` and the label used in messages (path or ``builtin:NAME``)."""
    text = str(source)
    name = text.removeprefix("builtin:")
    path = Path(source)
    if not text.startswith("builtin:") and path.is_file():
        return path, text
    if isinstance(source, str) and name in builtin_names():
        return builtin_path(name), f"builtin:{name}"
    reason = "is a folder, not a map file" if path.is_dir() else "no such file"
    if text.startswith("builtin:") or (path.suffix == "" and len(path.parts) == 1):
        reason += f" and no built-in map of that name (built-in: {', '.join(builtin_names())})"
    raise MapError([MapProblem(text, "(file)", reason)])


def _presence_problems(doc: dict[str, Any], file: str) -> list[MapProblem]:
    """Exactly one of ``grid`` and ``image``; image-only keys only with ``image``. A key
    given as ``null`` is not given (the map would have no occupancy)."""
    has_grid, has_image = doc.get("grid") is not None, doc.get("image") is not None
    if has_grid and has_image:
        return [MapProblem(file, "grid", "give either grid (inline ASCII) or image, not both")]
    if not (has_grid or has_image):
        return [MapProblem(file, "(top level)", "needs a grid (inline ASCII) or an image")]
    if has_grid:
        return [
            MapProblem(file, key, "only applies to image maps; this map has an inline grid")
            for key in IMAGE_KEYS
            if key in doc
        ]
    return []


def _salvage(doc: dict[str, Any], problems: ProblemList) -> None:
    """After structural problems, still check what can be checked: the grid and the names."""
    if isinstance(doc.get("grid"), str):
        _ascii_grid(doc["grid"], problems)
    vias, zones = doc.get("via_points"), doc.get("forbidden") or []
    if not isinstance(vias, dict) or not isinstance(zones, list):
        return
    names = [str(k) for k in vias]
    zone_names = [z["name"] for z in zones
                  if isinstance(z, dict) and isinstance(z.get("name"), str)]
    start, goal = (v if isinstance(v, str) else None for v in (doc.get("start"), doc.get("goal")))
    problems.extend(name_problems(problems.file, names, start, goal, zone_names))


# -------------------------------------------------------------------------- the grid
def _occupancy(spec: MapSpec, path: Path, problems: ProblemList, big: bool) -> np.ndarray | None:
    if spec.grid is not None:
        return _ascii_grid(spec.grid, problems)
    return _image_grid(spec, path, problems, big=big) if spec.image is not None else None


def _ascii_grid(text: str, problems: ProblemList) -> np.ndarray | None:
    rows = [line.rstrip() for line in text.splitlines()]
    while rows and not rows[-1]:
        rows.pop()
    if not rows:
        problems.add("grid", "is empty")
        return None
    width = len(rows[0])
    bad = [
        f"row {i} has {len(row)} cells, row 0 has {width} (all rows must be the same length)"
        for i, row in enumerate(rows)
        if len(row) != width
    ]
    for i, row in enumerate(rows):
        col = next((c for c, ch in enumerate(row) if ch not in "#."), None)
        if col is not None:
            bad.append(f"row {i}, column {col}: {row[col]!r} is neither '#' (occupied) nor '.'")
    for line in bad[:_MAX_GRID_PROBLEMS]:
        problems.add("grid", line)
    if len(bad) > _MAX_GRID_PROBLEMS:
        problems.add("grid", f"... and {len(bad) - _MAX_GRID_PROBLEMS} more bad rows")
    if bad:
        return None
    return np.array([[ch == "#" for ch in row] for row in rows], dtype=bool)


def _image_grid(
    spec: MapSpec | MaskSpec, path: Path, problems: ProblemList, *, keepout: bool = False,
    big: bool = False,
) -> np.ndarray | None:
    """The cells of a map_server image that are not free, or of a keepout mask (``keepout``)
    its occupied cells (:mod:`varauto.maps.ros`); ``None`` after a problem. An image too
    big for the memory budget is a problem found from its header, unless ``big``."""
    occ = ros.DEFAULT_OCCUPIED_THRESH if spec.occupied_thresh is None else spec.occupied_thresh
    free = ros.DEFAULT_FREE_THRESH if spec.free_thresh is None else spec.free_thresh
    if free >= occ:
        problems.add("free_thresh", f"must be below occupied_thresh ({occ}), got {free}")
    image = path.parent / str(spec.image)
    if not image.is_file():
        problems.add("image", f"image file not found: {image}")
        return None
    try:
        too_big = None if big else _image_budget(spec, image)
        if too_big is not None:
            problems.add("image", too_big)
            return None
        pixels, alpha = ros.read_pixels(image)
    except ros.ImageReadError as exc:
        problems.add("image", str(exc))
        return None
    if keepout:
        return ros.keepout(pixels, alpha, negate=spec.negate == 1, occupied_thresh=occ)
    mode = spec.mode or "trinary"
    return ros.occupancy(pixels, alpha, negate=spec.negate == 1, free_thresh=free, mode=mode)


def _image_budget(spec: MapSpec | MaskSpec, image: Path) -> str | None:
    """:func:`~varauto.maps.budget.image_problem` of the image's header: a map's pixels
    merged as :func:`~varauto.maps.coarsen.coarsened` would merge them at best, a mask's
    only loaded."""
    rows, cols = ros.image_size(image)
    if not isinstance(spec, MapSpec):
        return image_problem(rows, cols)
    radius = DEFAULT_RADIUS if spec.robot.radius is None else spec.robot.radius
    k = factor_for(spec.resolution, radius)
    return image_problem(rows, cols, (-(-rows // k), -(-cols // k)), len(spec.via_points))


# ------------------------------------------------------------------ points and zones
def _build(
    spec: MapSpec, occupied: np.ndarray, path: Path, problems: ProblemList, big: bool
) -> GridMap:
    origin, yaw = (spec.origin[0], spec.origin[1]), spec.origin[2]
    frame = GridMap("frame", occupied, spec.resolution, origin, yaw=yaw)
    vias = {name: ViaPoint(name, _cell(frame, p)) for name, p in spec.via_points.items()}
    zones = [
        _zone(frame, z, f"forbidden[{i}]", path, problems, big)
        for i, z in enumerate(spec.forbidden)
    ]
    if spec.name is not None and not spec.name.strip():
        problems.add("name", "must not be empty")
    grid = GridMap(
        name=spec.name or path.stem,
        occupied=occupied,
        resolution=spec.resolution,
        origin=frame.origin,
        yaw=yaw,
        via_points=vias,
        start=spec.start,
        goal=spec.goal,
        robot_radius=spec.robot.radius,
        zones=tuple(z for z in zones if z is not None),
        source=problems.file,
    )
    if grid.via_points or problems.items:
        _check(grid, problems)  # in the file's cells, before any coarsening
        problems.raise_if_any()
    grid = _with_topology(coarsened(grid), problems)
    _check(grid, problems)
    problems.raise_if_any()
    return grid


def _check(grid: GridMap, problems: ProblemList) -> None:
    try:
        check_map(grid)
    except MapError as exc:
        problems.extend(exc.problems)


def _with_topology(grid: GridMap, problems: ProblemList) -> GridMap:
    """Derived via points for a map that gives none, and the default task (docs/maps.md,
    "Via points from the map itself")."""
    if grid.via_points and grid.start is not None and grid.goal is not None:
        return grid
    if grid.start is not None and grid.start not in grid.via_points:
        return grid  # check_map names the bad start
    if grid.goal is not None and grid.goal not in grid.via_points:
        return grid
    derived = with_topology(grid)
    if len(derived.via_points) < 2:
        problems.add("via_points", f"the map gives none, and its free space has room for "
                                   f"{len(derived.via_points)} (at least two are needed for a "
                                   f"robot of radius {grid.radius:g} m)")
    return derived


def _cell(frame: GridMap, point: PointSpec) -> tuple[int, int]:
    if point.cell is not None:
        return (point.cell[0], point.cell[1])
    x, y = cast(list[float], point.xy)  # PointSpec guarantees exactly one form
    return frame.world_to_cell(x, y)


def _zone(
    frame: GridMap, spec: ZoneSpec, field: str, path: Path, problems: ProblemList, big: bool
) -> Zone | None:
    if spec.mask is not None:
        return _mask_zone(frame, spec, field, path, problems, big)
    corners = spec.cell if spec.rect is None else spec.rect.cell
    if corners is not None:
        (ra, ca), (rb, cb) = corners
        return Zone(spec.name, (min(ra, rb), min(ca, cb), max(ra, rb), max(ca, cb)), spec.active)
    xy = cast(list[list[float]], cast(RectSpec, spec.rect).xy)  # ZoneSpec: exactly one form
    (ua, va), (ub, vb) = frame.to_map_frame(np.array(xy, dtype=float)).tolist()
    cols = _span(ua, ub, 0.0, frame.resolution)
    ups = _span(va, vb, 0.0, frame.resolution)
    if cols is None or ups is None:
        problems.add(f"{field}.rect", f"zone {spec.name!r} has no area: {xy}")
        return None
    last = frame.shape[0] - 1
    return Zone(spec.name, (last - ups[1], cols[0], last - ups[0], cols[1]), spec.active)


def _span(a: float, b: float, origin: float, resolution: float) -> tuple[int, int] | None:
    """Indices of the cells that an interval ``[a, b]`` overlaps with positive length."""
    lo, hi = (min(a, b) - origin) / resolution, (max(a, b) - origin) / resolution
    first, last = math.floor(lo + _EPS), math.ceil(hi - _EPS) - 1
    return (first, last) if last >= first else None


# --------------------------------------------------------------------- keepout masks
def _mask_zone(
    frame: GridMap, spec: ZoneSpec, field: str, path: Path, problems: ProblemList, big: bool
) -> Zone | None:
    """A zone from a nav2 keepout mask (docs/maps.md, "Keepout masks"): its occupied cells
    resampled onto the map's grid (:func:`varauto.maps.masks.resample`). Every problem of
    the mask file becomes one problem of ``FIELD.mask`` naming the mask file and its field."""
    mask_path = path.parent / str(spec.mask)
    found = ProblemList(str(mask_path))
    try:
        cells = _mask_cells(frame, mask_path, found, big)
    except MapError:
        cells = None
    for p in found.items:
        where = p.file if p.field == "(file)" else f"{p.file}: {p.field}"
        problems.add(f"{field}.mask", f"{where}: {p.reason}")
    if cells is None or found:
        return None
    box, inside = cells
    return Zone(spec.name, box, spec.active, inside)


def _mask_cells(
    frame: GridMap, mask_path: Path, found: ProblemList, big: bool
) -> tuple[tuple[int, int, int, int], np.ndarray] | None:
    """The mask's zone on the map: bounding box and cells, or ``None`` after a problem."""
    if not mask_path.is_file():
        found.add("(file)", "no such mask file" if not mask_path.is_dir() else "is a folder")
        return None
    header, structural = parse_mask(read_yaml(mask_path, found), found.file)
    found.extend(structural)
    if header is None:
        return None
    keepout = _image_grid(header, mask_path, found, keepout=True, big=big)
    (x, y, yaw), res = header.origin, header.resolution
    if not math.isclose(yaw, frame.yaw, abs_tol=1e-9):
        found.add("origin", f"yaw {yaw:g} rad: a mask must lie on the map's axes, so its yaw "
                            f"must be the map's ({frame.yaw:g} rad)")
    if keepout is None or found:
        return None
    (u, v), (rows, cols) = frame.to_map_frame(np.array([[x, y]]))[0], keepout.shape
    height, width = frame.shape[0] * frame.resolution, frame.shape[1] * frame.resolution
    if u >= width or v >= height or u + cols * res <= 0 or v + rows * res <= 0:
        found.add("origin", f"the mask ({cols} x {rows} pixels of {res:g} m from x {x:g} m, "
                            f"y {y:g} m) does not overlap the map ({_extent_m(frame)})")
        return None
    zone = masks.crop(masks.resample(keepout, res, (u, v), frame.shape, frame.resolution))
    if zone is None:
        count = int(keepout.sum())
        what = (f"its {count} keepout pixels all lie outside the map" if count else
                f"none of its {keepout.size} pixels is a keepout pixel (opaque, with "
                f"p = (255 - mean) / 255 at least occupied_thresh)")
        found.add("image", f"keeps nothing out: {what}")
    return zone


def _extent_m(frame: GridMap) -> str:
    (x0, y0), (w, h) = frame.origin, frame.size_m
    return f"x {x0:g}..{x0 + w:g} m, y {y0:g}..{y0 + h:g} m"
