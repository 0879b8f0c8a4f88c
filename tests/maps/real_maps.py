"""Real ROS map_server maps for tests: where they are and which is which.

The maps are upstream ROS packages' own files (a YAML header and its PGM image), kept
byte-identical with a ``SOURCE.md`` each. They are data fetched from public repositories,
so they live outside this repository, in ``real_maps/`` of the workplace's shared folder
(``../shared`` from the project's root; CI has a copy beside its clone). The first folder
of these that exists is used:

1. ``$VARAUTO_REAL_MAPS``, if set;
2. ``<project>/../real_maps`` (a folder beside the clone);
3. ``<project>/../shared/real_maps``;
4. ``<project>/tests/data/real_maps``.

Tests that need a map call :func:`require`, which skips the test when it is absent, so the
suite runs the same without them.

The maps have no via points, start or goal: they are bare map_server headers.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

OFFICE = "willow_garage"
"""Willow Garage's office floor, 0.1 m, 566 x 608: rings of corridors (a real building)."""
WAREHOUSE = "nav2_warehouse"
"""Nav2's Gazebo warehouse, 0.03 m, 1006 x 1674 (1.68 M cells): racks and aisles."""
SMALL = "turtlebot3_world"
"""ROBOTIS' TurtleBot3 world, 0.05 m, 384 x 384, about 8,000 free cells: one small arena."""
DEPOT = "nav2_depot"
"""Spare: Nav2's Gazebo depot, 0.05 m, 604 x 307: one open hall."""
AWS_WAREHOUSE = "aws_small_warehouse"
"""Spare: AWS RoboMaker's small warehouse, 0.02 m, 1536 x 1504 (2.31 M cells)."""

KIND = {
    OFFICE: "office",
    WAREHOUSE: "warehouse",
    SMALL: "small",
    DEPOT: "warehouse",
    AWS_WAREHOUSE: "warehouse",
}
"""The kind of place each map is, by name."""

_YAML = {
    OFFICE: "willow-2010-02-18-0.10.yaml",
    WAREHOUSE: "warehouse.yaml",
    SMALL: "map.yaml",
    DEPOT: "depot.yaml",
    AWS_WAREHOUSE: "map.yaml",
}
_PROJECT = Path(__file__).resolve().parents[2]


def real_maps_dir() -> Path | None:
    """The folder the maps are read from, or None when there is none."""
    candidates = [_PROJECT.parent / "real_maps", _PROJECT.parent / "shared" / "real_maps",
                  _PROJECT / "tests/data/real_maps"]
    if os.environ.get("VARAUTO_REAL_MAPS"):
        candidates.insert(0, Path(os.environ["VARAUTO_REAL_MAPS"]))
    return next((path for path in candidates if path.is_dir()), None)


def real_map_paths() -> dict[str, Path]:
    """Name -> YAML path of every real map present (empty when there are none)."""
    folder = real_maps_dir()
    if folder is None:
        return {}
    paths = {name: folder / name / yaml for name, yaml in _YAML.items()}
    return {name: path for name, path in paths.items() if path.is_file()}


def require(name: str) -> Path:
    """The YAML path of map ``name``; skips the calling test when it is absent."""
    if name not in _YAML:
        raise KeyError(f"no real map is named {name!r}; the names are {sorted(_YAML)}")
    path = real_map_paths().get(name)
    if path is None:
        pytest.skip(f"real map {name!r} is absent (looked in $VARAUTO_REAL_MAPS, "
                    f"../real_maps, ../shared/real_maps and tests/data/real_maps)")
    return path
