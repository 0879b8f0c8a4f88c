"""What the supervisor says about a command: accepted, or refused with a reason code."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum


class Reason(StrEnum):
    """Why the supervisor refused or overrode a command (docs/model.md §1, §5)."""

    UNKNOWN_VIA_POINT = "unknown-via-point"
    """The command names no via point of this map."""
    NOT_APPLICABLE = "not-applicable"
    """No admissible controller to that via point runs from the current via point."""
    UNREACHABLE = "unreachable"
    """No safe route of controllers leads there."""
    FORBIDDEN_ZONE = "forbidden-zone"
    """The target, or the motion, lies in an active forbidden zone."""
    COLLISION_IMMINENT = "collision-imminent"
    """The motion would bring the robot's footprint into an obstacle."""
    NOT_AT_VIA_POINT = "not-at-via-point"
    """Controllers start at via points; the robot is between them."""
    ALREADY_THERE = "already-there"
    """A subgoal at the via point the robot is at: nothing to do."""
    AUTONOMY_LEVEL = "autonomy-level"
    """The robot is at the autonomous level and takes no commands."""


@dataclass(frozen=True)
class Verdict:
    """The supervisor's answer to one command."""

    accepted: bool
    reason: Reason | None = None
    detail: str = ""
    """A sentence for people: what was wrong, naming the via point or zone."""
    route: tuple[str, ...] = ()
    """For an accepted subgoal: the planned via points, current one first."""
    cost: Mapping[str, object] | None = None
    """For an accepted subgoal, what its route is expected to cost and whether the learner
    keeps it (``commands.subgoals.SubgoalCost.to_dict``: ``route_s``, ``fastest_s``,
    ``extra_s``, ``factor``, ``budget_s``, ``kept``); ``None`` otherwise."""

    @classmethod
    def ok(cls, route: tuple[str, ...] = ()) -> Verdict:
        return cls(True, None, "", route)

    @classmethod
    def refuse(cls, reason: Reason, detail: str) -> Verdict:
        return cls(False, reason, detail)

    def to_dict(self) -> dict[str, object]:
        return {
            "accepted": self.accepted,
            "reason": self.reason.value if self.reason else None,
            "detail": self.detail,
            "route": list(self.route),
            "cost": None if self.cost is None else dict(self.cost),
        }
