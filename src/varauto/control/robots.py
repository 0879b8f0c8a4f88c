"""Robot kinematics as pure functions: ``step(robot, pose, command, dt) -> pose``.

Both robots are unicycles (the Pioneer 2 of the paper is wheeled, Astro walks). One step
is first-order: the robot moves ``v * dt`` along its heading, then turns by ``w * dt``, so
the motion of a step is exactly the straight segment from the old to the new position and
the safety check of that segment (:func:`~varauto.control.geometry.segment_free`) is exact.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from varauto.maps.coarsen import refitted
from varauto.maps.grid import GridMap
from varauto.maps.topology import rederived


@dataclass(frozen=True)
class Pose:
    """Where the robot is: world metres and heading."""

    x: float
    """Metres, map frame."""
    y: float
    """Metres, map frame."""
    theta: float
    """Heading in radians, counter-clockwise from +x, in ``(-pi, pi]``."""


@dataclass(frozen=True)
class Velocity:
    """A velocity command."""

    v: float
    """Linear speed along the heading, m/s."""
    w: float
    """Turn rate, rad/s (counter-clockwise positive)."""


@dataclass(frozen=True)
class WheeledRobot:
    """A differential-drive robot like the paper's Pioneer 2, tracked by pursuit."""

    radius: float = 0.25
    """Footprint radius in metres: only the default for a map without ``robot.radius``
    (:func:`fit_robot`)."""
    max_speed: float = 0.5
    """Largest linear speed, m/s."""
    max_turn_rate: float = 1.5
    """Largest turn rate, rad/s."""
    lookahead_m: float = 0.5
    """Pursuit look-ahead: how far along the path the steering target may be."""
    turn_in_place_rad: float = 0.6
    """Heading errors beyond this are corrected by turning on the spot."""

    @property
    def turn_rate(self) -> float:
        return self.max_turn_rate

    @property
    def speed(self) -> float:
        return self.max_speed


@dataclass(frozen=True)
class LeggedRobot:
    """A walking robot like the paper's Astro: walks straight, turns on the spot."""

    radius: float = 0.2
    """Footprint radius in metres: only the default for a map without ``robot.radius``
    (:func:`fit_robot`)."""
    speed: float = 0.3
    """Walking speed, m/s."""
    turn_cost_s_per_rad: float = 0.5
    """Seconds to turn on the spot by one radian."""
    joystick_step_m: float = 0.25
    """Distance walked per joystick command (paper: "moves in the given direction for a
    fixed distance")."""

    @property
    def turn_rate(self) -> float:
        return 1.0 / self.turn_cost_s_per_rad

    @property
    def max_speed(self) -> float:
        return self.speed


Robot = WheeledRobot | LeggedRobot


def wrap_angle(angle: float) -> float:
    """The angle in ``(-pi, pi]``."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def saturate(robot: Robot, command: Velocity) -> Velocity:
    """The command clipped to the robot's speed and turn-rate limits."""
    v = min(max(command.v, -robot.max_speed), robot.max_speed)
    w = min(max(command.w, -robot.turn_rate), robot.turn_rate)
    return Velocity(v, w)


def step(robot: Robot, pose: Pose, command: Velocity, dt: float) -> Pose:
    """The pose after applying ``command`` (saturated) for ``dt`` seconds (first order)."""
    cmd = saturate(robot, command)
    return Pose(
        x=pose.x + cmd.v * math.cos(pose.theta) * dt,
        y=pose.y + cmd.v * math.sin(pose.theta) * dt,
        theta=wrap_angle(pose.theta + cmd.w * dt),
    )


def joystick_step(robot: LeggedRobot, pose: Pose, direction: float) -> Pose:
    """Astro's answer to one joystick command: face ``direction`` (world radians) and walk
    ``joystick_step_m``. The caller (the supervisor) checks the segment before executing."""
    return Pose(
        x=pose.x + robot.joystick_step_m * math.cos(direction),
        y=pose.y + robot.joystick_step_m * math.sin(direction),
        theta=wrap_angle(direction),
    )


def joystick_step_time(robot: LeggedRobot, pose: Pose, direction: float) -> float:
    """Seconds one joystick step takes: the turn on the spot plus the walk."""
    turn = abs(wrap_angle(direction - pose.theta))
    return turn * robot.turn_cost_s_per_rad + robot.joystick_step_m / robot.speed


def fit_robot(grid: GridMap, robot: Robot, radius: float | None = None) -> tuple[GridMap, Robot]:
    """The map and the robot with one footprint radius (docs/model.md §5.1).

    The radius is ``radius`` if given (a user's override, ``--radius``), else the map's
    ``robot.radius``, else the robot kind's own radius. The robot kind keeps its dynamics
    and movement patterns; only its radius is replaced.

    Raises:
        ValueError: for a negative or non-finite ``radius``.
    """
    if radius is not None and not (math.isfinite(radius) and radius >= 0.0):
        raise ValueError(f"--radius: must be >= 0 metres, got {radius}")
    if radius is None:
        radius = robot.radius if grid.robot_radius is None else grid.robot_radius
    radius = float(radius)
    fitted_grid = grid if grid.robot_radius == radius else replace(grid, robot_radius=radius)
    if fitted_grid.radius != grid.radius:
        # A coarsened grid is coarsened again for this footprint, and derived via points
        # placed anew: they fit the footprint they were derived for.
        fitted_grid = rederived(refitted(grid, radius))
    fitted_robot = robot if robot.radius == radius else replace(robot, radius=radius)
    return fitted_grid, fitted_robot


def for_robot(grid: GridMap, robot: Robot) -> GridMap:
    """The map with the footprint :func:`fit_robot` chooses for this robot."""
    return fit_robot(grid, robot)[0]


def robot_named(name: str) -> Robot:
    """The default robot of a kind: ``"wheeled"`` or ``"legged"`` (``ValueError`` otherwise)."""
    kinds: dict[str, Robot] = {"wheeled": WheeledRobot(), "legged": LeggedRobot()}
    if name not in kinds:
        raise ValueError(f"unknown robot {name!r}; choose one of {', '.join(kinds)}")
    return kinds[name]
