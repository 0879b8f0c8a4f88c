"""Robustness to unreliable users: a random user and an adversary, over seeds.

The robot starts from the learned office task (:func:`~varauto.experiments.common.converge`:
the learner's own update swept to its fixed point, so every seed starts from the same,
optimal policy). A simulated user then answers at a fraction P of the decisions for a
number of episodes while learning goes on; afterwards the robot runs alone.

* ``random:P``: a uniformly random admissible action. Its commands cancel in expectation
  (the biases of a state sum to zero), but with the linear f a random walk of the bias
  grows like the square root of the commands; the normalised f divides by the commands
  given, so the user reward fades (docs/model.md §4). Both are run.
* ``adversary:P``: the action leading away from the goal (longest time to the goal). With
  the bounds it may make the robot take longer routes (that is what r_u is for) but should
  never make it loop; the unbounded ablation is run beside it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from varauto.commands.episodes import run_episode
from varauto.commands.users import parse_user
from varauto.experiments import compiled_runs, plots
from varauto.experiments.common import (
    BASE_SETTINGS,
    Context,
    ExperimentResult,
    converge,
    is_optimal,
    optimal_duration,
    shared_graph,
    user_seed,
    wilson,
)
from varauto.experiments.report_stats import robustness_text
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.supervisor.graph import SMDPGraph

NAME = "robustness"


@dataclass(frozen=True)
class Robustness:
    """The experiment's parameters."""

    map_name: str = "office"
    """Built-in map."""
    p: float = 0.3
    """Fraction of decisions at which the user answers."""
    episodes: int = 200
    """Episodes with the user."""
    after_episodes: int = 50
    """Episodes without the user, afterwards."""


CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "random_default": ("random", {}),
    "random_linear": ("random", {"user_reward": "linear", "kappa": 5.0}),
    "random_normalised": ("random", {"user_reward": "normalised", "kappa": 5.0}),
    "adversary_default": ("adversary", {}),
    "adversary_bounded": ("adversary", {"user_reward": "linear", "kappa": 5.0}),
    "adversary_normalised": ("adversary", {"user_reward": "normalised", "kappa": 5.0}),
    "adversary_unbounded": ("adversary", {"bounds": False}),
}
"""Each case: the user's kind and the fields changed from BASE_SETTINGS. The ``*_default``
cases run the default settings and give the headline flags; ``*_bounded`` is the linear f of
the first version (kappa 5)."""


def robust_run(graph: SMDPGraph, settings: LearnSettings, spec: str, seed: int,
               cfg: Robustness) -> dict[str, np.ndarray]:
    """One seed: per episode with the user, then per episode alone, what the policy did."""
    learner = QLearner(graph, settings, seed=seed)
    converge(learner)
    best = optimal_duration(graph)
    user = parse_user(spec, graph, user_seed(seed))
    rows: dict[str, list[bool]] = {"optimal": [], "loop_free": [], "reached": [],
                                   "reached_after": [], "loop_free_after": []}
    if compiled_runs.applies(learner, [user]):  # the same loop, compiled
        with_user = compiled_runs.run_episodes(learner, [user], cfg.episodes, best,
                                               check_all=True)
        alone = compiled_runs.run_episodes(learner, [], cfg.after_episodes, best,
                                           check_all=True)
        return {"optimal": with_user.optimal, "loop_free": with_user.loop_free,
                "reached": with_user.reached_goal, "reached_after": alone.reached_goal,
                "loop_free_after": alone.loop_free}
    for _ in range(cfg.episodes):
        log = run_episode(learner, [user])
        rows["reached"].append(log.reached_goal)
        rows["optimal"].append(is_optimal(learner, best))
        rows["loop_free"].append(learner.loop_free())
    for _ in range(cfg.after_episodes):
        rows["reached_after"].append(run_episode(learner).reached_goal)
        rows["loop_free_after"].append(learner.loop_free())
    return {k: np.asarray(v, dtype=bool) for k, v in rows.items()}


def _robust_seed(shared: tuple[SMDPGraph, Robustness],
                 item: tuple[str, int]) -> dict[str, np.ndarray]:
    """One case and seed (a pure function: it runs on any backend)."""
    graph, cfg = shared
    case, seed = item
    kind, change = CASES[case]
    return robust_run(graph, replace(BASE_SETTINGS, **change), f"{kind}:{cfg.p}", seed, cfg)


def run(ctx: Context, cfg: Robustness | None = None) -> ExperimentResult:
    """Every case over ``ctx.seeds`` seeds: fractions of seeds and of episodes."""
    cfg = cfg or Robustness()
    if ctx.quick:
        cfg = replace(cfg, episodes=80, after_episodes=20)
    graph = shared_graph(cfg.map_name)
    raw: dict[str, list[dict[str, np.ndarray]]] = {}
    summary: dict[str, Any] = {}
    items = [(case, seed) for case in CASES for seed in range(ctx.seeds)]
    every = ctx.map(_robust_seed, (graph, cfg), items)
    for i, (case, (kind, change)) in enumerate(CASES.items()):
        spec = f"{kind}:{cfg.p}"
        runs = every[i * ctx.seeds:(i + 1) * ctx.seeds]
        raw[case] = runs
        summary[case] = {
            "user": spec, "settings": change,
            "optimal_at_end": float(np.mean([r["optimal"][-1] for r in runs])),
            "episodes_optimal": float(np.mean([r["optimal"].mean() for r in runs])),
            "never_a_loop": float(np.mean([r["loop_free"].all() and r["loop_free_after"].all()
                                           for r in runs])),
            "loop_free_at_end": float(np.mean([r["loop_free_after"][-1] for r in runs])),
            "episodes_reaching_goal_with_user": float(np.mean([r["reached"].mean()
                                                               for r in runs])),
            "episodes_reaching_goal_after": float(np.mean([r["reached_after"].mean()
                                                           for r in runs])),
            "goal_always_reached_after": float(np.mean([r["reached_after"].all()
                                                        for r in runs])),
        }
    results = {"map": cfg.map_name, "p": cfg.p, "seeds": ctx.seeds, "episodes": cfg.episodes,
               "after_episodes": cfg.after_episodes, "cases": summary,
               "adversary_never_loops": summary["adversary_default"]["never_a_loop"] == 1.0,
               "adversary_goal_always_reached_after":
                   summary["adversary_default"]["goal_always_reached_after"] == 1.0,
               "adversary_linear_f": {
                   "never_loops": summary["adversary_bounded"]["never_a_loop"] == 1.0,
                   "goal_always_reached_after":
                       summary["adversary_bounded"]["goal_always_reached_after"] == 1.0},
               "random_default_never_loops": summary["random_default"]["never_a_loop"] == 1.0,
               "random_normalised_stays_optimal":
                   summary["random_normalised"]["optimal_at_end"] == 1.0}
    figures = _figures(ctx, raw, cfg)
    return ExperimentResult(NAME, "Robustness: random and adversarial users", results, figures,
                            robustness_text(results))


def _figures(ctx: Context, raw: dict[str, list[dict[str, np.ndarray]]], cfg: Robustness,
             ) -> list[tuple[str, str]]:
    fig = plots.figure(12.0, 4.6)
    fig.subplots_adjust(left=0.06, right=0.98, top=0.9, bottom=0.12, wspace=0.2)
    optimal, loops = {}, {}
    for case, runs in raw.items():
        n = len(runs)
        k = np.sum([r["optimal"] for r in runs], axis=0)
        optimal[case] = (k / n, *wilson(k, n))
        free = np.sum([np.concatenate([r["loop_free"], r["loop_free_after"]]) for r in runs],
                      axis=0)
        loops[case] = (free / n, *wilson(free, n))
    ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    plots.learning_curves(ax1, optimal, "fraction of seeds whose greedy route is optimal")
    plots.learning_curves(ax2, loops, "fraction of seeds whose policy is loop-free")
    ax1.set_title(f"greedy route optimal while the user answers at P = {cfg.p} (95% Wilson)")
    ax2.axvline(cfg.episodes + 0.5, color="#1f77b4", lw=0.8, ls=":")
    ax2.set_title("loop-free from every via point (user stops at the dotted line)")
    plots.save(fig, ctx.out / "robustness.png")
    return [("robustness.png", "Random and adversarial users over seeds")]
