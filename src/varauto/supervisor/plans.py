"""Topological plans: the shortest safe route over admissible controllers (docs/model.md §3)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from varauto.supervisor.graph import SMDPGraph


def _weights(graph: SMDPGraph, cost: str) -> csr_matrix:
    """The admissible edges with their cost, as explicit entries: a zero-cost edge (two via
    points in one cell) stays an edge, where a dense matrix would read 0 as "no edge"."""
    w = graph.tau if cost == "tau" else graph.length
    rows, cols = np.nonzero(graph.admissible)
    n = graph.n_states
    return csr_matrix((w[rows, cols], (rows, cols)), shape=(n, n))


def shortest_route(
    graph: SMDPGraph, source: int, target: int, cost: str = "tau"
) -> list[int] | None:
    """States from ``source`` to ``target`` (both included) minimising total ``cost``.

    ``cost`` is ``"tau"`` (run time, the default: the optimal route of the task when the
    time cost is zero, since ``gamma ** tau`` discounting favours the fastest route) or
    ``"length"``. Returns ``None`` when ``target`` cannot be reached.
    """
    if source == target:
        return [source]
    _, pred = dijkstra(_weights(graph, cost), indices=source, return_predecessors=True)
    if pred[target] < 0:
        return None
    route = [target]
    while route[-1] != source:
        route.append(int(pred[route[-1]]))
    return route[::-1]


def cost_to_go(graph: SMDPGraph, target: int, cost: str = "tau") -> np.ndarray:
    """Minimal total cost from every state to ``target`` (``inf`` where unreachable)."""
    dist = dijkstra(_weights(graph, cost).T, indices=target)
    return np.asarray(dist, dtype=float)


def optimal_actions(graph: SMDPGraph, target: int, cost: str = "tau") -> dict[int, set[int]]:
    """For every state that reaches ``target``, the actions that start an optimal route."""
    togo = cost_to_go(graph, target, cost)
    w = graph.tau if cost == "tau" else graph.length
    best: dict[int, set[int]] = {}
    for s in range(graph.n_states):
        if s == target or not np.isfinite(togo[s]):
            continue
        acts = graph.actions(s)
        totals = w[s, acts] + togo[acts]
        best[s] = {int(a) for a, t in zip(acts, totals, strict=True) if t <= totals.min() + 1e-9}
    return best
