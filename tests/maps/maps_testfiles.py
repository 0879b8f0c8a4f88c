"""A small valid map document for the map tests to vary."""

from __future__ import annotations

from typing import Any

import numpy as np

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


def ward(doors_m=(0.8, 0.6), radius=0.2, zone=None) -> str:
    """A hospital ward at 0.2 m per cell: three rooms side by side joined by doors of the
    given widths (a wall 1 cell thick between rooms), via points in each room."""
    rows, cols, res = 25, 46, 0.2
    occ = np.zeros((rows, cols), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    for wall, door in zip((15, 30), doors_m, strict=True):
        occ[:, wall] = True
        n = int(round(door / res))
        occ[10 : 10 + n, wall] = False
    grid = "\n".join("  " + "".join("#" if v else "." for v in row) for row in occ)
    text = f"name: ward\nresolution: {res}\nrobot: {{radius: {radius}}}\ngrid: |\n{grid}\n"
    text += "via_points:\n  bed-1: {cell: [5, 5]}\n  bed-2: {cell: [20, 22]}\n"
    text += "  bed-3: {cell: [5, 40]}\nstart: bed-1\ngoal: bed-3\n"
    if zone:
        text += f"forbidden:\n  - name: wet-floor\n    rect: {{cell: {zone}}}\n"
    return text
