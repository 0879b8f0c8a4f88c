"""Frames with the slow parts only on change: a tab that keeps the parts it got (as the page
does) sees exactly ``views.frame``, whatever happens and whichever frames it misses; and
every message is strict JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands import views
from varauto.commands.session import RobotSession
from varauto.commands.types import SubgoalCommand
from varauto.interfaces.web.frames import PARTS, FrameEncoder, dumps
from varauto.interfaces.web.viewers import Client
from varauto.learning.qlearning import QLearner
from varauto.maps.grid import GridMap, ViaPoint
from varauto.smdp.world import make_world


def strict(text: str) -> object:
    """``json.loads`` refusing NaN and Infinity, as a browser's ``JSON.parse`` does."""
    def refuse(name: str) -> None:
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def corridor_world(robot: str = "wheeled"):
    occ = np.zeros((12, 28), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    vias = {n: ViaPoint(n, (6, c)) for n, c in (("a", 3), ("b", 10), ("c", 17), ("d", 24))}
    grid = GridMap("hall", occ, 0.25, via_points=vias, start="a", goal="d", robot_radius=0.2)
    return make_world(grid, robot, cache=False)


WORLDS = {robot: corridor_world(robot) for robot in ("wheeled", "legged")}
OPS = st.one_of(
    st.tuples(st.just("tick"), st.sampled_from([0.05, 0.25, 1.0, 4.0])),
    st.tuples(st.just("train"), st.integers(1, 5)),
    st.tuples(st.just("subgoal"), st.sampled_from("abcd")),
    st.tuples(st.just("reset"), st.booleans()),
    st.tuples(st.just("task"), st.sampled_from("cd")),
)


def apply(session: RobotSession, op: tuple) -> None:
    kind, arg = op
    if kind == "tick":
        for _ in range(int(arg / 0.05)):
            session.tick(0.05)
    elif kind == "train":
        session.train(arg)
    elif kind == "subgoal":
        session.command(SubgoalCommand(arg))
    elif kind == "reset":
        session.reset(learning=arg)
    else:
        session.set_task(arg)


@given(robot=st.sampled_from(sorted(WORLDS)), seed=st.integers(0, 3),
       steps=st.lists(st.tuples(OPS, st.booleans()), min_size=1, max_size=25))
@settings(max_examples=40, deadline=None)
def test_a_tab_keeping_the_parts_it_got_sees_every_frame_whole(robot, seed, steps):
    world = corridor_world(robot) if seed == 0 else WORLDS[robot]
    session = RobotSession(world, QLearner(world.task(), seed=seed))
    encoder, client, page = FrameEncoder(), Client(send=None), None
    for op, sends in steps:
        apply(session, op)
        text, parts = encoder.encode(session, {"type": "frame"})
        client.offer_frame(text, [], parts)
        if not sends:
            continue
        msg = strict(client.take_frame())
        if page is not None:  # what app.js does: keep the parts a frame does not carry
            msg = {**{k: page[k] for k in PARTS if k not in msg}, **msg}
        page = msg
        whole = json.loads(json.dumps(views.frame(session)))
        assert {k: v for k, v in page.items() if k not in ("type", "events")} == whole


def test_a_still_session_sends_its_slow_parts_once() -> None:
    world = WORLDS["wheeled"]
    session = RobotSession(world, QLearner(world.task(), seed=0))
    session.train(3)
    encoder, client = FrameEncoder(), Client(send=None)
    sent = []
    for _ in range(3):
        text, parts = encoder.encode(session, {})
        client.offer_frame(text, [], parts)
        sent.append(set(strict(client.take_frame())) & set(PARTS))
    assert sent == [set(PARTS), set(), set()]
    session.learner.q[0, 1] += 0.5  # any change of Q, however it was made, is seen
    text, parts = encoder.encode(session, {})
    client.offer_frame(text, [], parts)
    assert {"policy", "actions"} <= set(strict(client.take_frame()))
    other = Client(send=None)  # a new tab gets everything
    other.offer_frame(text, [], parts)
    assert set(PARTS) <= set(strict(other.take_frame()))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_messages_are_strict_json_a_non_finite_number_goes_out_as_null(bad) -> None:
    msg = {"type": "frame", "pose": {"x": bad, "y": 1.0}, "rows": [{"upper": bad}, (bad, 2)]}
    assert strict(dumps(msg)) == {"type": "frame", "pose": {"x": None, "y": 1.0},
                                  "rows": [{"upper": None}, [None, 2]]}
    client = Client(send=None)
    client.post(msg)
    assert strict(client.outbox.popleft())["pose"]["x"] is None


@pytest.mark.parametrize("bounds", [True, False])
def test_the_action_panel_at_every_via_point_is_strict_json(bounds) -> None:
    from varauto.learning.settings import LearnSettings

    world = WORLDS["wheeled"]
    session = RobotSession(world, QLearner(world.task(), LearnSettings(bounds=bounds), seed=0))
    session.train(3)
    for here in "abc":
        session.at = here
        text, parts = FrameEncoder().encode(session, {})
        client = Client(send=None)
        client.offer_frame(text, [], parts)
        rows = strict(client.take_frame())["actions"]
        assert rows and all(r["lower"] is not None for r in rows)
        into_goal = [r for r in rows if r["action"] == "d"]
        assert all(r["upper"] == 0.0 for r in into_goal)  # docs/model.md §4.2
