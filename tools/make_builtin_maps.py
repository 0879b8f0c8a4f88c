"""Generate the built-in maps in ``src/varauto/maps/builtin/`` (deterministic; run once).

    .venv/bin/python tools/make_builtin_maps.py

The three 50 x 50 maps are drawn from rectangles and written in the inline ASCII form; the
building is drawn in metres, rasterised at 0.05 m and written as a ROS map (PNG + YAML).
Conventions: cells are ``(row from the top, column)``; walls are 1 cell (0.25 m) on the
small maps. Doors are 7 cells wide; with the exact footprint of ``GridMap.inflated``
(radius 0.25 m = one cell: the cells touching a wall are blocked) 5 lanes stay free.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from make_building import write_building  # the sibling script in tools/

OUT = Path(__file__).resolve().parents[1] / "src" / "varauto" / "maps" / "builtin"


class Sketch:
    """A boolean occupancy grid drawn with inclusive cell rectangles."""

    def __init__(self, rows: int, cols: int) -> None:
        self.occ = np.zeros((rows, cols), dtype=bool)
        self.occ[0, :] = self.occ[-1, :] = self.occ[:, 0] = self.occ[:, -1] = True

    def wall(self, r0: int, c0: int, r1: int, c1: int) -> None:
        self.occ[r0 : r1 + 1, c0 : c1 + 1] = True

    def door(self, r0: int, c0: int, r1: int, c1: int) -> None:
        self.occ[r0 : r1 + 1, c0 : c1 + 1] = False

    def ascii(self) -> str:
        return "\n".join("".join("#" if v else "." for v in row) for row in self.occ)


def ascii_yaml(
    name: str,
    header: str,
    sketch: Sketch,
    vias: dict[str, tuple[int, int]],
    start: str,
    goal: str,
    zones: list[tuple[str, tuple[int, int, int, int], bool]] = (),  # type: ignore[assignment]
) -> str:
    lines = [f"# {line}".rstrip() for line in header.strip().splitlines()]
    lines += [f"name: {name}", "resolution: 0.25", "robot:", "  radius: 0.25", "grid: |"]
    lines += [f"  {row}" for row in sketch.ascii().splitlines()]
    lines.append("via_points:")
    lines += [f"  {n}: {{cell: [{r}, {c}]}}" for n, (r, c) in vias.items()]
    lines += [f"start: {start}", f"goal: {goal}"]
    if zones:
        lines.append("forbidden:")
        for zname, (r0, c0, r1, c1), active in zones:
            lines += [f"  - name: {zname}", f"    rect: {{cell: [[{r0}, {c0}], [{r1}, {c1}]]}}"]
            lines.append(f"    active: {'true' if active else 'false'}")
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- office
def office() -> str:
    s = Sketch(50, 50)
    s.wall(19, 0, 19, 49)  # corridor, north side
    s.wall(29, 0, 29, 49)  # corridor, south side
    s.wall(0, 16, 19, 16)  # between the north rooms
    s.wall(0, 33, 19, 33)
    s.wall(29, 24, 49, 24)  # between the south rooms
    for c0 in (5, 21, 38):  # north doors
        s.door(19, c0, 19, c0 + 6)
    s.door(29, 15, 29, 21)  # south-west room
    s.door(29, 28, 29, 34)  # south-east room
    s.door(40, 24, 46, 24)  # passage between the south rooms
    s.wall(34, 8, 39, 15)  # the cubicle
    s.wall(1, 34, 3, 48)  # kitchen counter
    s.wall(1, 1, 3, 9)  # bookshelf
    s.wall(44, 42, 48, 48)  # meeting table corner
    vias = {
        "room-nw": (9, 8),
        "room-n": (10, 24),
        "kitchen": (12, 41),
        "hall-w": (24, 8),
        "hall-mid": (24, 24),
        "hall-e": (24, 41),
        "room-sw": (33, 19),
        "desk-sw": (44, 17),
        "cubicle": (43, 5),
        "passage": (43, 24),
        "entry-se": (34, 31),
        "room-se": (39, 40),
    }
    zones = [("kitchen-stove", (4, 34, 8, 48), False)]
    header = """
    office: rooms off a corridor, like the paper's Fig. 3. The robot starts in the north-west
    room; the goal is the south-east room. In the south-west room a cubicle hides the via
    point "cubicle", off the natural route: one subgoal command there changes the policy.
    The kitchen stove is a forbidden zone, off by default (toggle it at run time).
    """
    return ascii_yaml("office", header, s, vias, "room-nw", "room-se", zones)


# ----------------------------------------------------------------------------- loop
def loop() -> str:
    s = Sketch(50, 50)
    s.wall(25, 0, 25, 49)  # side room above, main hall below
    s.door(25, 10, 25, 16)
    s.door(25, 33, 25, 39)
    s.wall(8, 20, 16, 29)  # pillar in the side room
    s.wall(40, 18, 48, 31)  # benches along the hall's south wall
    vias = {
        "west": (36, 5),
        "hall-w": (33, 14),
        "hall-mid": (34, 25),
        "hall-e": (33, 36),
        "east": (36, 45),
        "door-w": (20, 13),
        "door-e": (20, 36),
        "room-w": (10, 10),
        "room-e": (10, 39),
        "nook": (3, 25),
    }
    header = """
    loop: a hall from west (start) to east (goal) past a side room with a pillar, like the
    paper's Fig. 6. The side room's via points (door-w, room-w, nook, room-e, door-e) are
    reachable from the hall but off the direct route: a user can command a loop through
    them, and the bounded user reward keeps the learned policy loop-free.
    """
    return ascii_yaml("loop", header, s, vias, "west", "east")


# ---------------------------------------------------------------------- mavhome-lab
def mavhome_lab() -> str:
    s = Sketch(50, 50)
    s.wall(0, 24, 28, 25)  # the wall between start and goal
    s.wall(40, 37, 45, 45)  # lab table
    s.wall(19, 45, 25, 48)  # couch along the east wall
    s.wall(42, 1, 48, 3)  # shelf
    s.wall(1, 1, 4, 8)  # workbench
    vias = {
        "start": (12, 12),
        "via-001": (32, 7),
        "via-002": (42, 24),
        "via-003": (31, 22),
        "via-004": (34, 36),
        "via-005": (12, 38),
    }
    header = """
    mavhome-lab: the MavHome lab of the paper's Fig. 9 (robot dog Astro). A wall stands
    between start and goal (via-005), so the robot must go round its end; via-003 is free
    but close to the wall's corner, which the user discourages.
    """
    return ascii_yaml("mavhome-lab", header, s, vias, "start", "via-005")


def main() -> None:
    for name, text in (("office", office()), ("loop", loop()), ("mavhome-lab", mavhome_lab())):
        (OUT / f"{name}.yaml").write_text(text, encoding="utf-8")
    write_building(OUT)


if __name__ == "__main__":
    main()
