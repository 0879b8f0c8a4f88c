"""Forbidden zones switched at run time: which switches the session refuses, and why.

docs/model.md §5.2. Switching a zone on may never make the task impossible or leave the
robot where it cannot move, so the session refuses (with the reason) a zone that, on the
map as it would be (the zone inflated by the footprint like an obstacle):

1. covers the start or the goal: the robot's body there would overlap the zone;
2. cuts the goal off from the start: no safe route of controllers would lead there;
3. would trap the robot: its body overlaps the zone where it stands, or, from where it is
   (at a via point, on its way to one, or being steered), no safe motion leads on to
   the goal.

Then every episode end and every reset (the robot goes back to the start) stays outside
every active zone, and every episode can still end. Switching a zone off only frees
cells, so it is never refused. Pure functions of the session's state; the session applies
the switch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from varauto.commands.planning import NoResume, resume_motion
from varauto.control.robots import Pose
from varauto.maps.reach import unreachable_reason
from varauto.smdp.world import World
from varauto.supervisor.deds import Supervisor


class ZoneRefused(ValueError):
    """Switching the zone on was refused; the message says why."""


@dataclass(frozen=True)
class RobotState:
    """Where the robot is when a zone is switched, as the checks need it."""

    pose: Pose
    at: str | None
    """The via point the robot stands at, or ``None`` between via points."""
    heading_to: str | None = None
    """The via point of the motion under way, if its rest stays safe on the new map."""
    source: str | None = None
    """The via point the robot last left (for a motion that resumes from between)."""


def robot_state(session, after: Supervisor) -> RobotState:  # noqa: ANN001 - a RobotSession
    """The robot's state in a :class:`~varauto.commands.session.RobotSession`, for the checks
    on the map of ``after``: a motion under way counts only if its rest stays safe there."""
    heading_to = None
    leg = session.leg
    if leg is not None:
        poses = leg.motion.trajectory.poses
        k = min(len(poses) - 1, int(leg.t / max(leg.motion.tau, 1e-9) * (len(poses) - 1)))
        rest = np.vstack([[session.pose.x, session.pose.y], poses[k:, :2]])
        if after.check_motion(rest).accepted:
            heading_to = leg.motion.target
    return RobotState(session.pose, session.at, heading_to, session.last_via)


def switch_problem(
    after: Supervisor, name: str, start: str, goal: str, robot: RobotState
) -> str | None:
    """Why switching zone ``name`` on (``after``: the supervisor of the switched map) must be
    refused for the task ``start -> goal`` and the robot's state, or ``None`` if it is fine."""
    grid = after.grid
    for via, role in ((start, "start"), (goal, "goal")):
        if name in grid.zones_blocking(*grid.via_points[via].cell):
            return f"zone {name!r} would cover the {role} {via} (the robot's body would overlap it)"
    if not after.check_subgoal(start, goal).accepted:
        cut = unreachable_reason(grid, grid.via_points[start].cell, grid.via_points[goal].cell)
        return f"zone {name!r} would cut the goal {goal} off from the start {start}" + (
            f": {cut}" if cut else ": no safe route of controllers would lead there"
        )
    return _trap_problem(after, name, goal, robot)


def _trap_problem(after: Supervisor, name: str, goal: str, robot: RobotState) -> str | None:
    grid = after.grid
    xy = np.array([[robot.pose.x, robot.pose.y]])
    if bool(grid.zone_overlap(xy)[0]):
        return (
            f"the robot is inside zone {name!r} or too close to it: its body would overlap "
            "the zone and it could not leave; move it out before switching the zone on"
        )
    here = robot.at or robot.heading_to
    if here is None:
        plan = resume_motion(World(after), robot.pose, robot.source)
        if isinstance(plan, NoResume):
            return f"zone {name!r} would trap the robot: no safe motion leads back to a via point"
        here = plan.target
    if here != goal and not after.check_subgoal(here, goal).accepted:
        return (
            f"zone {name!r} would trap the robot at {here}: no safe route leads from there "
            f"to the goal {goal}"
        )
    return None
