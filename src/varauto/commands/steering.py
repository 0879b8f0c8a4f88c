"""The live session's joystick and crediting role (docs/model.md §3, joystick commands).

:class:`SteeringMixin` is the part of :class:`~varauto.commands.session.RobotSession` that
takes the stick: each step is executed as far as the supervisor allows
(:func:`~varauto.commands.joystick.safe_step`: moved, slid or stopped), a steered robot that
comes within the capture radius of a via point has arrived there, and when the stream ends
the robot resumes on its own. Every transition is credited with the time it really took:
from leaving the via point to arriving at the next, steered or not
(:func:`~varauto.learning.timing.timed_update`), never the harmonic controller's planned
time. A walking robot's steered segment also teaches the movement-pattern learner.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from varauto.commands.joystick import JoystickCommand, StopNotice, safe_step, steer
from varauto.commands.planning import NoResume, captured_via, resume_motion
from varauto.control.patterns import Pattern
from varauto.control.robots import Pose
from varauto.learning.timing import timed_update
from varauto.supervisor.deds import Motion


@dataclass
class Leg:
    """The motion being executed now, who asked for it, and the time already spent."""

    motion: Motion
    commanded: bool
    t: float = 0.0
    spent: float = 0.0
    """Seconds since the robot left ``motion.source`` before this motion began (a steered
    stretch, or the part of a motion a zone change stopped)."""

    def pose(self) -> Pose:
        poses = self.motion.trajectory.poses
        k = min(len(poses) - 1, int(round(self.t / max(self.motion.tau, 1e-9) * (len(poses) - 1))))
        return Pose(*map(float, poses[k]))

    @property
    def elapsed(self) -> float:
        """Seconds from leaving the source to arriving at the target (at the end)."""
        return self.spent + self.motion.tau


@dataclass
class Steer:
    """A joystick segment: where it started, when the robot left there, the path so far."""

    source: str | None
    t0: float
    points: list[tuple[float, float]] = field(default_factory=list)
    refused: bool = False


class SteeringMixin:
    """Joystick steps, capture, release and time-true crediting for ``RobotSession``."""

    # Provided by RobotSession.
    world: Any
    learner: Any
    patterns: Any
    settings: Any
    pose: Pose
    at: str | None
    leg: Leg | None
    route: list[str]
    steering: Steer | None
    _stick: tuple[JoystickCommand, float] | None
    _stop_notice: StopNotice | None
    joystick_outcomes: Any
    time: float
    arrivals: int
    if TYPE_CHECKING:  # a property of RobotSession

        @property
        def names(self) -> tuple[str, ...]: ...

    _log: Any
    _record: Any
    _index: Any

    def _learn(self, src: str, dst: str, commanded: bool, tau: float) -> None:
        """Learn the transition ``src -> dst`` that took ``tau`` seconds; journal and log it."""
        rec = timed_update(self.learner, self._index(src), self._index(dst), tau,
                           commanded=commanded)
        self._record("transition", s=src, a=dst, commanded=commanded, tau=float(tau))
        who = "user" if commanded else "robot"
        text = f"{src} -> {dst} ({who}) in {tau:.1f} s"
        if rec is not None:
            text += f", Q {rec.q_before:.1f} -> {rec.q_after:.1f}"
        self._log("arrival", text, executed=dst)

    def _pattern(self, src: str, dst: str) -> Pattern:
        """The walking robot's pattern for this leg (learned); the harmonic path on wheels."""
        if self.patterns is None:
            return Pattern.HARMONIC
        available = list(self.world.supervisor.motions[(src, dst)])
        return Pattern(self.patterns.choose((src, dst), available))

    def planned_paths(self, src: str, dst: str) -> dict[Pattern, np.ndarray]:
        """The planned path of each movement pattern from ``src`` to ``dst``."""
        return {p: m.path.points for p, m in self.world.supervisor.motions[(src, dst)].items()}

    def _learn_pattern(self, src: str, dst: str, points: list[tuple[float, float]]) -> None:
        """Reward each pattern of a steered segment by how close it runs to the steering."""
        if self.patterns is None or len(points) < 2:
            return
        executed = np.asarray(points, dtype=float)
        planned = self.planned_paths(src, dst)
        rewards = self.patterns.learn_from_steering((src, dst), planned, executed)
        self._record("steered", s=src, a=dst, points=executed.tolist())
        best = max(rewards, key=lambda p: rewards[p])
        self._log("pattern", f"steered {src} -> {dst}: closest pattern {best} "
                             f"({-rewards[best]:.2f} m from your path)")

    # ---------------------------------------------------------------- joystick
    def _steer_step(self, cmd: JoystickCommand, dt: float) -> None:
        if self.steering is None:
            source = self.leg.motion.source if self.leg else self.at
            left = self.time - dt - (self.leg.spent + self.leg.t if self.leg else 0.0)
            self.steering = Steer(source, left, [(self.pose.x, self.pose.y)])
            self.leg, self.route = None, []
        step = safe_step(self.world.supervisor, self.pose,
                         steer(self.world.robot, self.pose, cmd, dt))
        self.joystick_outcomes[step.outcome] += 1
        if step.outcome != "moved":
            reason = step.verdict.reason.value if step.verdict.reason else None
            last = self._stop_notice
            repeated = last is not None and last.repeats(self.time, self.pose, reason)
            if not self.steering.refused and not repeated:
                verb = "slides" if step.outcome == "slid" else "stopped"
                self._log("override", f"joystick {verb}: {step.verdict.detail}", reason=reason)
                self._stop_notice = StopNotice(self.time, self.pose.x, self.pose.y, reason)
            self.steering.refused = True
        else:
            self.steering.refused = False
        moved = (step.pose.x, step.pose.y) != (self.pose.x, self.pose.y)
        self.pose = step.pose
        if moved:
            self.steering.points.append((step.pose.x, step.pose.y))
            self.at = None
            self._capture()

    def _capture(self) -> None:
        """A steered robot near a via point has arrived there: credit the segment."""
        seg = self.steering
        if seg is None:
            return
        name = captured_via(
            self.world.grid, self.names, self.pose, seg.source, self.settings.capture_radius_m
        )
        if name is None:
            return
        self.at = name
        self.arrivals += 1
        if seg.source is not None and (seg.source, name) in self.world.supervisor.motions:
            self._learn(seg.source, name, commanded=True, tau=max(self.time - seg.t0, 1e-6))
            self._learn_pattern(seg.source, name, seg.points)
        else:
            self._log(
                "arrival", f"steered to {name} (no controller from {seg.source})", executed=name
            )
        self.steering = Steer(name, self.time, [(self.pose.x, self.pose.y)])

    def _release(self) -> None:
        """The stream ended: resume autonomously from wherever the robot is."""
        seg, self.steering, self._stick = self.steering, None, None
        if self.at is None and seg is not None:
            self._resume(seg.source, reason="joystick released", spent=self.time - seg.t0)

    def _resume(self, source: str | None, reason: str, spent: float = 0.0) -> None:
        """Drive to the via point whose controller field is strongest here, then decide.

        The motion (:func:`~varauto.commands.planning.resume_motion`) is checked by the
        supervisor like any other; if it is not safe the robot stays where it is and the
        override is logged. ``spent`` is the time since the robot left ``source``, added to
        the motion's when the arrival is credited.
        """
        plan = resume_motion(self.world, self.pose, source)
        self.leg = None
        if isinstance(plan, NoResume):
            where = "from here" if plan.target is None else f"safely to {plan.target}"
            self._log("override", f"cannot resume {where} ({reason})", reason=plan.reason.value)
            return
        self.leg = Leg(plan, commanded=False, spent=max(spent, 0.0))
        self._log("command", f"resuming: {reason}; heading to {plan.target}")
