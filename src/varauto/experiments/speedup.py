"""Speed-up of learning, against the peers at their best, under four simulated users.

On every map of :data:`MAPS` (built-in and generated), every method of
:data:`~varauto.experiments.speedup_runs.FAMILIES` learns the task from its start. Our
method runs at the library's :class:`LearnSettings` defaults; the autonomous learner and
the two peers are run over a small grid (q_init 0 / 0.25 / 1, and each peer's own
parameter) with the 10% oracle, *in the same run*, and each is reported at its best
configuration (fewest mean episodes to stay optimal); that configuration then also meets
the other users. Users:
``oracle:0.1`` (an optimal action at 10% of the decisions), ``random:0.1``,
``adversary:0.1`` (the action leading away from the goal) and a loop user
``loop:A,B:40`` (starts once the greedy route is optimal). After the user's episodes the
robot runs alone. The same seed gives every method the same user stream.

Per map, user and method: episodes until the greedy route is optimal and stays optimal (the
primary measure, which also picks each family's best configuration), the run's total run
time (the area under the learning curve) and episodes to the first optimal greedy route
(each a mean with a bootstrap CI); episode boundaries with a greedy loop once the greedy
route has reached the goal (mean, CI, seeds with any); and final success (greedy route and
last episode reach the goal; Wilson CI). Beside each map's figures, the same from a zero
start (``q_init`` 0 for every method: no hop-count prior, docs/model.md §4.3), to show how
much of them the prior explains.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np

from varauto.experiments import plots
from varauto.experiments.common import (
    Context,
    ExperimentResult,
    mean_interval,
    optimal_duration,
    ratio_interval,
    shared_graph,
    user_map_sources,
    wilson,
)
from varauto.experiments.generated_maps import HELD_OUT_SEEDS, generated_maps, held_out_maps
from varauto.experiments.report_stats import speedup_text
from varauto.experiments.speedup_runs import (
    FAMILIES,
    PEERS,
    Q_STARTS,
    Config,
    RunResult,
    configurations,
    guide_study,
    learning_run,
    loop_pair,
)
from varauto.learning.settings import LearnSettings
from varauto.maps.grid import GridMap
from varauto.supervisor.graph import SMDPGraph

NAME = "speedup"
MAPS: tuple[str, ...] = ("office", "loop", "mavhome-lab", "building")
"""The built-in maps, every one with the wheeled robot (``--quick``: the first alone)."""
GENERATED_SEED, GENERATED = 0, 2
"""Seed of the generated maps and how many of them (``generated_maps.generated_maps``: the
ring of rooms, then random buildings). ``--quick`` runs ``office`` alone, 5 seeds at most."""
QUICK_SEEDS = 5
USERS = {"oracle": "oracle:0.1", "random": "random:0.1", "adversary": "adversary:0.1",
         "loop": "loop:{a},{b}:40"}
"""The simulated users, by table key (the loop user's pair is chosen per map)."""
GraphSource = Callable[[], SMDPGraph]


@dataclass(frozen=True)
class Speedup:
    """The experiment's parameters."""

    episodes: int = 80
    """Episodes with the user per run (the cap of "episodes to optimal" is this + ``after``)."""
    after: int = 20
    """Episodes without the user afterwards."""


def map_sources(quick: bool, extra: Sequence[str] = (),
                held_out: bool = False) -> dict[str, str | GridMap]:
    """The maps of the run by name: the built-in ones, the generated ones, with ``held_out``
    the ten held-out maps, then ``extra`` (``reproduce --map`` files)."""
    built: dict[str, str | GridMap] = {name: name for name in (MAPS[:1] if quick else MAPS)}
    if not quick:
        built.update({grid.name: grid for grid in
                      list(generated_maps(GENERATED_SEED).values())[:GENERATED]})
    if held_out:
        built.update(held_out_maps())
    built.update(user_map_sources(extra))
    return built


def task_graphs(quick: bool, extra: Sequence[str] = (),
                held_out: bool = False) -> dict[str, GraphSource]:
    """The task graphs of :func:`map_sources`, each built when first asked for."""
    return {name: partial(shared_graph, source)
            for name, source in map_sources(quick, extra, held_out).items()}


def user_specs(graph: SMDPGraph) -> dict[str, str]:
    """The four users on this graph (the loop user's pair from ``loop_pair``)."""
    a, b = loop_pair(graph)
    return {key: spec.format(a=a, b=b) for key, spec in USERS.items()}


def summarise(runs: list[RunResult], cap: int, seed: int) -> dict[str, Any]:
    """Statistics of one configuration's seeds (``mean`` and ``ci95``: the primary measure)."""
    stays = [r.episodes_to_stay_optimal for r in runs]
    firsts = [r.episodes_to_optimal for r in runs]
    times = [r.total_time for r in runs]
    loops = [r.loop_episodes for r in runs]
    success = int(sum(r.final_success for r in runs))
    mean, lo, hi = mean_interval(stays, seed)
    fmean, flo, fhi = mean_interval(firsts, seed)
    tmean, tlo, thi = mean_interval(times, seed)
    lmean, llo, lhi = mean_interval(loops, seed)
    slo, shi = wilson(np.array(success), len(runs))
    return {
        "episodes_to_stay_optimal": stays, "mean": mean, "ci95": [lo, hi],
        "median": float(np.median(stays)), "never_stays": int(sum(f > cap for f in stays)),
        "episodes_to_first_optimal": firsts, "first_mean": fmean, "first_ci95": [flo, fhi],
        "never_optimal": int(sum(f > cap for f in firsts)),
        "total_time_s": times, "time_mean": tmean, "time_ci95": [tlo, thi],
        "loop_episodes": loops, "loop_episodes_mean": lmean, "loop_episodes_ci95": [llo, lhi],
        "seeds_with_a_loop": int(sum(x > 0 for x in loops)),
        "final_success": success / len(runs), "final_success_ci95": [float(slo), float(shi)],
        "commands_per_run": float(np.mean([r.commands for r in runs])),
    }


class _Counter:
    """Progress over the whole experiment: runs done of ``total``."""

    def __init__(self, ctx: Context, total: int):
        self.ctx, self.total, self.done = ctx, total, 0


Job = tuple[Config, str | None]
"""One configuration's seeds: the configuration and the user (``None``: none)."""


def _one_run(shared: tuple[SMDPGraph, Speedup], item: tuple[Config, str | None, int],
             ) -> RunResult:
    graph, cfg = shared
    config, user, seed = item
    return learning_run(config, graph, user, seed, cfg.episodes, cfg.after)


def _batch(jobs: list[Job], graph: SMDPGraph, ctx: Context, cfg: Speedup,
           counter: _Counter) -> list[list[RunResult]]:
    """Every job's seeds ``0 .. ctx.seeds-1``, on ``ctx``'s backend, in one batch."""
    items = [(*job, seed) for job in jobs for seed in range(ctx.seeds)]
    every = ctx.map(_one_run, (graph, cfg), items, counter.done, counter.total)
    counter.done += len(items)
    return [every[k * ctx.seeds:(k + 1) * ctx.seeds] for k in range(len(jobs))]


def _tuned(configs: list[Config], runs: list[list[RunResult]], cap: int,
           seed: int) -> tuple[int, list[dict[str, Any]]]:
    """The index of the configuration with the fewest mean episodes to stay optimal, and
    every configuration's statistics."""
    rows = [{**config.describe(), **summarise(seeds, cap, seed)}
            for config, seeds in zip(configs, runs, strict=True)]
    k = min(range(len(rows)), key=lambda i: (rows[i]["mean"], rows[i]["ci95"][1]))
    return k, rows


def one_map(graph: SMDPGraph, grid: dict[str, list[Config]], ctx: Context, cfg: Speedup,
            counter: _Counter) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Tune every family under the oracle, then run the best configurations under every user.

    A tuned family's oracle cell is its best configuration's tuning run (the same seeds).
    Returns the map's results and, for the curves, each best configuration's per-episode
    optimal flags under the oracle.
    """
    specs = user_specs(graph)
    cap = cfg.episodes + cfg.after
    study = guide_study(LearnSettings())
    tuning = {f: c for f, c in grid.items() if len(c) > 1}
    jobs: list[Job] = [(c, None if f == "autonomous" else specs["oracle"])
                       for f, configs in tuning.items() for c in configs]
    jobs += [(c, specs["oracle"]) for c in study]
    runs = iter(_batch(jobs, graph, ctx, cfg, counter))
    tuned: dict[str, list[dict[str, Any]]] = {}
    best = {f: c[0] for f, c in grid.items()}
    oracle_runs: dict[str, list[RunResult]] = {}
    for family, configs in tuning.items():
        family_runs = [next(runs) for _ in configs]
        k, tuned[family] = _tuned(configs, family_runs, cap, ctx.seed)
        best[family], oracle_runs[family] = configs[k], family_runs[k]
    _, study_rows = _tuned(study, [next(runs) for _ in study], cap, ctx.seed)
    cells = [(f, key) for f in best for key in specs
             if (f != "autonomous" or key == "oracle") and not (f in tuning and key == "oracle")]
    full = _batch([(best[f], None if f == "autonomous" else specs[key]) for f, key in cells],
                  graph, ctx, cfg, counter)
    done = {**{(f, "oracle"): r for f, r in oracle_runs.items()}, **dict(zip(cells, full,
                                                                             strict=True))}
    table: dict[str, dict[str, Any]] = {key: {} for key in specs}
    curves = {}
    for (family, key), seeds in done.items():
        table[key][family] = summarise(seeds, cap, ctx.seed)
        if key == "oracle":
            curves[family] = np.array([r.optimal for r in seeds])
    for key in specs:
        table[key]["autonomous"] = table["oracle"]["autonomous"]
        table[key] = {f: table[key][f] for f in best}
    result = {
        "via_points": graph.n_states, "controllers": int(graph.admissible.sum()),
        "start": graph.names[graph.start], "goal": graph.names[graph.goal],
        "optimal_duration_s": optimal_duration(graph), "users": specs,
        "grid": tuned, "guide_study": study_rows,
        "best": {f: c.describe() for f, c in best.items()},
        "table": table, "headline": headline(table["oracle"], best, tuned, ctx.seed),
    }
    return result, curves


def _zero_start(tuned: dict[str, list[dict[str, Any]]], family: str) -> dict[str, Any]:
    """The best zero-start (``q_init`` 0) configuration of a tuned family: its tuning row."""
    rows = [r for r in tuned[family] if r["settings_changed"].get("q_init") == 0.0]
    return min(rows, key=lambda r: (r["mean"], r["ci95"][1]))


def headline(oracle: dict[str, Any], best: dict[str, Any], tuned: dict[str, list[dict[str, Any]]],
             seed: int) -> dict[str, Any]:
    """Our default method against the best peer and the best autonomous learner (oracle), on
    the primary measure and on the total run time; and the same from a zero start."""
    peer = min(PEERS, key=lambda f: oracle[f]["mean"])
    full = oracle["full"]
    ratio, lo, hi = ratio_interval(oracle["autonomous"]["episodes_to_stay_optimal"],
                                   full["episodes_to_stay_optimal"], seed=seed)
    zero_peer = min((_zero_start(tuned, f) for f in PEERS), key=lambda r: r["mean"])
    zero_auto, zero_full = _zero_start(tuned, "autonomous"), oracle["full_zero"]
    zratio, zlo, zhi = ratio_interval(zero_auto["episodes_to_stay_optimal"],
                                      zero_full["episodes_to_stay_optimal"], seed=seed)
    return {
        "full_mean": full["mean"], "full_ci95": full["ci95"], "best_peer": peer,
        "best_peer_label": best[peer].label, "best_peer_mean": oracle[peer]["mean"],
        "best_peer_ci95": oracle[peer]["ci95"],
        "full_within_best_peer": bool(full["mean"] <= oracle[peer]["ci95"][1]),
        "full_time_s": full["time_mean"], "best_peer_time_s": oracle[peer]["time_mean"],
        "best_peer_time_ci95": oracle[peer]["time_ci95"],
        "full_time_within_best_peer": bool(full["time_mean"] <= oracle[peer]["time_ci95"][1]),
        "autonomous_label": best["autonomous"].label,
        "ratio_autonomous_over_full": ratio, "ratio_ci95": [lo, hi],
        "zero_start": {
            "full_mean": zero_full["mean"], "full_ci95": zero_full["ci95"],
            "best_peer_label": zero_peer["label"], "best_peer_mean": zero_peer["mean"],
            "best_peer_ci95": zero_peer["ci95"],
            "full_within_best_peer": bool(zero_full["mean"] <= zero_peer["ci95"][1]),
            "autonomous_label": zero_auto["label"], "autonomous_mean": zero_auto["mean"],
            "ratio_autonomous_over_full": zratio, "ratio_ci95": [zlo, zhi],
        },
    }


def flags(maps: dict[str, Any]) -> dict[str, bool]:
    """Issue 13 §3's targets over every map, for our default method."""
    def every(test: Callable[[dict[str, Any]], bool], users: tuple[str, ...]) -> bool:
        return all(test(m["table"][u]["full"]) for m in maps.values() for u in users)

    hard = ("loop", "adversary")
    return {
        "full_within_best_peer": all(m["headline"]["full_within_best_peer"]
                                     for m in maps.values()),
        "full_within_best_peer_from_zero_start": all(
            m["headline"]["zero_start"]["full_within_best_peer"] for m in maps.values()),
        "full_loop_free_under_loop_and_adversary": every(
            lambda s: s["seeds_with_a_loop"] == 0, hard),
        "full_reaches_goal_under_loop_and_adversary": every(
            lambda s: s["final_success"] == 1.0, hard),
        "full_loop_free_under_every_user": every(
            lambda s: s["seeds_with_a_loop"] == 0, tuple(USERS)),
    }


def run(ctx: Context, cfg: Speedup | None = None) -> ExperimentResult:
    """Every map: the grid under the oracle, then the best configurations under every user."""
    cfg = cfg or Speedup()
    if ctx.quick:
        cfg, ctx = replace(cfg, episodes=40, after=10), replace(ctx, seeds=min(ctx.seeds,
                                                                               QUICK_SEEDS))
    defaults = LearnSettings()
    grid = configurations(defaults, quick=ctx.quick)
    sources = task_graphs(ctx.quick, ctx.maps, ctx.held_out)
    tuning = sum(len(c) for c in grid.values() if len(c) > 1)
    tuned_families = sum(len(c) > 1 for c in grid.values())  # their oracle cell is tuning's
    per_map = tuning + len(Q_STARTS) * 2 + len(USERS) * (len(grid) - 1) + 1 - tuned_families
    counter = _Counter(ctx, len(sources) * per_map * ctx.seeds)
    maps: dict[str, dict[str, Any]] = {}
    curves: dict[str, tuple[str, dict[str, np.ndarray]]] = {}
    for name, source in sources.items():
        maps[name], curve = one_map(source(), grid, ctx, cfg, counter)
        curves.setdefault("first", (name, curve))
    first = next(iter(maps))
    results = {
        "seeds": ctx.seeds, "episodes": cfg.episodes, "after": cfg.after,
        "settings": defaults.to_dict(), "families": FAMILIES, "maps": maps,
        "held_out": sorted(held_out_maps()) if ctx.held_out else [],
        "held_out_seeds": list(HELD_OUT_SEEDS) if ctx.held_out else [],
        "flags": flags(maps),
        "ratio_autonomous_over_full": maps[first]["headline"]["ratio_autonomous_over_full"],
        "ratio_ci95": maps[first]["headline"]["ratio_ci95"],
    }
    figures = _figures(ctx, maps, curves["first"], cfg)
    return ExperimentResult(NAME, "Speed-up of learning, against the peers at their best",
                            results, figures, speedup_text(results))


SHOWN = ("autonomous", "training", "full", "full_alt", "shaping", "advise")


def _figures(ctx: Context, maps: dict[str, Any], first: tuple[str, dict[str, np.ndarray]],
             cfg: Speedup) -> list[tuple[str, str]]:
    name, curves = first
    fig = plots.figure(7.0, 4.4)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.9, bottom=0.12)
    ax = fig.add_subplot()
    frac = {}
    for family in SHOWN:
        k, n = curves[family].sum(axis=0), curves[family].shape[0]
        lo, hi = wilson(k, n)
        frac[maps[name]["best"][family]["label"]] = (k / n, lo, hi)
    plots.learning_curves(ax, frac, "fraction of seeds whose greedy route is optimal")
    ax.set_xscale("log")
    ax.set_title(f"{name}, oracle:0.1, best configurations (95% Wilson bands)")
    plots.save(fig, ctx.out / "speedup_curves.png")
    fig = plots.figure(10.0, 4.4)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.9, bottom=0.14)
    ax = fig.add_subplot()
    width = 0.8 / len(SHOWN)
    for i, family in enumerate(SHOWN):
        stats = [m["table"]["oracle"][family] for m in maps.values()]
        means = np.array([s["mean"] for s in stats])
        err = np.array([[m - s["ci95"][0], s["ci95"][1] - m] for m, s in zip(means, stats,
                                                                              strict=True)]).T
        ax.bar(np.arange(len(maps)) + (i - len(SHOWN) / 2 + 0.5) * width, means, width,
               yerr=err, capsize=2, label=family)
    ax.set_xticks(np.arange(len(maps)), list(maps))
    ax.set_yscale("log")
    ax.set_ylabel("episodes until the greedy route stays optimal")
    ax.set_title(f"oracle:0.1, mean over {ctx.seeds} seeds, 95% bootstrap intervals "
                 f"(never counts as {cfg.episodes + cfg.after + 1}; log axis)")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(axis="y", alpha=0.3)
    plots.save(fig, ctx.out / "speedup_episodes.png")
    return [("speedup_curves.png", f"Learning curves on {name}, best configuration of each "
             "method"), ("speedup_episodes.png", "Episodes until the greedy route is optimal "
                         "and stays optimal, per map and method")]
