"""Benchmark of the learner: update throughput, learning from scratch, the loop ablation.

``varauto bench learn`` runs :func:`run`; :func:`bench_learn` measures given graphs.
Sections per graph (docs/benchmarks.md, "Learning"):

* ``learner``: Q updates per second of one ``QLearner`` (``update(s, a, record=False)``
  and ``update(s, a)``, which builds the record, and whole decisions: explore + update +
  log inside ``train``);
* ``batch``: whole decisions (each one Q update) per second of a ``BatchQLearner`` of
  ``agents`` learners learning from scratch (many seeds stepped together by the same
  update functions);
* ``learn``: episodes and wall time until the greedy route from the start is a fastest
  route for good (``window`` episodes in a row), learning autonomously from scratch from
  the graph's start, per seed; also the first episode it was one;
* ``reference`` (from :func:`~varauto.benchmarks.reference.reference_rates`, on the first
  graph), all on the same transitions in the same run: the standard SMDP update (no
  bounds) in plain Python, in a numba loop and in a numpy batch
  (:mod:`~varauto.benchmarks.standard`); ``QLearner.update`` without and with its record,
  timed in turn with the standard plain-Python update; the project's bounded update in
  plain Python (:mod:`~varauto.benchmarks.reference`) and every agent of a
  ``BatchQLearner``; whole decisions per second in ``train`` and of a batch learning from
  scratch; the load average (targets: ``QLearner.update`` >= 1x the standard plain-Python
  update, issue 22; the batch >= 20x the bounded plain-Python update and ``train`` >= 300k
  decisions/s, issue 8; ``targets_met`` says which were met);
* ``loops`` (from :func:`loop_ablation`): share of start states that cannot reach the goal
  after a user commanded a two-state loop, without bounds, with bounds but no margin, and
  with the default margin (docs/model.md §4).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from varauto.benchmarks import machine_info
from varauto.benchmarks.reference import (
    batch_decision_rate,
    call_rate,
    reference_rates,
    train_decision_rate,
)
from varauto.commands.episodes import run_episode, train
from varauto.commands.users import parse_user
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph, random_graph, with_two_way
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import optimal_actions

Progress = Callable[[str], None]

TARGETS = {"qlearner_vs_standard": 1.0, "batch_vs_bounded": 20.0, "decision_per_s": 300_000.0}
"""Issue 22's target, one ``QLearner.update`` (bounds on, no record) as fast as the standard
plain-Python update; issue 8's, the batch 20x the bounded plain-Python update and
``train`` 300k decisions/s."""


def _is_fastest(graph: SMDPGraph, route: list[int], best: dict[int, set[int]]) -> bool:
    return route[-1] == graph.goal and all(
        v in best.get(u, ()) for u, v in zip(route, route[1:], strict=False)
    )


def _learner_rates(graph: SMDPGraph, seconds: float) -> dict[str, float]:
    rng = np.random.default_rng(0)
    pairs = np.argwhere(graph.admissible & (np.arange(graph.n_states) != graph.goal)[:, None])
    picks = [(int(pairs[i][0]), int(pairs[i][1])) for i in rng.integers(len(pairs), size=20_000)]
    learner = QLearner(graph)
    learner.update(*picks[0])  # numba compiles (or loads) the kernels outside the timing
    learner.update(*picks[0], record=False)
    train(QLearner(graph), 1, starts="random")
    return {"update_per_s": call_rate(learner.update, picks[:2000], seconds, record=False),
            "update_record_per_s": call_rate(learner.update, picks[:2000], seconds, record=True),
            "decision_per_s": train_decision_rate(graph, seconds)}


def _learn_from_scratch(
    graph: SMDPGraph, seed: int, max_episodes: int, window: int
) -> tuple[int | None, int | None, float]:
    """Episodes until the greedy route is a fastest one: first time, and for good.

    "For good" is the first episode of a run of ``window`` consecutive episodes after each
    of which the greedy route is a fastest route. The time is the wall time to that point.
    """
    best = optimal_actions(graph, graph.goal)
    learner, start = QLearner(graph, LearnSettings(), seed), time.perf_counter()
    first, streak_from, elapsed = None, None, 0.0
    for episode in range(1, max_episodes + 1):
        run_episode(learner)
        if _is_fastest(graph, learner.greedy_route(graph.start), best):
            first = first or episode
            if streak_from is None:
                streak_from, elapsed = episode, time.perf_counter() - start
            if episode - streak_from + 1 >= window:
                return first, streak_from, elapsed
        else:
            streak_from = None
    return first, None, time.perf_counter() - start


def bench_learn(
    graphs: dict[str, SMDPGraph],
    seeds: Sequence[int] = (0, 1, 2, 3, 4),
    progress: Progress | None = None,
    *,
    agents: int = 4096,
    steps: int = 100,
    seconds: float = 1.0,
    max_episodes: int = 2000,
    window: int = 50,
) -> dict[str, Any]:
    """Measure the learner on each graph (see the module docstring for the sections).

    Args:
        graphs: Named graphs (the real maps' graphs, or synthetic ones).
        seeds: Seeds of the learning-from-scratch runs.
        progress: Called with a line of text per finished measurement.
        agents: Learners in the batch throughput run.
        steps: Decisions of every batch learner timed.
        seconds: Wall time of each single-learner throughput run.
        max_episodes: Give up learning from scratch after this many episodes.
        window: Consecutive episodes the route must stay a fastest one to count as learned.
    """
    say = progress or (lambda _line: None)
    report: dict[str, Any] = {
        "machine": machine_info(),
        "settings": LearnSettings().to_dict(),
        "graphs": {},
    }
    for name, graph in graphs.items():
        rates = _learner_rates(graph, seconds)
        batch = batch_decision_rate(graph, agents, steps)
        runs = [_learn_from_scratch(graph, seed, max_episodes, window) for seed in seeds]
        episodes = [e for _, e, _ in runs]
        learned = [e for e in episodes if e is not None]
        report["graphs"][name] = {
            "states": graph.n_states,
            "actions": int(graph.admissible.sum()),
            "learner": rates,
            "batch": {"agents": agents, "update_per_s": batch},
            "learn": {
                "first_episodes": [f for f, _, _ in runs],
                "episodes": episodes,
                "seconds": [t for _, _, t in runs],
                "window": window,
                "median_episodes": statistics.median(learned) if learned else None,
                "max_episodes": max(learned) if learned else None,
                "median_seconds": statistics.median(t for _, _, t in runs),
                "failed": len(episodes) - len(learned),
            },
        }
        say(
            f"{name}: {rates['update_per_s']:,.0f} updates/s (learner), {batch:,.0f} (batch "
            f"of {agents}); fastest route after {episodes} episodes"
        )
    return report


def loop_ablation(
    cases: int = 20, commands: int = 200, episodes: int = 600, progress: Progress | None = None
) -> dict[str, Any]:
    """Share of start states trapped in a loop after a user commanded one (docs/model.md §4).

    On ``cases`` random graphs (4-12 via points) a user commands a two-state loop
    ``commands`` times from the first episode; then ``episodes`` autonomous episodes from
    random starts. Reported per setting: the mean share of non-goal start states whose
    greedy route does not reach the goal, and the share of cases with any loop. The
    default optimistic start (Q = R_goal) is compared with Q starting at 0 (docs/model.md).
    """
    variants = {
        "unbounded": LearnSettings(bounds=False),
        "bounds, no margin": LearnSettings(margin=0.0),
        "bounds, margin": LearnSettings(),
        "bounds, no margin, Q from 0": LearnSettings(margin=0.0, q_init=0.0),
        "bounds, margin, Q from 0": LearnSettings(q_init=0.0),
    }
    stuck: dict[str, list[float]] = {name: [] for name in variants}
    for case in range(cases):
        rng = np.random.default_rng(case)
        base = random_graph(int(rng.integers(4, 13)), case)
        others = [s for s in range(base.n_states) if s != base.goal]
        a, b = (int(x) for x in rng.choice(others, size=2, replace=False))
        graph = with_two_way(base, a, b)
        for name, settings in variants.items():
            learner = QLearner(graph, settings, case)
            user = parse_user(f"loop:{graph.names[a]},{graph.names[b]}:{commands}@0", graph, case)
            while learner.n_commands < commands:
                train(learner, 1, [user], starts="random")
            train(learner, episodes, starts="random")
            starts = [s for s in range(graph.n_states) if s != graph.goal]
            trapped = sum(learner.greedy_route(s)[-1] != graph.goal for s in starts)
            stuck[name].append(trapped / len(starts))
        if progress is not None:
            progress(f"loop case {case + 1}/{cases}")
    return {
        name: {
            "stuck_start_states": float(np.mean(v)),
            "cases_with_a_loop": float(np.mean([x > 0 for x in v])),
        }
        for name, v in stuck.items()
    }


def synthetic_graphs() -> dict[str, SMDPGraph]:
    """A 3 x 4 grid world and a random graph: what ``run`` measures when given no graphs.

    ``varauto bench learn`` passes the built-in maps' graphs instead.
    """
    return {"grid-3x4": grid_graph(3, 4, seed=0), "random-12": random_graph(12, 7)}


def run(
    quick: bool = False,
    graphs: dict[str, SMDPGraph] | None = None,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """The whole learning benchmark; ``quick`` shrinks it to seconds for tests."""
    graphs = graphs if graphs is not None else synthetic_graphs()
    if quick:
        report = bench_learn(
            graphs,
            seeds=(0,),
            progress=progress,
            agents=64,
            steps=5,
            seconds=0.05,
            max_episodes=200,
            window=5,
        )
        report["loops"] = loop_ablation(cases=2, commands=20, episodes=10, progress=progress)
        reference = reference_rates(next(iter(graphs.values())), 0.05, agents=64, steps=5)
    else:
        report = bench_learn(graphs, progress=progress)
        report["loops"] = loop_ablation(progress=progress)
        reference = reference_rates(next(iter(graphs.values())))
    report["reference"] = {"graph": next(iter(graphs)), **reference}
    report["targets"] = TARGETS
    report["targets_met"] = targets_met(report["reference"])
    return report


def targets_met(reference: dict[str, Any]) -> dict[str, bool]:
    """Each of :data:`TARGETS` met or missed by the ``reference`` block (one run, one graph)."""
    return {
        "qlearner_vs_standard": (reference["qlearner_vs_standard"]
                                 >= TARGETS["qlearner_vs_standard"]),
        "batch_vs_bounded": reference["batch_vs_bounded"] >= TARGETS["batch_vs_bounded"],
        "decision_per_s": reference["train_decisions_per_s"] >= TARGETS["decision_per_s"],
    }
