"""User commands at the levels of docs/model.md §3, as named values the logs and the UI can show."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ActionCommand:
    """"From here, run the controller to via point ``target``" (docs/model.md §3)."""

    target: str
    """Name of the via point the controller drives to, e.g. ``via-003``."""

    @property
    def name(self) -> str:
        return f"go to {self.target}"

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class SubgoalCommand:
    """"Go via ``target``": follow the shortest safe route there, then resume (docs/model.md §3)."""

    target: str
    """Name of the via point to pass through, e.g. ``via-007``."""

    @property
    def name(self) -> str:
        return f"go via {self.target}"

    def __str__(self) -> str:
        return self.name


Command = ActionCommand | SubgoalCommand
"""A discrete user command (the joystick stream is added by the live session)."""
