"""Task modification (paper Figs. 3 and 4; docs/model.md §6.1): one subgoal changes the policy.

The robot learns the office task autonomously; the user then gives a single subgoal command
off the learned route ("go via cubicle", behind the cubicle in the bottom-left room); the
robot follows the supervisor's route there and resumes; learning then goes on autonomously.
The subgoal's steps are user commands, so they enter the bias and, as the bounded user
reward, every later update.

It runs at the default settings (f = share, docs/model.md §4.1), and, for comparison, with
the first version's linear f (kappa 5). With the bounds, a commanded action can at most
approach the value of the state it leads to (``Q(s,a) < V(s')``), so what makes the detour
greedy is the penalty the same command puts on the *other* actions of each commanded state;
the share f takes it to the lower bound with one command, the linear f with kappa 5 does
not (it worked only with kappa 40, tuned for this map). ``sensitivity`` below measures this
over maps x f x kappa.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from varauto.commands.episodes import has_revisit, run_episode
from varauto.commands.subgoals import simple_route_through
from varauto.commands.users import parse_user
from varauto.experiments import compiled_runs, plots
from varauto.experiments.backends import SerialBackend
from varauto.experiments.common import (
    BASE_SETTINGS,
    Context,
    ExperimentResult,
    arrows,
    episode,
    learn_task,
    names,
    route_duration,
    shared_world,
    wilson,
)
from varauto.experiments.report_text import task_modification_text
from varauto.learning.qlearning import QLearner, UpdateRecord
from varauto.learning.settings import LearnSettings
from varauto.rendering.scene import map_scene
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import cost_to_go, shortest_route

NAME = "task-modification"


@dataclass(frozen=True)
class TaskModification:
    """The experiment's parameters."""

    map_name: str = "office"
    """Built-in map (start room-nw, goal room-se)."""
    subgoal: str = "cubicle"
    """The via point of the single subgoal command, off the learned route."""
    learn_episodes: int = 500
    """Autonomous episodes, from random via points, before the command."""
    after_episodes: int = 500
    """Autonomous episodes after the command."""


FIRST_VERSION = replace(BASE_SETTINGS, user_reward="linear", kappa=5.0)
"""The first version's user reward (linear f, kappa 5), run beside the defaults."""


def modify(graph: SMDPGraph, cfg: TaskModification, settings: LearnSettings, seed: int,
           updates: list[UpdateRecord] | None = None) -> dict[str, Any]:
    """Learn, command the subgoal once, learn on; the routes and policies before and after."""
    updates = [] if updates is None else updates
    learner = QLearner(graph, settings, seed=seed)
    learn_task(learner, cfg.learn_episodes, updates=updates)
    before = learner.greedy_route(graph.start)
    policy_before, arrows_before = learner.greedy_policy(), arrows(learner)
    command_at = len(updates)
    user = parse_user(f"subgoal:{cfg.subgoal}@{learner.episodes}", graph)
    log = episode(learner, [user], updates, start=graph.start)
    resumed_at = len(updates)
    passes = []
    for _ in range(cfg.after_episodes):
        learn_task(learner, 1, updates=updates)
        passes.append(graph.index(cfg.subgoal) in learner.greedy_route(graph.start))
    after = learner.greedy_route(graph.start)
    return {
        "learner": learner, "before": before, "after": after, "log": log,
        "policy_before": policy_before, "arrows_before": arrows_before,
        "command_at": command_at, "resumed_at": resumed_at, "passes": passes,
    }


def _modify_seed(shared: tuple[SMDPGraph, TaskModification, dict[str, LearnSettings]],
                 item: tuple[str, int]) -> dict[str, Any]:
    """One settings variant and seed of :func:`modify` (pure: it runs on any backend)."""
    graph, cfg, variants = shared
    label, seed = item
    return modify(graph, cfg, variants[label], seed)


def changed_state(graph: SMDPGraph, run: dict[str, Any]) -> tuple[int, int, int]:
    """``(s, previously best, new best)`` where the route after first leaves the route before."""
    before, after, learner = run["before"], run["after"], run["learner"]
    for i, s in enumerate(after[:-1]):
        if i + 1 < len(before) and before[i] == s and before[i + 1] != after[i + 1]:
            return s, before[i + 1], after[i + 1]
    s = next((s for s in run["log"].states if len(learner.tables.actions[s]) > 1), graph.start)
    return s, run["policy_before"].get(s, s), learner.greedy(s)


def run(ctx: Context, cfg: TaskModification | None = None) -> ExperimentResult:
    """Run the experiment on seed ``ctx.seed`` (figures), then summarise over ``ctx.seeds``."""
    cfg = cfg or TaskModification()
    if ctx.quick:
        cfg = replace(cfg, learn_episodes=500, after_episodes=300)
    world = shared_world(cfg.map_name)
    graph = world.task()
    sub = graph.index(cfg.subgoal)
    updates: list[UpdateRecord] = []
    main = modify(graph, cfg, BASE_SETTINGS, ctx.seed, updates)
    weak = modify(graph, cfg, FIRST_VERSION, ctx.seed)
    seeds = max(1, min(ctx.seeds, 5 if ctx.quick else 20))
    summary = {}
    variants = {"kappa": BASE_SETTINGS, "default_kappa": FIRST_VERSION}
    every = ctx.map(_modify_seed, (graph, cfg, variants),
                    [(label, seed) for label in variants for seed in range(seeds)])
    for k, (label, settings) in enumerate(variants.items()):
        outs = every[k * seeds:(k + 1) * seeds]
        summary[label] = {
            "kappa": settings.kappa, "f": settings.user_reward, "seeds": seeds,
            "passes_subgoal": sum(sub in o["after"] for o in outs) / seeds,
            "reached_goal": sum(o["after"][-1] == graph.goal for o in outs) / seeds,
            "loop_free": sum(o["learner"].loop_free() for o in outs) / seeds,
        }
    s, old, new = changed_state(graph, main)
    results = {
        "map": cfg.map_name, "subgoal": cfg.subgoal, "kappa": BASE_SETTINGS.kappa,
        "f": BASE_SETTINGS.user_reward,
        "learn_episodes": cfg.learn_episodes, "after_episodes": cfg.after_episodes,
        "route_before": names(graph, main["before"]),
        "route_after": names(graph, main["after"]),
        "commanded_route": names(graph, main["log"].states),
        "passes_subgoal": sub in main["after"],
        "reached_goal": main["after"][-1] == graph.goal,
        "loop_free_after": main["learner"].loop_free(),
        "duration_before_s": route_duration(graph, main["before"]),
        "duration_after_s": route_duration(graph, main["after"]),
        "after_episodes_passing_subgoal": sum(main["passes"]) / max(1, len(main["passes"])),
        "changed_state": graph.names[s], "previous_best": graph.names[old],
        "new_best": graph.names[new],
        "default_kappa": {"kappa": FIRST_VERSION.kappa, "f": FIRST_VERSION.user_reward,
                          "route_after": names(graph, weak["after"]),
                          "passes_subgoal": sub in weak["after"]},
        "over_seeds": summary,
    }
    results["values"] = {
        "previous_best": _trace(main, updates, s, old),
        "new_best": _trace(main, updates, s, new),
    }
    figures = _figures(ctx, world, graph, main, (s, old, new), updates)
    return ExperimentResult(NAME, "Task modification (Figs. 3, 4)", results, figures,
                            task_modification_text(results, BASE_SETTINGS))


def _trace(run: dict[str, Any], updates: list[UpdateRecord], s: int, a: int) -> dict[str, Any]:
    """Q(s,a) just before the command and at the end, and the user reward it ends with."""
    learner: QLearner = run["learner"]
    before = [u for u in updates[: run["command_at"]] if (u.state, u.action) == (s, a)]
    after = [u for u in updates[run["command_at"]:] if (u.state, u.action) == (s, a)]
    last = after[-1] if after else None
    return {
        "q_before_command": before[-1].q_after if before else learner.settings.q_init_abs,
        "q_end": float(learner.q[s, a]),
        "updates_after_command": len(after),
        "r_u_raw_end": learner.user_reward(s, a),
        "r_u_last_update": None if last is None else last.r_user,
        "upper_bound_last_update": None if last is None else last.upper,
        "lower_bound_last_update": None if last is None else last.lower,
    }


def _figures(ctx: Context, world: Any, graph: SMDPGraph, main: dict[str, Any],
             change: tuple[int, int, int], updates: list[UpdateRecord]) -> list[tuple[str, str]]:
    s, old, new = change
    learner = main["learner"]
    before = map_scene(world.grid, arrows=main["arrows_before"],
                       title="policy before the command")
    after = map_scene(world.grid, arrows=arrows(learner), highlight=["cubicle"],
                      title="policy after one subgoal command (cubicle)")
    plots.map_panels([before, after], ctx.out / "fig3_policy.png")
    fig = plots.figure(9.0, 6.5)
    fig.subplots_adjust(left=0.09, right=0.98, top=0.93, bottom=0.08, hspace=0.25)
    axes = (fig.add_subplot(2, 1, 1), fig.add_subplot(2, 1, 2))
    n = graph.names
    plots.value_traces(
        axes, updates,
        [(s, old, f"{n[s]} -> {n[old]} (previously best)", plots.BLACK),
         (s, new, f"{n[s]} -> {n[new]} (new best)", plots.GREY)],
        marks=[(main["command_at"], "subgoal command")], bound_of=1,
    )
    axes[0].set_title(f"Q-values and user rewards at {n[s]}")
    plots.save(fig, ctx.out / "fig4_values.png")
    return [
        ("fig3_policy.png", "Fig. 3: greedy policy before (left) and after (right) the command"),
        ("fig4_values.png", f"Fig. 4: Q (top) and r_u (bottom) of the two actions at {n[s]}"),
    ]


# ------------------------------------------------------------ sensitivity study
@dataclass(frozen=True)
class Sensitivity:
    """Budget of the maps x f x kappa study of one subgoal command."""

    learn_episodes: int = 200
    """Autonomous episodes, from random via points, before the command."""
    after_episodes: int = 150
    """Autonomous episodes after it."""
    subgoals_per_map: int = 4
    """Subgoals tried per map (off the fastest route, on some loop-free route)."""


def eligible_subgoals(graph: SMDPGraph, count: int,
                      passable: Sequence[bool] | None = None) -> list[int]:
    """Up to ``count`` via points off the fastest route that a loop-free route can pass.

    Spread evenly over the candidates sorted by the detour they cost. ``passable[k]`` may
    give, for the k-th of :func:`off_route` (graph), whether a loop-free route passes it
    (``simple_route_through``; computed here if not given).
    """
    off = off_route(graph)
    if passable is None:
        passable = [_passable(graph, v) for v in off]
    back = SMDPGraph(graph.names, graph.admissible.T, graph.tau.T, graph.length.T,
                     graph.goal, graph.start)
    togo, come = cost_to_go(graph, graph.goal), cost_to_go(back, graph.start)
    cands = sorted((float(come[v] + togo[v]), v) for v, ok in zip(off, passable, strict=True)
                   if ok)
    if len(cands) <= count:
        return [v for _, v in cands]
    picks = np.linspace(0, len(cands) - 1, count).round().astype(int)
    return [cands[i][1] for i in dict.fromkeys(picks)]


def off_route(graph: SMDPGraph) -> list[int]:
    """The via points off the fastest route from the start, in index order."""
    best = shortest_route(graph, graph.start, graph.goal) or []
    return [v for v in range(graph.n_states) if v not in best]


def _passable(graph: SMDPGraph, v: int) -> bool:
    return simple_route_through(graph, graph.start, v, first=True) is not None


def _passable_item(graphs: Mapping[str, SMDPGraph], item: tuple[str, int]) -> bool:
    """Whether a loop-free route passes via point ``v`` of a map (pure: any backend)."""
    return _passable(graphs[item[0]], item[1])


def subgoal_sticks(graph: SMDPGraph, settings: LearnSettings, via: int, seed: int,
                   cfg: Sensitivity) -> dict[str, Any]:
    """Learn, command ``go via`` once from the start, learn on: is the route through it kept?"""
    learner = QLearner(graph, settings, seed=seed)
    learn_task(learner, cfg.learn_episodes)
    user = parse_user(f"subgoal:{graph.names[via]}@{learner.episodes}", graph)
    run_episode(learner, [user], start=graph.start)
    passes = []
    if compiled_runs.applies(learner, []):  # the loop below, compiled
        passes = compiled_runs.run_episodes(learner, [], cfg.after_episodes, np.inf,
                                            random_starts=True, watch=via).passes.tolist()
    for _ in range(len(passes), cfg.after_episodes):
        learn_task(learner, 1)
        passes.append(via in learner.greedy_route(graph.start))
    route = learner.greedy_route(graph.start)
    return {"kept": bool(passes[-1]) if passes else False,
            "loop_free": route[-1] == graph.goal and not has_revisit(route),
            "episodes_passing": float(np.mean(passes)) if passes else 0.0}


def _sticks(shared: tuple[Mapping[str, SMDPGraph], Mapping[str, LearnSettings], Sensitivity],
            item: tuple[str, str, int, int]) -> dict[str, Any]:
    """One map x variant x subgoal x seed (a pure function: it runs on any backend)."""
    graphs, variants, cfg = shared
    map_name, label, via, seed = item
    return subgoal_sticks(graphs[map_name], variants[label], via, seed, cfg)


def sensitivity(graphs: Mapping[str, SMDPGraph], variants: Mapping[str, LearnSettings],
                seeds: Sequence[int], cfg: Sensitivity | None = None,
                progress: Any = None, ctx: Context | None = None) -> list[dict[str, Any]]:
    """One row per map x variant: the fraction of (subgoal, seed) trials that kept the route.

    ``variants`` maps a label to the settings (typically the defaults with another ``f`` or
    ``kappa``). Each row has the Wilson 95% interval of the fraction.
    """
    cfg = cfg or Sensitivity()
    mapper = ctx.map if ctx is not None else SerialBackend().map
    # which via points a loop-free route passes, in parallel (a search over simple routes)
    offs = {m: off_route(g) for m, g in graphs.items()}
    checks = iter(mapper(_passable_item, graphs, [(m, v) for m in graphs for v in offs[m]]))
    subgoals_of = {m: eligible_subgoals(g, cfg.subgoals_per_map, [next(checks) for _ in offs[m]])
                   for m, g in graphs.items()}
    items = [(m, label, v, seed) for m in graphs for label in variants
             for v in subgoals_of[m] for seed in seeds]
    every = iter(mapper(_sticks, (graphs, variants, cfg), items))
    rows, done = [], 0
    for map_name, graph in graphs.items():
        subgoals = subgoals_of[map_name]
        for label, settings in variants.items():
            trials = [next(every) for _v in subgoals for _seed in seeds]
            n, kept = len(trials), sum(t["kept"] for t in trials)
            lo, hi = wilson(np.array(kept), max(n, 1))
            rows.append({"map": map_name, "variant": label, "f": settings.user_reward,
                         "kappa": settings.kappa, "subgoals": [graph.names[v] for v in subgoals],
                         "trials": n, "kept": kept, "rate": kept / n if n else None,
                         "ci": [float(lo), float(hi)],
                         "loop_free": sum(t["loop_free"] for t in trials)})
            done += 1
            if progress is not None:
                progress(done, len(graphs) * len(variants))
    return rows


def sensitivity_plot(rows: Sequence[dict[str, Any]], path: Path) -> None:
    """Kept fraction per variant (x) and map (one line each), with the Wilson intervals."""
    fig = plots.figure(9.0, 4.5)
    ax = fig.add_subplot(1, 1, 1)
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    for map_name in dict.fromkeys(r["map"] for r in rows):
        mine = {r["variant"]: r for r in rows if r["map"] == map_name and r["trials"]}
        xs = [i for i, v in enumerate(variants) if v in mine]
        ys = [mine[variants[i]]["rate"] for i in xs]
        # max(0, .): at a rate of 0 or 1 the Wilson bound equals it up to rounding
        err = [[max(0.0, ys[k] - mine[variants[i]]["ci"][0]) for k, i in enumerate(xs)],
               [max(0.0, mine[variants[i]]["ci"][1] - ys[k]) for k, i in enumerate(xs)]]
        ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=map_name)
    ax.axhline(0.9, color="grey", lw=0.8, ls=":")
    ax.set_xticks(range(len(variants)), variants, rotation=20)
    ax.set_ylim(0.0, 1.05)
    ax.set_ylabel("subgoal kept at the end (fraction of trials)")
    ax.set_title("one subgoal command: kept route vs f and kappa (95% Wilson)")
    ax.legend(fontsize=7)
    plots.save(fig, path)


SENSITIVITY = "subgoal-sensitivity"

VARIANTS = {"linear, kappa 5": ("linear", 5.0), "linear, kappa 40": ("linear", 40.0),
            "normalised, kappa 5": ("normalised", 5.0), "share, kappa 0.3": ("share", 0.3),
            "share, kappa 1 (default)": ("share", 1.0)}
"""The f x kappa variants of the sensitivity study."""


def run_sensitivity(ctx: Context) -> ExperimentResult:
    """The maps x f x kappa study at the default settings otherwise (docs/learning.md)."""
    from varauto.experiments.loop_freedom import study_graphs

    cfg = Sensitivity(learn_episodes=80, after_episodes=40, subgoals_per_map=1) if ctx.quick \
        else Sensitivity()
    seeds = range(min(ctx.seeds, 1 if ctx.quick else 10))
    graphs = study_graphs(ctx.quick, ctx.maps)
    variants = {label: replace(LearnSettings(), user_reward=f, kappa=k)
                for label, (f, k) in VARIANTS.items()}
    rows = sensitivity(graphs, variants, seeds, cfg, ctx=ctx)
    sensitivity_plot(rows, ctx.out / "subgoal_sensitivity.png")
    head = "| map | subgoals | " + " | ".join(variants) + " |\n|---|---|" + "---|" * len(variants)
    lines = []
    for map_name in graphs:
        mine = {r["variant"]: r for r in rows if r["map"] == map_name}
        cells = [f"{mine[v]['kept']}/{mine[v]['trials']}" + (
            f" ({mine[v]['ci'][0]:.2f}-{mine[v]['ci'][1]:.2f})" if mine[v]["trials"] else "")
            for v in variants]
        subs = ", ".join(next(iter(mine.values()))["subgoals"]) or "none (all dead ends)"
        lines.append(f"| {map_name} | {subs} | " + " | ".join(cells) + " |")
    text = (f"\n**Setup.** Per map, up to {cfg.subgoals_per_map} via points off the fastest "
            "route that some loop-free route passes; per subgoal and seed the robot learns for "
            f"{cfg.learn_episodes} episodes, gets one `go via` command from the start, learns "
            f"{cfg.after_episodes} more; kept = the final greedy route passes the subgoal. "
            f"{len(seeds)} seeds. Cells: trials kept of trials (95% Wilson CI of the "
            "fraction); issue 13's target is >= 90% at the default, for the subgoals "
            "the default max_detour lets one command buy (docs/model.md §4.4).\n\n" + head + "\n"
            + "\n".join(lines) + "\n")
    return ExperimentResult(SENSITIVITY, "One subgoal command: sensitivity to f and kappa",
                            {"rows": rows, "seeds": len(seeds)},
                            [("subgoal_sensitivity.png", "Subgoal kept vs f and kappa")], text)
