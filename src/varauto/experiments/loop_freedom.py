"""Loop-freedom at every moment (docs/model.md §4.3), measured over maps x users x seeds.

At every episode boundary the greedy route from the start is followed; the boundary *has a
greedy loop* when that route revisits a state. A run counts the boundaries with a greedy
loop after the route first reached the goal, while the user commands and after it stopped.
The users are the three that try hardest to make the robot loop: ``loop`` (a commanded loop
between two via points, one of them on the fastest route), ``random`` (an arbitrary
admissible action at every decision) and ``adversary`` (the action leading away from the
goal). ``bounds=False`` is the ablation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from varauto.commands.episodes import has_revisit, run_episode
from varauto.commands.users import parse_user
from varauto.experiments import compiled_runs, plots
from varauto.experiments.backends import SerialBackend
from varauto.experiments.common import (
    Context,
    ExperimentResult,
    optimal_duration,
    shared_graph,
    user_map_sources,
    user_seed,
    wilson,
)
from varauto.experiments.generated_maps import generated_maps
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps.grid import GridMap
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route

USERS = ("loop", "random", "adversary")
"""The user kinds of the study."""


@dataclass(frozen=True)
class LoopStudy:
    """The study's budget."""

    episodes_with_user: int = 150
    """Episodes during which the user commands (from episode 0)."""
    episodes_after: int = 150
    """Autonomous episodes after the user stopped."""
    loop_commands: int = 200
    """Commands of the loop user."""
    p: float = 1.0
    """Probability per decision that the random / adversary user commands."""


def loop_pair(graph: SMDPGraph) -> tuple[str, str]:
    """Two via points with controllers both ways, the first on the fastest route, not the goal.

    Prefers the pair whose second point is off the fastest route (a real detour loop).
    """
    route = shortest_route(graph, graph.start, graph.goal) or [graph.start]
    on_route = [s for s in route if s != graph.goal]
    adm = graph.admissible
    pairs = [(a, b) for a in on_route for b in range(graph.n_states)
             if b != graph.goal and b != a and adm[a, b] and adm[b, a]]
    if not pairs:
        raise ValueError("loop_pair: no two-way pair of controllers next to the fastest route")
    off = [(a, b) for a, b in pairs if b not in route]
    a, b = (off or pairs)[0]
    return graph.names[a], graph.names[b]


def user_spec(kind: str, graph: SMDPGraph, cfg: LoopStudy) -> str:
    """The ``--user`` spec of a user kind on a graph."""
    if kind == "loop":
        a, b = loop_pair(graph)
        return f"loop:{a},{b}:{cfg.loop_commands}@0"
    return f"{kind}:{cfg.p}"


def has_greedy_loop(learner: QLearner) -> bool:
    """The greedy route from the start revisits a state."""
    return has_revisit(learner.greedy_route(learner.graph.start))


def loop_run(graph: SMDPGraph, settings: LearnSettings, spec: str, seed: int,
             cfg: LoopStudy) -> dict[str, Any]:
    """One seed: greedy loops at every boundary, with the user and after it."""
    learner = QLearner(graph, settings, seed=seed)
    user = parse_user(spec, graph, user_seed(seed))
    loops, reached, v_start = [], [], []
    if compiled_runs.applies(learner, [user]):  # the same loop, compiled
        best = optimal_duration(graph)
        for users, n in (([user], cfg.episodes_with_user), ([], cfg.episodes_after)):
            out = compiled_runs.run_episodes(learner, users, n, best)
            loops += out.revisit.tolist()
            reached += out.reaches_goal.tolist()
            v_start += out.v_start.tolist()
    for i in range(len(loops), cfg.episodes_with_user + cfg.episodes_after):
        run_episode(learner, [user] if i < cfg.episodes_with_user else [])
        loops.append(has_greedy_loop(learner))
        reached.append(learner.greedy_route(graph.start)[-1] == graph.goal)
        v_start.append(learner.value(graph.start))
    first = next((i for i, ok in enumerate(reached) if ok), None)
    begin = len(loops) if first is None else first
    tail, split = slice(begin, None), max(begin, cfg.episodes_with_user)
    with_user, after = loops[begin:split], loops[split:]
    return {
        "first_reached": first,
        "loops_after_first_reached": int(sum(loops[tail])),
        "loops_with_user": int(sum(with_user)), "loops_after_user": int(sum(after)),
        "loops_any": int(sum(loops)),
        "v_start_positive_after_first_reached": bool(all(v > 0 for v in v_start[tail])),
        "reached_at_end": bool(reached[-1]),
    }


def _loop_seed(shared: tuple[Mapping[str, SMDPGraph], Mapping[str, LearnSettings], LoopStudy],
               item: tuple[str, str, str, int]) -> dict[str, Any]:
    """One map x settings x user x seed (a pure function: it runs on any backend)."""
    graphs, settings, cfg = shared
    map_name, label, kind, seed = item
    graph = graphs[map_name]
    return loop_run(graph, settings[label], user_spec(kind, graph, cfg), seed, cfg)


def loop_study(graphs: Mapping[str, SMDPGraph], settings: Mapping[str, LearnSettings],
               seeds: Sequence[int], cfg: LoopStudy | None = None,
               users: Sequence[str] = USERS, ctx: Context | None = None) -> list[dict[str, Any]]:
    """One row per map x settings label x user: seeds with a loop and boundaries with one.

    With the bounds, boundaries count from the first one whose greedy route reached the goal;
    for the ablation (``bounds=False``), every boundary counts.
    """
    cfg = cfg or LoopStudy()
    seeds = list(seeds)
    cells = [(map_name, label, kind) for map_name in graphs for label in settings
             for kind in users]
    items = [(*cell, seed) for cell in cells for seed in seeds]
    mapper = ctx.map if ctx is not None else SerialBackend().map
    every = mapper(_loop_seed, (graphs, settings, cfg), items)
    rows = []
    for c, (map_name, label, kind) in enumerate(cells):
        graph, s = graphs[map_name], settings[label]
        spec = user_spec(kind, graph, cfg)
        runs = every[c * len(seeds):(c + 1) * len(seeds)]
        n = len(runs)
        key = "loops_after_first_reached" if s.bounds else "loops_any"
        bad = sum(r[key] > 0 for r in runs)
        lo, hi = wilson(np.array(bad), n)
        rows.append({
            "map": map_name, "settings": label, "user": spec, "seeds": n,
            "seeds_with_a_loop": bad, "seeds_with_a_loop_ci": [float(lo), float(hi)],
            "boundaries_with_a_loop": sum(r[key] for r in runs),
            "boundaries_with_a_loop_while_commanding":
                sum(r["loops_with_user"] for r in runs),
            "boundaries_with_a_loop_after": sum(r["loops_after_user"] for r in runs),
            "boundaries": n * (cfg.episodes_with_user + cfg.episodes_after),
            "boundaries_with_a_loop_at_all": sum(r["loops_any"] for r in runs),
            "never_reached": sum(r["first_reached"] is None for r in runs),
            "v_start_stayed_positive":
                sum(r["v_start_positive_after_first_reached"] for r in runs),
            "reached_goal_at_end": sum(r["reached_at_end"] for r in runs),
        })
    return rows


NAME = "loop-freedom"

BUILTIN = ("office", "loop", "mavhome-lab", "building")
"""The built-in maps of the study (the quick run has ``loop`` and one generated map only)."""


def study_sources(quick: bool, extra: Sequence[str] = ()) -> dict[str, str | GridMap]:
    """The built-in maps, the generated maps and ``extra`` (``reproduce --map`` files) of
    the study, by name."""
    gens = generated_maps(0)
    if quick:
        gens = dict(list(gens.items())[:1])
    builtin = {name: name for name in (("loop",) if quick else BUILTIN)}
    return {**builtin, **gens, **user_map_sources(extra)}


def study_graphs(quick: bool, extra: Sequence[str] = ()) -> dict[str, SMDPGraph]:
    """The task graphs of :func:`study_sources` (wheeled robot)."""
    return {name: shared_graph(source) for name, source in study_sources(quick, extra).items()}


def run(ctx: Context) -> ExperimentResult:
    """Default settings and the unbounded ablation, every map x user x ``ctx.seeds`` seeds."""
    cfg = LoopStudy(episodes_with_user=15, episodes_after=15) if ctx.quick else LoopStudy(
        episodes_with_user=40, episodes_after=40)
    graphs = study_graphs(ctx.quick, ctx.maps)
    settings = {"default": LearnSettings(), "no-bounds": LearnSettings(bounds=False)}
    seeds = range(min(ctx.seeds, 3) if ctx.quick else ctx.seeds)
    rows = loop_study(graphs, settings, seeds, cfg, ctx=ctx)
    default = [r for r in rows if r["settings"] == "default"]
    results = {
        "seeds": len(seeds), "maps": list(graphs), "episodes_with_user": cfg.episodes_with_user,
        "episodes_after": cfg.episodes_after, "rows": rows,
        "default_greedy_loop_boundaries": sum(r["boundaries_with_a_loop"] for r in default),
        "default_boundaries": sum(r["boundaries"] for r in default),
        "unbounded_greedy_loop_boundaries": sum(r["boundaries_with_a_loop"]
                                                for r in rows if r["settings"] == "no-bounds"),
    }
    _figure(rows, ctx.out / "loop_freedom.png")
    return ExperimentResult(NAME, "Loop-freedom at every episode boundary", results,
                            [("loop_freedom.png", "Episode boundaries with a greedy loop")],
                            _text(results))


def _text(r: dict[str, Any]) -> str:
    head = ("| map | settings | user | seeds with a loop (95% CI) | boundaries with a loop "
            "(commanding / after) | of boundaries |\n|---|---|---|---|---|---|\n")
    body = "".join(
        f"| {x['map']} | {x['settings']} | `{x['user']}` | {x['seeds_with_a_loop']} of "
        f"{x['seeds']} ({x['seeds_with_a_loop_ci'][0]:.2f}-{x['seeds_with_a_loop_ci'][1]:.2f})"
        f" | {x['boundaries_with_a_loop']}"
        f" ({x['boundaries_with_a_loop_while_commanding']} / {x['boundaries_with_a_loop_after']})"
        f" | {x['boundaries']} |\n" for x in r["rows"])
    return (f"\n**Setup.** {r['seeds']} seeds per map and user; the user commands for "
            f"{r['episodes_with_user']} episodes from episode 0, then {r['episodes_after']} "
            "autonomous episodes. At every episode boundary the greedy route from the start is "
            "followed; a boundary has a greedy loop iff it revisits a state (counted from the "
            "first boundary where the route reached the goal; for `no-bounds`, at all "
            f"boundaries). Default settings: {r['default_greedy_loop_boundaries']} of "
            f"{r['default_boundaries']} boundaries with a greedy loop; unbounded ablation: "
            f"{r['unbounded_greedy_loop_boundaries']}.\n\n" + head + body)


def _figure(rows: Sequence[dict[str, Any]], path: Path) -> None:
    fig = plots.figure(10.0, 4.0)
    ax = fig.add_subplot(1, 1, 1)
    labels = [f"{r['map']}\n{r['user'].split(':')[0]}" for r in rows if r["settings"] == "default"]
    for k, label in enumerate(("default", "no-bounds")):
        mine = [r for r in rows if r["settings"] == label]
        ys = [r["boundaries_with_a_loop"] / r["boundaries"] for r in mine]
        ax.bar(np.arange(len(mine)) + 0.4 * k, ys, width=0.4, label=label)
    ax.set_xticks(np.arange(len(labels)) + 0.2, labels, fontsize=6)
    ax.set_ylabel("fraction of episode boundaries with a greedy loop")
    ax.set_ylim(0.0, 1.0)
    ax.legend()
    plots.save(fig, path)
