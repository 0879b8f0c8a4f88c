"""The live robot session: one thin mutable object that the web app, the CLI and tests drive.

It runs the robot in continuous simulated time (``tick(dt)``), takes user commands at every
level through the supervisor, and learns from every transition: autonomous, commanded or
steered with the joystick (MODEL.md §3). Everything it executes has passed the supervisor.
"""

from __future__ import annotations

import time as wallclock
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from varauto.commands.autonomy import Autonomy, SessionSettings
from varauto.commands.joystick import JoystickCommand, steer
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.control.follow import follow_path
from varauto.control.paths import descend
from varauto.control.patterns import Pattern
from varauto.control.robots import Pose
from varauto.learning.qlearning import QLearner
from varauto.smdp.world import World
from varauto.supervisor.deds import Motion
from varauto.supervisor.verdicts import Reason, Verdict


@dataclass(frozen=True)
class Event:
    """One line of the session's log: a command, an override, an arrival, an episode."""

    t: float
    kind: str
    """``command``, ``override``, ``arrival``, ``episode``, ``zone``, ``autonomy``."""
    text: str
    commanded: str | None = None
    executed: str | None = None
    reason: str | None = None


@dataclass
class _Leg:
    """The motion being executed now, and who asked for it."""

    motion: Motion
    commanded: bool
    t: float = 0.0

    def pose(self) -> Pose:
        poses = self.motion.trajectory.poses
        k = min(len(poses) - 1, int(round(self.t / max(self.motion.tau, 1e-9) * (len(poses) - 1))))
        return Pose(*map(float, poses[k]))


@dataclass
class _Steer:
    """A joystick segment: where it started and the path the user has steered so far."""

    source: str | None
    t0: float
    points: list[tuple[float, float]] = field(default_factory=list)
    refused: bool = False


class RobotSession:
    """A robot on a map, learning its task while a person watches and commands it."""

    def __init__(
        self,
        world: World,
        learner: QLearner,
        settings: SessionSettings | None = None,
        clock: Callable[[], float] = wallclock.monotonic,
    ) -> None:
        self.world, self.learner, self.clock = world, learner, clock
        self.settings = settings or SessionSettings()
        self.autonomy = self.settings.autonomy
        self.time = 0.0
        self.at: str | None = world.graph.names[world.graph.start]
        self.pose = Pose(*world.grid.via_xy(self.at), 0.0)
        self.leg: _Leg | None = None
        self.route: list[str] = []
        self.waited = 0.0
        self.steering: _Steer | None = None
        self._stick: tuple[JoystickCommand, float] | None = None
        self.trail: deque[tuple[float, float]] = deque(maxlen=self.settings.trail_points)
        self.events: deque[Event] = deque(maxlen=self.settings.event_log)
        self.episode_durations: list[float] = []
        self._episode_t0 = 0.0

    # ----------------------------------------------------------------- helpers
    @property
    def names(self) -> tuple[str, ...]:
        return self.world.graph.names

    def _index(self, name: str) -> int:
        return self.world.graph.index(name)

    def _log(self, kind: str, text: str, **kw: Any) -> None:
        self.events.append(Event(round(self.time, 3), kind, text, **kw))

    def _decision_point(self) -> str | None:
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
            verdict = self.world.supervisor.check_action(self._decision_point(), cmd.target)
        else:
            verdict = self.world.supervisor.check_subgoal(self._decision_point(), cmd.target)
        if verdict.accepted:
            self.route = list(verdict.route[1:])
            self._log("command", f"{cmd.name}: accepted", commanded=cmd.target)
        else:
            self._log(
                "override",
                f"{cmd.name}: refused, {verdict.detail}",
                commanded=getattr(cmd, "target", None),
                reason=verdict.reason.value,
            )
        return verdict

    def set_autonomy(self, level: Autonomy) -> None:
        self.autonomy = level
        if level is Autonomy.AUTONOMOUS:
            self.route.clear()
        self._log("autonomy", f"autonomy level: {level.value}")

    def set_zone(self, name: str, active: bool) -> None:
        """Toggle a forbidden zone; the supervisor recomputes every admissible set."""
        sup = self.world.supervisor
        sup.set_zone(name, active)
        graph = self.world.graph
        self.learner.set_graph(graph.with_task(graph.start, self.learner.graph.goal))
        self.route.clear()
        if (
            self.leg is not None
            and (self.leg.motion.source, self.leg.motion.target) not in sup.motions
        ):
            self._resume(
                self.leg.motion.source, reason="the zone change stopped the current motion"
            )
        self._log("zone", f"zone {name} {'on' if active else 'off'}")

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
            self._log(
                "override",
                f"go to {target}: refused, {verdict.detail}",
                commanded=target,
                reason=verdict.reason.value,
            )
            self.route.clear()
            return
        self.waited = 0.0
        self.leg = _Leg(
            self.world.supervisor.motion(here, target, self._pattern(here, target)), commanded
        )
        self.at = None

    def _pattern(self, src: str, dst: str) -> Pattern:
        return Pattern.HARMONIC

    def _arrive(self) -> None:
        leg, self.leg = self.leg, None
        if leg is None:
            return
        src, dst = leg.motion.source, leg.motion.target
        self.at, self.pose = dst, leg.pose()
        self._learn(src, dst, leg.commanded)

    def _learn(self, src: str, dst: str, commanded: bool) -> None:
        rec = self.learner.update(self._index(src), self._index(dst), commanded=commanded)
        who = "user" if commanded else "robot"
        text = f"{src} -> {dst} ({who})"
        if rec is not None:
            text += f", Q {rec.q_before:.1f} -> {rec.q_after:.1f}"
        self._log("arrival", text, executed=dst)

    def _end_episode(self) -> None:
        self.learner.end_episode()
        self.episode_durations.append(round(self.time - self._episode_t0, 3))
        self._log(
            "episode",
            f"episode {self.learner.episodes} reached the goal "
            f"in {self.episode_durations[-1]:.1f} s",
        )
        self._episode_t0 = self.time
        self.at = self.names[self.learner.graph.start]
        self.pose = Pose(*self.world.grid.via_xy(self.at), 0.0)
        self.trail.clear()

    # ---------------------------------------------------------------- joystick
    def _steer_step(self, cmd: JoystickCommand, dt: float) -> None:
        if self.steering is None:
            source = self.leg.motion.source if self.leg else self.at
            self.steering = _Steer(source, self.time, [(self.pose.x, self.pose.y)])
            self.leg, self.route = None, []
        new = steer(self.world.robot, self.pose, cmd, dt)
        verdict = self.world.supervisor.check_motion(
            np.array([[self.pose.x, self.pose.y], [new.x, new.y]])
        )
        if not verdict.accepted:
            if not self.steering.refused:
                self._log(
                    "override", f"joystick stopped: {verdict.detail}", reason=verdict.reason.value
                )
            self.steering.refused = True
            self.pose = Pose(self.pose.x, self.pose.y, new.theta)
            return
        self.steering.refused = False
        self.pose = new
        self.steering.points.append((new.x, new.y))
        self.at = None
        self._capture()

    def _capture(self) -> None:
        """A steered robot near a via point has arrived there: credit the segment."""
        seg = self.steering
        if seg is None:
            return
        for name in self.names:
            if name == seg.source:
                continue
            x, y = self.world.grid.via_xy(name)
            if np.hypot(self.pose.x - x, self.pose.y - y) <= self.settings.capture_radius_m:
                self.at = name
                if seg.source is not None and (seg.source, name) in self.world.supervisor.motions:
                    self._learn(seg.source, name, commanded=True)
                else:
                    self._log(
                        "arrival",
                        f"steered to {name} (no controller from {seg.source})",
                        executed=name,
                    )
                self.steering = _Steer(name, self.time, [(self.pose.x, self.pose.y)])
                return

    def _release(self) -> None:
        """The stream ended: resume autonomously from wherever the robot is."""
        seg, self.steering, self._stick = self.steering, None, None
        if self.at is None and seg is not None:
            self._resume(seg.source, reason="joystick released")

    def _resume(self, source: str | None, reason: str) -> None:
        """Drive to the via point whose controller field is strongest here, then decide."""
        grid, sup = self.world.grid, self.world.supervisor
        row, col = grid.world_to_cell(self.pose.x, self.pose.y)
        candidates = [
            (float(f[row, col]), n) for n, f in sup.fields.items() if grid.in_bounds(row, col)
        ]
        value, target = max(candidates, default=(0.0, None))
        self.leg = None
        if target is None or value <= 0.0:
            self._log("override", f"cannot resume from here ({reason})", reason="unreachable")
            return
        path = descend(
            grid, sup.fields[target], (self.pose.x, self.pose.y), grid.via_points[target].cell
        )
        traj = follow_path(self.world.robot, grid, path)
        src = source or target
        self.leg = _Leg(Motion(src, target, Pattern.HARMONIC, path, traj), commanded=False)
        self._log("command", f"resuming: {reason}; heading to {target}")

    # ------------------------------------------------------------------- views
    def frame(self) -> dict[str, Any]:
        """The state viewers draw, 30 times a second: JSON-able and small."""
        here = self._decision_point()
        return {
            "t": round(self.time, 3),
            "pose": {
                "x": round(self.pose.x, 3),
                "y": round(self.pose.y, 3),
                "theta": round(self.pose.theta, 3),
            },
            "at": self.at,
            "heading_to": self.leg.motion.target if self.leg else None,
            "path": self.leg.motion.path.points.round(3).tolist() if self.leg else [],
            "steering": self.steering is not None,
            "autonomy": self.autonomy.value,
            "episode": self.learner.episodes,
            "route": list(self.route),
            "policy": [
                {"from": self.names[s], "to": self.names[a]}
                for s, a in self.learner.greedy_policy().items()
            ],
            "actions": self.action_panel(here) if here else [],
            "zones": [{"name": z.name, "active": z.active} for z in self.world.grid.zones],
            "episode_durations": self.episode_durations[-200:],
            "events": [asdict(e) for e in list(self.events)[-30:]],
        }

    def action_panel(self, here: str) -> list[dict[str, Any]]:
        """Q-values, user rewards and their bounds for the actions of via point ``here``."""
        from varauto.learning.user_reward import bounded_user_reward

        s, lrn = self._index(here), self.learner
        rows = []
        for a in lrn.tables.actions[s]:
            a = int(a)
            t = lrn.tables
            raw = lrn.user_reward(s, a)
            r_u, lo, hi = bounded_user_reward(
                raw,
                float(lrn.q[s, a]),
                lrn.value(s),
                float(t.task_reward[s, a]),
                float(t.discount[s, a]),
                a == t.goal,
                lrn.settings,
            )
            rows.append(
                {
                    "action": self.names[a],
                    "q": round(float(lrn.q[s, a]), 3),
                    "bias": float(lrn.bias[s, a]),
                    "r_user_raw": round(float(raw), 3),
                    "r_user": round(float(r_u), 3),
                    "lower": round(float(lo), 3),
                    "upper": None if not np.isfinite(hi) else round(float(hi), 3),
                    "greedy": a == lrn.greedy(s),
                }
            )
        return rows
