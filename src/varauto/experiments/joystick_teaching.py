"""Joystick-only teaching of the wheeled robot (docs/experiments.md, "Joystick teaching").

The robot learns the office task in a live :class:`~varauto.commands.session.RobotSession`
(continuous simulated time, every motion through the supervisor). The only user is a
simulated person with a joystick: at a fraction of the decisions the person takes the
stick and drives the robot towards the next via point of the fastest route, aiming at a
point ahead on that controller's harmonic path, with Gaussian noise on the stick's
direction. Every stick sample goes through the session: the supervisor lets the step move,
slide along a wall, or stop; a steered robot that comes within the capture radius of a via
point has arrived there, and the leg is credited with the time it really took
(docs/model.md §3). If the robot is stuck for ``stuck_s`` the person lets go and the robot
resumes on its own. The same seeds without the person are the autonomous baseline, tuned
as the speed-up experiment tunes it: from each ``q_init`` of ``speedup_runs.Q_STARTS``, the
one with the fewest episodes to stay optimal reported. The person teaches our learner at
the library's defaults (``LearnSettings()``, as ``varauto train`` runs it) and, as an
ablation without the hop-count prior (docs/model.md §4.3), from a zero start.

Measures, per run (as the speed-up's, ``speedup_runs``): the episodes until the greedy
route is optimal and stays optimal (primary) and the episodes to the first optimal one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.joystick import JoystickCommand
from varauto.commands.session import RobotSession
from varauto.experiments import plots
from varauto.experiments.common import (
    Context,
    ExperimentResult,
    is_optimal,
    mean_interval,
    optimal_duration,
    ratio_interval,
    shared_world,
    user_seed,
    wilson,
)
from varauto.experiments.report_text import num, table
from varauto.experiments.speedup_runs import Q_STARTS, first_optimal, stays_optimal_from
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.smdp.world import World
from varauto.supervisor.plans import optimal_actions
from varauto.supervisor.safety import first_unsafe_cell

NAME = "joystick-teaching"
QUICK_SEEDS = 5
"""Most seeds of a ``--quick`` run (the steering is simulated sample by sample)."""
DRIFT = 0.95
"""Correlation of the aiming error from one stick sample to the next: a person's error
drifts (an AR(1) process whose spread is ``noise_rad``), it is not fresh at every sample."""


@dataclass(frozen=True)
class JoystickTeaching:
    """The experiment's parameters."""

    map_name: str = "office"
    episodes: int = 400
    """Episodes per run; a run never optimal counts as ``episodes + 1``."""
    rate: float = 0.1
    """Fraction of the decisions at which the person takes the stick."""
    noise_rad: float = 0.4
    """Spread (standard deviation) of the person's aiming error, radians."""
    push: float = 0.8
    """How far the stick is pushed (the speed is ``push * max_speed`` when aligned)."""
    lookahead_m: float = 0.6
    """How far ahead on the path the person aims."""
    dt: float = 0.1
    """Simulated seconds per stick sample."""
    stuck_s: float = 60.0
    """The person lets go after this long on one leg without arriving."""


METHODS: dict[str, tuple[float, bool]] = {
    **{f"autonomous q_init={q:g}": (q, False) for q in Q_STARTS},
    "joystick": (LearnSettings().q_init, True),
    "joystick q_init=0": (0.0, True),
}
"""The runs of every seed: ``(q_init, with the person)``; the rest are the library defaults."""


@dataclass(frozen=True)
class TeachingResult:
    """Per seed and method: episodes to stay optimal and to the first optimal episode; the
    steering's safety."""

    seeds: int
    episodes: int
    stays: dict[str, list[int]]
    """Per method, per seed: episodes until the greedy route is optimal to the end."""
    firsts: dict[str, list[int]]
    """Per method, per seed: episodes to the first optimal greedy route."""
    steered_legs: int
    """Steered segments that arrived at a via point (credited transitions)."""
    released: int
    """Legs the person gave up on (the robot resumed on its own)."""
    moved_steps: int
    slid_steps: int
    stopped_steps: int
    """Stick samples the supervisor executed as steered, slid along a wall, or stopped."""
    unsafe_steps: int
    """Executed steps that entered a blocked cell (checked independently afterwards)."""
    steered_over_controller_time: float
    """Mean ratio of a steered leg's credited time to its harmonic controller's tau."""
    curves: dict[str, list[float]]
    """Fraction of seeds optimal after each episode, per method."""

    def summary(self) -> dict[str, Any]:
        """The JSON-able figures: means with 95% bootstrap CIs, the tuned autonomous learner
        and the speed-up ratios (tuned autonomous over each joystick method)."""
        stats: dict[str, dict[str, Any]] = {}
        for m, stays in self.stays.items():
            stay, first = mean_interval(stays), mean_interval(self.firsts[m])
            stats[m] = {"stay_mean": stay[0], "stay_ci95": list(stay[1:]),
                        "first_mean": first[0], "first_ci95": list(first[1:]),
                        "never_stays": int(sum(x > self.episodes for x in stays))}
        autos = [m for m, (_, person) in METHODS.items() if not person]
        best = min(autos, key=lambda m: (stats[m]["stay_mean"], stats[m]["stay_ci95"][1]))
        ratios = {m: list(ratio_interval(self.stays[best], self.stays[m]))
                  for m, (_, person) in METHODS.items() if person}
        return asdict(self) | {
            "methods": stats, "baseline": best,
            "autonomous_mean": stats[best]["stay_mean"],
            "autonomous_ci95": stats[best]["stay_ci95"],
            "joystick_mean": stats["joystick"]["stay_mean"],
            "joystick_ci95": stats["joystick"]["stay_ci95"],
            "ratio_autonomous_over_joystick": ratios["joystick"][0],
            "ratio_ci95": ratios["joystick"][1:], "ratios": ratios,
            "collisions": self.unsafe_steps,
        }


class StickUser:
    """A person who sometimes drives the robot along the fastest route with a noisy stick."""

    def __init__(self, world: World, rng: np.random.Generator, cfg: JoystickTeaching):
        self.world, self.rng, self.cfg = world, rng, cfg
        graph = world.task()
        self.best = optimal_actions(graph, graph.goal)
        self.offset = 0.0
        """The person's aiming error now, radians: it drifts (see ``DRIFT``)."""
        self._arc: tuple[np.ndarray | None, np.ndarray] = (None, np.zeros(1))

    def target(self, here: str) -> str | None:
        """Where the person drives from ``here`` now, or ``None`` (the robot decides)."""
        s = self.world.graph.index(here)
        if s not in self.best or self.rng.random() >= self.cfg.rate:
            return None
        return self.world.graph.names[min(self.best[s])]

    def stick(self, path: np.ndarray, x: float, y: float) -> JoystickCommand:
        """The stick aimed ``lookahead_m`` ahead of the path point nearest to ``(x, y)``."""
        near = int(np.argmin(np.hypot(path[:, 0] - x, path[:, 1] - y)))
        if self._arc[0] is not path:  # the arc length along the path, once per path
            self._arc = (path, np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path,
                                                                              axis=0).T))]))
        arc = self._arc[1]
        k = int(np.searchsorted(arc, arc[near] + self.cfg.lookahead_m))
        aim = path[min(k, len(path) - 1)] - (x, y)
        self.offset = DRIFT * self.offset + float(
            self.rng.normal(0.0, self.cfg.noise_rad * math.sqrt(1.0 - DRIFT**2)))
        angle = math.atan2(aim[1], aim[0]) + self.offset
        return JoystickCommand(self.cfg.push * math.cos(angle), self.cfg.push * math.sin(angle))


class _Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _new_tally() -> dict[str, Any]:
    return {"moved": 0, "slid": 0, "stopped": 0, "unsafe": 0, "legs": 0, "released": 0,
            "ratios": []}


def _teach_seed(shared: tuple[World, JoystickTeaching],
                seed: int) -> tuple[dict[str, list[bool]], dict[str, Any]]:
    """One seed, every method of :data:`METHODS` (a pure function: it runs on any backend)."""
    world, cfg = shared
    tally = _new_tally()
    runs = {m: teach(world, cfg, seed, cfg.rate if person else 0.0, tally,
                     LearnSettings(q_init=q))
            for m, (q, person) in METHODS.items()}
    return runs, tally


def teach(world: World, cfg: JoystickTeaching, seed: int, rate: float,
          tally: dict[str, Any], settings: LearnSettings | None = None) -> list[bool]:
    """One run: ``cfg.episodes`` episodes in a session; whether optimal after each."""
    clock = _Clock()
    learner = QLearner(world.task(), settings or LearnSettings(), seed=seed)
    session = RobotSession(world, learner, clock=clock)
    user = StickUser(world, np.random.default_rng(user_seed(seed, 7)), replace(cfg, rate=rate))
    best, optimal = optimal_duration(world.task()), []
    while session.learner.episodes < cfg.episodes:
        episodes = session.learner.episodes
        here = session.at
        target = user.target(here) if here is not None and session.leg is None else None
        if here is not None and target is not None:  # a target only where the robot is at
            _drive(session, clock, user, here, target, tally)
        elif session.leg is not None:
            session.tick(max(session.leg.motion.tau - session.leg.t, 0.0) + 1e-9)
        else:
            session.tick(cfg.dt)
        if session.learner.episodes > episodes:
            optimal.append(is_optimal(session.learner, best))
    return optimal


def _drive(session: RobotSession, clock: _Clock, user: StickUser, here: str, target: str,
           tally: dict[str, Any]) -> None:
    """The person drives from ``here`` towards ``target`` until the robot arrives somewhere."""
    cfg, grid = user.cfg, session.world.grid
    path = session.world.supervisor.motion(here, target).path.points
    user.offset = float(user.rng.normal(0.0, cfg.noise_rad))
    counts, t0 = dict(session.joystick_outcomes), session.time
    steps: list[tuple[tuple[float, float], tuple[float, float]]] = []
    while session.at in (here, None) and session.time - t0 < cfg.stuck_s:
        before = (session.pose.x, session.pose.y)
        session.command(user.stick(path, session.pose.x, session.pose.y))
        session.tick(cfg.dt)
        clock.now += cfg.dt
        steps.append((before, (session.pose.x, session.pose.y)))
    tally["unsafe"] += unsafe_steps(grid, steps)
    for outcome, n in session.joystick_outcomes.items():
        tally[outcome] += n - counts.get(outcome, 0)
    arrived = session.at not in (here, None)
    if arrived and session.journal and session.journal[-1].get("kind") == "transition":
        rec = session.journal[-1]
        tally["ratios"].append(rec["tau"] / session.world.supervisor.motion(rec["s"],
                                                                            rec["a"]).tau)
        tally["legs"] += 1
    clock.now += 10.0 * session.settings.deadman_s  # the person lets go
    session.tick(cfg.dt)
    tally["released"] += not arrived
    session.take_journal()


def unsafe_steps(grid: Any, steps: list[tuple[tuple[float, float], tuple[float, float]]]) -> int:
    """How many executed steps ``(before, after)`` touch a cell motion may not enter.

    Each step is checked by ``first_unsafe_cell``; when the steps join up into one
    polyline (each starts where the last ended) and that polyline is safe, so is every
    step, and one check of the polyline answers for all of them.
    """
    if not steps:
        return 0
    joined = all(a[1] == b[0] for a, b in zip(steps, steps[1:], strict=False))
    if joined and first_unsafe_cell(grid, np.array([steps[0][0], *(s[1] for s in steps)])) \
            is None:
        return 0
    return sum(first_unsafe_cell(grid, np.array(step)) is not None for step in steps)


def run(ctx: Context, cfg: JoystickTeaching | None = None) -> ExperimentResult:
    """Every seed with and without the person; episodes to optimal, speed-up, safety."""
    cfg = cfg or JoystickTeaching()
    if ctx.quick:  # a first look: at most QUICK_SEEDS seeds, a short run each
        cfg = replace(cfg, episodes=60)
        ctx = replace(ctx, seeds=min(ctx.seeds, QUICK_SEEDS))
    world = shared_world(cfg.map_name)
    tally = _new_tally()
    curves: dict[str, list[list[bool]]] = {m: [] for m in METHODS}
    for runs, part in ctx.map(_teach_seed, (world, cfg), range(ctx.seeds)):
        for m, optimal in runs.items():
            curves[m].append(optimal)
        for key, value in part.items():  # merged in seed order, as one run would add them
            tally[key] += value
    stays = {k: [stays_optimal_from(c) for c in v] for k, v in curves.items()}
    firsts = {k: [first_optimal(c) for c in v] for k, v in curves.items()}
    result = TeachingResult(
        ctx.seeds, cfg.episodes, stays, firsts, tally["legs"],
        tally["released"], tally["moved"], tally["slid"], tally["stopped"], tally["unsafe"],
        float(np.mean(tally["ratios"])) if tally["ratios"] else float("nan"),
        {k: np.mean(np.array(v, dtype=float), axis=0).tolist() for k, v in curves.items()})
    results = result.summary() | {"map": cfg.map_name, "rate": cfg.rate,
                                  "noise_rad": cfg.noise_rad, "push": cfg.push}
    figure = _figure(ctx, result)
    return ExperimentResult(NAME, "Joystick-only teaching (wheeled robot)", results, [figure],
                            _markdown(results))


def _figure(ctx: Context, result: TeachingResult) -> tuple[str, str]:
    fig = plots.figure(7.0, 3.6)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.9, bottom=0.14)
    ax = fig.add_subplot()
    for label, colour in ((result.summary()["baseline"], plots.GREY), ("joystick", "#1f77b4"),
                          ("joystick q_init=0", "#9467bd")):
        frac = np.asarray(result.curves[label])
        lo, hi = wilson(np.round(frac * result.seeds), result.seeds)
        x = np.arange(1, len(frac) + 1)
        ax.plot(x, frac, color=colour, lw=1.5, label=label)
        ax.fill_between(x, lo, hi, color=colour, alpha=0.15, lw=0)
    ax.set_ylim(0, 1.02)
    ax.set_xlim(0, result.episodes)
    ax.set_xlabel("episode")
    ax.set_ylabel("fraction of seeds optimal")
    ax.set_title("joystick-only teaching vs autonomous learning (95% Wilson bands)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    plots.save(fig, ctx.out / "joystick_teaching.png")
    return ("joystick_teaching.png", "Fraction of seeds whose greedy route is optimal, per "
                                     "episode (y from 0)")


def _markdown(r: dict[str, Any]) -> str:
    def ci(stats: dict[str, Any], key: str) -> str:
        lo, hi = stats[f"{key}_ci95"]
        return f"{num(stats[f'{key}_mean'])} [{num(lo)}, {num(hi)}]"

    rows = [[f"`{m}`" + (" (the tuned baseline)" if m == r["baseline"] else ""),
             ci(st, "stay"), ci(st, "first"), f"{st['never_stays']} of {r['seeds']}"]
            for m, st in r["methods"].items()]
    ratios = "; ".join(f"`{m}` {num(v[0], 2)}x (95% CI {num(v[1], 2)}-{num(v[2], 2)})"
                       for m, v in r["ratios"].items())
    steps = r["moved_steps"] + r["slid_steps"] + r["stopped_steps"]
    return f"""
**Setup.** The wheeled robot on `{r['map']}`, {r['seeds']} seeds, {r['episodes']} episodes
each, in a live session (continuous time, every motion checked by the supervisor). At
{100 * r['rate']:.0f}% of the decisions a simulated person takes the joystick and drives
towards the next via point of the fastest route: stick pushed to {r['push']}, aimed 0.6 m
ahead on the controller's path, with an aiming error that drifts (AR(1), correlation
{DRIFT} per 0.1 s sample, spread {r['noise_rad']} rad). Arrival within the capture radius
credits the transition with the time it really took. No other commands. The person
teaches our learner at the library defaults (`joystick`) and from a zero start
(`joystick q_init=0`, no hop-count prior); the same seeds without the person, from each
start of the speed-up experiment's grid, are the autonomous runs, and the best of them is
the baseline (as in the speed-up experiment).

{table(["method", "episodes to stay optimal (95% CI)", "episodes to first optimal",
        "never stays optimal"], rows)}

Speed-up, tuned autonomous (`{r["baseline"]}`) over each joystick method, episodes to
stay optimal: {ratios}. Steered legs credited (both joystick methods): {r['steered_legs']},
at {num(r['steered_over_controller_time'], 2)}x the harmonic controller's tau on average;
legs given up (the robot resumed): {r['released']}. Safety: of {steps} stick samples the
supervisor executed {r['moved_steps']} as steered, slid {r['slid_steps']} along a wall and
stopped {r['stopped_steps']}; executed steps entering a blocked cell: {r['collisions']}.
"""
