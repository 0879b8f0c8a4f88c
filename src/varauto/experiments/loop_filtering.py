"""Filtering inconsistent commands (paper Figs. 6 and 7; docs/model.md §6.2): a commanded loop.

After the robot has learned the ``loop`` map's task (west -> east along the hall), the user
commands a loop between two via points K times (``loop:A,B:K``: from A go to B, from B go
back to A, ...). The robot executes each command, and each is recorded in the bias, so the
user reward of the loop's actions climbs until it reaches the upper bound
``(1 - gamma**tau) Q(s,a) - r_T``. Once the commands stop, learning goes on autonomously:
the original order of the actions at A returns and the greedy route is loop-free. The same
run with the bounds switched off (``LearnSettings(bounds=False)``) keeps the loop.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.users import LoopUser, parse_user
from varauto.experiments import plots
from varauto.experiments.common import (
    BASE_SETTINGS,
    Context,
    ExperimentResult,
    arrows,
    episode,
    learn_task,
    names,
    shared_world,
)
from varauto.experiments.report_text import loop_filtering_text
from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.learning.settings import LearnSettings
from varauto.rendering.scene import map_scene
from varauto.supervisor.graph import SMDPGraph

NAME = "loop-filtering"


@dataclass(frozen=True)
class LoopFiltering:
    """The experiment's parameters."""

    map_name: str = "loop"
    """Built-in map (start west, goal east, a side room off the direct route)."""
    a: str = "hall-w"
    """First via point of the loop (on the learned route)."""
    b: str = "door-w"
    """Second via point of the loop (the side room's door)."""
    k: int = 40
    """Loop commands the user gives."""
    learn_episodes: int = 300
    """Autonomous episodes, from random via points, before the commands."""
    after_episodes: int = 300
    """Autonomous episodes after the last command."""


def _order(learner: QLearner, s: int) -> list[int]:
    """Actions of s from best to worst (ties in the learner's tie order, as ``greedy``)."""
    acts = learner.tables.actions[s]
    return [int(a) for a in acts[np.lexsort((learner.tie_rank[acts], -learner.q[s, acts]))]]


def settled(history: list[bool]) -> int | None:
    """Episodes until the policy became loop-free for good (``None`` if it never did)."""
    if not history or not history[-1]:
        return None
    bad = [i for i, ok in enumerate(history) if not ok]
    return bad[-1] + 2 if bad else 0


def _loop_seed(shared: tuple[SMDPGraph, LoopFiltering, dict[str, LearnSettings]],
               item: tuple[str, int]) -> dict[str, Any]:
    """One settings variant and seed of :func:`commanded_loop` (pure: runs on any backend)."""
    graph, cfg, variants = shared
    label, seed = item
    return commanded_loop(graph, cfg, variants[label], seed)


def commanded_loop(graph: SMDPGraph, cfg: LoopFiltering, settings: LearnSettings, seed: int,
                   updates: list[UpdateRecord] | None = None) -> dict[str, Any]:
    """Learn, let the user command the loop K times, learn on; what happened, step by step."""
    updates = [] if updates is None else updates
    a, b = graph.index(cfg.a), graph.index(cfg.b)
    learner = QLearner(graph, settings, seed=seed)
    learn_task(learner, cfg.learn_episodes, updates=updates)
    before, order_before = learner.greedy_route(graph.start), _order(learner, a)
    user = parse_user(f"loop:{cfg.a},{cfg.b}:{cfg.k}@{learner.episodes}", graph)
    if not isinstance(user, LoopUser):
        raise TypeError(f"expected a loop user, got {type(user).__name__}")
    start = len(updates)
    for _ in range(4 * cfg.k):  # each episode runs at least one loop command
        if user.remaining <= 0:
            break
        episode(learner, [user], updates, start=graph.start)
    stop = len(updates)
    loop_pairs = {(a, b), (b, a)}
    executed = sum(u.commanded and (u.state, u.action) in loop_pairs for u in updates[start:stop])
    at_bound = [u for u in updates[start:stop] if u.commanded and (u.state, u.action) in loop_pairs
                and np.isfinite(u.upper) and u.r_user_raw > u.r_user + 1e-9]  # clipped
    loop_free_history = []
    for _ in range(cfg.after_episodes):
        learn_task(learner, 1, updates=updates)
        loop_free_history.append(learner.loop_free())
    return {
        "learner": learner, "before": before, "after": learner.greedy_route(graph.start),
        "order_before": order_before, "order_after": _order(learner, a),
        "executed": executed, "at_bound": at_bound, "start": start, "stop": stop,
        "loop_free_history": loop_free_history,
    }


def run(ctx: Context, cfg: LoopFiltering | None = None) -> ExperimentResult:
    """The bounded run and the unbounded ablation on seed ``ctx.seed``, then over seeds."""
    cfg = cfg or LoopFiltering()
    if ctx.quick:
        cfg = replace(cfg, learn_episodes=200, after_episodes=150)
    world = shared_world(cfg.map_name)
    graph = world.task()
    unbounded = replace(BASE_SETTINGS, bounds=False)
    traces: dict[str, list[UpdateRecord]] = {"bounded": [], "unbounded": []}
    runs = {label: commanded_loop(graph, cfg, s, ctx.seed, traces[label])
            for label, s in (("bounded", BASE_SETTINGS), ("unbounded", unbounded))}
    seeds = max(1, min(ctx.seeds, 5 if ctx.quick else 20))
    normalised = replace(BASE_SETTINGS, user_reward="normalised", kappa=5.0)
    variants = {"bounded": BASE_SETTINGS, "unbounded": unbounded, "normalised": normalised}
    every = ctx.map(_loop_seed, (graph, cfg, variants),
                    [(label, seed) for label in variants for seed in range(seeds)])
    over_runs = {label: every[k * seeds:(k + 1) * seeds] for k, label in enumerate(variants)}
    over = {label: sum(r["learner"].loop_free() for r in rs) / seeds
            for label, rs in over_runs.items()}
    until = {label: [settled(r["loop_free_history"]) for r in over_runs[label]]
             for label in ("bounded", "normalised")}
    # Fig. 7's claim, per seed: the order of A's actions by Q after the commands and the
    # autonomous episodes is the order before them (the whole order, and its first action)
    order = {label: sum(r["order_after"] == r["order_before"] for r in rs) / seeds
             for label, rs in over_runs.items()}
    best = {label: sum(r["order_after"][0] == r["order_before"][0] for r in rs) / seeds
            for label, rs in over_runs.items()}
    ctx.advance(2, 2)
    bounded, free = runs["bounded"], runs["unbounded"]
    results = {
        "map": cfg.map_name, "loop": [cfg.a, cfg.b], "commands": cfg.k,
        "learn_episodes": cfg.learn_episodes, "after_episodes": cfg.after_episodes,
        "route_before": names(graph, bounded["before"]),
        "loop_executed_while_commanded": bounded["executed"] == cfg.k,
        "loop_steps_executed": bounded["executed"],
        "user_reward_reached_bound": len(bounded["at_bound"]) > 0,
        "commands_at_bound": len(bounded["at_bound"]),
        "route_after": names(graph, bounded["after"]),
        "loop_free_after": bounded["learner"].loop_free(),
        "loop_free_every_episode_after": all(bounded["loop_free_history"]),
        "episodes_with_a_loop_after": len(bounded["loop_free_history"])
        - sum(bounded["loop_free_history"]),
        "episodes_until_loop_free": settled(bounded["loop_free_history"]),
        "original_order_restored": bounded["order_after"][0] == bounded["order_before"][0],
        "order_before": names(graph, bounded["order_before"]),
        "order_after": names(graph, bounded["order_after"]),
        "route_after_unbounded": names(graph, free["after"]),
        "loop_free_after_unbounded": free["learner"].loop_free(),
        "over_seeds": {"seeds": seeds, "loop_free_bounded": over["bounded"],
                       "loop_free_unbounded": over["unbounded"],
                       "episodes_until_loop_free": until["bounded"],
                       "loop_free_normalised": over["normalised"],
                       "episodes_until_loop_free_normalised": until["normalised"],
                       "order_restored": order, "best_action_restored": best},
    }
    figures = _figures(ctx, world, graph, cfg, runs, traces)
    return ExperimentResult(NAME, "Filtering inconsistent commands (Figs. 6, 7)", results,
                            figures, loop_filtering_text(results))


def _figures(ctx: Context, world: Any, graph: SMDPGraph, cfg: LoopFiltering,
             runs: dict[str, dict[str, Any]], traces: dict[str, list[UpdateRecord]],
             ) -> list[tuple[str, str]]:
    loop = [{"from": cfg.a, "to": cfg.b}, {"from": cfg.b, "to": cfg.a}]
    scenes = [
        map_scene(world.grid, arrows=loop, highlight=[cfg.a, cfg.b],
                  title=f"user-specified loop {cfg.a} <-> {cfg.b} ({cfg.k} commands)"),
        map_scene(world.grid, arrows=arrows(runs["bounded"]["learner"]),
                  title="policy after the commands (bounded r_u)"),
        map_scene(world.grid, arrows=arrows(runs["unbounded"]["learner"]),
                  highlight=[cfg.a, cfg.b], title="ablation: the same with the bounds off"),
    ]
    plots.map_panels(scenes, ctx.out / "fig6_loop.png", width_in=5.0)
    a, b = graph.index(cfg.a), graph.index(cfg.b)
    n = graph.names
    fig = plots.figure(12.0, 6.5)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.93, bottom=0.08, hspace=0.25, wspace=0.2)
    for col, label in enumerate(("bounded", "unbounded")):
        best = runs[label]["order_before"][0]
        axes = (fig.add_subplot(2, 2, col + 1), fig.add_subplot(2, 2, col + 3))
        plots.value_traces(
            axes, traces[label],
            [(a, best, f"{n[a]} -> {n[best]} (originally best)", plots.BLACK),
             (a, b, f"{n[a]} -> {n[b]} (commanded loop)", plots.GREY)],
            marks=[(runs[label]["start"], "loop commands"), (runs[label]["stop"], "stop")],
            bound_of=1,
        )
        axes[0].set_title(f"{label} user reward, at {n[a]}")
        if label == "unbounded":
            axes[0].set_yscale("symlog", linthresh=100.0)
            axes[1].set_yscale("symlog", linthresh=100.0)
    plots.save(fig, ctx.out / "fig7_values.png")
    return [
        ("fig6_loop.png", "Fig. 6: the commanded loop (left), the policy after it (middle), "
                          "and the unbounded ablation (right)"),
        ("fig7_values.png", f"Fig. 7: Q (top) and r_u (bottom) at {n[a]}, bounded (left) and "
                            "unbounded (right)"),
    ]
