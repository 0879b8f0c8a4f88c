"""The session's joystick role: steps slide along walls, legs are credited with their real time."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands import persistence
from varauto.commands.joystick import JoystickCommand, safe_step, steer
from varauto.commands.session import RobotSession
from varauto.control.robots import Pose, WheeledRobot
from varauto.learning.qlearning import QLearner
from varauto.learning.timing import timed_update
from varauto.maps.grid import GridMap, ViaPoint
from varauto.smdp.world import make_world
from varauto.supervisor.safety import first_unsafe_cell


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def hall() -> GridMap:
    """A walled 4 m x 6 m hall with via points at its left and right ends."""
    occ = np.zeros((16, 24), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    vias = {"a": ViaPoint("a", (8, 3)), "b": ViaPoint("b", (8, 20))}
    return GridMap("hall", occ, 0.25, via_points=vias, start="a", goal="b", robot_radius=0.2)


def drive(session: RobotSession, clock: Clock, stick: tuple[float, float], until, limit=600):
    for _ in range(limit):
        if until():
            return
        session.command(JoystickCommand(*stick))
        session.tick(0.1)
        clock.now += 0.1


def test_a_steered_leg_is_credited_with_the_time_it_took_not_the_controllers() -> None:
    world = make_world(hall(), "wheeled", cache=False)
    clock = Clock()
    s = RobotSession(world, QLearner(world.task(), seed=2), clock=clock)
    twin = QLearner(world.task(), seed=2)
    a, b = world.graph.index("a"), world.graph.index("b")
    t0 = s.time
    drive(s, clock, (0.4, 0.0), lambda: s.at == "b")  # slowly: at 0.4 of full speed
    assert s.at == "b"
    record = next(r for r in s.journal if r["kind"] == "transition")
    assert (record["s"], record["a"], record["commanded"]) == ("a", "b", True)
    assert abs(record["tau"] - (s.time - t0)) <= 0.1 + 1e-9
    assert record["tau"] > 1.5 * world.supervisor.motion("a", "b").tau
    timed_update(twin, a, b, record["tau"], commanded=True)
    assert np.array_equal(s.learner.q, twin.q)
    replayed = RobotSession(make_world(hall(), "wheeled", cache=False),
                            QLearner(world.task(), seed=2))
    persistence.replay(replayed, s.take_journal())
    assert np.array_equal(replayed.learner.q, s.learner.q)


def test_an_autonomous_leg_is_credited_with_its_motion_time() -> None:
    world = make_world(hall(), "wheeled", cache=False)
    s = RobotSession(world, QLearner(world.task(), seed=0))
    s.step()
    record = next(r for r in s.journal if r["kind"] == "transition")
    assert record["tau"] == world.supervisor.motion(record["s"], record["a"]).tau


def test_a_step_into_a_wall_slides_along_it_and_says_so() -> None:
    world = make_world(hall(), "wheeled", cache=False)
    clock = Clock()
    s = RobotSession(world, QLearner(world.task(), seed=0), clock=clock)
    drive(s, clock, (0.0, 1.0), lambda: False, limit=40)  # up to the top wall
    y_top = s.pose.y
    x0 = s.pose.x
    drive(s, clock, (1.0, 1.0), lambda: False, limit=20)  # up-right: into the wall
    assert s.pose.x > x0 + 0.3 and abs(s.pose.y - y_top) < 0.05
    assert any("joystick slides" in e.text for e in s.events)


@settings(max_examples=60, deadline=None)
@given(x=st.floats(0.3, 5.7), y=st.floats(0.3, 3.7), theta=st.floats(-3.14, 3.14),
       dx=st.floats(-1, 1), dy=st.floats(-1, 1), dt=st.floats(0.05, 0.6))
def test_no_joystick_step_moves_or_slides_into_an_obstacle(x, y, theta, dx, dy, dt) -> None:
    world = make_world(hall(), "wheeled", cache=False)
    grid = world.grid
    pose = Pose(x, y, theta)
    new = steer(WheeledRobot(), pose, JoystickCommand(dx, dy), dt)
    step = safe_step(world.supervisor, pose, new)
    segment = np.array([[x, y], [step.pose.x, step.pose.y]])
    if step.outcome == "stopped":
        assert (step.pose.x, step.pose.y) == (x, y)
    else:
        assert first_unsafe_cell(grid, segment) is None
    if first_unsafe_cell(grid, np.array([[x, y], [new.x, new.y]])) is None:
        assert step.outcome == "moved"
