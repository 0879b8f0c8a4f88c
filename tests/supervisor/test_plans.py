"""Topological plans over the admissible graph."""

from __future__ import annotations

from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import cost_to_go, optimal_actions, shortest_route


def test_a_zero_time_controller_is_still_an_edge():
    # a and b share a cell (check_map warns): the controller a -> b takes no time, and the
    # cheapest route to c goes through it.
    g = SMDPGraph.from_edges(["a", "b", "c"], {(0, 1): 0.0, (1, 2): 1.0, (0, 2): 5.0}, 0, 2)
    assert shortest_route(g, 0, 1) == [0, 1]
    assert shortest_route(g, 0, 2) == [0, 1, 2]
    assert cost_to_go(g, 2).tolist() == [1.0, 1.0, 0.0]
    assert optimal_actions(g, 2) == {0: {1}, 1: {2}}
