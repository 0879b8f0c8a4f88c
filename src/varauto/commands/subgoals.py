"""Subgoals that the learned task can keep: routes through a via point that never come back.

The learned greedy route never visits a via point twice (docs/model.md §4.3). A subgoal
``go via V`` can therefore change the learned route only along a route from the robot's
via point through V to the goal that repeats no via point. This module finds such a route
(``simple_route_through``), the route the robot should be led along to V so that it can
go on to the goal without coming back (``subgoal_route``), and, for a dead end, the
sentence that says why the subgoal will not stick (``dead_end_note``), and what an accepted
subgoal is expected to cost and whether one command may buy it (``subgoal_cost``,
``cost_sentence``; docs/model.md §4.4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import networkx as nx
import numpy as np

from varauto.learning.settings import LearnSettings
from varauto.learning.user_reward import budget_time
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import cost_to_go, shortest_route


def _duration(graph: SMDPGraph, route: list[int]) -> float:
    return float(sum(graph.tau[a, b] for a, b in zip(route, route[1:], strict=False)))


def _head(graph: SMDPGraph, at: int, via: int, avoid: set[int]) -> list[int] | None:
    """The fastest route ``at -> via`` through none of ``avoid`` (``via`` excepted)."""
    blocked = avoid - {via}
    if at in blocked:
        return None
    keep = graph.admissible.copy()
    for s in blocked:
        keep[s, :] = keep[:, s] = False
    sub = SMDPGraph(graph.names, keep, graph.tau, graph.length, at, via)
    route = shortest_route(sub, at, via)
    return list(route) if route is not None else None


def simple_route_through(graph: SMDPGraph, at: int, via: int, budget: int = 500,
                         first: bool = False) -> list[int] | None:
    """The fastest found route ``at -> ... -> via -> ... -> goal`` with no via point twice.

    When the fastest way to ``via`` and the fastest way on from it share no via point, they
    are the route. Otherwise such a route is two paths out of ``via`` that share no via
    point: one back to ``at``,
    one on to the goal. Over the controllers that run both ways (a building's graph, nearly
    always all of them) the cheapest such pair is one min-cost flow of two units out of
    ``via`` (Suurballe's construction, each via point split into an in- and an out-node of
    capacity one; :func:`_disjoint_route`), found in milliseconds on graphs of hundreds of
    via points; on a graph whose controllers all run both ways its answer is exact. Where
    some run one way only and the flow finds none, a depth-first search over the directed
    graph, fastest continuation first, takes at most ``budget`` steps (so on a building's
    graph it may miss a route that uses a one-way controller).
    ``first``: the first route found (whether one exists is the same answer).
    ``None`` when there is none.
    """
    goal = graph.goal
    if via in (goal, at):
        route = shortest_route(graph, at, goal)
        return list(route) if route is not None else None
    there, on = shortest_route(graph, at, via), shortest_route(graph, via, goal)
    if there is None or on is None:
        return None
    if not set(there) & set(on[1:]):
        return list(there) + list(on[1:])  # the two fastest legs share no via point
    route = _disjoint_route(graph, at, via)
    if route is not None or (graph.admissible == graph.admissible.T).all():
        return route  # on a two-way graph the flow's answer is exact
    return _search_route(graph, at, via, budget, first)


def _disjoint_route(graph: SMDPGraph, at: int, via: int) -> list[int] | None:
    """The cheapest pair of via-point-disjoint paths ``via -> at`` and ``via -> goal`` over
    the controllers admissible both ways, as the route ``at -> via -> goal``; ``None``
    when there is no such pair (there may still be one using one-way controllers)."""
    both = graph.admissible & graph.admissible.T
    cost = np.maximum(graph.tau, graph.tau.T)
    flow_graph: nx.DiGraph[tuple[str, int] | str] = nx.DiGraph()
    for s in range(len(graph.names)):
        flow_graph.add_edge(("in", s), ("out", s), capacity=2 if s == via else 1, weight=0)
    for u, v in zip(*np.nonzero(both), strict=True):
        weight = int(round(1000 * float(cost[u, v])))
        flow_graph.add_edge(("out", int(u)), ("in", int(v)), capacity=1, weight=weight)
    for end in (at, graph.goal):
        flow_graph.add_edge(("out", end), "sink", capacity=1, weight=0)
    flow = nx.max_flow_min_cost(flow_graph, ("in", via), "sink")
    if sum(flow[("in", via)].values()) < 2:
        return None
    paths = {}
    for first_hop in [n for n, f in flow[("out", via)].items() if f > 0]:
        path, node = [via], first_hop
        while node != "sink":
            _, s = node
            if path[-1] != s:
                path.append(s)
            node = next(n for n, f in flow[("out", s)].items() if f > 0)
            flow[("out", s)][node] -= 1
        paths[path[-1]] = path
    return paths[at][::-1] + paths[graph.goal][1:]


def _search_route(graph: SMDPGraph, at: int, via: int, budget: int,
                  first: bool) -> list[int] | None:
    """:func:`simple_route_through` by depth-first search over the directed graph."""
    goal = graph.goal
    togo = cost_to_go(graph, goal)
    best: list[int] | None = None
    steps, path = 0, [via]

    def dfs() -> None:
        nonlocal steps, best
        s = path[-1]
        steps += 1
        if s == goal:
            head = _head(graph, at, via, set(path))
            if head is not None:
                route = head[:-1] + path
                if best is None or _duration(graph, route) < _duration(graph, best):
                    best = route
            return
        for v in sorted(np.flatnonzero(graph.admissible[s]),
                        key=lambda v: graph.tau[s, v] + togo[v]):
            if steps >= budget or (first and best is not None):
                return
            if int(v) not in path and np.isfinite(togo[v]):
                path.append(int(v))
                dfs()
                path.pop()

    dfs()
    return best


def subgoal_route(graph: SMDPGraph, at: int, via: int) -> list[int] | None:
    """The route to lead the robot along for ``go via V``, ``at`` and ``via`` included.

    **decision** (docs/learning.md): the supervisor's shortest route to V when the fastest
    way on from V to the goal does not come back through it; otherwise the head of the
    fastest route through V that repeats no via point, if there is one (so the learned task
    can keep the subgoal); otherwise (a dead end) the shortest route. ``None``: unreachable.
    """
    shortest = shortest_route(graph, at, via)
    if shortest is None or via == graph.goal:
        return None if shortest is None else list(shortest)
    on = _head(graph, via, graph.goal, set(shortest) - {via})  # on to the goal, not back
    if on is not None:
        return list(shortest)
    through = simple_route_through(graph, at, via)
    return list(shortest) if through is None else through[: through.index(via) + 1]


def dead_end_note(graph: SMDPGraph, at: int, via: int) -> str | None:
    """Why a subgoal cannot stick, or ``None``: every route through it repeats a via point.

    The learned task keeps the greedy route loop-free (docs/model.md §4.3), so a subgoal
    that only a route coming back through some via point can pass is executed but not kept.
    The message names the via point the shortest such route passes twice.
    """
    if simple_route_through(graph, at, via, first=True) is not None:
        return None
    there, back = shortest_route(graph, at, via), shortest_route(graph, via, graph.goal)
    if there is None or back is None:
        return None  # unreachable: the supervisor refuses it with its own reason
    seen = set(there)
    again = next((s for s in back[1:] if s in seen), via)
    names = graph.names
    return (f"a route through {names[via]} must come back through {names[again]}; "
            "the learned task cannot keep it without a loop")


@dataclass(frozen=True)
class SubgoalCost:
    """What the route of an accepted subgoal is expected to cost (docs/learning.md, "What a
    command may cost"), and whether the learner's settings let one command buy it."""

    route_s: float
    """Run time of the led route to the subgoal and on to the goal by the fastest way that
    does not come back through it (the route the learned task can keep)."""
    fastest_s: float
    """Run time of the fastest route from the same via point."""
    budget_s: float | None
    """The most extra time one command may buy on this task (``budget_time``: ``(max_detour
    - 1)`` times the task's fastest time); ``None`` with ``max_detour = inf`` or step
    discounting (a budget in decisions)."""
    kept: bool | None
    """The learned task keeps the route (``extra_s < budget_s``), or not (also a dead end);
    ``None`` where the settings make no such promise (the paper's bounds, another mode, no
    bounds, a time cost, step discounting, or a user reward that does not reach the budget)."""

    @property
    def extra_s(self) -> float:
        return self.route_s - self.fastest_s

    @property
    def factor(self) -> float:
        return self.route_s / self.fastest_s if self.fastest_s > 0.0 else 1.0

    def to_dict(self) -> dict[str, float | bool | None]:
        return {"route_s": round(self.route_s, 3), "fastest_s": round(self.fastest_s, 3),
                "extra_s": round(self.extra_s, 3), "factor": round(self.factor, 4),
                "budget_s": None if self.budget_s is None else round(self.budget_s, 3),
                "kept": self.kept}


def route_through_time(graph: SMDPGraph, route: list[int] | tuple[int, ...]) -> float | None:
    """Run time of ``route`` (the current via point first, the subgoal last) and on from the
    subgoal to the goal by the fastest way not back through it (else the fastest way);
    ``None`` when the goal cannot be reached from the subgoal."""
    via = route[-1]
    on = _head(graph, via, graph.goal, set(route) - {via}) if via != graph.goal else [via]
    if on is None:
        on = shortest_route(graph, via, graph.goal)
    return None if on is None else _duration(graph, list(route)) + _duration(graph, on)


def subgoal_cost(graph: SMDPGraph, route: list[int] | tuple[int, ...],
                 settings: LearnSettings, task_time: float) -> SubgoalCost | None:
    """The cost of leading the robot along ``route`` (current via point first, the subgoal
    last), against the fastest route from there, for a learner of ``settings`` on a task
    whose fastest time is ``task_time`` (``TransitionTables.task_time``); ``None`` when
    either route cannot reach the goal, or when ``route`` passes the goal (the episode ends
    there: the cost of the rest is no route's)."""
    at = route[0]
    if graph.goal in route[:-1]:
        return None
    through = route_through_time(graph, route)
    fastest = shortest_route(graph, at, graph.goal)
    if through is None or fastest is None:
        return None
    fastest_s = _duration(graph, fastest)
    exact = (settings.mode == "full" and settings.bounds and settings.discount == "smdp"
             and settings.time_cost == 0.0 and settings.user_reward == "share"
             and settings.kappa >= 1.0)
    if math.isinf(settings.max_detour) or settings.discount != "smdp":
        return SubgoalCost(through, fastest_s, None, None)  # no budget in seconds
    budget = budget_time(settings, task_time)
    kept: bool | None = through - fastest_s < budget if exact else None
    if dead_end_note(graph, at, route[-1]) is not None:
        kept = False
    return SubgoalCost(through, fastest_s, budget, kept)


def cost_sentence(cost: SubgoalCost, settings: LearnSettings) -> str:
    """The verdict's sentence: "this route takes 12.3 s longer, 1.44x the fastest from here;
    within max_detour 2x ...: it will be kept" (docs/learning.md)."""
    if cost.extra_s <= 1e-9:
        head = f"this route is as fast as the fastest from here ({cost.route_s:.1f} s)"
    else:
        head = (f"this route takes {cost.extra_s:.1f} s longer, {cost.factor:.2f}x the "
                "fastest from here")
    m = settings.max_detour
    if cost.budget_s is None and math.isinf(m):
        return (f"{head}; max_detour inf (the paper's bounds) sets no budget: its cost does "
                "not decide whether the robot keeps it")
    if cost.budget_s is None:
        return f"{head}; max_detour {m:g}x counts decisions here (discount step), not seconds"
    budget = f"a command may add up to {cost.budget_s:.1f} s to this task"
    if cost.kept is None:
        return f"{head}; max_detour {m:g}x: {budget}"
    if cost.kept:
        return f"{head}; within max_detour {m:g}x ({budget}): it will be kept"
    if cost.extra_s < cost.budget_s:  # within the budget, but a dead end
        return f"{head}; it cannot be kept: every way on from it comes back"
    return (f"{head}; more than max_detour {m:g}x allows ({budget}): the robot will follow "
            "it now but return to the fastest route as it learns")
