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
from typing import Any

import numpy as np

from varauto.commands.episodes import run_episode
from varauto.commands.users import parse_user
from varauto.experiments.common import user_seed, wilson
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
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
    route = learner.greedy_route(learner.graph.start)
    return len(set(route)) < len(route)


def loop_run(graph: SMDPGraph, settings: LearnSettings, spec: str, seed: int,
             cfg: LoopStudy) -> dict[str, Any]:
    """One seed: greedy loops at every boundary, with the user and after it."""
    learner = QLearner(graph, settings, seed=seed)
    user = parse_user(spec, graph, user_seed(seed))
    loops, reached, v_start = [], [], []
    for i in range(cfg.episodes_with_user + cfg.episodes_after):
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


def loop_study(graphs: Mapping[str, SMDPGraph], settings: Mapping[str, LearnSettings],
               seeds: Sequence[int], cfg: LoopStudy | None = None,
               users: Sequence[str] = USERS) -> list[dict[str, Any]]:
    """One row per map x settings label x user: seeds with a loop and boundaries with one."""
    cfg = cfg or LoopStudy()
    rows = []
    for map_name, graph in graphs.items():
        for label, s in settings.items():
            for kind in users:
                spec = user_spec(kind, graph, cfg)
                runs = [loop_run(graph, s, spec, seed, cfg) for seed in seeds]
                n = len(runs)
                bad = sum(r["loops_after_first_reached"] > 0 for r in runs)
                lo, hi = wilson(np.array(bad), n)
                rows.append({
                    "map": map_name, "settings": label, "user": spec, "seeds": n,
                    "seeds_with_a_loop": bad, "seeds_with_a_loop_ci": [float(lo), float(hi)],
                    "boundaries_with_a_loop": sum(r["loops_after_first_reached"] for r in runs),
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
