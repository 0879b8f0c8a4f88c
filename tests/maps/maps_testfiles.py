"""A small valid map document for the map tests to vary."""

from __future__ import annotations

from typing import Any

ROOM = [  # 10 x 16; free for a robot of radius 0.25 m (1 cell): rows 2..7, cols 2..13
    "################",
    "#..............#",
    "#..............#",
    "#..............#",
    "#..............#",
    "#..............#",
    "#..............#",
    "#..............#",
    "#..............#",
    "################",
]


def room_doc(**changes: Any) -> dict[str, Any]:
    """A valid inline-grid map document; keyword arguments replace or add top-level keys."""
    doc: dict[str, Any] = {
        "name": "room",
        "resolution": 0.25,
        "grid": "\n".join(ROOM) + "\n",
        "via_points": {"a": {"cell": [3, 3]}, "b": {"cell": [6, 12]}},
        "start": "a",
        "goal": "b",
    }
    doc.update(changes)
    return doc
