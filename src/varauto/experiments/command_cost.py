"""What a command may cost (docs/model.md §4.4): one subgoal's keep-rate over its detour factor.

The question of issue 18 §3: is a commanded detour kept when it is moderate and ignored when
it is prohibitively costly, and does ``LearnSettings.max_detour`` say where the line lies?
Per trial the robot learns the task (random starts, as in the subgoal-sensitivity study),
gets one ``go via V`` command at the start, then does its task from the start again and
again; the trial is *kept* when the final greedy route from the start passes V.

The detour factor of V is the run time of the route the robot is led along to V and on to
the goal by the fastest way that does not come back through it, over the fastest route from
the start (``commands.subgoals.route_through_time``: what the verdict of the command says).
Detours of every factor from 1.1x to 5x come from generated maps: rings of rooms round a
rectangle with the goal a chosen number of rooms from the start
(``generated_maps.long_ring_map``: the longer way round is a detour of about the ratio of
the two ways), and random buildings of 3 x 4 and 4 x 4 rooms for the small factors. The
subgoals are binned by factor; trial k of a bin takes the k-th subgoal of the bin (spread
over the maps, cycled) with learner seed k, the same trials for every setting. With a
finite ``max_detour = m`` the model predicts *kept iff factor < m* (docs/model.md §4.4);
the study counts where the trials agree.

Beside the curves, the built-in maps ``office`` and ``building`` (whose detours are
1.1x-2.4x) with every eligible subgoal, and the price of the budget for the speed-up
question: episodes to a lasting optimal route under a 10% oracle on the speed-up
experiment's six maps, the default against the paper's bounds (:func:`price`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from varauto.commands.episodes import check_command, run_episode
from varauto.commands.subgoals import route_through_time, simple_route_through
from varauto.commands.types import SubgoalCommand
from varauto.commands.users import parse_user
from varauto.experiments import compiled_runs, plots
from varauto.experiments.common import (
    Context,
    ExperimentResult,
    learn_task,
    mean_interval,
    optimal_duration,
    shared_graph,
    user_seed,
    wilson,
)
from varauto.experiments.generated_maps import generated_maps, long_ring_map, random_rooms_map
from varauto.experiments.task_modification import eligible_subgoals, off_route
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps.grid import GridMap
from varauto.supervisor.graph import SMDPGraph

NAME = "command-cost"

EDGES = (1.1, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0, 5.0)
"""Bin edges of the detour factor (each bin ``[lo, hi)``, the last one closed): the values
of ``max_detour`` the study runs fall on edges, so each bin lies wholly on one side."""

VARIANTS: dict[str, float] = {"max_detour 1.5": 1.5, "max_detour 2 (default)": 2.0,
                              "max_detour 3": 3.0, "max_detour inf (paper's bounds)": math.inf}
"""The settings compared: the library defaults with these ``max_detour``."""

RINGS = ((2, 3, 1), (3, 5, 2), (2, 5, 2), (3, 4, 2), (4, 5, 3), (3, 3, 2), (3, 5, 3),
         (4, 5, 4), (2, 5, 3), (3, 4, 3), (4, 4, 4), (3, 5, 4), (2, 3, 2), (4, 5, 5),
         (3, 3, 3), (5, 5, 6), (3, 4, 4), (2, 5, 4), (3, 5, 5), (4, 5, 6), (5, 5, 7))
"""``long_ring_map(rows, cols, goal_steps)`` of the study: the longer ways round take from
about 1.3x (5 x 5, goal 7 rooms on) to 4.8x (3 x 5, goal 2 rooms on) the shorter."""
ROOMS = ((3, 4), (4, 4))
"""``random_rooms_map(rows, cols, seed, extra_doors=0.4)`` for seeds 0-3: detours of
1.0x-1.4x."""
QUICK_RINGS = ((2, 3, 1), (3, 3, 2), (2, 3, 2), (3, 4, 4))
BUILTIN = ("office", "building")
"""The built-in maps of the table beside the curves."""
PRICE_MAPS = ("office", "loop", "mavhome-lab", "building")
"""The built-in maps of the price check (with ``generated_maps(0)``'s ring and first random
building: the speed-up experiment's six maps)."""
PRICE_VARIANTS = {"max_detour 2 (default)": 2.0, "max_detour inf (paper's bounds)": math.inf}


@dataclass(frozen=True)
class CostStudy:
    """The study's budget."""

    learn_episodes: int = 200
    """Autonomous episodes, from random via points, before the command."""
    after_episodes: int = 150
    """Episodes of the task, from its start, after it; kept = the greedy route passes the
    subgoal then."""
    seeds: int = 20
    """Trials per bin and setting: trial k takes the k-th subgoal of the bin (cycled) and
    learner seed k."""
    builtin_seeds: int = 10
    """Seeds per subgoal of the built-in maps' table."""
    price_seeds: int = 20
    """Seeds of the price check: learning with ``oracle:0.1`` (0: not run)."""
    price_episodes: int = 80
    """Episodes with the oracle in the price check, followed by ``price_after`` without."""
    price_after: int = 20


@dataclass(frozen=True)
class Candidate:
    """A subgoal of a map and what its route costs from the start."""

    map: str
    via: int
    name: str
    route_s: float
    fastest_s: float

    @property
    def factor(self) -> float:
        return self.route_s / self.fastest_s


def map_sources(quick: bool) -> dict[str, GridMap]:
    """The generated maps of the study, by name."""
    maps = [long_ring_map(r, c, j) for r, c, j in (QUICK_RINGS if quick else RINGS)]
    if not quick:
        maps += [random_rooms_map(r, c, seed, extra_doors=0.4) for r, c in ROOMS
                 for seed in range(4)]
    return {m.name: m for m in maps}


def candidates(graphs: Mapping[str, SMDPGraph]) -> list[Candidate]:
    """Every via point off the fastest route that the robot can be led to from the start
    without reaching the goal first and that a loop-free route passes (so the learned task
    can keep it), with the cost of its route (map order, index order)."""
    out = []
    for name, graph in graphs.items():
        fastest = optimal_duration(graph)
        for v in off_route(graph):
            check = check_command(graph, graph.start, SubgoalCommand(graph.names[v]))
            route = [graph.start, *check.route]
            if not check.accepted or graph.goal in route or \
                    simple_route_through(graph, graph.start, v, first=True) is None:
                continue  # led through the goal (the episode ends there), or a dead end
            through = route_through_time(graph, route)
            if through is not None:
                out.append(Candidate(name, v, graph.names[v], through, fastest))
    return out


def bin_of(factor: float, edges: Sequence[float] = EDGES) -> int | None:
    """The bin of a detour factor, or ``None`` outside ``[edges[0], edges[-1]]``."""
    if not edges[0] <= factor <= edges[-1]:
        return None
    return min(int(np.searchsorted(edges, factor, side="right")) - 1, len(edges) - 2)


def trials_of_bins(cands: Sequence[Candidate], seeds: int,
                   edges: Sequence[float] = EDGES) -> list[list[Candidate]]:
    """Per bin, ``seeds`` subgoals: the bin's candidates taken one map at a time (so the
    trials spread over the maps), cycled when there are fewer."""
    out = []
    for b in range(len(edges) - 1):
        mine = [c for c in cands if bin_of(c.factor, edges) == b]
        by_map: dict[str, list[Candidate]] = {}
        for c in sorted(mine, key=lambda c: (c.map, c.factor, c.via)):
            by_map.setdefault(c.map, []).append(c)
        spread: list[Candidate] = []
        while any(by_map.values()):
            for queue in by_map.values():
                if queue:
                    spread.append(queue.pop(0))
        out.append([spread[k % len(spread)] for k in range(seeds)] if spread else [])
    return out


def subgoal_kept(graph: SMDPGraph, settings: LearnSettings, via: int, seed: int,
                 cfg: CostStudy) -> bool:
    """Learn the task (random starts), command ``go via`` once from the start, then do the
    task ``cfg.after_episodes`` times from its start: does the final greedy route pass it?"""
    learner = QLearner(graph, settings, seed=seed)
    learn_task(learner, cfg.learn_episodes)
    run_episode(learner, [parse_user(f"subgoal:{graph.names[via]}@{learner.episodes}", graph)],
                start=graph.start)
    passes = compiled_runs.run_episodes(learner, [], cfg.after_episodes, np.inf,
                                        watch=via).passes
    return bool(passes[-1]) if len(passes) else via in learner.greedy_route(graph.start)


def _trial(shared: tuple[Mapping[str, SMDPGraph], Mapping[str, LearnSettings], CostStudy],
           item: tuple[str, str, int, int]) -> bool:
    """One map x setting x subgoal x seed: kept? (a pure function: any backend)."""
    graphs, variants, cfg = shared
    map_name, label, via, seed = item
    return subgoal_kept(graphs[map_name], variants[label], via, seed, cfg)


def oracle_run(graph: SMDPGraph, settings: LearnSettings, seed: int, cfg: CostStudy,
               oracle: bool = True) -> tuple[int, int]:
    """The price check's run: ``oracle:0.1`` for ``cfg.price_episodes`` episodes from the
    start, then ``cfg.price_after`` without; ``(episodes until the greedy route from the
    start is optimal and stays so, episodes until it is first optimal)``, 1-based (the run's
    length + 1: never), as the speed-up experiment counts them (docs/experiments.md).
    ``oracle=False``: the same run without a user (the autonomous yardstick)."""
    learner = QLearner(graph, settings, seed=seed)
    best = optimal_duration(graph)
    users = [parse_user("oracle:0.1", graph, user_seed(seed))] if oracle else []
    optimal = np.concatenate([
        compiled_runs.run_episodes(learner, users, cfg.price_episodes, best).optimal,
        compiled_runs.run_episodes(learner, [], cfg.price_after, best).optimal])
    misses, hits = np.flatnonzero(~optimal), np.flatnonzero(optimal)
    stays = int(misses[-1]) + 2 if len(misses) else 1
    first = int(hits[0]) + 1 if len(hits) else len(optimal) + 1
    return stays, first


def _price(shared: tuple[Mapping[str, SMDPGraph], Mapping[str, LearnSettings], CostStudy],
           item: tuple[str, str, int]) -> tuple[int, int]:
    """One map x setting x seed of the price check (a pure function: any backend)."""
    graphs, variants, cfg = shared
    map_name, label, seed = item
    return oracle_run(graphs[map_name], variants[label], seed, cfg,
                      oracle=not label.startswith("no user"))


def price_sources(quick: bool) -> dict[str, str | GridMap]:
    """The maps of the price check: the speed-up experiment's six."""
    gens = generated_maps(0)
    return {**{n: n for n in PRICE_MAPS}, **dict(list(gens.items())[:2])} if not quick else {}


def price(ctx: Context, cfg: CostStudy) -> dict[str, Any]:
    """What the budget costs the speed-up: with ``oracle:0.1``, the defaults (``q_init = 1``)
    and a zero start, max_detour 2 against the paper's bounds; per map the mean episodes to
    stay optimal and to the first optimal route, with bootstrap intervals."""
    if not cfg.price_seeds:
        return {}
    graphs = {n: shared_graph(src) for n, src in price_sources(ctx.quick).items()}
    variants = {f"{label}, q_init {q:g}": replace(LearnSettings(), max_detour=m, q_init=q)
                for q in (1.0, 0.0) for label, m in PRICE_VARIANTS.items()}
    variants["no user, q_init 1"] = LearnSettings()
    items = [(n, label, seed) for n in graphs for label in variants
             for seed in range(cfg.price_seeds)]
    every = iter(ctx.map(_price, (graphs, variants, cfg), items))
    out: dict[str, Any] = {}
    for n in graphs:
        for label in variants:
            runs = [next(every) for _ in range(cfg.price_seeds)]
            stay, first = mean_interval([r[0] for r in runs]), mean_interval([r[1] for r in runs])
            out.setdefault(n, {})[label] = {"stays_optimal": stay[0], "stays_ci": list(stay[1:]),
                                            "first_optimal": first[0], "first_ci": list(first[1:])}
    return out


def _rate(kept: int, n: int) -> dict[str, Any]:
    lo, hi = wilson(np.array(kept), max(n, 1))
    return {"trials": n, "kept": kept, "rate": kept / n if n else None,
            "ci": [float(lo), float(hi)]}


def run(ctx: Context, cfg: CostStudy | None = None) -> ExperimentResult:
    """The curves over the generated maps and the built-in maps' table (docs/learning.md)."""
    cfg = cfg or (CostStudy(learn_episodes=80, after_episodes=40, seeds=2, builtin_seeds=0,
                            price_seeds=0) if ctx.quick else CostStudy())
    seeds = min(cfg.seeds, ctx.seeds)
    variants = {label: replace(LearnSettings(), max_detour=m) for label, m in VARIANTS.items()}
    graphs = {name: shared_graph(source) for name, source in map_sources(ctx.quick).items()}
    bins = trials_of_bins(candidates(graphs), seeds)
    items = [(c.map, label, c.via, k) for label in variants for trials in bins
             for k, c in enumerate(trials)]
    builtin = {n: shared_graph(n) for n in BUILTIN} if cfg.builtin_seeds else {}
    subs = {n: [c for c in candidates({n: g}) if c.via in eligible_subgoals(g, g.n_states)]
            for n, g in builtin.items()}
    extra = [(c.map, label, c.via, seed) for label in variants for n in builtin
             for c in subs[n] for seed in range(cfg.builtin_seeds)]
    every = iter(ctx.map(_trial, ({**graphs, **builtin}, variants, cfg), items + extra))
    curves: dict[str, list[dict[str, Any]]] = {}
    for label, m in VARIANTS.items():
        rows = []
        for b, trials in enumerate(bins):
            kept = [next(every) for _ in trials]
            predicted = [c.factor < m for c in trials]
            rows.append({
                "bin": [EDGES[b], EDGES[b + 1]],
                "factor_mean": float(np.mean([c.factor for c in trials])) if trials else None,
                "subgoals": sorted({f"{c.map}:{c.name}" for c in trials}),
                **_rate(sum(kept), len(kept)),
                "predicted_kept": sum(predicted) if math.isfinite(m) else None,
                "as_predicted": sum(k == p for k, p in zip(kept, predicted, strict=True))
                if math.isfinite(m) else None})
        curves[label] = rows
    table: dict[str, list[dict[str, Any]]] = {}
    for label in VARIANTS:
        for n in builtin:
            for c in subs[n]:
                hits = sum(bool(next(every)) for _ in range(cfg.builtin_seeds))
                table.setdefault(f"{n}:{c.name}", []).append(
                    {"variant": label, "factor": c.factor, "extra_s": c.route_s - c.fastest_s,
                     **_rate(hits, cfg.builtin_seeds)})
    finite = [r for label, rows in curves.items() if math.isfinite(VARIANTS[label])
              for r in rows]
    results = {
        "learn_episodes": cfg.learn_episodes, "after_episodes": cfg.after_episodes,
        "seeds": seeds, "maps": list(graphs), "edges": list(EDGES),
        "variants": {label: (None if math.isinf(m) else m) for label, m in VARIANTS.items()},
        "curves": curves, "builtin": table,
        "as_predicted": sum(r["as_predicted"] for r in finite),
        "trials_with_a_prediction": sum(r["trials"] for r in finite),
        "price": price(ctx, cfg), "price_seeds": cfg.price_seeds,
        "price_episodes": [cfg.price_episodes, cfg.price_after],
    }
    _figure(results, ctx.out / "command_cost.png")
    return ExperimentResult(NAME, "What a command may cost: keep-rate over the detour factor",
                            results, [("command_cost.png", "One subgoal kept vs its detour "
                                       "factor, per max_detour (95% Wilson bands)")],
                            _text(results, cfg))


def _figure(results: dict[str, Any], path: Path) -> None:
    fig = plots.figure(9.0, 4.8)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.92, bottom=0.12)
    ax = fig.add_subplot(1, 1, 1)
    styles = {"max_detour 1.5": ("#1f77b4", "o"), "max_detour 2 (default)": (plots.BLACK, "s"),
              "max_detour 3": ("#2ca02c", "^"), "max_detour inf (paper's bounds)": (plots.GREY,
                                                                                    "x")}
    for i, (label, rows) in enumerate(results["curves"].items()):
        rows = [r for r in rows if r["trials"]]
        x = np.array([r["factor_mean"] for r in rows]) * (1.0 + 0.012 * (i - 1.5))  # apart
        y = np.array([r["rate"] for r in rows])
        # max(0, .): at a rate of 0 or 1 the Wilson bound equals it up to rounding
        err = [np.maximum(0.0, y - [r["ci"][0] for r in rows]),
               np.maximum(0.0, np.array([r["ci"][1] for r in rows]) - y)]
        colour, marker = styles.get(label, (plots.GREY, "."))
        ax.errorbar(x, y, yerr=err, marker=marker, color=colour, label=label, capsize=3,
                    lw=1.2, elinewidth=0.8)
        m = results["variants"][label]
        if m is not None:
            ax.axvline(m, color=colour, lw=0.8, ls=":")
    ax.set_xscale("log")
    ticks = results["edges"]
    ax.set_xticks(ticks, [f"{t:g}x" for t in ticks])
    ax.minorticks_off()
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("detour factor: the commanded route's run time / the fastest route's")
    ax.set_ylabel("subgoal kept at the end (fraction)")
    ax.set_title(f"one subgoal command on generated maps, {results['seeds']} trials per point; "
                 "dotted: max_detour")
    ax.legend(fontsize=8, loc="center left")
    plots.save(fig, path)


def keep_table(results: dict[str, Any]) -> str:
    """The keep-rate per detour-factor bin and setting, as a Markdown table."""
    head = ("| detour factor | subgoals (maps) | " + " | ".join(results["curves"])
            + " |\n|---|---|" + "---|" * len(results["curves"]))
    lines = []
    first = next(iter(results["curves"].values()))
    for b, row in enumerate(first):
        cells = []
        for rows in results["curves"].values():
            r = rows[b]
            cells.append(f"{r['kept']}/{r['trials']}" + (
                f" ({r['ci'][0]:.2f}-{r['ci'][1]:.2f})" if r["trials"] else ""))
        subs, maps = len(row["subgoals"]), len({s.split(":")[0] for s in row["subgoals"]})
        lo, hi = row["bin"]
        mean = "no subgoal" if row["factor_mean"] is None else f"mean {row['factor_mean']:.2f}"
        lines.append(f"| {lo:g}-{hi:g}x ({mean}) | {subs} ({maps}) | " + " | ".join(cells)
                     + " |")
    return (head + "\n" + "\n".join(lines) + "\n\n"
            f"With a finite max_detour m the model predicts *kept iff factor < m*: "
            f"{results['as_predicted']} of {results['trials_with_a_prediction']} trials as "
            "predicted.")


def price_table(results: dict[str, Any]) -> str:
    """Episodes to stay optimal (first optimal in brackets) per map and setting, oracle."""
    labels = list(next(iter(results["price"].values())))
    rows = ["| map | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for name, cells in results["price"].items():
        rows.append(f"| {name} | " + " | ".join(
            f"{c['stays_optimal']:.1f} [{c['stays_ci'][0]:.1f}, {c['stays_ci'][1]:.1f}] "
            f"({c['first_optimal']:.1f})" for c in cells.values()) + " |")
    return "\n".join(rows)


def builtin_table(results: dict[str, Any]) -> str:
    """Kept / trials of every eligible subgoal of the built-in maps, per setting."""
    labels = list(results["curves"])
    rows = ["| subgoal | factor | extra s | " + " | ".join(labels) + " |",
            "|---|---|---|" + "---|" * len(labels)]
    for name, cells in results["builtin"].items():
        rows.append(f"| {name} | {cells[0]['factor']:.2f}x | {cells[0]['extra_s']:.1f} | "
                    + " | ".join(f"{c['kept']}/{c['trials']}" for c in cells) + " |")
    return "\n".join(rows)


def _text(results: dict[str, Any], cfg: CostStudy) -> str:
    text = (f"\n**Setup.** Generated maps ({len(results['maps'])}: rings of rooms round a "
            "rectangle with the goal a chosen number of rooms on, and random buildings); per "
            "trial the robot learns for "
            f"{cfg.learn_episodes} episodes from random starts, gets one `go via V` command at "
            f"the start, learns {cfg.after_episodes} more; kept = the final greedy route from "
            "the start passes V. Detour factor = (the led route to V and on to the goal) / the "
            f"fastest route. {results['seeds']} trials per cell (trial k: the k-th subgoal of "
            "the bin, learner seed k, the same trials in every column). Cells: kept / trials "
            "(95% Wilson interval).\n\n" + keep_table(results) + "\n")
    if results["price"]:
        with_oracle, after = results["price_episodes"]
        text += ("\n**The price** (the speed-up's question, `oracle:0.1` for "
                 f"{with_oracle} episodes from the start, then {after} without, "
                 f"{results['price_seeds']} seeds): mean episodes until the greedy route is "
                 "optimal and stays so [95% bootstrap interval] (first optimal in "
                 "brackets):\n\n" + price_table(results) + "\n")
    if results["builtin"]:
        text += ("\n**Built-in maps** (every eligible subgoal, "
                 f"{cfg.builtin_seeds} seeds):\n\n" + builtin_table(results) + "\n")
    return text
