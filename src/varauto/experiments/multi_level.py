"""Multi-level input (paper Figs. 8 and 9; MODEL.md §6.3): a walking robot in the MavHome lab.

Astro (the legged robot) has learned to walk from ``start`` to ``via-005``. Then it repeats
the task with a scripted user beside it, who works at two levels:

* **subgoals**: whenever the robot is about to choose via-003 (too close to the wall), the
  user commands the best other via point instead: a command at that state, so the bias
  favours the alternative and counts against via-003;
* **joystick**: on one leg per repetition whose chosen movement pattern is a curved harmonic
  motion, the user takes the stick and walks the robot towards the next via point in steps
  of ``LeggedRobot.joystick_step_m``, each step checked by ``Supervisor.check_motion``. The
  steered path is compared with every pattern's planned path and the pattern learner rewards
  the closest (``PatternLearner.learn_from_steering``); arriving at the via point counts as a
  user command for that controller (MODEL.md §3).

A repetition executes the learned policy greedily (no exploration: it is the task being
done, not explored) and keeps learning from every transition. Its duration is the sum of
the chosen patterns' motion times ``Supervisor.motion(src, dst, pattern).tau``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.episodes import check_command
from varauto.commands.types import ActionCommand, Command
from varauto.commands.users import AvoidUser, Decision, User
from varauto.control.patterns import Pattern
from varauto.control.robots import LeggedRobot, Pose, joystick_step, joystick_step_time
from varauto.experiments import plots
from varauto.experiments.common import BASE_SETTINGS, Context, ExperimentResult, learn_task, names
from varauto.experiments.report_text import multi_level_text
from varauto.learning.patterns import PatternLearner, PatternSettings
from varauto.learning.qlearning import QLearner
from varauto.rendering.scene import map_scene
from varauto.smdp.world import World, make_world

NAME = "multi-level"
TURNS = (0.0, 1, -1, 2, -2, 3, -3, 4, -4)
"""Direction offsets the user tries, in multiples of 15 degrees, when a step is refused."""


@dataclass(frozen=True)
class MultiLevel:
    """The experiment's parameters."""

    map_name: str = "mavhome-lab"
    """Built-in map: start, via-001 .. via-005, goal via-005."""
    avoid: str = "via-003"
    """The via point the user discourages (near the wall)."""
    repetitions: int = 6
    """Repetitions of the task with the user."""
    learn_episodes: int = 200
    """Autonomous episodes, from random via points, before the repetitions."""
    curved: float = 0.005
    """A harmonic leg is "curved" when its path is this much longer than the straight line."""


class DiscourageUser:
    """Commands the best other action whenever the robot's greedy choice here is ``avoid``."""

    def __init__(self, world: World, avoid: str):
        graph = world.graph
        self.spec, self.v = f"discourage:{avoid}", graph.index(avoid)
        self._alternative = AvoidUser(self.spec, graph, self.v)
        self.commands = 0

    def command(self, decision: Decision) -> Command | None:
        if decision.learner.greedy(decision.state) != self.v:
            return None
        cmd = self._alternative.command(decision)
        self.commands += cmd is not None
        return cmd


class SteerUser:
    """Takes the joystick on the first curved harmonic leg of a repetition (once per repetition)."""

    def __init__(self, world: World, patterns: PatternLearner, curved: float):
        self.spec, self.world, self.patterns, self.curved = "joystick", world, patterns, curved
        self.budget, self.steered = 0, []

    def command(self, decision: Decision) -> Command | None:
        if self.budget <= 0:
            return None
        names_ = self.world.graph.names
        pair = (names_[decision.state], names_[decision.learner.greedy(decision.state)])
        if choose_pattern(self.world, self.patterns, pair) != Pattern.HARMONIC.value:
            return None
        sup = self.world.supervisor
        harmonic = sup.motion(*pair).path.length_m
        line = float(np.hypot(*np.subtract(self.world.grid.via_xy(pair[1]),
                                           self.world.grid.via_xy(pair[0]))))
        if harmonic <= line * (1.0 + self.curved):
            return None
        self.budget -= 1
        self.steered.append(pair)
        return ActionCommand(pair[1])


def choose_pattern(world: World, patterns: PatternLearner, pair: tuple[str, str]) -> str:
    """The robot's movement pattern on a leg: the learner's greedy one among the safe ones."""
    return patterns.greedy(pair, list(world.supervisor.motions[pair]))


def steer(world: World, src: str, dst: str, max_steps: int = 400) -> dict[str, Any] | None:
    """Walk from ``src`` to ``dst`` by joystick steps towards ``dst``, each checked first.

    When the supervisor refuses a step, the user turns the stick by 15, 30, ... degrees;
    ``None`` when no direction works (the robot then finishes the leg on its own).
    """
    robot, sup = world.robot, world.supervisor
    if not isinstance(robot, LeggedRobot):
        raise ValueError("joystick steps are defined for the legged robot")
    goal = np.asarray(world.grid.via_xy(dst), dtype=float)
    x, y = world.grid.via_xy(src)
    pose, points, refused, time_s = Pose(x, y, 0.0), [(x, y)], 0, 0.0
    for _ in range(max_steps):
        gap = goal - (pose.x, pose.y)
        if float(np.hypot(*gap)) <= robot.joystick_step_m:
            last = np.array([[pose.x, pose.y], goal])
            if not sup.check_motion(last).accepted:
                return None
            time_s += float(np.hypot(*gap)) / robot.speed
            points.append((float(goal[0]), float(goal[1])))
            return {"points": np.asarray(points), "refused": refused, "time_s": time_s}
        heading = math.atan2(gap[1], gap[0])
        for turn in TURNS:
            new = joystick_step(robot, pose, heading + turn * math.pi / 12)
            if sup.check_motion(np.array([[pose.x, pose.y], [new.x, new.y]])).accepted:
                break
            refused += 1
        else:
            return None
        time_s += joystick_step_time(robot, pose, new.theta)
        pose = new
        points.append((pose.x, pose.y))
    return None


def repetition(world: World, learner: QLearner, patterns: PatternLearner,
               users: list[User]) -> dict[str, Any]:
    """The task done once, greedily, with the users; learns from every transition."""
    graph = learner.graph
    s, states, legs = graph.start, [graph.start], []
    for d in range(learner.settings.decisions_limit(graph.n_states)):
        if s == graph.goal:
            break
        a, commanded = learner.greedy(s), False
        for user in users:
            cmd = user.command(Decision(learner, s, learner.episodes, d))
            if cmd is not None:
                verdict = check_command(graph, s, cmd)
                if verdict.accepted:
                    a, commanded = verdict.route[0], True
                break
        legs.append(_leg(world, patterns, s, a))
        learner.update(s, a, commanded=commanded)
        s = a
        states.append(s)
    learner.end_episode()
    return {"states": states, "legs": legs, "duration_s": sum(leg["tau_s"] for leg in legs)}


def run(ctx: Context, cfg: MultiLevel | None = None) -> ExperimentResult:
    """Learn the lab task, then repeat it with the scripted user; routes, patterns, durations."""
    cfg = cfg or MultiLevel()
    if ctx.quick:
        cfg = replace(cfg, learn_episodes=150, repetitions=6)
    world = make_world(cfg.map_name, "legged")
    graph = world.graph
    learner = QLearner(graph, BASE_SETTINGS, seed=ctx.seed)
    learn_task(learner, cfg.learn_episodes)
    patterns = PatternLearner(PatternSettings(epsilon=0.0), seed=ctx.seed)
    before = _plan(world, learner, patterns)
    discourage = DiscourageUser(world, cfg.avoid)
    joystick = SteerUser(world, patterns, cfg.curved)
    reps, steered = [], []
    for r in range(cfg.repetitions):
        joystick.budget, joystick.steered, given = 1, [], discourage.commands
        rep = repetition(world, learner, patterns, [discourage, joystick])
        for pair in joystick.steered:
            path = steer(world, *pair)
            if path is not None:
                planned = {p: m.path.points for p, m in world.supervisor.motions[pair].items()}
                rewards = patterns.learn_from_steering(pair, planned, path["points"])
                steered.append({"repetition": r + 1, "leg": list(pair), "path": path,
                                "rewards": rewards})
        rep |= {"repetition": r + 1, "discouraged": discourage.commands - given,
                "steered": [list(p) for p in joystick.steered]}
        reps.append(rep)
        ctx.advance(r + 1, cfg.repetitions)
    after = _plan(world, learner, patterns)
    durations = [before["duration_s"]] + [rep["duration_s"] for rep in reps]
    results = {
        "map": cfg.map_name, "robot": "legged", "discouraged": cfg.avoid,
        "learn_episodes": cfg.learn_episodes,
        "before": _public(graph, before), "after": _public(graph, after),
        "durations_s": durations,
        "duration_fell": durations[-1] < durations[1],
        "avoids_discouraged_after": graph.index(cfg.avoid) not in after["states"],
        "reached_goal_after": after["states"][-1] == graph.goal,
        "repetitions": [{"repetition": rep["repetition"], "route": names(graph, rep["states"]),
                         "duration_s": rep["duration_s"], "discourage_commands": rep["discouraged"],
                         "joystick_legs": rep["steered"]} for rep in reps],
        "steered_legs": [{"repetition": s["repetition"], "leg": s["leg"],
                          "joystick_time_s": s["path"]["time_s"],
                          "refused_steps": s["path"]["refused"],
                          "pattern_rewards": s["rewards"]} for s in steered],
    }
    figures = _figures(ctx, world, cfg, before, after, steered, durations, reps)
    return ExperimentResult(NAME, "Multi-level input (Figs. 8, 9)", results, figures,
                            multi_level_text(results))


def _plan(world: World, learner: QLearner, patterns: PatternLearner) -> dict[str, Any]:
    """The greedy route from the start and the greedy pattern of each of its legs."""
    states = learner.greedy_route(world.graph.start)
    legs = [_leg(world, patterns, s, a) for s, a in zip(states, states[1:], strict=False)]
    return {"states": states, "legs": legs, "duration_s": sum(leg["tau_s"] for leg in legs)}


def _leg(world: World, patterns: PatternLearner, s: int, a: int) -> dict[str, Any]:
    """The leg s -> a with the robot's pattern on it and that pattern's motion time."""
    pair = (world.graph.names[s], world.graph.names[a])
    pattern = choose_pattern(world, patterns, pair)
    return {"leg": list(pair), "pattern": pattern,
            "tau_s": world.supervisor.motion(*pair, Pattern(pattern)).tau}


def _public(graph: Any, plan: dict[str, Any]) -> dict[str, Any]:
    return {"route": names(graph, plan["states"]), "duration_s": plan["duration_s"],
            "patterns": {f"{a} -> {b}": leg["pattern"] for leg in plan["legs"]
                         for a, b in [leg["leg"]]}}


def _figures(ctx: Context, world: World, cfg: MultiLevel, before: dict[str, Any],
             after: dict[str, Any], steered: list[dict[str, Any]], durations: list[float],
             reps: list[dict[str, Any]]) -> list[tuple[str, str]]:
    sup = world.supervisor

    def scene(plan: dict[str, Any], title: str, extra: list[dict[str, Any]]) -> dict[str, Any]:
        paths = [{"points": sup.motion(*leg["leg"], Pattern(leg["pattern"])).path.points,
                  "style": "path" if leg["pattern"] != "harmonic" else "planned"}
                 for leg in plan["legs"]]
        return map_scene(world.grid, paths=paths + extra, highlight=[cfg.avoid], title=title)

    user_paths = [{"points": s["path"]["points"], "style": "user"} for s in steered]
    plots.map_panels([scene(before, "before: learned route, harmonic motions (dashed)", []),
                      scene(after, "after: route and patterns (solid), joystick paths (purple)",
                            user_paths)], ctx.out / "fig9_lab.png")
    fig = plots.figure(8.0, 4.0)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.9, bottom=0.14)
    ax = fig.add_subplot()
    x = np.arange(len(durations))
    ax.bar(x, durations, color=["#8c8c8c"] + ["#1f77b4"] * len(reps))
    for i, rep in enumerate(reps, start=1):
        notes = (["discouraged"] if rep["discouraged"] else []) + \
                [f"joystick {a}->{b}" for a, b in rep["steered"]]
        ax.annotate("\n".join(notes), (i, durations[i]), xytext=(0, 3),
                    textcoords="offset points", ha="center", fontsize=6)
    ax.set_xticks(x, ["before"] + [str(i) for i in range(1, len(reps) + 1)])
    ax.set_ylim(min(durations) * 0.95, max(durations) * 1.04)
    ax.set_xlabel("repetition")
    ax.set_ylabel("task duration [s]")
    ax.set_title("duration of the task per repetition (chosen patterns' motion times)")
    plots.save(fig, ctx.out / "fig9_duration.png")
    return [("fig9_lab.png", "Fig. 9: the lab with via points; route and movement patterns "
                             "before (left) and after (right)"),
            ("fig9_duration.png", "Task duration per repetition")]
