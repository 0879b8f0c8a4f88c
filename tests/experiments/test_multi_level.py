"""The walking robot's patterns: safe motions and steering, and the tau the route learner sees."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from varauto.control.patterns import Pattern
from varauto.control.robots import LeggedRobot
from varauto.experiments.common import converge, route_duration
from varauto.experiments.generated_maps import ring_map
from varauto.experiments.multi_level import (
    MultiLevel,
    WalkingUser,
    load_world,
    pattern_graph,
    steer_along,
)
from varauto.learning.patterns import PatternLearner, PatternSettings
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.timing import with_tau
from varauto.maps.grid import GridMap, ViaPoint
from varauto.smdp.world import make_world
from varauto.supervisor.plans import shortest_route
from varauto.supervisor.safety import first_unsafe_cell

SIZE = 24


@st.composite
def rooms(draw: st.DrawFn) -> GridMap:
    """A walled room split by a wall with a door, random blocks, 3-4 via points."""
    occ = np.zeros((SIZE, SIZE), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    col = draw(st.integers(8, 15))
    occ[:, col] = True
    door = draw(st.integers(2, SIZE - 9))
    occ[door : door + draw(st.integers(5, 7)), col] = False
    for _ in range(draw(st.integers(0, 3))):
        r, c = draw(st.integers(2, SIZE - 6)), draw(st.integers(2, SIZE - 6))
        occ[r : r + draw(st.integers(1, 3)), c : c + draw(st.integers(1, 3))] = True
    free = np.argwhere(~GridMap("probe", occ, 0.25, robot_radius=0.2).blocked)
    if len(free) < 4:
        occ[1:-1, 1:-1] = False
        free = np.argwhere(~GridMap("probe", occ, 0.25, robot_radius=0.2).blocked)
    picks = draw(st.lists(st.integers(0, len(free) - 1), min_size=3, max_size=4, unique=True))
    vias = {f"v{i}": ViaPoint(f"v{i}", tuple(int(x) for x in free[k])) for i, k in
            enumerate(picks)}
    return GridMap("random", occ, 0.25, via_points=vias, start="v0", goal=f"v{len(picks) - 1}",
                   robot_radius=0.2)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(grid=rooms(), seed=st.integers(0, 2**32 - 1), noise=st.floats(0.0, 1.0))
def test_no_pattern_motion_or_steered_motion_enters_an_obstacles_footprint(grid, seed, noise):
    world = make_world(grid, "legged", cache=False)
    rng = np.random.default_rng(seed)
    for (_a, _b), by in world.supervisor.motions.items():
        for pattern, motion in by.items():
            assert first_unsafe_cell(world.grid, motion.trajectory.poses[:, :2]) is None, pattern
            if pattern is Pattern.TWO_SEGMENT:
                assert world.supervisor.motions[(_a, _b)].get(Pattern.STRAIGHT) is None
            walk = steer_along(world, motion.path.points, rng, noise, 0.5)
            if walk is None:
                continue
            points = walk["points"]
            assert first_unsafe_cell(world.grid, points) is None
            np.testing.assert_allclose(points[-1], motion.path.points[-1])
            steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
            assert steps.max() <= world.robot.joystick_step_m + 1e-9
            assert walk["time_s"] >= steps.sum() / world.robot.speed - 1e-9


@pytest.fixture(scope="module")
def rooms_world():
    # a ring whose fastest patterns make the other way round the quicker one (seeds 0, 1
    # and 3 have the same route either way since controllers join Voronoi neighbours)
    return make_world(ring_map(3, 2), "legged")


def test_a_learned_faster_pattern_is_the_tau_the_route_learner_sees_and_changes_its_route(
        rooms_world) -> None:
    world, graph = rooms_world, rooms_world.graph
    sup = world.supervisor
    fastest = {pair: min(by, key=lambda p: by[p].tau) for pair, by in sup.motions.items()}
    best = with_tau(graph, {(graph.index(a), graph.index(b)): sup.motions[(a, b)][p].tau
                            for (a, b), p in fastest.items()})
    harmonic_route = shortest_route(graph, graph.start, graph.goal)
    pattern_route = shortest_route(best, graph.start, graph.goal)
    assert harmonic_route != pattern_route  # the map is one where patterns matter

    learner = QLearner(graph, LearnSettings(alpha=1.0, q_init=0.0), seed=0)
    converge(learner)
    assert learner.greedy_route(graph.start) == harmonic_route
    patterns = PatternLearner(PatternSettings(epsilon=0.0))
    assert np.array_equal(pattern_graph(world, patterns).tau, graph.tau)  # nothing learned
    for pair, way in fastest.items():  # the user walks every leg exactly along its fastest way
        planned = {p: m.path.points for p, m in sup.motions[pair].items()}
        patterns.learn_from_steering(pair, planned, planned[way])
    refreshed = pattern_graph(world, patterns)
    assert np.array_equal(refreshed.tau, best.tau)
    learner.set_graph(refreshed)
    converge(learner)
    route = learner.greedy_route(graph.start)
    assert route == pattern_route
    assert route_duration(refreshed, route) < route_duration(graph, harmonic_route)


def test_the_walking_user_knows_only_faster_non_harmonic_ways_and_respects_the_subgoal() -> None:
    world = load_world("mavhome-lab")
    cfg = MultiLevel(knows=1.0)
    user = WalkingUser(world, np.random.default_rng(0), cfg)
    motions = world.supervisor.motions
    assert user.known and all(p is not Pattern.HARMONIC for p in user.known.values())
    for pair, way in user.known.items():
        assert motions[pair][way].tau == min(m.tau for m in motions[pair].values())
    avoid = world.graph.index(cfg.avoid)
    assert not user.graph.admissible[:, avoid].any()
    nobody = WalkingUser(world, np.random.default_rng(0), MultiLevel(knows=0.0))
    assert all(nobody.advice(s, a, "harmonic") is None for s in range(world.graph.n_states)
               for a in world.graph.actions(s))


def test_generated_maps_are_named_as_the_experiment_loads_them() -> None:
    world = load_world("ring-3-0")
    assert world.grid.name == "ring-3-0" and isinstance(world.robot, LeggedRobot)
    assert MultiLevel().maps[1:] == ("ring-3-0", "rooms-3x3-0", "rooms-3x3-1")
