"""Subgoals that the learned task can keep: routes through a via point that never come back.

The learned greedy route never visits a via point twice (docs/model.md §4.3). A subgoal
``go via V`` can therefore change the learned route only along a route from the robot's
via point through V to the goal that repeats no via point. This module finds such a route
(``simple_route_through``), the route the robot should be led along to V so that it can
go on to the goal without coming back (``subgoal_route``), and, for a dead end, the
sentence that says why the subgoal will not stick (``dead_end_note``).
"""

from __future__ import annotations

import networkx as nx
import numpy as np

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
