"""The live robot session: one thin mutable object that the web app, the CLI and tests drive.

It runs the robot in continuous simulated time (``tick(dt)``), takes user commands at every
level through the supervisor, and learns from every transition: autonomous, commanded or
steered with the joystick (docs/model.md §3). Everything it executes has passed the supervisor.

Everything that changes what the robot has learned is also written to a *journal* of plain
records (transitions, finished episodes, zone toggles, task changes, resets, commands), so
that a session can be persisted, exported and replayed by :mod:`varauto.commands.persistence`
(``snapshot``, ``restore``, ``replay``). What viewers draw is read by the functions of
:mod:`varauto.commands.views`; where a steered robot has arrived and how it gets back to a
via point are planned by the pure functions of :mod:`varauto.commands.planning`.
"""

from __future__ import annotations

import math
import time as wallclock
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands import zones
from varauto.commands.autonomy import Autonomy, SessionSettings
from varauto.commands.curve import Curve
from varauto.commands.joystick import JoystickCommand, StopNotice
from varauto.commands.steering import Leg, Steer, SteeringMixin
from varauto.commands.subgoals import cost_sentence, dead_end_note, subgoal_cost
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.control.robots import LeggedRobot, Pose
from varauto.learning.patterns import PatternLearner
from varauto.learning.qlearning import QLearner
from varauto.smdp.world import World
from varauto.supervisor.deds import Supervisor
from varauto.supervisor.verdicts import Reason, Verdict

MAX_SPEED = 100.0
"""Fastest simulation speed (simulated seconds per wall-clock second)."""
TICK_S = 0.05
"""Largest simulated step of :meth:`RobotSession.advance`; faster speeds take more steps."""
STEP_LIMIT_S = 600.0
""":meth:`RobotSession.step` gives up after this many simulated seconds without an arrival."""


@dataclass(frozen=True)
class Event:
    """One line of the session's log: a command, an override, an arrival, an episode."""

    t: float
    kind: str
    """``command``, ``override``, ``arrival``, ``episode``, ``zone``, ``autonomy``, ``task``,
    ``train``, ``control`` (pause, step, reset, speed)."""
    text: str
    commanded: str | None = None
    executed: str | None = None
    reason: str | None = None
    seq: int = 0
    """Position in the session's whole log (1, 2, ...), for viewers and the store."""


class RobotSession(SteeringMixin):
    """A robot on a map, learning its task while a person watches and commands it.

    Args:
        world: The map, robot and supervisor.
        learner: The learner of the current task (its graph's goal is the task's goal).
        settings: How the session runs.
        clock: Wall clock for the joystick's dead-man timeout (tests pass a fake one).
    """

    def __init__(
        self,
        world: World,
        learner: QLearner,
        settings: SessionSettings | None = None,
        clock: Callable[[], float] = wallclock.monotonic,
    ) -> None:
        self.world, self.learner, self.clock = world, learner, clock
        self.settings = settings or SessionSettings()
        self.learners: dict[str, QLearner] = {self.goal: learner}
        self.patterns: PatternLearner | None = (
            PatternLearner(seed=learner.seed) if isinstance(world.robot, LeggedRobot) else None
        )
        """The walking robot's movement-pattern learner (docs/model.md §3); ``None`` on wheels."""
        self.autonomy = self.settings.autonomy
        self.time = 0.0
        self.speed = 1.0
        self.paused = False
        self.at: str | None = self.start
        self.pose = Pose(*world.grid.via_xy(self.at), 0.0)
        self.leg: Leg | None = None
        self.route: list[str] = []
        self.waited = 0.0
        self.steering: Steer | None = None
        self._stick: tuple[JoystickCommand, float] | None = None
        self.joystick_outcomes: Counter[str] = Counter()
        """Stick samples the supervisor executed as ``moved``, ``slid`` or ``stopped``."""
        self._stop_notice: StopNotice | None = None
        """The last "joystick stopped" line logged (repeats of it are not logged again)."""
        self.trail: deque[tuple[float, float]] = deque(maxlen=self.settings.trail_points)
        self.events: deque[Event] = deque(maxlen=self.settings.event_log)
        self.event_seq = 0
        self.journal: list[dict[str, Any]] = []
        self.episode_durations = Curve()
        """Every episode's duration, thinned as it grows (:mod:`varauto.commands.curve`)."""
        self._episode_t0 = 0.0
        self.arrivals = 0

    # ----------------------------------------------------------------- helpers
    @property
    def names(self) -> tuple[str, ...]:
        return self.world.graph.names

    @property
    def goal(self) -> str:
        """The via point the current task ends at."""
        return self.learner.graph.names[self.learner.graph.goal]

    @property
    def start(self) -> str:
        """Where every episode starts."""
        return self.learner.graph.names[self.learner.graph.start]

    @property
    def last_via(self) -> str:
        """The via point the robot is at, or last left."""
        if self.at is not None:
            return self.at
        if self.leg is not None:
            return self.leg.motion.source
        if self.steering is not None and self.steering.source is not None:
            return self.steering.source
        return self.start

    def _index(self, name: str) -> int:
        return self.world.graph.index(name)

    def _log(self, kind: str, text: str, **kw: Any) -> None:
        self.event_seq += 1
        self.events.append(Event(round(self.time, 3), kind, text, seq=self.event_seq, **kw))

    def _log_refused(self, what: str, verdict: Verdict, commanded: str | None) -> None:
        """Log a command the supervisor refused: what was commanded and the reason (§5)."""
        reason = verdict.reason.value if verdict.reason else None
        self._log("override", f"{what}: refused, {verdict.detail}", commanded=commanded,
                  reason=reason)

    def note(self, kind: str, text: str) -> None:
        """Add a line to the event log (e.g. what a viewer started: ``train``)."""
        self._log(kind, text)

    def _record(self, kind: str, **data: Any) -> None:
        self.journal.append({"kind": kind, "t": round(self.time, 3), **data})

    def take_journal(self) -> list[dict[str, Any]]:
        """The journal records since the last call (the store persists them)."""
        records, self.journal = self.journal, []
        return records

    def decision_point(self) -> str | None:
        """Where the next decision happens: here, or the end of the current leg."""
        return self.leg.motion.target if self.leg else self.at

    # ---------------------------------------------------------------- commands
    def command(self, cmd: ActionCommand | SubgoalCommand | JoystickCommand) -> Verdict:
        """Pass a user command through the supervisor; queue it if it is accepted."""
        if self.autonomy is Autonomy.AUTONOMOUS:
            verdict = Verdict.refuse(
                Reason.AUTONOMY_LEVEL, "the robot is autonomous; switch to shared or supervised"
            )
        elif isinstance(cmd, JoystickCommand):
            self._stick = (cmd, self.clock())
            return Verdict.ok()
        elif isinstance(cmd, ActionCommand):
            verdict = self.world.supervisor.check_action(self.decision_point(), cmd.target)
        elif self.leg is not None and cmd.target == self.leg.motion.target:
            verdict = Verdict(True, None, f"the robot is driving to {cmd.target} already",
                              (cmd.target,))  # not "at it already": it is not there yet
        else:
            verdict = self.world.supervisor.check_subgoal(self.decision_point(), cmd.target)
        target = getattr(cmd, "target", None)
        self._record(
            "command",
            command=cmd.name,
            accepted=verdict.accepted,
            reason=verdict.reason.value if verdict.reason else None,
        )
        if verdict.accepted and isinstance(cmd, SubgoalCommand) and not verdict.detail:
            verdict = self._costed(verdict)
        if verdict.accepted:
            self.route = list(verdict.route[1:])
            said = f": {verdict.detail}" if verdict.cost is not None else ""
            self._log("command", f"{cmd.name}: accepted{said}", commanded=target)
            if isinstance(cmd, SubgoalCommand):
                self._note_dead_end(verdict.route[0], cmd.target)
        else:
            self._log_refused(cmd.name, verdict, commanded=target)
        return verdict

    def _costed(self, verdict: Verdict) -> Verdict:
        """An accepted subgoal's verdict with what its route is expected to cost, and
        whether the learner's settings keep it, as its detail (docs/learning.md)."""
        lrn = self.learner
        cost = subgoal_cost(lrn.graph, [lrn.graph.index(v) for v in verdict.route],
                            lrn.settings, lrn.tables.task_time)
        if cost is None:
            return verdict
        return replace(verdict, detail=cost_sentence(cost, lrn.settings), cost=cost.to_dict())

    def _note_dead_end(self, at: str, target: str) -> None:
        """Say when a subgoal can only be passed by coming back (it will not stick)."""
        graph = self.learner.graph
        note = dead_end_note(graph, graph.index(at), graph.index(target))
        if note is not None:
            self._log("command", note, commanded=target)

    def set_autonomy(self, level: Autonomy) -> None:
        """Switch who decides at the via points (docs/model.md §3)."""
        self.autonomy = Autonomy(level)
        if self.autonomy is Autonomy.AUTONOMOUS:
            self._drop_route("the robot is autonomous")
        self._record("autonomy", level=self.autonomy.value)
        self._log("autonomy", f"autonomy level: {self.autonomy.value}")

    def set_zone(self, name: str, active: bool, supervisor: Supervisor | None = None) -> None:
        """Toggle a forbidden zone; the supervisor recomputes every admissible set.

        Switching a zone on is refused when it would cover the start or the goal, cut the
        goal off from the start, or trap the robot (:mod:`varauto.commands.zones`).

        Args:
            name: The zone.
            active: Switch it on (forbidden) or off.
            supervisor: Optionally, the supervisor already rebuilt for the toggled map (by
                :meth:`Supervisor.with_zone`, e.g. in a worker thread while this session runs
                on); it replaces the world's.

        Raises:
            ValueError: naming the unknown zone; :class:`~varauto.commands.zones.ZoneRefused`
                (a ``ValueError``) with the reason the switch is refused.
        """
        self.world.grid.with_zone(name, bool(active))  # checks the name
        after = supervisor or self.world.supervisor.with_zone(name, bool(active))
        problem = None
        if active:
            state = zones.robot_state(self, after)
            problem = zones.switch_problem(after, name, self.start, self.goal, state)
        if problem is not None:
            self._log("override", f"zone {name} on: refused, {problem}", reason="zone-refused")
            raise zones.ZoneRefused(problem)
        self.world.supervisor = after
        self.adopt_graph()
        self._drop_route(f"zone {name} changed")
        if self.leg is not None and not self._leg_still_safe(self.leg):
            self._resume(self.leg.motion.source, spent=self.leg.spent + self.leg.t,
                         reason="the zone change stopped the current motion")
        self._record("zone", name=name, active=bool(active))
        self._log("zone", f"zone {name} {'on' if active else 'off'}")

    def _drop_route(self, why: str) -> None:
        """Forget the route of a subgoal, saying so in the log (the user may command it again)."""
        if self.route:
            target = self.route[-1]
            self._log("override", f"go via {target} dropped: {why}", commanded=target)
        self.route.clear()

    def _leg_still_safe(self, leg: Leg) -> bool:
        """Is the rest of the leg's trajectory safe on the map as it is now?"""
        poses = leg.motion.trajectory.poses
        k = min(len(poses) - 1, int(leg.t / max(leg.motion.tau, 1e-9) * (len(poses) - 1)))
        rest = np.vstack([[self.pose.x, self.pose.y], poses[k:, :2]])
        return self.world.supervisor.check_motion(rest).accepted

    def adopt_graph(self) -> None:
        """Move every goal's learner onto the world's current graph (after a zone toggle)."""
        graph = self.world.graph
        for lrn in self.learners.values():
            lrn.set_graph(graph.with_task(graph.start, lrn.graph.goal))

    def set_task(self, goal: str) -> Verdict:
        """Make ``goal`` the task's goal (a task from a home agent, docs/model.md §2).

        Each goal keeps its own learner, so switching back resumes what was learned for it.
        Refused, with the supervisor's reason, when the goal is unknown, lies in an active
        forbidden zone, or cannot be reached from the start.
        """
        verdict = self.world.supervisor.check_subgoal(self.start, goal)
        if not verdict.accepted and verdict.reason is Reason.UNREACHABLE and goal == self.start:
            verdict = Verdict.ok((goal,))
        if not verdict.accepted:
            self._log_refused(f"task go to {goal}", verdict, commanded=goal)
            return verdict
        self.switch_task(goal)
        self._record("task", goal=goal)
        self._log("task", f"task: reach {goal}", commanded=goal)
        return verdict

    def switch_task(self, goal: str) -> None:
        """Make ``goal``'s learner current (a new one if needed), unchecked and unrecorded."""
        if goal not in self.learners:
            graph = self.world.graph
            base = self.learner
            self.learners[goal] = QLearner(
                graph.with_task(graph.start, graph.index(goal)), base.settings, base.seed
            )
        self.learner = self.learners[goal]
        self.route.clear()

    # ------------------------------------------------------------ run control
    def set_speed(self, speed: float) -> None:
        """Simulated seconds per wall-clock second, in ``(0, MAX_SPEED]``."""
        if not (isinstance(speed, int | float) and math.isfinite(speed) and 0 < speed):
            raise ValueError(f"speed must be a positive number, got {speed!r}")
        self.speed = min(float(speed), MAX_SPEED)
        self._log("control", f"speed x{self.speed:g}")

    def pause(self, paused: bool = True) -> None:
        """Stop (or restart) the simulated clock; commands are still checked and queued."""
        self.paused = bool(paused)
        self._log("control", "paused" if self.paused else "running")

    def advance(self, wall_dt: float) -> None:
        """Advance by ``wall_dt`` wall-clock seconds at the session's speed (nothing if paused)."""
        if self.paused or wall_dt <= 0:
            return
        sim = wall_dt * self.speed
        n = max(1, math.ceil(sim / TICK_S - 1e-9))
        for _ in range(n):
            self.tick(sim / n)

    def step(self) -> None:
        """Run to the next via point at once (one SMDP transition), paused or not."""
        arrivals, episodes = self.arrivals, self.learner.episodes
        end = self.time + STEP_LIMIT_S
        while self.time < end:
            self.tick(TICK_S)
            if self.arrivals != arrivals or self.learner.episodes != episodes:
                break
        self._log("control", f"step: at {self.at or 'no via point'}")

    def reset(self, learning: bool = False) -> None:
        """Put the robot back at the start; with ``learning`` also forget everything learned."""
        if learning:
            self.forget()
        self._record("reset", learning=bool(learning))
        self.to_start()
        self._log("control", "reset: learning forgotten" if learning else "reset: back at start")

    def forget(self) -> None:
        """Fresh learners (same settings and seed) for the current task; no other task."""
        graph, base = self.learner.graph, self.learner
        self.learner = QLearner(graph, base.settings, base.seed)
        self.learners = {self.goal: self.learner}
        if self.patterns is not None:
            self.patterns = PatternLearner(self.patterns.settings, self.patterns.seed)
        self.episode_durations.clear()

    def to_start(self) -> None:
        """Put the robot at the start, still, with no route or steering; a new episode clock."""
        self.leg, self.steering, self._stick = None, None, None
        self.route.clear()
        self.waited = 0.0
        self._episode_t0 = self.time
        self.at = self.start
        x, y = self.world.grid.via_xy(self.at)
        self.pose = Pose(x, y, 0.0)
        self.trail.clear()

    # -------------------------------------------------------------------- time
    def tick(self, dt: float) -> None:
        """Advance the simulation by ``dt`` simulated seconds."""
        self.time += dt
        if self._stick is not None and self.clock() - self._stick[1] <= self.settings.deadman_s:
            self._steer_step(self._stick[0], dt)
        elif self.steering is not None:
            self._release()
        elif self.leg is not None:
            self.leg.t += dt
            self.pose = self.leg.pose()
            if self.leg.t >= self.leg.motion.tau:
                self._arrive()
        else:
            self._decide(dt)
        self.trail.append((round(self.pose.x, 3), round(self.pose.y, 3)))

    def _decide(self, dt: float) -> None:
        here = self.at
        if here is None:
            return
        if self._index(here) == self.learner.graph.goal:
            self._end_episode()
            return
        commanded = bool(self.route)
        if commanded:
            target = self.route.pop(0)
        elif (
            self.autonomy is Autonomy.SUPERVISED and self.waited < self.settings.decision_timeout_s
        ):
            self.waited += dt
            return
        else:
            if not len(self.learner.tables.actions[self._index(here)]):
                return
            target = self.names[self.learner.choose(self._index(here))]
        verdict = self.world.supervisor.check_action(here, target)
        if not verdict.accepted:  # the map changed under a queued route
            self._log_refused(f"go to {target}", verdict, commanded=target)
            self.route.clear()
            return
        self.waited = 0.0
        self.leg = Leg(
            self.world.supervisor.motion(here, target, self._pattern(here, target)), commanded
        )
        self.at = None

    def _arrive(self) -> None:
        leg, self.leg = self.leg, None
        if leg is None:
            return
        src, dst = leg.motion.source, leg.motion.target
        self.at, self.pose = dst, leg.pose()
        self.arrivals += 1
        if self.learner.tables.admissible[self._index(src), self._index(dst)]:
            self._learn(src, dst, leg.commanded, tau=leg.elapsed)
        else:
            self._log("arrival", f"back at {dst}", executed=dst)

    def _end_episode(self) -> None:
        self.learner.end_episode()
        duration = round(self.time - self._episode_t0, 3)
        self.episode_durations.append(duration)
        self._record("episode", duration=duration)
        self._log(
            "episode",
            f"episode {self.learner.episodes} reached {self.goal} in {duration:.1f} s",
        )
        pending = self.route[-1] if self.route else None
        self.to_start()
        if pending is not None and pending != self.at:
            # A subgoal whose route passed the goal is carried into the next episode.
            verdict = self.world.supervisor.check_subgoal(self.at, pending)
            if verdict.accepted:
                self.route = list(verdict.route[1:])
                self._log("command", f"go via {pending}: planned again from {self.at}",
                          commanded=pending)

    # ---------------------------------------------------------------- training
    def train(self, episodes: int) -> int:
        """Learn ``episodes`` autonomous episodes at once over the SMDP graph (no motion):
        to the learning curve, and to the journal as one ``train`` record
        (:func:`varauto.commands.training.train_session`). Returns how many reached the goal.
        """
        from varauto.commands.training import train_session

        return train_session(self, episodes)
