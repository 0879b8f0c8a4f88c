"""Multi-level input (paper Figs. 8 and 9; docs/experiments.md): the walking robot's patterns.

The walking robot has learned a task over the harmonic controllers. Then it repeats the task
greedily with a user beside it who works at two levels:

* **subgoals** (on ``mavhome-lab``, as in the paper): whenever the robot is about to choose
  via-003 (too close to the wall) the user commands the best other via point;
* **joystick**: the user knows a faster way on some legs: a leg walked with its fastest safe
  pattern (straight where the line is free, two-segment round a corner, never harmonic).
  Once per repetition, at the first decision where the user's fastest way from here (on
  the times the user knows) differs from what the robot is about to do, the user takes the
  stick and walks the robot along that way: steps of ``LeggedRobot.joystick_step_m``
  towards a point ahead on the user's path with Gaussian heading noise, each step checked
  by ``Supervisor.check_motion`` (a refused step is turned by 15, 30, ... degrees). The
  route learner is credited with the steered time
  (:func:`~varauto.learning.timing.timed_update`) and the pattern learner rewards each
  planned pattern by minus its distance to the steered path.

After each repetition the route learner's tables are refreshed from the pattern learner
(:func:`pattern_graph`): a leg's tau is the motion time of its learned pattern, so a faster
pattern can change the route. The duration reported after a repetition is what the robot
would now do alone: its greedy route, walked with its greedy patterns.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.episodes import check_command
from varauto.commands.users import AvoidUser, Decision
from varauto.control.patterns import Pattern
from varauto.control.robots import LeggedRobot, Pose, joystick_step, wrap_angle
from varauto.experiments import multi_level_text
from varauto.experiments.common import (
    BASE_SETTINGS,
    Context,
    ExperimentResult,
    learn_task,
    user_seed,
)
from varauto.experiments.common import names as route_names
from varauto.experiments.generated_maps import generated_maps, random_rooms_map, ring_map
from varauto.learning.patterns import PatternLearner, PatternSettings, resample
from varauto.learning.qlearning import QLearner
from varauto.learning.timing import timed_update, with_tau
from varauto.smdp.world import World, make_world
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route
from varauto.supervisor.safety import first_unsafe_cell

NAME = "multi-level"
SUBGOAL_PHASE = 5
"""Most repetitions with subgoal commands only, before the joystick repetitions."""
TURNS = (0.0, 1, -1, 2, -2, 3, -3, 4, -4)
"""Direction offsets the user tries, in multiples of 15 degrees, when a step is refused."""


@dataclass(frozen=True)
class MultiLevel:
    """The experiment's parameters."""

    maps: tuple[str, ...] = ("mavhome-lab", *generated_maps(0))
    """Built-in maps and generated ones (``ring-K-SEED``, ``rooms-RxC-SEED``: the maps of
    :mod:`~varauto.experiments.generated_maps`)."""
    avoid: str = "via-003"
    """The via point the user discourages, on maps that have it (mavhome-lab)."""
    repetitions: int = 8
    """Repetitions of the task with the user."""
    learn_episodes: int = 200
    """Autonomous episodes, from random via points, before the repetitions."""
    knows: float = 0.5
    """Probability that the user knows the faster pattern of a leg that has one."""
    noise_rad: float = 0.25
    """Standard deviation of the user's stick direction, radians."""
    lookahead_m: float = 0.5
    """How far ahead on the path the user aims the stick."""


def load_world(name: str) -> World:
    """The walking robot's world on a built-in map, a generated ``ring-K-SEED`` (a ring of
    rooms, K per side) or ``rooms-RxC-SEED`` (R x C random rooms and doors)."""
    if ring := re.fullmatch(r"ring-(\d+)-(\d+)", name):
        return make_world(ring_map(int(ring[1]), int(ring[2])), "legged")
    if rooms := re.fullmatch(r"rooms-(\d+)x(\d+)-(\d+)", name):
        return make_world(random_rooms_map(int(rooms[1]), int(rooms[2]), int(rooms[3])),
                          "legged")
    return make_world(name, "legged")


def choose_pattern(world: World, patterns: PatternLearner, pair: tuple[str, str]) -> str:
    """The robot's movement pattern on a leg: the learner's greedy one among the safe ones."""
    return patterns.greedy(pair, list(world.supervisor.motions[pair]))


def pattern_graph(world: World, patterns: PatternLearner) -> SMDPGraph:
    """The world's graph with each leg's tau = the motion time of its learned pattern.

    This is what the route learner is refreshed with (``QLearner.set_graph``): the time a
    leg takes is the time of the pattern the robot will walk it with (docs/model.md §3).
    """
    graph, sup = world.graph, world.supervisor
    taus = {(graph.index(a), graph.index(b)): sup.motion(a, b, Pattern(choose_pattern(
        world, patterns, (a, b)))).tau for a, b in sup.motions}
    return with_tau(graph, taus)


class WalkingUser:
    """Knows the fastest pattern of some legs, and steers the robot along it (noisily)."""

    def __init__(self, world: World, rng: np.random.Generator, cfg: MultiLevel):
        self.world, self.rng, self.cfg = world, rng, cfg
        graph, motions = world.graph, world.supervisor.motions
        self.known: dict[tuple[str, str], Pattern] = {}
        # In the graph's order: the supervisor's dict order depends on string hashing.
        for pair in sorted(motions, key=lambda ab: (graph.index(ab[0]), graph.index(ab[1]))):
            by = motions[pair]
            fastest = min(by, key=lambda p: by[p].tau)
            if fastest is not Pattern.HARMONIC and rng.random() < cfg.knows:
                self.known[pair] = fastest
        taus = {(graph.index(a), graph.index(b)): motions[(a, b)][p].tau
                for (a, b), p in self.known.items()}
        known = with_tau(graph, taus)
        adm = known.admissible.copy()
        if cfg.avoid in graph.names:  # the same user does not want to pass there
            adm[:, graph.index(cfg.avoid)] = False
        self.graph = SMDPGraph(graph.names, adm, known.tau, known.length, graph.start,
                               graph.goal)
        """The legs and durations as the user knows them."""

    def advice(self, s: int, a: int, pattern: str) -> tuple[int, Pattern] | None:
        """The user's way from ``s`` when it is faster than ``(a, pattern)``, else ``None``."""
        route = shortest_route(self.graph, s, self.graph.goal)
        if route is None or len(route) < 2:
            return None
        names = self.graph.names
        hop = route[1]
        way = self.known.get((names[s], names[hop]))
        if way is None or (hop, way.value) == (a, pattern):
            return None
        return hop, way

    def best_duration(self) -> float:
        """The task's duration along the user's fastest way (the user's known times)."""
        route = shortest_route(self.graph, self.graph.start, self.graph.goal)
        if route is None:
            raise ValueError("the user knows no way from the start to the goal")
        return float(sum(self.graph.tau[x, y] for x, y in zip(route, route[1:], strict=False)))


def steer_along(world: World, path: np.ndarray, rng: np.random.Generator, noise_rad: float,
                lookahead_m: float, max_steps: int = 400) -> dict[str, Any] | None:
    """Walk the robot along ``path`` by joystick steps, each checked by the supervisor first.

    The user aims at the path's point ``lookahead_m`` ahead, with Gaussian noise of
    ``noise_rad``; a refused step is turned by 15, 30, ... 60 degrees; the last step lands
    on the path's end. ``None`` when no direction works (the user gives up).
    """
    robot, sup = world.robot, world.supervisor
    if not isinstance(robot, LeggedRobot):
        raise ValueError("joystick steps are defined for the legged robot")
    pts = np.asarray(path, dtype=float)
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    samples = resample(pts, max(2, int(math.ceil(length / 0.05)) + 1))
    goal, k = samples[-1], 0
    first = samples[min(1, len(samples) - 1)] - samples[0]
    pose = Pose(float(pts[0, 0]), float(pts[0, 1]), math.atan2(first[1], first[0]))
    points, refused, time_s = [(pose.x, pose.y)], 0, 0.0
    for _ in range(max_steps):
        gap = goal - (pose.x, pose.y)
        if float(np.hypot(*gap)) <= robot.joystick_step_m:
            if not sup.check_motion(np.array([[pose.x, pose.y], goal])).accepted:
                return None
            time_s += _step_time(robot, pose, math.atan2(gap[1], gap[0]), float(np.hypot(*gap)))
            points.append((float(goal[0]), float(goal[1])))
            return {"points": np.asarray(points), "refused": refused, "time_s": time_s}
        while k < len(samples) - 1 and np.hypot(*(samples[k] - (pose.x, pose.y))) < lookahead_m:
            k += 1
        aim = samples[k] - (pose.x, pose.y)
        heading = math.atan2(aim[1], aim[0]) + float(rng.normal(0.0, noise_rad))
        for turn in TURNS:
            new = joystick_step(robot, pose, heading + turn * math.pi / 12)
            if sup.check_motion(np.array([[pose.x, pose.y], [new.x, new.y]])).accepted:
                break
            refused += 1
        else:
            return None
        time_s += _step_time(robot, pose, new.theta, robot.joystick_step_m)
        pose = new
        points.append((pose.x, pose.y))
    return None


def _step_time(robot: LeggedRobot, pose: Pose, direction: float, distance: float) -> float:
    return abs(wrap_angle(direction - pose.theta)) * robot.turn_cost_s_per_rad + \
        distance / robot.speed


def plan(world: World, learner: QLearner, patterns: PatternLearner) -> dict[str, Any]:
    """What the robot would do alone now: its greedy route and each leg's greedy pattern."""
    states = learner.greedy_route(world.graph.start)
    legs = [_leg(world, patterns, s, a) for s, a in zip(states, states[1:], strict=False)]
    reached = states[-1] == world.graph.goal
    duration = sum(leg["tau_s"] for leg in legs) if reached else float("inf")
    return {"states": states, "legs": legs, "duration_s": duration}


def _leg(world: World, patterns: PatternLearner, s: int, a: int) -> dict[str, Any]:
    pair = (world.graph.names[s], world.graph.names[a])
    pattern = choose_pattern(world, patterns, pair)
    return {"leg": list(pair), "pattern": pattern,
            "tau_s": world.supervisor.motion(*pair, Pattern(pattern)).tau}


@dataclass
class Run:
    """One seed on one map: the learners, the user and what happened."""

    world: World
    learner: QLearner
    patterns: PatternLearner
    user: WalkingUser
    avoid: AvoidUser | None
    plans: list[dict[str, Any]]
    steered: list[dict[str, Any]]
    discouraged: int = 0


def run_seed(world: World, cfg: MultiLevel, seed: int) -> Run:
    """Learn the task, then repeat it with the user: with subgoal commands only until a
    repetition needs none (at most ``SUBGOAL_PHASE``), then ``repetitions`` times with the
    joystick too. ``plans[0]`` is before the user, ``plans[1]`` after the subgoal phase,
    ``plans[1 + r]`` after joystick repetition r."""
    graph = world.graph
    learner = QLearner(graph, BASE_SETTINGS, seed=seed)
    learn_task(learner, cfg.learn_episodes)
    patterns = PatternLearner(PatternSettings(epsilon=0.0), seed=seed)
    user = WalkingUser(world, np.random.default_rng(user_seed(seed, 5)), cfg)
    avoid = (AvoidUser(f"discourage:{cfg.avoid}", graph, graph.index(cfg.avoid))
             if cfg.avoid in graph.names else None)
    run = Run(world, learner, patterns, user, avoid, [plan(world, learner, patterns)], [])
    for _ in range(SUBGOAL_PHASE):  # until the robot's own route needs no more commands
        given = run.discouraged
        repetition(run, 0)
        if run.discouraged == given:
            break
    run.plans.append(plan(world, learner, patterns))
    for r in range(1, cfg.repetitions + 1):
        repetition(run, r)
        learner.set_graph(pattern_graph(world, patterns))
        run.plans.append(plan(world, learner, patterns))
    return run


def repetition(run: Run, number: int) -> None:
    """The task done once, greedily, with the user; learns from every transition.

    Repetition 0 (the subgoal phase) has subgoal commands only: the user first sets the
    route. From repetition 1 on, the user also takes the joystick on the first leg where
    the user's way differs from the robot's (one steered leg per repetition; a leg the user
    gives up on does not count).
    """
    world, learner, graph = run.world, run.learner, run.world.graph
    s, joystick = graph.start, number > 0  # at most one steered leg per repetition
    for d in range(learner.settings.decisions_limit(graph.n_states)):
        if s == graph.goal:
            break
        a, commanded = learner.greedy(s), False
        if run.avoid is not None and a == run.avoid.v:
            cmd = run.avoid.command(Decision(learner, s, learner.episodes, d))
            verdict = check_command(graph, s, cmd) if cmd is not None else None
            if verdict is not None and verdict.accepted:
                a, commanded, run.discouraged = verdict.route[0], True, run.discouraged + 1
        pair = (graph.names[s], graph.names[a])
        pattern = choose_pattern(world, run.patterns, pair)
        tau = world.supervisor.motion(*pair, Pattern(pattern)).tau
        advice = run.user.advice(s, a, pattern) if joystick else None
        if advice is not None:
            walked = _steer(run, s, *advice, number)
            if walked is not None:
                a, tau, commanded, joystick = advice[0], walked, True, False
        timed_update(learner, s, a, tau, commanded=commanded)
        s = a
    learner.end_episode()


def _steer(run: Run, s: int, target: int, way: Pattern, number: int) -> float | None:
    """The user walks the leg ``s -> target`` along ``way``; the steered time, or ``None``."""
    world, names = run.world, run.world.graph.names
    pair = (names[s], names[target])
    motions = world.supervisor.motions[pair]
    walk = steer_along(world, motions[way].path.points, run.user.rng, run.user.cfg.noise_rad,
                       run.user.cfg.lookahead_m)
    if walk is None:
        run.steered.append({"repetition": number, "leg": list(pair), "way": way.value,
                            "reached": False})
        return None
    planned = {p: m.path.points for p, m in motions.items()}
    rewards = run.patterns.learn_from_steering(pair, planned, walk["points"])
    unsafe = first_unsafe_cell(world.grid, walk["points"]) is not None
    run.steered.append({"repetition": number, "leg": list(pair), "way": way.value,
                        "reached": True, "time_s": walk["time_s"],
                        "pattern_time_s": motions[way].tau, "refused_steps": walk["refused"],
                        "unsafe": unsafe, "closest": max(rewards, key=lambda p: rewards[p]),
                        "points": walk["points"]})
    return float(walk["time_s"])


def _load(_shared: None, name: str) -> World:
    """:func:`load_world` (a pure function: it runs on any backend)."""
    return load_world(name)


def _both_arms(shared: tuple[World, MultiLevel], seed: int) -> tuple[Run, Run]:
    """One seed with the joystick and, as the control arm, with subgoal commands only."""
    world, cfg = shared
    return run_seed(world, cfg, seed), run_seed(world, replace(cfg, knows=0.0), seed)


def run(ctx: Context, cfg: MultiLevel | None = None) -> ExperimentResult:
    """Every map x seed, with and without the joystick; durations with CIs, route changes."""
    cfg = cfg or MultiLevel()
    if ctx.quick:
        cfg = replace(cfg, learn_episodes=150, repetitions=5)
    per_map, first, total = {}, None, len(cfg.maps) * ctx.seeds
    worlds = ctx.backend.map(_load, None, list(cfg.maps))  # built in parallel
    for m, (name, world) in enumerate(zip(cfg.maps, worlds, strict=True)):
        pairs = ctx.map(_both_arms, (world, cfg), range(ctx.seeds), m * ctx.seeds, total)
        joystick, subgoals = [j for j, _ in pairs], [s for _, s in pairs]
        per_map[name] = multi_level_text.summarise(joystick, subgoals)
        first = first or joystick[0]
    results = {"maps": per_map, "seeds": ctx.seeds, "repetitions": cfg.repetitions,
               "learn_episodes": cfg.learn_episodes, "knows": cfg.knows,
               "noise_rad": cfg.noise_rad, "discouraged": cfg.avoid,
               "duration_fell_on_every_map": all(v["fall_ci95"][0] > 0 for v in per_map.values()),
               "unsafe_steps": sum(v["unsafe_steered_legs"] for v in per_map.values()),
               "example": multi_level_text.example(first, route_names)}
    figures = multi_level_text.figures(ctx.out, per_map, first)
    return ExperimentResult(NAME, "Multi-level input (Figs. 8, 9)", results, figures,
                            multi_level_text.markdown(results))
