"""Saving, resuming and replaying a live session.

A :class:`~varauto.commands.session.RobotSession` writes everything that changes what the
robot has learned to its *journal* (transitions, finished episodes, zone toggles, task
changes, resets, commands). :func:`replay` applies a journal to a fresh session and
reproduces its Q, bias and episode count exactly; :func:`snapshot` and :func:`restore` save
and resume the whole session, with the learners in the agent-file format of
:mod:`varauto.learning.agent_file`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from varauto.commands.autonomy import Autonomy
from varauto.commands.curve import Curve
from varauto.commands.session import Event, RobotSession
from varauto.commands.training import trained_records
from varauto.control.robots import Pose
from varauto.learning.agent_file import agent_from_dict, agent_to_dict, patterns_from_dict
from varauto.learning.patterns import PatternLearner
from varauto.learning.qlearning import QLearner
from varauto.learning.timing import timed_update

if TYPE_CHECKING:
    from varauto.supervisor.deds import Supervisor

SNAPSHOT_FORMAT = "varauto-session"
SNAPSHOT_VERSION = 1
SOURCE = "session snapshot"
"""How errors in a snapshot's agent documents name where they come from."""
SNAPSHOT_COMMANDS = 100
"""Most recent commands of each learner's command log a snapshot keeps. The log only
informs (no update reads it), and whole it would grow every snapshot with use."""


def snapshot(session: RobotSession) -> dict[str, Any]:
    """The whole session as JSON-able data (the event log is kept separately).

    Its size is set by the map (via points, goals learned), not by how long the session
    ran: the learning curve is thinned (:class:`Curve`) and each learner's command log cut
    to its last :data:`SNAPSHOT_COMMANDS` commands.
    """
    s = session
    return {
        "format": SNAPSHOT_FORMAT,
        "version": SNAPSHOT_VERSION,
        "time": s.time,
        "at": s.last_via,
        "autonomy": s.autonomy.value,
        "speed": s.speed,
        "paused": s.paused,
        "goal": s.goal,
        "zones": {z.name: z.active for z in s.world.grid.zones},
        "curve": s.episode_durations.to_dict(),
        "event_seq": s.event_seq,
        "agents": {goal: _agent(lrn) for goal, lrn in s.learners.items()},
        "patterns": None if s.patterns is None
        else agent_to_dict(s.learner, s.patterns)["patterns"],
    }


def _agent(learner: QLearner) -> dict[str, Any]:
    """A learner in the agent-file format with only its last commands (a shallow copy
    carries them, so that a long log is not turned into JSON-able data whole)."""
    recent = copy.copy(learner)
    recent.command_log = learner.command_log[-SNAPSHOT_COMMANDS:]
    return agent_to_dict(recent)


def restore(
    session: RobotSession, snap: Mapping[str, Any], events: Iterable[Mapping[str, Any]] = ()
) -> None:
    """Resume from :func:`snapshot`: same zones, learners, log; the robot at its last via point.

    Raises:
        ValueError: if ``snap`` is not a session snapshot of this map.
    """
    if snap.get("format") != SNAPSHOT_FORMAT or snap.get("version") != SNAPSHOT_VERSION:
        raise ValueError("not a varauto session snapshot (format/version)")
    _restore_zones(session, dict(snap.get("zones", {})))
    _restore_learners(session, snap)
    session.autonomy = Autonomy(snap.get("autonomy", session.autonomy.value))
    session.speed = float(snap.get("speed", 1.0))
    session.paused = bool(snap.get("paused", False))
    session.time = float(snap.get("time", 0.0))
    session.episode_durations = Curve.from_snapshot(snap)
    _restore_events(session, events, int(snap.get("event_seq", 0)))
    session.to_start()
    at = snap.get("at")
    if isinstance(at, str) and at in session.world.supervisor.usable:
        session.at = at
        x, y = session.world.grid.via_xy(at)
        session.pose = Pose(x, y, 0.0)
    session.note("control", f"session resumed at {session.at}")


def _restore_zones(session: RobotSession, zones: Mapping[str, Any]) -> None:
    for name, active in zones.items():
        zone = next((z for z in session.world.grid.zones if z.name == name), None)
        if zone is not None and zone.active != bool(active):
            session.world.supervisor.set_zone(name, bool(active))


def _restore_learners(session: RobotSession, snap: Mapping[str, Any]) -> None:
    """Every goal's learner (Q kept where still admissible) and the pattern learner."""
    graph, agents, goal = session.world.graph, dict(snap["agents"]), str(snap["goal"])
    session.learners = {
        g: agent_from_dict(data, graph.with_task(graph.start, graph.index(g)), source=SOURCE,
                           allow_graph_change=True)
        for g, data in agents.items()
    }
    session.learner = session.learners[goal]
    if session.patterns is not None and snap.get("patterns") is not None:
        session.patterns = _patterns(agents[goal], snap["patterns"])


def _patterns(agent: Mapping[str, Any], patterns: Mapping[str, Any]) -> PatternLearner:
    """The pattern learner of a snapshot's ``patterns`` part (stored beside an agent)."""
    learner = patterns_from_dict({**agent, "patterns": dict(patterns)}, source=SOURCE)
    if learner is None:  # pragma: no cover - the part is there by construction
        raise ValueError("the snapshot's patterns are missing")
    return learner


def _restore_events(
    session: RobotSession, events: Iterable[Mapping[str, Any]], event_seq: int
) -> None:
    session.events.clear()
    for e in events:
        fields: dict[str, Any] = {k: e.get(k) for k in Event.__dataclass_fields__}
        session.events.append(Event(**fields))
    last = session.events[-1].seq if session.events else 0
    session.event_seq = max(event_seq, last)


CHECK_EVERY = 4096
"""A replay calls its ``check`` every this many transitions of a training job."""


def replay(session: RobotSession, records: Iterable[Mapping[str, Any]],
           check: Callable[[], None] | None = None) -> dict[str, int]:
    """Apply a journal to this (fresh) session: the same learning, in the same order.

    Transitions are re-learned (a training job's too, :func:`trained_records`), episodes
    counted, zones toggled, tasks switched and resets done exactly as recorded; commands and
    autonomy changes are informational. A zone toggled back reuses the supervisor it left
    (toggling one zone on and off rebuilds its fields once, not at every toggle).
    ``check``, if given, is called before each record and every :data:`CHECK_EVERY`
    transitions of a training job; a ``ValueError`` it raises stops the replay there (the
    web app's CPU budget).
    Returns how many records of each kind were applied.

    Raises:
        ValueError: naming the first record that does not fit this session's map, or the
            record ``check`` stopped at.
    """
    applied: dict[str, int] = {}
    zones = _Supervisors()
    for i, rec in enumerate(records):
        kind = rec.get("kind")
        try:
            if check is not None:
                check()
            _apply(session, rec, zones, check)
        except (KeyError, ValueError) as err:
            raise ValueError(f"journal record {i} ({kind}): {err}") from None
        applied[str(kind)] = applied.get(str(kind), 0) + 1
    return applied


def _apply(session: RobotSession, rec: Mapping[str, Any], zones: _Supervisors,
           check: Callable[[], None] | None = None) -> None:
    kind = rec.get("kind")
    if kind == "train":
        for k, part in enumerate(trained_records(session, rec)):
            if check is not None and k % CHECK_EVERY == CHECK_EVERY - 1:
                check()
            _apply(session, part, zones)
    elif kind == "transition":
        index = session.world.graph.index
        s, a = index(rec["s"]), index(rec["a"])
        tau = float(rec["tau"]) if "tau" in rec else float(session.learner.graph.tau[s, a])
        timed_update(session.learner, s, a, tau, commanded=bool(rec["commanded"]))
    elif kind == "episode":
        session.learner.end_episode()
        session.episode_durations.append(float(rec.get("duration", 0.0)))
    elif kind == "zone":
        zones.toggle(session, str(rec["name"]), bool(rec["active"]))
    elif kind == "task":
        session.switch_task(str(rec["goal"]))
    elif kind == "steered" and session.patterns is not None:
        s, a = str(rec["s"]), str(rec["a"])
        session.patterns.learn_from_steering(
            (s, a), session.planned_paths(s, a), np.asarray(rec["points"], dtype=float)
        )
    elif kind == "reset" and rec.get("learning"):
        session.forget()


class _Supervisors:
    """The supervisor a replay's last zone toggle left, with its active zones: toggling
    back reuses it instead of rebuilding its fields (seconds each on a big map)."""

    def __init__(self) -> None:
        self.left: tuple[frozenset[str], Supervisor] | None = None

    def toggle(self, session: RobotSession, name: str, active: bool) -> None:
        sup = session.world.supervisor
        now = frozenset(z.name for z in sup.grid.zones if z.active)
        after = now | {name} if active else now - {name}
        if name not in {z.name for z in sup.grid.zones}:
            sup.with_zone(name, active)  # raises ValueError naming the map's zones
        if after == now:
            new = sup  # nothing changes
        elif self.left is not None and self.left[0] == after:
            new = self.left[1]
        else:
            new = sup.with_zone(name, active)
        self.left = (now, sup)
        session.world.supervisor = new
        session.adopt_graph()
