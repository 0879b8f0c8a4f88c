"""Synthetic SMDP graphs for tests and benchmarks, until (and beside) the real maps' graphs."""

from __future__ import annotations

import numpy as np

from varauto.supervisor.graph import SMDPGraph


def via_names(n: int) -> tuple[str, ...]:
    """``via-000``, ``via-001``, ... as the maps name their via points."""
    return tuple(f"via-{i:03d}" for i in range(n))


def random_graph(
    n_states: int, seed: int | np.random.SeedSequence, extra_edges: float = 0.3
) -> SMDPGraph:
    """A random graph from which the goal can be reached from every via point.

    Every state but the goal gets an edge towards a state closer to the goal in a random
    order (so the goal is reachable from all), the reverse of that edge with probability
    1/2, and each remaining ordered pair with probability ``extra_edges``. Run times are
    multiples of 0.5 s in [1, 5]. The start is the state with the longest optimal route.

    Args:
        n_states: Number of via points, >= 2.
        seed: Seed of the graph's own generator.
        extra_edges: Probability of each further edge.
    """
    if n_states < 2:
        raise ValueError(f"random_graph: n_states = {n_states} must be >= 2")
    rng = np.random.default_rng(seed)
    order = rng.permutation(n_states)
    goal = int(order[0])
    tau = lambda: float(rng.integers(2, 11)) / 2.0  # noqa: E731
    edges: dict[tuple[int, int], float] = {}
    for rank in range(1, n_states):
        s, v = int(order[rank]), int(order[rng.integers(0, rank)])
        edges[(s, v)] = tau()
        if rng.random() < 0.5:
            edges[(v, s)] = tau()
    for s in range(n_states):
        for v in range(n_states):
            if s != v and (s, v) not in edges and rng.random() < extra_edges:
                edges[(s, v)] = tau()
    graph = SMDPGraph.from_edges(via_names(n_states), edges, start=0, goal=goal)
    return graph.with_task(_farthest(graph), goal)


def grid_graph(rows: int = 3, cols: int = 4, seed: int = 0) -> SMDPGraph:
    """A grid-world-like graph: via points on a grid, controllers to the 4-neighbours.

    Run times are 2 s per cell times a random factor in [1, 2) (so routes rarely tie); the
    start is the top-left via point and the goal the bottom-right one. ``3 x 4`` gives the
    ~12 via points of a small map.
    """
    if rows < 1 or cols < 1 or rows * cols < 2:
        raise ValueError(f"grid_graph: a {rows} x {cols} grid needs at least 2 via points")
    rng = np.random.default_rng(seed)
    edges: dict[tuple[int, int], float] = {}
    for r in range(rows):
        for c in range(cols):
            s = r * cols + c
            for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
                rr, cc = r + dr, c + dc
                if 0 <= rr < rows and 0 <= cc < cols:
                    edges[(s, rr * cols + cc)] = round(2.0 * (1.0 + rng.random()), 3)
    return SMDPGraph.from_edges(via_names(rows * cols), edges, start=0, goal=rows * cols - 1)


def with_two_way(graph: SMDPGraph, a: int, b: int, tau: float = 2.0) -> SMDPGraph:
    """The graph with controllers both ways between ``a`` and ``b`` (added ones take ``tau``).

    A user can then command the loop ``a -> b -> a`` (docs/model.md §4, the loop experiment).
    """
    if a == b:
        raise ValueError(f"with_two_way: a loop needs two via points, got {a} twice")
    adm, times = graph.admissible.copy(), graph.tau.copy()
    for u, v in ((a, b), (b, a)):
        if not adm[u, v]:
            adm[u, v], times[u, v] = True, tau
    length = np.where(adm & ~graph.admissible, times, graph.length)
    return SMDPGraph(graph.names, adm, times, length, graph.start, graph.goal)


def _farthest(graph: SMDPGraph) -> int:
    from varauto.supervisor.plans import cost_to_go

    togo = cost_to_go(graph, graph.goal)
    togo[graph.goal] = -1.0
    return int(np.argmax(np.where(np.isfinite(togo), togo, -1.0)))
