"""Autonomy levels and the live session's settings (docs/model.md §3)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Autonomy(StrEnum):
    """Who decides at a via point."""

    AUTONOMOUS = "autonomous"
    """The robot decides everything; user commands are refused (it still learns)."""
    SHARED = "shared"
    """User commands are taken whenever they are given; otherwise the robot decides."""
    SUPERVISED = "supervised"
    """At each via point the robot waits for a command, then decides itself after a timeout."""


@dataclass(frozen=True)
class SessionSettings:
    """How a live robot session runs."""

    autonomy: Autonomy = Autonomy.SHARED
    """The starting autonomy level."""
    decision_timeout_s: float = 3.0
    """Supervised level: simulated seconds the robot waits at a via point for a command."""
    deadman_s: float = 0.4
    """Joystick: the stream ends this many wall-clock seconds after its last sample."""
    capture_radius_m: float = 0.35
    """A steered robot this close to a via point has arrived there."""
    trail_points: int = 400
    """How many past positions the trail keeps."""
    event_log: int = 200
    """How many events the session keeps for its viewers."""

    def __post_init__(self) -> None:
        for name in ("decision_timeout_s", "deadman_s", "capture_radius_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SessionSettings.{name} must be > 0, got {getattr(self, name)}")
