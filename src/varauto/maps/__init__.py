"""maps layer: the occupancy grid, map files (inline ASCII and ROS), checks, built-in maps.

* :func:`load_map` reads a built-in map or a YAML file (MAP_FORMAT.md, summarised in
  ``docs/maps.md``) and reports every problem at once as a :class:`MapError`;
* :func:`check_map` is the public checker, :func:`summarize` a one-paragraph description;
* :func:`write_ros` writes a map in ROS map_server form that loads back exactly.
"""

from __future__ import annotations

from varauto.maps.builtin import builtin_names, builtin_path
from varauto.maps.check import check_map, summarize
from varauto.maps.errors import MapError, MapProblem
from varauto.maps.grid import GridMap, ViaPoint, Zone
from varauto.maps.loader import load_map
from varauto.maps.writer import write_ros

__all__ = [
    "GridMap",
    "MapError",
    "MapProblem",
    "ViaPoint",
    "Zone",
    "builtin_names",
    "builtin_path",
    "check_map",
    "load_map",
    "summarize",
    "write_ros",
]
