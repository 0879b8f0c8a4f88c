"""A navigation world: a map, a robot and its supervisor, built from names or objects.

This is where the CLI, the Gymnasium environment, the experiments and the web app get their
SMDP from, so that they all drive the same core.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from varauto.control.domains import DomainSettings
from varauto.control.robots import Robot, robot_named
from varauto.maps import load_map
from varauto.maps.grid import GridMap
from varauto.supervisor.deds import BuildProgress, Supervisor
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
        s = graph.index(start) if start else graph.start
        g = graph.index(goal) if goal else graph.goal
        return graph.with_task(s, g)


def make_world(
    source: str | Path | GridMap,
    robot: str | Robot = "wheeled",
    domain: DomainSettings | None = None,
    *,
    cache: bool = True,
    progress: BuildProgress | None = None,
) -> World:
    """Load a map (built-in name, file or :class:`GridMap`) and build its supervisor.

    ``progress(done, total, text)``, if given, is told how far the build is.
    """
    grid = source if isinstance(source, GridMap) else load_map(source)
    bot = robot_named(robot) if isinstance(robot, str) else robot
    return World(Supervisor(grid, bot, domain, cache=cache, progress=progress))
