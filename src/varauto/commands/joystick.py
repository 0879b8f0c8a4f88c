"""The joystick: a stream of velocity commands, filtered by the supervisor (docs/model.md §3)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from varauto.control.robots import Pose, Robot, Velocity, step, wrap_angle
from varauto.supervisor.deds import Supervisor
from varauto.supervisor.verdicts import Verdict

STOP_NOTICE_S = 3.0
"""A joystick stop like the last one logged is logged again only after this many seconds."""
STOP_NOTICE_M = 0.3
"""... or once the robot stands this many metres from where that one was logged."""


@dataclass(frozen=True)
class JoystickCommand:
    """One sample of the stream: a direction in the map frame and how far the stick is pushed.

    ``(dx, dy)`` is the stick: x to the right of the map, y up; its length (clipped to 1)
    scales the speed. ``(0, 0)`` holds the robot still while keeping the stream alive.
    """

    dx: float
    dy: float

    @property
    def name(self) -> str:
        return f"joystick ({self.dx:+.2f}, {self.dy:+.2f})"

    @property
    def magnitude(self) -> float:
        return min(1.0, math.hypot(self.dx, self.dy))


def joystick_velocity(robot: Robot, pose: Pose, cmd: JoystickCommand) -> Velocity:
    """Turn towards the stick's direction and drive at a speed scaled by how far it is pushed.

    The robot turns on the spot while the heading error exceeds 90 degrees, so it never
    backs into what it cannot see.
    """
    if cmd.magnitude < 1e-6:
        return Velocity(0.0, 0.0)
    error = wrap_angle(math.atan2(cmd.dy, cmd.dx) - pose.theta)
    v = robot.max_speed * cmd.magnitude * max(0.0, math.cos(error))
    return Velocity(v, robot.turn_rate * max(-1.0, min(1.0, 2.0 * error)))


def steer(robot: Robot, pose: Pose, cmd: JoystickCommand, dt: float) -> Pose:
    """The pose after ``dt`` seconds of the stick held at ``cmd`` (not yet checked for safety)."""
    return step(robot, pose, joystick_velocity(robot, pose, cmd), dt)


@dataclass(frozen=True)
class SafeStep:
    """What the supervisor let a joystick step do."""

    pose: Pose
    """Where the robot stands after the step."""
    outcome: str
    """``moved`` (as steered), ``slid`` (along one map axis only: the steered step would
    have entered an obstacle's margin or a zone) or ``stopped`` (turned on the spot only)."""
    verdict: Verdict
    """The supervisor's verdict on the steered step."""


def safe_step(supervisor: Supervisor, pose: Pose, new: Pose) -> SafeStep:
    """The joystick step ``pose -> new`` as far as the supervisor allows (docs/model.md §3).

    The steered segment is checked first. When it is refused, the robot slides: the step's
    x-only and y-only parts are checked, and the longer safe one is executed. When neither
    is safe the robot only turns. Every executed segment has passed ``check_motion``.
    """
    here = np.array([pose.x, pose.y])
    verdict = supervisor.check_motion(np.array([here, [new.x, new.y]]))
    if verdict.accepted:
        return SafeStep(new, "moved", verdict)
    parts = sorted(((abs(new.x - pose.x), (new.x, pose.y)), (abs(new.y - pose.y), (pose.x, new.y))),
                   reverse=True)
    for size, (x, y) in parts:
        if size > 1e-9 and supervisor.check_motion(np.array([here, [x, y]])).accepted:
            return SafeStep(Pose(x, y, new.theta), "slid", verdict)
    return SafeStep(Pose(pose.x, pose.y, new.theta), "stopped", verdict)


@dataclass(frozen=True)
class StopNotice:
    """The last "joystick stopped" line of the log: when, where and why.

    A robot pushed against a wall creeps in by ever smaller steps, each one accepted and the
    next refused; one line per refusal would flood the log (3 a second), so a stop that
    :meth:`repeats` this one gets none.
    """

    t: float
    x: float
    y: float
    reason: str | None

    def repeats(self, t: float, pose: Pose, reason: str | None) -> bool:
        """Is a stop at time ``t`` and ``pose`` for ``reason`` this one again?"""
        return (reason == self.reason and t - self.t < STOP_NOTICE_S
                and math.hypot(pose.x - self.x, pose.y - self.y) < STOP_NOTICE_M)
