"""Command checks over the admissible graph alone: the rules every command passes
(docs/model.md §3).

:class:`~varauto.supervisor.deds.Supervisor` adds what only the map knows (forbidden zones)
and then applies these; offline training over a graph applies them directly.
"""

from __future__ import annotations

from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route
from varauto.supervisor.verdicts import Reason, Verdict


def check_on_graph(graph: SMDPGraph, current: str | None, target: str, *, subgoal: bool) -> Verdict:
    """May the robot at ``current`` run the controller to ``target`` (or, for a subgoal, a
    route of controllers that ends there)? Accepted verdicts carry the route, ``current`` first.
    """
    if target not in graph.names:
        known = ", ".join(graph.names)
        return Verdict.refuse(Reason.UNKNOWN_VIA_POINT, f"no via point {target!r} (known: {known})")
    if current is None:
        return Verdict.refuse(Reason.NOT_AT_VIA_POINT, "the robot is between via points")
    s, v = graph.index(current), graph.index(target)
    if not subgoal:
        if graph.admissible[s, v]:
            return Verdict.ok((current, target))
        options = ", ".join(graph.names[a] for a in graph.actions(s)) or "none"
        return Verdict.refuse(
            Reason.NOT_APPLICABLE,
            f"no safe controller to {target} runs from {current} (admissible: {options})",
        )
    if s == v:
        return Verdict.refuse(Reason.ALREADY_THERE, f"the robot is at {target} already")
    route = shortest_route(graph, s, v)
    if route is None:
        return Verdict.refuse(
            Reason.UNREACHABLE, f"no safe route of controllers leads from {current} to {target}"
        )
    return Verdict.ok(tuple(graph.names[i] for i in route))
