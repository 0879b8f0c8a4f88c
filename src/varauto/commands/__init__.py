"""commands layer: user commands, simulated users and episodes over the SMDP graph."""

from varauto.commands.episodes import (
    REASONS,
    CheckResult,
    CommandRecord,
    EpisodeLog,
    TrainLog,
    check_command,
    run_episode,
    train,
)
from varauto.commands.types import ActionCommand, Command, SubgoalCommand
from varauto.commands.users import KINDS, Decision, User, parse_user, parse_users

__all__ = [
    "KINDS",
    "REASONS",
    "ActionCommand",
    "CheckResult",
    "Command",
    "CommandRecord",
    "Decision",
    "EpisodeLog",
    "SubgoalCommand",
    "TrainLog",
    "User",
    "check_command",
    "parse_user",
    "parse_users",
    "run_episode",
    "train",
]
