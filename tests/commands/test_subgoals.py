"""Subgoals the learned task can keep, and the note for a dead end (commands/subgoals.py)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands.autonomy import Autonomy
from varauto.commands.episodes import check_command
from varauto.commands.session import RobotSession
from varauto.commands.subgoals import dead_end_note, simple_route_through, subgoal_route
from varauto.commands.types import SubgoalCommand
from varauto.learning.qlearning import QLearner
from varauto.learning.synthetic import random_graph
from varauto.maps.grid import GridMap, ViaPoint
from varauto.smdp.world import make_world
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route

CHAIN = SMDPGraph.from_edges(  # start - door - goal, and a desk behind the door
    ["start", "door", "desk", "goal"],
    {(0, 1): 1.0, (1, 0): 1.0, (1, 2): 1.0, (2, 1): 1.0, (1, 3): 1.0, (3, 1): 1.0},
    start=0, goal=3)


def test_a_dead_end_is_named_with_the_via_point_passed_twice() -> None:
    assert simple_route_through(CHAIN, 0, 2) is None
    assert dead_end_note(CHAIN, 0, 2) == ("a route through desk must come back through door; "
                                          "the learned task cannot keep it without a loop")
    assert dead_end_note(CHAIN, 0, 1) is None and simple_route_through(CHAIN, 0, 1) == [0, 1, 3]


@settings(max_examples=40, deadline=None)
@given(n=st.integers(3, 10), seed=st.integers(0, 2**32 - 1), pick=st.integers(0, 100))
def test_routes_through_a_subgoal_repeat_no_via_point(n, seed, pick) -> None:
    graph = random_graph(n, seed)
    via = pick % n
    route = simple_route_through(graph, graph.start, via)
    first = simple_route_through(graph, graph.start, via, first=True)
    assert (first is None) == (route is None)  # the first route found answers "is there one"
    for found in (route, first):
        if found is not None:
            assert found[0] == graph.start and found[-1] == graph.goal and via in found
            assert len(set(found)) == len(found)
            assert all(graph.admissible[u, v] for u, v in zip(found, found[1:], strict=False))
    if route is not None:
        assert dead_end_note(graph, graph.start, via) is None
    lead = subgoal_route(graph, graph.start, via)
    if shortest_route(graph, graph.start, via) is None:
        assert lead is None and route is None  # not reachable from the start
        return
    assert lead is not None and lead[0] == graph.start and lead[-1] == via
    if route is not None and via != graph.goal:
        # the robot is led where it can go on to the goal without coming back
        rest = check_command(graph, graph.start, SubgoalCommand(graph.names[via])).route
        assert rest == tuple(lead[1:])


def ward() -> GridMap:
    """A corridor a - b - c (0.5 m cells) and a pocket above b whose only way out is b."""
    occ = np.zeros((16, 24), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    occ[1:7, :10] = occ[1:7, 13:] = True
    vias = {k: ViaPoint(k, cell) for k, cell in
            {"a": (8, 3), "b": (8, 11), "c": (8, 20), "d": (3, 11)}.items()}
    return GridMap("pocket", occ, 0.5, via_points=vias, start="a", goal="c", robot_radius=0.2)


def test_the_session_says_when_a_subgoal_cannot_stick() -> None:
    world = make_world(ward(), "wheeled", cache=False)
    graph = world.task()
    assert not graph.admissible[graph.index("a"), graph.index("d")]
    session = RobotSession(world, QLearner(graph, seed=3))
    session.set_autonomy(Autonomy.SHARED)
    assert session.command(SubgoalCommand("d")).accepted
    texts = [e.text for e in session.events]
    assert ("a route through d must come back through b; the learned task cannot keep it "
            "without a loop") in texts
    assert session.command(SubgoalCommand("b")).accepted
    assert sum("cannot keep it" in e.text for e in session.events) == 1



@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 9), seed=st.integers(0, 2**32 - 1), pick=st.integers(0, 100))
def test_the_flow_finds_a_route_exactly_when_the_search_does_on_two_way_graphs(n, seed, pick):
    from varauto.commands.subgoals import _disjoint_route, _search_route

    graph = random_graph(n, seed)
    both = graph.admissible & graph.admissible.T
    graph = SMDPGraph(graph.names, both, np.where(both, graph.tau, np.inf),
                      np.where(both, graph.length, np.inf), graph.start, graph.goal)
    via = pick % n
    if via in (graph.start, graph.goal):
        return
    flow = _disjoint_route(graph, graph.start, via)
    search = _search_route(graph, graph.start, via, budget=10**6, first=False)
    assert (flow is None) == (search is None)
    if flow is not None:
        assert flow[0] == graph.start and flow[-1] == graph.goal and via in flow
        assert len(set(flow)) == len(flow)  # no via point twice
        assert all(graph.admissible[a, b] for a, b in zip(flow, flow[1:], strict=False))


def test_a_subgoal_on_a_building_with_many_loops_is_planned_at_once() -> None:
    # a 12 x 12 grid of corridors: far too many simple routes to search one by one
    k, edges = 12, {}
    for r in range(k):
        for c in range(k):
            s = r * k + c
            for t in ((s + 1) if c + 1 < k else None, (s + k) if r + 1 < k else None):
                if t is not None:
                    edges[(s, t)] = edges[(t, s)] = 1.0
    graph = SMDPGraph.from_edges([f"x{i}" for i in range(k * k)], edges, start=0,
                                 goal=k * k - 1)
    route = simple_route_through(graph, 0, k * (k - 1))  # the far corner, then the goal
    assert route is not None and route[0] == 0 and route[-1] == k * k - 1
    assert len(set(route)) == len(route) and k * (k - 1) in route
