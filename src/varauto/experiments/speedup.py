"""Speed-up of learning: episodes until the greedy route is optimal, per method, over seeds.

Every method learns the office task (room-nw -> room-se, 12 via points) from the task's
start for a fixed number of episodes. After each episode the greedy route from the start
is compared with ``shortest_route`` by run time; the first episode where they are equal is
the method's "episodes to optimal" (a run that never gets there counts as
``episodes + 1``, so the mean of a method that sometimes fails is a lower bound).

All methods use the same :data:`SETTINGS` and, except the autonomous one, the same simulated
user (``oracle:0.1``: an optimal action at 10% of the decisions, same seed per run); they
differ only in what they make of its commands. :data:`VARIANTS` re-runs some methods with
one setting changed, to show how much the result depends on it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.episodes import run_episode
from varauto.commands.users import parse_user
from varauto.experiments import plots
from varauto.experiments.baselines import AdviseLearner, ShapingLearner
from varauto.experiments.common import (
    BASE_SETTINGS,
    Context,
    ExperimentResult,
    is_optimal,
    mean_interval,
    optimal_duration,
    ratio_interval,
    t_band,
    user_seed,
    wilson,
)
from varauto.experiments.report_stats import speedup_text
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.smdp.world import make_world
from varauto.supervisor.graph import SMDPGraph

NAME = "speedup"
SETTINGS = replace(BASE_SETTINGS, user_reward="normalised")
"""BASE_SETTINGS with the normalised f, ``kappa * b / ((n - 1) N(s))``: an oracle that answers
hundreds of times makes the linear ``kappa * b`` grow without limit on transitions into the
goal (they have no upper bound, MODEL.md §4), so the user reward outweighs the task there.
The linear f is the variant ``linear_f``. Only ``full`` and ``unbounded`` use f at all."""
METHODS: dict[str, str] = {
    "autonomous": "Q-learning alone, no user",
    "guidance": "commands executed, not learned from (mode guidance)",
    "training": "commands executed and learned from with r_T (mode training)",
    "full": "guidance + training + bounded user reward (mode full): our method",
    "unbounded": "our method with the bounds off (ablation)",
    "shaping": "baseline: potential-based shaping from the commands (Ng et al. 1999)",
    "advise": "baseline: policy shaping, Advise (Griffith et al. 2013)",
}


@dataclass(frozen=True)
class Speedup:
    """The experiment's parameters."""

    map_name: str = "office"
    """Built-in map; office has the most interesting learning problem (near-equal routes)."""
    user: str = "oracle:0.1"
    """The simulated user of every method but the autonomous one."""
    episodes: int = 500
    """Episodes per run (the cap of "episodes to optimal")."""


def make_learner(method: str, graph: SMDPGraph, settings: LearnSettings, seed: int) -> QLearner:
    """The learner of a method, on the shared settings."""
    if method == "shaping":
        return ShapingLearner(graph, settings, seed)
    if method == "advise":
        return AdviseLearner(graph, settings, seed)
    modes = {"autonomous": {}, "guidance": {"mode": "guidance"}, "training": {"mode": "training"},
             "full": {"mode": "full"}, "unbounded": {"mode": "full", "bounds": False}}
    if method not in modes:
        raise ValueError(f"unknown method {method!r} (known: {', '.join(METHODS)})")
    return QLearner(graph, replace(settings, **modes[method]), seed)


def learning_run(method: str, graph: SMDPGraph, settings: LearnSettings, user: str, seed: int,
                 episodes: int) -> dict[str, np.ndarray]:
    """One seed of one method: per episode, optimal or not, its duration and its commands."""
    learner = make_learner(method, graph, settings, seed)
    users = [] if method == "autonomous" else [parse_user(user, graph, user_seed(seed))]
    best = optimal_duration(graph)
    optimal, duration, commands = (np.zeros(episodes, dtype=bool), np.zeros(episodes),
                                   np.zeros(episodes, dtype=int))
    for e in range(episodes):
        log = run_episode(learner, users)
        optimal[e] = is_optimal(learner, best)
        duration[e], commands[e] = log.duration, len(log.commands)
    return {"optimal": optimal, "duration": duration, "commands": commands}


def first_optimal(optimal: np.ndarray) -> int:
    """1-based episode after which the greedy route was first optimal (``len + 1`` if never)."""
    hits = np.flatnonzero(optimal)
    return int(hits[0]) + 1 if len(hits) else len(optimal) + 1


def _one_run(shared: tuple[SMDPGraph, LearnSettings, Speedup],
             item: tuple[str, int]) -> dict[str, np.ndarray]:
    graph, settings, cfg = shared
    method, seed = item
    return learning_run(method, graph, settings, cfg.user, seed, cfg.episodes)


def compare(graph: SMDPGraph, settings: LearnSettings, methods: list[str], ctx: Context,
            cfg: Speedup, done: int = 0, total: int | None = None) -> dict[str, dict[str, Any]]:
    """Every method over seeds ``0 .. ctx.seeds-1`` (on ``ctx``'s backend): curves and stats."""
    items = [(method, seed) for method in methods for seed in range(ctx.seeds)]
    every = ctx.map(_one_run, (graph, settings, cfg), items, done, total)
    out: dict[str, dict[str, Any]] = {}
    for k, method in enumerate(methods):
        runs = every[k * ctx.seeds:(k + 1) * ctx.seeds]
        firsts = [first_optimal(r["optimal"]) for r in runs]
        optimal = np.array([r["optimal"] for r in runs])
        mean, lo, hi = mean_interval(firsts)
        out[method] = {
            "episodes_to_optimal": firsts, "mean": mean, "ci95": [lo, hi],
            "median": float(np.median(firsts)),
            "never_optimal": int(sum(f > cfg.episodes for f in firsts)),
            "optimal_at_end": float(optimal[:, -1].mean()),
            "commands_per_run": float(np.mean([r["commands"].sum() for r in runs])),
            "_optimal": optimal, "_duration": np.array([r["duration"] for r in runs]),
        }
    return out


def _public(stats: dict[str, dict[str, Any]]) -> dict[str, Any]:
    return {m: {k: v for k, v in s.items() if not k.startswith("_")} for m, s in stats.items()}


def _ratio(stats: dict[str, dict[str, Any]], seed: int) -> dict[str, float]:
    r, lo, hi = ratio_interval(stats["autonomous"]["episodes_to_optimal"],
                               stats["full"]["episodes_to_optimal"], seed=seed)
    return {"ratio": r, "ci95": [lo, hi]}


VARIANTS: dict[str, tuple[dict[str, Any], list[str]]] = {
    "linear_f": ({"user_reward": "linear"}, ["full", "unbounded"]),
    "optimistic_q": ({"q_init": 1.0}, ["autonomous", "training", "full"]),
}
"""Sensitivity runs: fields changed from SETTINGS, and the methods re-run with them (the
autonomous runs of SETTINGS are reused where a variant does not change them)."""


def run(ctx: Context, cfg: Speedup | None = None) -> ExperimentResult:
    """All methods on the headline settings, then the sensitivity variants."""
    cfg = cfg or Speedup()
    if ctx.quick:
        cfg = replace(cfg, episodes=200)
    graph = make_world(cfg.map_name).task()
    methods = list(METHODS)
    total = ctx.seeds * (len(methods) + sum(len(m) for _, m in VARIANTS.values()))
    main = compare(graph, SETTINGS, methods, ctx, cfg, 0, total)
    done = ctx.seeds * len(methods)
    variants: dict[str, Any] = {}
    for label, (change, names_) in VARIANTS.items():
        stats = compare(graph, replace(SETTINGS, **change), names_, ctx, cfg, done, total)
        done += ctx.seeds * len(names_)
        stats.setdefault("autonomous", main["autonomous"])
        variants[label] = {"settings": change, "methods": _public(stats),
                           "ratio_autonomous_over_full": _ratio(stats, ctx.seed)}
    ratio = _ratio(main, ctx.seed)
    results = {
        "map": cfg.map_name, "user": cfg.user, "seeds": ctx.seeds, "episodes": cfg.episodes,
        "via_points": graph.n_states, "controllers": int(graph.admissible.sum()),
        "optimal_duration_s": optimal_duration(graph), "settings": SETTINGS.to_dict(),
        "ratio_autonomous_over_full": ratio["ratio"], "ratio_ci95": ratio["ci95"],
        "methods": _public(main), "variants": variants,
    }
    figures = _figures(ctx, main, cfg)
    return ExperimentResult(NAME, "Speed-up of learning", results, figures,
                            speedup_text(results, METHODS))


def _figures(ctx: Context, stats: dict[str, dict[str, Any]], cfg: Speedup,
             ) -> list[tuple[str, str]]:
    fig = plots.figure(12.0, 4.8)
    fig.subplots_adjust(left=0.06, right=0.98, top=0.9, bottom=0.12, wspace=0.22)
    frac, dur = {}, {}
    for method, s in stats.items():
        n = s["_optimal"].shape[0]
        k = s["_optimal"].sum(axis=0)
        lo, hi = wilson(k, n)
        frac[method] = (k / n, lo, hi)
        dur[method] = t_band(s["_duration"])
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    plots.learning_curves(ax1, frac, "fraction of seeds whose greedy route is optimal")
    ax1.set_xscale("log")
    ax1.set_title(f"greedy route optimal ({cfg.user}, 95% Wilson bands)")
    plots.learning_curves(ax2, dur, "episode duration [s]")
    ax2.set_xscale("log")
    ax2.set_yscale("log")
    ax2.set_title("executed episode duration (mean, 95% t bands)")
    plots.save(fig, ctx.out / "speedup_curves.png")
    fig = plots.figure(9.0, 4.2)
    fig.subplots_adjust(left=0.08, right=0.98, top=0.9, bottom=0.2)
    ax = fig.add_subplot()
    x = np.arange(len(stats))
    means = np.array([s["mean"] for s in stats.values()])
    err = np.array([[m - s["ci95"][0], s["ci95"][1] - m] for m, s in zip(means, stats.values(),
                                                                           strict=True)]).T
    ax.bar(x, means, yerr=err, capsize=4, color="#1f77b4")
    ax.set_xticks(x, list(stats), rotation=20)
    ax.set_ylabel("episodes until the greedy route is optimal")
    ax.set_title(f"mean over {ctx.seeds} seeds, 95% bootstrap intervals "
                 f"(never optimal counts as {cfg.episodes + 1})")
    ax.grid(axis="y", alpha=0.3)
    plots.save(fig, ctx.out / "speedup_episodes.png")
    return [("speedup_curves.png", "Learning curves of every method"),
            ("speedup_episodes.png", "Episodes until the greedy route is optimal")]
