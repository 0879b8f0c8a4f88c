"""Pure planning for the live session: where a steered robot has arrived, and how a robot
standing between via points gets back to one (docs/model.md §3, joystick commands).

Functions of the world and a pose that change nothing; :class:`~varauto.commands.session.
RobotSession` applies what they return.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from varauto.control.follow import follow_path
from varauto.control.paths import descend
from varauto.control.patterns import Pattern
from varauto.control.robots import Pose
from varauto.maps import GridMap
from varauto.smdp.world import World
from varauto.supervisor.deds import Motion
from varauto.supervisor.verdicts import Reason


def captured_via(
    grid: GridMap, names: Iterable[str], pose: Pose, source: str | None, radius: float
) -> str | None:
    """The first via point other than ``source`` within ``radius`` metres of ``pose``, if any.

    A steered robot that comes this close to a via point has arrived there.
    """
    for name in names:
        if name == source:
            continue
        x, y = grid.via_xy(name)
        if np.hypot(pose.x - x, pose.y - y) <= radius:
            return name
    return None


@dataclass(frozen=True)
class NoResume:
    """Why no safe motion leads from a pose back to a via point."""

    target: str | None
    """The via point tried (its field is strongest here), or ``None`` if no field reaches."""
    reason: Reason


def resume_motion(world: World, pose: Pose, source: str | None) -> Motion | NoResume:
    """The motion to the via point whose controller field is strongest at ``pose``.

    It descends that field from the pose, is followed by the robot, and is checked by the
    supervisor like any other motion.

    Args:
        world: The map, robot and supervisor.
        pose: Where the robot stands (between via points).
        source: The via point the robot last left; the motion's source (the target if none).

    Returns:
        The motion, or why there is none (:class:`NoResume`).
    """
    grid, sup = world.grid, world.supervisor
    row, col = grid.world_to_cell(pose.x, pose.y)
    inside = grid.in_bounds(row, col)
    candidates = [(float(f[row, col]), n) for n, f in sup.fields.items() if inside]
    value, target = max(candidates, default=(0.0, None))
    if target is None or value <= 0.0:
        return NoResume(None, Reason.UNREACHABLE)
    path = descend(grid, sup.fields[target], (pose.x, pose.y), grid.via_points[target].cell)
    traj = follow_path(world.robot, grid, path, theta0=pose.theta)
    check = sup.check_motion(traj.poses[:, :2])
    if not (path.reached and traj.reached) or not check.accepted:
        return NoResume(target, check.reason or Reason.UNREACHABLE)
    return Motion(source or target, target, Pattern.HARMONIC, path, traj)
