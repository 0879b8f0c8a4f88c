"""Following a path in continuous time: pursuit for the wheeled robot, turn-and-walk for the legged.

The simulation advances in fixed ticks of ``dt`` seconds; within a tick the robot may finish
a turn and start the next motion, so durations carry no rounding to whole ticks. Each
motion is a straight segment or a turn on the spot (:func:`~varauto.control.robots.step`)
and every segment is checked against ``grid.blocked`` before it is executed: a motion that
would touch a blocked cell is not executed, the robot stops and the trajectory is marked
``collided``.

Safety of the pursuit (wheeled robot): the steering target is always a vertex of the path
whose straight segment from the robot is free. A pursuit arc is accepted only if it keeps
that property; otherwise the robot turns on the spot towards the target and drives along
the free segment. On a free path (e.g. a descent path) the robot therefore never collides.
The walking robot always turns on the spot and walks the path's segments exactly, paying
``turn_cost_s_per_rad`` per radian of turning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from varauto.control.geometry import segment_free
from varauto.control.paths import Path
from varauto.control.robots import Pose, Robot, Velocity, WheeledRobot, step, wrap_angle
from varauto.maps.grid import GridMap

AT_POINT_M = 1e-3
"""Distance below which the robot is at a path vertex (it then steps onto it exactly: pure
pursuit converges on its target only asymptotically, and a turn on the spot to close the
last millimetre would cost seconds)."""
ALIGNED_RAD = 1e-9
"""Heading error below which the robot drives straight."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """The simulated motion of a robot along a path."""

    poses: np.ndarray
    """``(N, 3)`` poses ``(x, y, theta)``, one per tick of ``dt`` plus the first and last."""
    duration_s: float
    """Time from the first to the last pose, seconds."""
    min_clearance_m: float
    """Smallest exact clearance (``GridMap.clearance``) over the poses."""
    reached: bool
    """Whether the robot arrived at the path's last point."""
    collided: bool = False
    """Whether a motion would have touched a blocked cell (the robot then stopped)."""


class _Tracker:
    """The mutable state of one :func:`follow_path` run."""

    def __init__(self, robot: Robot, grid: GridMap, points: np.ndarray, pose: Pose) -> None:
        self.robot, self.grid, self.points, self.pose = robot, grid, points, pose
        self.k = 1
        self.collided = False
        self.pursuit = isinstance(robot, WheeledRobot)
        if self.pursuit:
            self._look_ahead()

    @property
    def done(self) -> bool:
        return self.collided or self.k >= len(self.points)

    def _target(self) -> tuple[float, float]:
        return (float(self.points[self.k, 0]), float(self.points[self.k, 1]))

    def _free(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        return segment_free(self.grid, a, b)

    def tick(self, dt: float) -> float:
        """Run for up to ``dt`` seconds; returns the time used."""
        remaining = dt
        while remaining > 0.0 and not self.done:
            remaining -= self._motion(remaining)
        return dt - remaining

    def _motion(self, budget: float) -> float:
        here = (self.pose.x, self.pose.y)
        tx, ty = self._target()
        dist = math.hypot(tx - here[0], ty - here[1])
        if dist <= AT_POINT_M:
            if not self._free(here, (tx, ty)):
                self.collided = True
                return budget
            self.pose = Pose(tx, ty, self.pose.theta)
            self.k += 1
            if self.pursuit:
                self._look_ahead()
            return 0.0
        error = wrap_angle(math.atan2(ty - here[1], tx - here[0]) - self.pose.theta)
        if self.pursuit and self._pursue(error, dist, budget):
            return budget
        if abs(error) > ALIGNED_RAD:
            return self._turn(error, budget)
        return self._drive(dist, budget)

    def _look_ahead(self) -> None:
        robot = cast(WheeledRobot, self.robot)  # only the pursuit (wheeled) looks ahead
        here = (self.pose.x, self.pose.y)
        while self.k + 1 < len(self.points):
            nxt = (float(self.points[self.k + 1, 0]), float(self.points[self.k + 1, 1]))
            too_far = math.hypot(nxt[0] - here[0], nxt[1] - here[1]) > robot.lookahead_m
            if too_far or not self._free(here, nxt):
                return
            self.k += 1

    def _pursue(self, error: float, dist: float, budget: float) -> bool:
        """A pure-pursuit arc for the whole budget, if it keeps the target's segment free."""
        robot = cast(WheeledRobot, self.robot)  # called only when self.pursuit
        if abs(error) > robot.turn_in_place_rad or dist <= robot.max_speed * budget:
            return False
        v = robot.max_speed
        new = step(robot, self.pose, Velocity(v, 2.0 * v * math.sin(error) / dist), budget)
        here, there = (self.pose.x, self.pose.y), (new.x, new.y)
        if not (self._free(here, there) and self._free(there, self._target())):
            return False
        self.pose = new
        self._look_ahead()
        return True

    def _turn(self, error: float, budget: float) -> float:
        rate = self.robot.turn_rate
        needed = abs(error) / rate
        if needed <= budget:
            self.pose = Pose(self.pose.x, self.pose.y, wrap_angle(self.pose.theta + error))
            return needed
        self.pose = step(self.robot, self.pose, Velocity(0.0, math.copysign(rate, error)), budget)
        return budget

    def _drive(self, dist: float, budget: float) -> float:
        speed = self.robot.max_speed
        used = min(budget, dist / speed)
        new = step(self.robot, self.pose, Velocity(speed, 0.0), used)
        if used == dist / speed:
            new = Pose(*self._target(), new.theta)
        if not self._free((self.pose.x, self.pose.y), (new.x, new.y)):
            self.collided = True
            return budget
        self.pose = new
        return used


def _initial_heading(points: np.ndarray) -> float:
    for a, b in zip(points[:-1], points[1:], strict=True):
        if np.any(b != a):
            return math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))
    return 0.0


def follow_path(
    robot: Robot,
    grid: GridMap,
    path: Path,
    dt: float = 0.05,
    *,
    theta0: float | None = None,
    max_time_s: float | None = None,
) -> Trajectory:
    """Simulate ``robot`` following ``path`` from its first point (heading ``theta0``,
    default along the first segment) until it reaches the last point, collides, or runs
    out of ``max_time_s`` (default: three times a generous estimate)."""
    points = np.asarray(path.points, dtype=float).reshape(-1, 2)
    heading = _initial_heading(points) if theta0 is None else wrap_angle(theta0)
    pose = Pose(float(points[0, 0]), float(points[0, 1]), heading)
    if max_time_s is None:
        max_time_s = 3.0 * (
            path.length_m / robot.max_speed + math.pi * len(points) / robot.turn_rate
        )
        max_time_s += 10.0
    tracker = _Tracker(robot, grid, points, pose)
    poses, elapsed = [pose], 0.0
    while not tracker.done and elapsed < max_time_s:
        elapsed += tracker.tick(dt)
        poses.append(tracker.pose)
    array = np.array([(p.x, p.y, p.theta) for p in poses])
    return Trajectory(
        poses=array,
        duration_s=elapsed,
        min_clearance_m=float(grid.clearance(array[:, :2]).min()),
        reached=tracker.k >= len(points) and not tracker.collided,
        collided=tracker.collided,
    )
