"""Write a map in ROS map_server form (a P5 PGM next to a YAML file), atomically.

The YAML names every via point and zone by cell, so :func:`~varauto.maps.loader.load_map`
reads back exactly the same grid, via cells, zones, task and robot radius.
"""

from __future__ import annotations

import os
import tempfile
import threading
from pathlib import Path
from typing import Any

import yaml

from varauto.maps import ros
from varauto.maps.check import check_map
from varauto.maps.grid import GridMap, Zone


def write_ros(grid: GridMap, yaml_path: str | Path) -> Path:
    """Write ``grid`` as ``yaml_path`` plus an image ``<stem>.pgm`` beside it.

    The map is checked first (:func:`~varauto.maps.check.check_map`), so a map that could
    not be loaded back is never written. Each file is replaced atomically: a reader sees
    the old file or the new one, never half of one. The image is written before the YAML
    that points to it. Missing folders of ``yaml_path`` are created.

    Returns:
        ``yaml_path``, ready for :func:`~varauto.maps.loader.load_map`.

    Raises:
        MapError: if the map fails :func:`~varauto.maps.check.check_map`.
    """
    check_map(grid)
    yaml_path = Path(yaml_path)
    image_path = yaml_path.with_name(f"{yaml_path.stem}.pgm")
    if image_path == yaml_path:
        raise ValueError(f"{yaml_path}: the YAML file cannot be named like its .pgm image")
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(image_path, ros.pgm_bytes(grid.occupied))
    text = "# Written by varauto.maps.write_ros (ROS map_server form).\n"
    text += yaml.safe_dump(ros_document(grid, image_path.name), sort_keys=False)
    atomic_write_bytes(yaml_path, text.encode("utf-8"))
    return yaml_path


def ros_document(grid: GridMap, image_name: str) -> dict[str, Any]:
    """The YAML document of :func:`write_ros`, as plain Python data."""
    doc: dict[str, Any] = {
        "name": grid.name,
        "image": image_name,
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1]), float(grid.yaw)],
        "negate": 0,
        "occupied_thresh": ros.DEFAULT_OCCUPIED_THRESH,
        "free_thresh": ros.DEFAULT_FREE_THRESH,
        "via_points": {
            name: {"cell": [int(v.cell[0]), int(v.cell[1])]} for name, v in grid.via_points.items()
        },
    }
    if grid.robot_radius is not None:
        doc["robot"] = {"radius": float(grid.robot_radius)}
    for key in ("start", "goal"):
        if getattr(grid, key) is not None:
            doc[key] = getattr(grid, key)
    if grid.zones:
        doc["forbidden"] = [_zone_doc(z) for z in grid.zones]
    return doc


def _zone_doc(zone: Zone) -> dict[str, Any]:
    r0, c0, r1, c1 = (int(v) for v in zone.cells)
    return {"name": zone.name, "rect": {"cell": [[r0, c0], [r1, c1]]}, "active": bool(zone.active)}


def file_mode() -> int:
    """The mode a new file gets from ``open()``: ``0o666`` less the process's umask."""
    with _UMASK_LOCK:  # reading the umask means setting it: keep other threads out
        mask = os.umask(0o022)
        os.umask(mask)
    return 0o666 & ~mask


_UMASK_LOCK = threading.Lock()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Replace ``path`` by ``data`` in one step (temporary file in the same folder + rename).

    The file gets the mode of a plain ``open()`` (the user's umask), not ``mkstemp``'s 0600.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
