"""Subgoals that the learned task can keep: routes through a via point that never come back.

The learned greedy route never visits a via point twice (docs/model.md §4.3). A subgoal
``go via V`` can therefore change the learned route only along a route from the robot's
via point through V to the goal that repeats no via point. This module finds such a route
(``simple_route_through``), the route the robot should be led along to V so that it can
go on to the goal without coming back (``subgoal_route``), and, for a dead end, the
sentence that says why the subgoal will not stick (``dead_end_note``).
"""

from __future__ import annotations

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


def simple_route_through(graph: SMDPGraph, at: int, via: int, budget: int = 2000,
                         first: bool = False) -> list[int] | None:
    """The fastest found route ``at -> ... -> via -> ... -> goal`` with no via point twice.

    Depth-first over the routes from ``via`` to the goal that repeat no via point, fastest
    continuation first; each gets the fastest way from ``at`` to ``via`` avoiding it, and the
    fastest whole route wins. At most ``budget`` continuations are tried (the maps' graphs
    have tens of via points: in practice all of them). ``None`` when there is none.
    ``first``: the first route found, in the same order (whether one exists is then the
    same answer, found without trying the rest).
    """
    goal = graph.goal
    if via in (goal, at):
        route = shortest_route(graph, at, goal)
        return list(route) if route is not None else None
    togo = cost_to_go(graph, goal)
    best: list[int] | None = None
    tried, path = 0, [via]

    def dfs() -> None:
        nonlocal tried, best
        s = path[-1]
        if s == goal:
            tried += 1
            head = _head(graph, at, via, set(path))
            if head is not None:
                route = head[:-1] + path
                if best is None or _duration(graph, route) < _duration(graph, best):
                    best = route
            return
        for v in sorted(np.flatnonzero(graph.admissible[s]),
                        key=lambda v: graph.tau[s, v] + togo[v]):
            if tried >= budget or (first and best is not None):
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
