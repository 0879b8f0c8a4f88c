"""What every experiment shares: the settings, routes and their durations, statistics, results.

The experiments reproduce the paper's Section "Experiments" (docs/model.md §6). Each one is a
module with a ``run(ctx) -> ExperimentResult`` function; :mod:`varauto.experiments.runner`
runs them, and :mod:`varauto.experiments.report` writes what they return.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from varauto.commands.episodes import EpisodeLog, run_episode, train
from varauto.commands.users import User
from varauto.experiments.backends import Backend, SerialBackend
from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.learning.settings import LearnSettings
from varauto.maps.grid import GridMap
from varauto.smdp.world import World, make_world
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route

BASE_SETTINGS = LearnSettings(q_init=0.0)
"""The settings every experiment starts from: the library's :class:`LearnSettings` defaults
(report.md prints them all) except ``q_init = 0``: Q-learning starts from zero, as in the
paper and docs/model.md §4 ("while Q is still zero ..."). An experiment that changes a field
says so in its report section."""


Progress = Callable[[int, int], None]
"""Called with ``(done, total)`` as an experiment advances."""


@dataclass(frozen=True)
class Context:
    """How one reproduction runs: where it writes, how many seeds, how much work."""

    out: Path
    """Folder that receives the figures (the runner writes report.md and results.json)."""
    seeds: int = 20
    """Seeds of the experiments that average over seeds (speed-up, robustness), >= 1."""
    quick: bool = False
    """Smaller budgets everywhere (for tests and a first look), same code paths."""
    seed: int = 0
    """Seed of the single-run experiments (task modification, loops, multi-level)."""
    progress: Progress | None = None
    """Progress callback of the experiment being run."""
    backend: Backend = field(default_factory=SerialBackend)
    """Where the independent runs (one per seed) execute; results are the same on every one."""
    maps: tuple[str, ...] = ()
    """The user's own map files (``reproduce --map``), studied beside the built-in and the
    generated maps by task modification's sensitivity study, loop freedom and the speed-up."""
    held_out: bool = False
    """The speed-up also runs on the ten held-out maps (``reproduce --held-out``:
    ``generated_maps.held_out_maps``), which nobody tuned for."""

    def advance(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress(done, total)

    def map(self, fn: Callable[[Any, Any], Any], shared: Any, items: Sequence[Any],
            done: int = 0, total: int | None = None) -> list[Any]:
        """``[fn(shared, item) for item in items]`` on the backend, in item order.

        Progress counts on from ``done`` towards ``total`` (default ``done + len(items)``) as
        runs finish, so an experiment with several batches shows one bar.
        """
        total = done + len(items) if total is None else total
        finished = [done]

        def tick(_i: int, _result: Any) -> None:
            finished[0] += 1
            self.advance(finished[0], total)

        return self.backend.map(fn, shared, items, on_result=tick)


@dataclass
class ExperimentResult:
    """What one experiment hands to the report: numbers, figures and prose."""

    name: str
    """The experiment's CLI name, e.g. ``task-modification``; also its results.json key."""
    title: str
    """Section title in report.md."""
    results: dict[str, Any]
    """JSON-able numbers and outcomes (no wall times, so runs compare byte for byte)."""
    figures: list[tuple[str, str]] = field(default_factory=list)
    """``(file name in the output folder, caption)`` of every PNG written."""
    markdown: str = ""
    """The report section's body: setup, numbers, paper vs this run."""


# ---------------------------------------------------------------------- worlds
_WORLDS: dict[tuple[Any, ...], World] = {}


def _map_key(source: str | GridMap) -> tuple[Any, ...]:
    """What a world is built from: a built-in map's name, or a map's content."""
    if isinstance(source, str):
        return ("builtin", source)
    g = source
    digest = hashlib.sha256(np.ascontiguousarray(g.occupied).tobytes()).hexdigest()
    return ("grid", g.name, digest, g.occupied.shape, g.resolution, g.origin,
            repr(sorted(g.via_points.items())), g.start, g.goal, g.robot_radius,
            repr(g.zones), g.yaw)


def shared_world(source: str | GridMap) -> World:
    """``make_world(source)`` (wheeled robot), built once per process and then shared.

    Building a world simulates every controller's motion (seconds on the larger maps), and
    ``reproduce all`` uses the same maps in several experiments; they only read the world
    (its grid, its task graph), so one build serves them all.
    """
    key = _map_key(source)
    if key not in _WORLDS:
        _WORLDS[key] = make_world(source)
    return _WORLDS[key]


_GRAPHS: dict[tuple[Any, ...], SMDPGraph] = {}


def _task_of(_shared: None, source: str | GridMap) -> SMDPGraph:
    return make_world(source).task()


def user_map_sources(paths: Sequence[str]) -> dict[str, str]:
    """``reproduce --map`` files by a readable, unique name (the file's stem, or its folder
    and stem where stems repeat: ROS maps are often all ``map.yaml``)."""
    out: dict[str, str] = {}
    for path in paths:
        p = Path(path)
        name = p.stem if p.stem != "map" else f"{p.parent.name}-{p.stem}"
        while name in out:
            name += "+"
        out[name] = str(path)
    return out


def shared_graph(source: str | GridMap) -> SMDPGraph:
    """The task graph of :func:`shared_world` (source), built once per process.

    Only the graph is kept when the world was not built here (:func:`build_graphs`).
    """
    key = _map_key(source)
    if key not in _GRAPHS:
        _GRAPHS[key] = shared_world(source).task()
    return _GRAPHS[key]


def build_graphs(backend: Backend, sources: Sequence[str | GridMap]) -> int:
    """Build the task graphs of ``sources`` not built yet, in parallel on ``backend``.

    Each world is built in a worker and only its graph comes back (a world with its
    controllers' fields is hundreds of MB). A world is a pure function of its map, so
    the graph equals the one built here. Returns how many were built.
    """
    todo = list({_map_key(s): s for s in sources if _map_key(s) not in _GRAPHS}.items())
    for (key, _), graph in zip(todo, backend.map(_task_of, None, [s for _, s in todo]),
                               strict=True):
        _GRAPHS[key] = graph
    return len(todo)


# ---------------------------------------------------------------------- routes
def names(graph: SMDPGraph, route: Sequence[int]) -> list[str]:
    """Via-point names of a route of state indices."""
    return [graph.names[s] for s in route]


def route_duration(graph: SMDPGraph, route: Sequence[int]) -> float:
    """Total run time of a route in seconds; ``inf`` unless it ends at the goal."""
    if not route or route[-1] != graph.goal:
        return float("inf")
    return float(sum(graph.tau[a, b] for a, b in zip(route, route[1:], strict=False)))


def optimal_duration(graph: SMDPGraph, start: int | None = None) -> float:
    """Run time of ``shortest_route`` (by tau) from ``start`` (default: the task's) to the goal."""
    route = shortest_route(graph, graph.start if start is None else start, graph.goal)
    return float("inf") if route is None else route_duration(graph, route)


def is_optimal(learner: QLearner, best: float) -> bool:
    """The greedy route from the start reaches the goal as fast as the shortest route."""
    return route_duration(learner.graph, learner.greedy_route(learner.graph.start)) <= best + 1e-9


def arrows(learner: QLearner) -> list[dict[str, str]]:
    """The greedy policy as map-scene arrows ``{"from", "to"}`` (every non-goal state)."""
    n = learner.graph.names
    return [{"from": n[s], "to": n[a]} for s, a in sorted(learner.greedy_policy().items())]


# -------------------------------------------------------------------- learning
def learn_task(learner: QLearner, episodes: int, progress: Progress | None = None,
               updates: list[UpdateRecord] | None = None) -> None:
    """Autonomous episodes from random via points, so that every state's policy is learned.

    Appends every Q update to ``updates`` when given (for plots of Q over time). Without
    ``progress`` the episodes run in one ``train`` call (compiled where the learner allows
    it, bit-equal to one ``run_episode`` per episode).
    """
    if progress is None:
        log = train(learner, episodes, starts="random")
        if updates is not None:
            for ep in log.episodes:
                updates.extend(ep.updates)
        return
    for i in range(episodes):
        episode = run_episode(learner, start=learner.random_start())
        if updates is not None:
            updates.extend(episode.updates)
        if progress is not None:
            progress(i + 1, episodes)


def episode(learner: QLearner, users: Sequence[User], updates: list[UpdateRecord],
            start: int | None = None) -> EpisodeLog:
    """One episode from ``start`` (default the task's) whose updates are appended to ``updates``."""
    log = run_episode(learner, users, start=start)
    updates.extend(log.updates)
    return log


def converge(learner: QLearner, sweeps: int = 500, tol: float = 1e-10) -> int:
    """Sweep the learner's own update over every admissible action until Q stops changing.

    With ``alpha = 1`` on a deterministic graph this is value iteration with exactly the
    learner's reward (r_T plus the bounded r_u); it gives a robot that "has learned the task"
    without depending on how exploration went. Returns the number of sweeps used.
    """
    pairs = [(s, int(a)) for s in range(learner.graph.n_states) if s != learner.graph.goal
             for a in learner.tables.actions[s]]
    for k in range(1, sweeps + 1):
        before = learner.q.copy()
        for s, a in pairs:
            learner.update(s, a, record=False)
        if np.max(np.abs(learner.q - before)) < tol:
            return k
    return sweeps


def user_seed(seed: int, stream: int = 1) -> np.random.SeedSequence:
    """The simulated user's seed, a child of ``SeedSequence(seed)`` apart from the learner's."""
    return np.random.SeedSequence([seed, stream])


# ------------------------------------------------------------------ statistics
def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the Student-t confidence interval of the mean (``(m, m, m)`` for one value)."""
    x = np.asarray(values, dtype=float)
    mean = float(x.mean())
    if len(x) < 2 or float(x.std(ddof=1)) == 0.0:
        return mean, mean, mean
    lo, hi = stats.t.interval(level, len(x) - 1, loc=mean, scale=stats.sem(x))
    return mean, float(lo), float(hi)


def mean_interval(values: Sequence[float], seed: int = 0,
                  level: float = 0.95) -> tuple[float, float, float]:
    """Mean and its percentile-bootstrap interval (``scipy.stats.bootstrap``, 2000 resamples).

    Episodes-to-optimal are skewed (most runs are fast, a few very slow), where a t-interval
    would reach below zero; the bootstrap interval stays inside the data's range.
    """
    x = np.asarray(values, dtype=float)
    mean = float(x.mean())
    if len(x) < 2 or np.ptp(x) == 0:
        return mean, mean, mean
    res = stats.bootstrap((x,), np.mean, n_resamples=2000, confidence_level=level,
                          method="percentile", random_state=np.random.default_rng(seed))
    return mean, float(res.confidence_interval.low), float(res.confidence_interval.high)


def t_band(samples: np.ndarray, level: float = 0.95) -> tuple[np.ndarray, ...]:
    """Column means of ``(runs, points)`` samples with Student-t intervals: ``(mean, lo, hi)``."""
    x = np.asarray(samples, dtype=float)
    mean = x.mean(axis=0)
    if len(x) < 2:
        return mean, mean, mean
    half = stats.t.ppf(0.5 + level / 2.0, len(x) - 1) * x.std(axis=0, ddof=1) / np.sqrt(len(x))
    return mean, mean - half, mean + half


def wilson(successes: np.ndarray, n: int, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Wilson score interval of proportions ``successes / n`` (element-wise)."""
    z = float(stats.norm.ppf(0.5 + level / 2.0))
    p = np.asarray(successes, dtype=float) / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def ratio_interval(num: Sequence[float], den: Sequence[float], seed: int = 0,
                   level: float = 0.95) -> tuple[float, float, float]:
    """``mean(num) / mean(den)`` with a percentile bootstrap interval (two samples)."""
    a, b = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    ratio = float(a.mean() / b.mean())
    if len(a) < 2 or len(b) < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        return ratio, ratio, ratio
    res = stats.bootstrap((a, b), lambda x, y, axis=-1: x.mean(axis) / y.mean(axis),
                          n_resamples=2000, confidence_level=level, method="percentile",
                          vectorized=True, random_state=np.random.default_rng(seed))
    return ratio, float(res.confidence_interval.low), float(res.confidence_interval.high)


def rounded(value: Any, digits: int = 4) -> Any:
    """Floats rounded, numpy scalars made plain and ``inf``/``nan`` made ``None``, throughout."""
    if isinstance(value, dict):
        return {str(k): rounded(v, digits) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [rounded(v, digits) for v in value]
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer | int):
        return int(value)
    if isinstance(value, np.floating | float):
        v = float(value)
        return round(v, digits) if np.isfinite(v) else None
    return value
