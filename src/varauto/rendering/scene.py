"""Scenes: a plain, JSON-able description of what to draw (STYLE.md, "Rendering from a scene").

The world produces a scene; the matplotlib renderer (:mod:`varauto.rendering.png`) and the
browser canvas both draw the same dict. Nothing here imports a plotting library. The schema
is documented in ``docs/maps.md`` ("Scenes"); :data:`SCENE_VERSION` changes when it does.

Masks (occupancy, inflation margin) are run-length encoded over the cells in row-major
order, row 0 at the top: ``runs`` alternate free, set, free, ... and start with a free run
(possibly of length 0). A zone is drawn from its ``rects`` (disjoint rectangles that tile
it: one for a rectangle, a few per row run for a keepout mask) and its ``outline``
(straight boundary segments), so a renderer fills the one and strokes the other.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from varauto.maps import masks
from varauto.maps.grid import GridMap, Zone

SCENE_VERSION = 2
"""2: zones carry ``mask``, ``rects`` and ``outline`` (keepout masks)."""
PATH_STYLES = ("path", "planned", "executed", "user", "field")
"""Known path styles; renderers draw unknown styles like ``path``."""
_DECIMALS = 4
"""World coordinates are rounded to 0.1 mm to keep scenes small."""


def map_scene(
    grid: GridMap,
    *,
    field: np.ndarray | None = None,
    paths: Iterable[Any] = (),
    arrows: Iterable[Any] = (),
    robot: Any = None,
    trail: Any = None,
    highlight: Iterable[str] = (),
    title: str | None = None,
) -> dict[str, Any]:
    """Describe ``grid`` and what happens on it as a JSON-able dict.

    Args:
        grid: The map.
        field: Optional ``(rows, cols)`` values to overlay (a controller's potential).
        paths: Paths, each an ``(N, 2)`` array of world metres, an object with ``.points``
            (and optionally ``.style``), or a dict ``{"points": ..., "style": ...}``.
        arrows: Policy arrows, each ``(from_via, to_via)`` or ``{"from": ..., "to": ...}``.
        robot: Robot pose ``(x, y, theta)`` or ``{"x", "y", "theta"}``.
        trail: The robot's past positions, ``(N, 2)`` world metres.
        highlight: Names of via points to emphasise.
        title: Title to show; defaults to the map's name.

    Raises:
        ValueError: naming the unknown via point, or a field of the wrong shape.
    """
    highlight = set(highlight)
    _require_vias(grid, highlight, "highlight")
    rows, cols = grid.shape
    width, height = grid.size_m
    return {
        "version": SCENE_VERSION,
        "name": grid.name,
        "source": grid.source,
        "title": title if title is not None else grid.name,
        "size": {"rows": rows, "cols": cols, "width": width, "height": height},
        "view": known_area(grid),
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1])],
        "yaw": float(grid.yaw),
        "robot_radius": float(grid.radius),
        "occupancy": encode_mask(grid.occupied),
        "margin": encode_mask(grid.inflated & ~grid.occupied),
        "zones": [_zone(grid, z) for z in grid.zones],
        "via_points": _vias(grid, highlight),
        "start": grid.start,
        "goal": grid.goal,
        "field": None if field is None else _field(grid, field),
        "paths": [_path(grid, p) for p in paths],
        "arrows": [_arrow(grid, a) for a in arrows],
        "robot": None if robot is None else _robot(grid, robot),
        "trail": None if trail is None else _points(grid, trail),
    }


def known_area(grid: GridMap) -> list[float]:
    """``[x0, x1, y0, y1]`` in the drawing frame: the box round the free cells plus a metre
    (a SLAM map is mostly unknown space round the building), within the map."""
    free = ~grid.occupied
    rows, cols = grid.shape
    res = grid.resolution
    if not free.any():
        r0, r1, c0, c1 = 0, rows - 1, 0, cols - 1
    else:
        used_r, used_c = np.nonzero(free.any(axis=1))[0], np.nonzero(free.any(axis=0))[0]
        pad = max(1, int(round(1.0 / res)))
        r0, r1 = max(used_r[0] - pad, 0), min(used_r[-1] + pad, rows - 1)
        c0, c1 = max(used_c[0] - pad, 0), min(used_c[-1] + pad, cols - 1)
    x0, y0 = grid.origin
    box = (x0 + c0 * res, x0 + (c1 + 1) * res, y0 + (rows - 1 - r1) * res, y0 + (rows - r0) * res)
    return [round(float(v), _DECIMALS) for v in box]


# ------------------------------------------------------------------------ masks
def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """Run-length encode a bool mask (row-major, first run is free)."""
    flat = np.asarray(mask, dtype=bool).ravel()
    if flat.size == 0:
        return {"encoding": "rle", "runs": []}
    change = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    runs = np.diff(np.concatenate([[0], change, [flat.size]])).tolist()
    return {"encoding": "rle", "runs": ([0] if flat[0] else []) + runs}


def decode_mask(encoded: Mapping[str, Any], rows: int, cols: int) -> np.ndarray:
    """Inverse of :func:`encode_mask`."""
    runs = np.asarray(encoded["runs"], dtype=np.int64)
    values = np.arange(len(runs)) % 2 == 1
    return np.repeat(values, runs).reshape(rows, cols)


# ------------------------------------------------------------------ the parts
def zone_rect(grid: GridMap, zone: Zone) -> list[float]:
    """A zone's rectangle (a mask zone's bounding box) in drawing metres, ``[x0, y0, x1,
    y1]`` (lower-left, upper-right)."""
    return _cell_rect(grid, zone.cells)


def _cell_rect(grid: GridMap, cells: Iterable[int]) -> list[float]:
    r0, c0, r1, c1 = (int(v) for v in cells)
    rows, res = grid.shape[0], grid.resolution
    x0, y0 = grid.origin[0] + c0 * res, grid.origin[1] + (rows - 1 - r1) * res
    x1, y1 = grid.origin[0] + (c1 + 1) * res, grid.origin[1] + (rows - r0) * res
    return [round(float(v), _DECIMALS) for v in (x0, y0, x1, y1)]


def _outline(grid: GridMap, zone: Zone) -> list[list[float]]:
    """The zone's boundary as segments ``[xa, ya, xb, yb]`` in drawing metres."""
    r0, c0, r1, c1 = zone.cells
    if zone.mask is None:
        corners = np.array([[r0, c0, r0, c1 + 1], [r1 + 1, c0, r1 + 1, c1 + 1],
                            [r0, c0, r1 + 1, c0], [r0, c1 + 1, r1 + 1, c1 + 1]])  # fmt: skip
    else:
        corners = masks.outline(zone.mask) + np.array([r0, c0, r0, c0])
    rows, res, (ox, oy) = grid.shape[0], grid.resolution, grid.origin
    x, y = ox + corners[:, [1, 3]] * res, oy + (rows - corners[:, [0, 2]]) * res
    xy = np.stack([x[:, 0], y[:, 0], x[:, 1], y[:, 1]], axis=1)
    return np.round(xy, _DECIMALS).tolist()


def _zone(grid: GridMap, zone: Zone) -> dict[str, Any]:
    return {
        "name": zone.name,
        "active": zone.active,
        "cells": [int(v) for v in zone.cells],
        "rect": zone_rect(grid, zone),
        "mask": zone.mask is not None,
        "rects": [_cell_rect(grid, cells) for cells in zone.rects.tolist()],
        "outline": _outline(grid, zone),
    }


def _vias(grid: GridMap, highlight: set[str]) -> list[dict[str, Any]]:
    out = []
    for name, via in grid.via_points.items():
        x, y = drawing_xy(grid, grid.cell_to_world(*via.cell))[0].tolist()
        out.append(
            {
                "name": name,
                "x": round(x, _DECIMALS),
                "y": round(y, _DECIMALS),
                "row": int(via.cell[0]),
                "col": int(via.cell[1]),
                "start": name == grid.start,
                "goal": name == grid.goal,
                "highlight": name in highlight,
            }
        )
    return out


def _field(grid: GridMap, field: np.ndarray) -> dict[str, Any]:
    values = np.asarray(field, dtype=float)
    if values.shape != grid.shape:
        raise ValueError(f"field has shape {values.shape}, the map {grid.shape}")
    values = np.where(np.isfinite(values), values, 0.0)
    positive = values[values > 0]
    return {
        "values": values.tolist(),
        "min_positive": float(positive.min()) if positive.size else None,
        "max": float(values.max()),
    }


def drawing_xy(grid: GridMap, points: Any) -> np.ndarray:
    """World metres ``(N, 2)`` -> the drawing frame: the map frame placed at ``origin``
    unturned (the world itself when the map has no yaw), so the grid draws axis-aligned."""
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    return xy if grid.yaw == 0.0 else grid.to_map_frame(xy) + np.asarray(grid.origin)


def _points(grid: GridMap, points: Any) -> list[list[float]]:
    return np.round(drawing_xy(grid, points), _DECIMALS).tolist()


def _path(grid: GridMap, path: Any) -> dict[str, Any]:
    if isinstance(path, Mapping):
        points, style = path["points"], path.get("style", "path")
    else:
        points, style = getattr(path, "points", path), getattr(path, "style", "path")
    return {"points": _points(grid, points), "style": str(style)}


def _arrow(grid: GridMap, arrow: Any) -> dict[str, Any]:
    a, b = (arrow["from"], arrow["to"]) if isinstance(arrow, Mapping) else arrow
    _require_vias(grid, {a, b}, "arrows")
    (ax, ay), (bx, by) = drawing_xy(grid, [grid.via_xy(a), grid.via_xy(b)]).tolist()
    return {"from": a, "to": b, "from_xy": [ax, ay], "to_xy": [bx, by]}


def _robot(grid: GridMap, pose: Any) -> dict[str, float]:
    if isinstance(pose, Mapping):
        x, y, theta = pose["x"], pose["y"], pose.get("theta", 0.0)
    else:
        x, y, theta = (list(pose) + [0.0])[:3]
    (x, y), theta = drawing_xy(grid, [x, y])[0].tolist(), float(theta) - grid.yaw
    return {"x": float(x), "y": float(y), "theta": float(theta), "radius": grid.radius}


def _require_vias(grid: GridMap, names: Iterable[str], what: str) -> None:
    unknown = sorted(set(names) - set(grid.via_points))
    if unknown:
        raise ValueError(f"{grid.source}: {what}: no via point named {', '.join(unknown)}")

