"""A navigation world: a map, a robot and its supervisor, built from names or objects.

This is where the CLI, the Gymnasium environment, the experiments and the web app get their
SMDP from, so that they all drive the same core.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from varauto.control.domains import DomainSettings
from varauto.control.robots import Robot, fit_robot, robot_named
from varauto.maps import load_map
from varauto.maps.budget import check_budget
from varauto.maps.grid import GridMap
from varauto.maps.reach import task_reason
from varauto.maps.topology import voronoi_of
from varauto.supervisor.deds import Supervisor
from varauto.supervisor.graph import SMDPGraph


@dataclass
class World:
    """The supervisor of one map and robot, with the task's start and goal as states."""

    supervisor: Supervisor

    @property
    def grid(self) -> GridMap:
        return self.supervisor.grid

    @property
    def robot(self) -> Robot:
        return self.supervisor.robot

    @property
    def graph(self) -> SMDPGraph:
        return self.supervisor.graph

    def task(self, start: str | None = None, goal: str | None = None) -> SMDPGraph:
        """The SMDP graph with the given start and goal (defaults: the map's task)."""
        graph = self.graph
        s = self._state("start", start) if start else graph.start
        g = self._state("goal", goal) if goal else graph.goal
        return graph.with_task(s, g)

    def _state(self, field: str, name: str) -> int:
        """The state of ``name``: a via point's name, or ``X,Y`` in metres for the via point
        nearest to that spot along the free space (its geodesic Voronoi region); a
        ``ValueError`` naming the map, field and choices otherwise."""
        if name in self.graph.names:
            return self.graph.index(name)
        xy = _parse_xy(name)
        if xy is None:
            raise ValueError(f"{self.grid.source}: {field}: no via point named {name!r} "
                             f"(via points: {', '.join(self.graph.names)}; or give X,Y in "
                             f"metres)")
        return self.graph.index(self._nearest_via(field, *xy))

    def _nearest_via(self, field: str, x: float, y: float) -> str:
        grid = self.grid
        row, col = grid.world_to_cell(x, y)
        where = f"{field}: {x:g},{y:g}"
        if not grid.in_bounds(row, col):
            raise ValueError(f"{grid.source}: {where} is outside the map")
        label = int(voronoi_of(grid).labels[row, col])
        if label == 0:
            raise ValueError(f"{grid.source}: {where} is not free for a robot of radius "
                             f"{grid.radius:g} m, or no via point can be reached from there")
        return tuple(grid.via_points)[label - 1]

    def task_problem(self, start: str | None = None, goal: str | None = None) -> str | None:
        """Why the task cannot be done (docs/model.md §5.1), or ``None``: the goal cannot be
        reached from the start, naming what cuts it off and where the narrowest passage is."""
        graph = self.task(start, goal)
        s, g = graph.names[graph.start], graph.names[graph.goal]
        if s == g:
            return None
        reason = task_reason(self.grid, s, g)
        if reason is None and not self.supervisor.check_subgoal(s, g).accepted:
            reason = (
                f"the goal {g} cannot be reached from the start {s}: no safe route of "
                f"controllers leads there"
            )
        return reason


def _parse_xy(text: str) -> tuple[float, float] | None:
    """``"X,Y"`` (metres) as two finite numbers, else ``None``."""
    parts = text.split(",")
    try:
        x, y = (float(p) for p in parts) if len(parts) == 2 else (math.nan, math.nan)
    except ValueError:
        return None
    return (x, y) if math.isfinite(x) and math.isfinite(y) else None


def make_world(
    source: str | Path | GridMap,
    robot: str | Robot = "wheeled",
    domain: DomainSettings | None = None,
    *,
    cache: bool = True,
    radius: float | None = None,
    big: bool = False,
    progress: Callable[[str], None] | None = None,
) -> World:
    """Load a map (built-in name, file or :class:`GridMap`) and build its supervisor.

    The footprint is the map's ``robot.radius`` for every command, ``radius`` overrides it,
    and the robot kind's radius is only the default of a map without one
    (:func:`~varauto.control.robots.fit_robot`). A map whose solve would exceed the memory
    budget is refused before any work (:class:`~varauto.maps.budget.MapTooBig`; an image
    map from its header, before it is decoded: a ``MapError``) unless ``big``.
    ``progress`` is told each step of the build (fields, paths, motions), one line each.
    """
    grid = source if isinstance(source, GridMap) else load_map(source, big=big)
    bot = robot_named(robot) if isinstance(robot, str) else robot
    grid, bot = fit_robot(grid, bot, radius)
    check_budget(grid, go_ahead=big)
    return World(Supervisor(grid, bot, domain, cache=cache, progress=progress))
