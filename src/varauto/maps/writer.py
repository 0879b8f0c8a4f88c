"""Write a map in ROS map_server form (a P5 PGM next to a YAML file), atomically.

The YAML names every via point and rectangular zone by cell, and every mask zone by a
keepout mask in nav2's form (``<stem>-keepout-<i>.yaml`` + ``.pgm``: the map's own header,
the zone's cells black), so :func:`~varauto.maps.loader.load_map` reads back exactly the
same grid, via cells, zones, task and robot radius, and nav2's keepout filter reads the
same masks.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np
import yaml

from varauto.maps import ros
from varauto.maps.check import check_map
from varauto.maps.coarsen import at_file_resolution
from varauto.maps.grid import GridMap, Zone
from varauto.outputs import output_target, write_output


def write_ros(grid: GridMap, yaml_path: str | Path) -> Path:
    """Write ``grid`` as ``yaml_path`` plus an image ``<stem>.pgm`` beside it.

    The map is checked first (:func:`~varauto.maps.check.check_map`), so a map that could
    not be loaded back is never written. Each file is replaced atomically: a reader sees
    the old file or the new one, never half of one. The images and masks are written
    before the YAML that points to them. Missing folders of ``yaml_path`` are created.
    Zone ``i`` given as a mask is written as ``<stem>-keepout-<i>.yaml`` and ``.pgm``.
    A coarsened map (:mod:`varauto.maps.coarsen`) is written at its file's resolution.
    A symbolic link ``yaml_path`` stays: the file it points to is written, the images
    beside that file.

    Returns:
        The YAML file written (``yaml_path``, or the file it links to), ready for
        :func:`~varauto.maps.loader.load_map`.

    Raises:
        MapError: if the map fails :func:`~varauto.maps.check.check_map`.
        OutputError: a file cannot be written, or ``yaml_path`` is not a regular file
            (a FIFO, a device, a folder).
    """
    grid = at_file_resolution(grid)  # a coarsened map is written on the file's own grid
    check_map(grid)
    # a map is files side by side: a link's file, its image beside it; no FIFO or device
    # (into=False returns a file or raises)
    yaml_path = cast(Path, output_target(yaml_path, into=False))
    image_path = yaml_path.with_name(f"{yaml_path.stem}.pgm")
    if image_path == yaml_path:
        raise ValueError(f"{yaml_path}: the YAML file cannot be named like its .pgm image")
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    mask_names = {}
    for i, zone in enumerate(grid.zones):
        if zone.mask is not None:
            stem = yaml_path.with_name(f"{yaml_path.stem}-keepout-{i}")
            mask_names[i] = _write_mask(grid, zone, stem)
    write_output(image_path, ros.pgm_bytes(grid.occupied))
    text = "# Written by varauto.maps.write_ros (ROS map_server form).\n"
    text += yaml.safe_dump(ros_document(grid, image_path.name, mask_names), sort_keys=False)
    write_output(yaml_path, text.encode("utf-8"))
    return yaml_path


def _write_mask(grid: GridMap, zone: Zone, stem: Path) -> str:
    """Write a mask zone as a nav2 keepout mask on the map's own grid; return its YAML name."""
    cells = np.zeros(grid.shape, dtype=bool)
    zone.paint(cells)
    image, header = stem.with_name(f"{stem.name}.pgm"), stem.with_name(f"{stem.name}.yaml")
    write_output(image, ros.pgm_bytes(cells))
    doc = {**_header(grid, image.name), "mode": "trinary"}
    text = f"# Keepout mask of zone {zone.name!r}, written by varauto.maps.write_ros.\n"
    write_output(header, (text + yaml.safe_dump(doc, sort_keys=False)).encode("utf-8"))
    return header.name


def _header(grid: GridMap, image_name: str) -> dict[str, Any]:
    """map_server's header of an image on ``grid``'s cells (occupied black, free 254)."""
    return {
        "image": image_name,
        "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1]), float(grid.yaw)],
        "negate": 0,
        "occupied_thresh": ros.DEFAULT_OCCUPIED_THRESH,
        "free_thresh": ros.DEFAULT_FREE_THRESH,
    }


def ros_document(
    grid: GridMap, image_name: str, mask_names: Mapping[int, str] | None = None
) -> dict[str, Any]:
    """The YAML document of :func:`write_ros`, as plain Python data.

    ``mask_names`` names the mask file of each mask zone, by the zone's index.
    """
    doc: dict[str, Any] = {
        "name": grid.name,
        **_header(grid, image_name),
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
        names = mask_names or {}
        doc["forbidden"] = [_zone_doc(z, names.get(i)) for i, z in enumerate(grid.zones)]
    return doc


def _zone_doc(zone: Zone, mask_name: str | None) -> dict[str, Any]:
    if zone.mask is not None:
        if mask_name is None:
            raise ValueError(f"zone {zone.name!r} is a mask: ros_document needs its file name")
        return {"name": zone.name, "mask": mask_name, "active": bool(zone.active)}
    r0, c0, r1, c1 = (int(v) for v in zone.cells)
    return {"name": zone.name, "rect": {"cell": [[r0, c0], [r1, c1]]}, "active": bool(zone.active)}
