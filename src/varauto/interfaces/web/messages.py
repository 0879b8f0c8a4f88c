"""The web app's message schemas: what a browser (or a higher-level agent) may send.

Untrusted input enters here, so it is validated with pydantic: a WebSocket message is one
of the models of :data:`ClientMessage`, told apart by its ``"type"`` (a discriminated union).
Anything else gets an ``{"type": "error", ...}`` reply (:func:`error_reply`); the simulation
never sees it. The protocol is documented in ``docs/web.md``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
)

from varauto.commands.autonomy import Autonomy
from varauto.commands.session import MAX_SPEED
from varauto.interfaces.web.retention import KEEP_RECORDS, KEEP_ZONE_TOGGLES
from varauto.maps.errors import validation_reason

MAX_TRAIN_EPISODES = 100_000
"""Most episodes one ``train`` message may ask for."""


class _Message(BaseModel):
    """Strict: no unknown fields, no inf or nan, no coercion (``"1"`` is not a number,
    ``"yes"`` not a boolean)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class Subgoal(_Message):
    """Go via a via point: the supervisor plans the route (docs/model.md §3)."""

    type: Literal["subgoal"]
    via: str = Field(min_length=1, max_length=200)


class Action(_Message):
    """From the current via point, run the controller to ``via``."""

    type: Literal["action"]
    via: str = Field(min_length=1, max_length=200)


class Joystick(_Message):
    """One joystick sample: direction in the map frame (x right, y up), length = speed."""

    type: Literal["joystick"]
    dx: float = Field(ge=-1.0, le=1.0)
    dy: float = Field(ge=-1.0, le=1.0)


class SetAutonomy(_Message):
    """Who decides at the via points."""

    type: Literal["autonomy"]
    level: Autonomy


class SetZone(_Message):
    """Switch a forbidden zone on or off."""

    type: Literal["zone"]
    name: str = Field(min_length=1, max_length=200)
    active: bool


class Pause(_Message):
    """Stop or restart the simulated clock (``paused`` omitted: toggle)."""

    type: Literal["pause"]
    paused: bool | None = None


class Step(_Message):
    """Run to the next via point at once."""

    type: Literal["step"]


class Reset(_Message):
    """Robot back to the start; with ``learning`` also forget what was learned."""

    type: Literal["reset"]
    learning: bool = False


class Speed(_Message):
    """Simulated seconds per wall-clock second."""

    type: Literal["speed"]
    speed: float = Field(gt=0.0, le=MAX_SPEED)


class Train(_Message):
    """Learn this many episodes fast, in the background, over the SMDP graph."""

    type: Literal["train"]
    episodes: int = Field(ge=1, le=MAX_TRAIN_EPISODES)


class Choose(_Message):
    """Watch (and command) the session of another map and/or robot."""

    type: Literal["choose"]
    map: str | None = Field(default=None, min_length=1, max_length=200)
    robot: Literal["wheeled", "legged"] | None = None


class FieldRequest(_Message):
    """Overlay the harmonic field of the controller to ``via`` (``None``: no overlay)."""

    type: Literal["field"]
    via: str | None = Field(default=None, max_length=200)


class Task(_Message):
    """Make ``goal`` the task's goal (what the REST API's ``POST /api/task`` does)."""

    type: Literal["task"]
    goal: str = Field(min_length=1, max_length=200)


ClientMessage = Annotated[
    Subgoal | Action | Joystick | SetAutonomy | SetZone | Pause | Step | Reset | Speed | Train
    | Choose | FieldRequest | Task,
    Field(discriminator="type"),
]
"""Every message a browser may send over the WebSocket."""

_ADAPTER: TypeAdapter[Any] = TypeAdapter(ClientMessage)
MESSAGE_TYPES = (
    "subgoal", "action", "joystick", "autonomy", "zone", "pause", "step", "reset", "speed",
    "train", "choose", "field", "task",
)


class InvalidMessage(ValueError):
    """A message that is not valid JSON or fits none of the schemas."""

    def __init__(self, detail: str) -> None:
        super().__init__(detail)
        self.detail = detail


def parse_message(text: str | bytes) -> Any:
    """The validated message, or :class:`InvalidMessage` saying what is wrong with it."""
    try:
        return _ADAPTER.validate_json(text)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "message"
        if first["type"] == "union_tag_invalid" or first["type"] == "union_tag_not_found":
            known = ", ".join(MESSAGE_TYPES)
            raise InvalidMessage(f"field 'type': must be one of {known}") from None
        raise InvalidMessage(f"field {where!r}: {validation_reason(first)}") from None


def error_text(err: Exception) -> str:
    """An error's message as a person reads it (a ``KeyError``'s without the quotes repr adds)."""
    if isinstance(err, KeyError) and err.args:
        return str(err.args[0])
    return str(err)


def error_reply(detail: str, error: str = "invalid-message") -> dict[str, Any]:
    """The reply to a message that was not executed."""
    return {"type": "error", "error": error, "detail": detail}


# ------------------------------------------------------------------ REST bodies
class TaskBody(_Message):
    """``POST /api/task``: the goal a home agent hands the robot."""

    goal: str = Field(min_length=1, max_length=200, examples=["room-se"])


class CommandBody(_Message):
    """``POST /api/command``: a subgoal or action command from a higher-level agent."""

    type: Literal["subgoal", "action"]
    via: str = Field(min_length=1, max_length=200, examples=["cubicle"])


MAX_REPLAY_RECORDS = KEEP_RECORDS
"""Most journal records one replay may apply (docs/web.md, "Limits"): what the default
retention keeps, so that every export of a default server replays."""
MAX_REPLAY_ZONE_TOGGLES = KEEP_ZONE_TOGGLES
"""Most zone toggles one replay may apply (each rebuilds the supervisor's fields): what the
retention keeps."""
MAX_REPLAY_TRANSITIONS = 2_000_000
"""Most transitions one replay may learn again (about 10 s of one core): more than the
default retention keeps (4 MiB of journal, at least 3 bytes a transition)."""
MAX_SEED = 2**63 - 1


class _Loose(BaseModel):
    """A part of an export: known fields checked, others (newer versions') kept."""

    model_config = ConfigDict(extra="allow", allow_inf_nan=False)


class ExportedSettings(_Loose):
    """What a fresh copy of the session is built with (``hub.new_session``)."""

    seed: int = Field(0, ge=0, le=MAX_SEED)
    learn: dict[str, Any] = Field(default_factory=dict)
    session: dict[str, Any] = Field(default_factory=dict)


class ExportedSession(_Loose):
    """The ``session`` part of an export: what a fresh copy is built from."""

    id: str = Field(max_length=400)
    map: str = Field(max_length=400)
    robot: Literal["wheeled", "legged"]
    settings: ExportedSettings = Field(default_factory=ExportedSettings)


class JournalRecord(_Loose):
    """One journal record (``varauto.commands.persistence``); its kind says the rest."""

    kind: str = Field(max_length=40)


class SnapshotAgent(_Loose):
    """One goal's learner in a snapshot (the agent-file format, docs/learning.md)."""

    episodes: int = Field(ge=0)
    q: list[list[float]]
    bias: list[list[float]]
    counts: list[list[int]]


class SnapshotPatterns(_Loose):
    values: list[dict[str, Any]] | None = None


class ExportedSnapshot(_Loose):
    """The parts of a session snapshot a replay compares with."""

    agents: dict[str, SnapshotAgent]
    patterns: SnapshotPatterns | None = None


class ExportedBase(_Loose):
    """Where a compacted journal starts: the snapshot after its first ``records`` records."""

    records: int = Field(ge=0)
    snapshot: dict[str, Any]


class ExportBody(_Loose):
    """``POST /api/sessions/replay``: a document from ``GET /api/sessions/{id}/export``."""

    format: Literal["varauto-session-export"]
    version: Literal[1]
    session: ExportedSession
    records: list[JournalRecord] = Field(max_length=MAX_REPLAY_RECORDS)
    events: list[dict[str, Any]] = Field(default_factory=list)
    snapshot: ExportedSnapshot | None = None
    base: ExportedBase | None = None

    def work_problem(self) -> str | None:
        """Why replaying this document is more work than one request may do, in plain
        words (which field, what limit), or ``None``. Counted before any work starts."""
        zones = sum(1 for r in self.records if r.kind == "zone")
        if zones > MAX_REPLAY_ZONE_TOGGLES:
            return (f"field 'records': {zones} zone toggles; a replay applies at most "
                    f"{MAX_REPLAY_ZONE_TOGGLES} (each rebuilds the supervisor's fields, "
                    "seconds on a big map)")
        transitions = sum(_transitions(r) for r in self.records)
        if transitions > MAX_REPLAY_TRANSITIONS:
            return (f"field 'records': {transitions:,} transitions to learn again; a replay "
                    f"learns at most {MAX_REPLAY_TRANSITIONS:,}")
        return None


def _transitions(rec: JournalRecord) -> int:
    """The transitions a journal record has a replay learn (a training job's: one fewer
    than the via points each of its episodes visited)."""
    if rec.kind == "transition":
        return 1
    extra = rec.model_extra or {}
    states, lengths = extra.get("states"), extra.get("lengths")
    if rec.kind == "train" and isinstance(states, list) and isinstance(lengths, list):
        return max(0, len(states) - len(lengths))
    return 0
