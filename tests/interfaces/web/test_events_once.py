"""Each event reaches a viewer once: not in every frame, never lost with a replaced frame."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands import views
from varauto.commands.session import RobotSession
from varauto.interfaces.web.viewers import Client
from varauto.learning.qlearning import QLearner
from varauto.maps.grid import GridMap, ViaPoint
from varauto.smdp.world import make_world


def small_session() -> RobotSession:
    occ = np.zeros((12, 16), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    vias = {"a": ViaPoint("a", (6, 3)), "b": ViaPoint("b", (6, 12))}
    grid = GridMap("hall", occ, 0.25, via_points=vias, start="a", goal="b", robot_radius=0.2)
    world = make_world(grid, "wheeled", cache=False)
    return RobotSession(world, QLearner(world.task(), seed=1))


SESSION = small_session()


@given(st.lists(st.tuples(st.integers(0, 5), st.booleans()), min_size=1, max_size=40))
@settings(max_examples=40, deadline=None)
def test_a_viewer_gets_every_event_once_in_order_whatever_frames_it_misses(ticks):
    """``ticks``: events noted before each frame, and whether the viewer sends that frame."""
    session, client = SESSION, Client(send=None)
    sent_seq, received, waiting, overflow = session.event_seq, [], 0, False
    for n, sends in ticks:
        for _ in range(n):
            session.note("control", "tick")
        waiting += n
        overflow |= waiting > views.FRAME_EVENTS  # a viewer that far behind keeps the newest
        waiting = 0 if sends else waiting
        frame = views.frame(session)
        events = views.events_after(session, sent_seq)
        sent_seq = session.event_seq
        client.offer_frame(json.dumps(frame), events)
        if sends:
            message = json.loads(client.take_frame())
            assert message["event_seq"] == session.event_seq
            received += [e["seq"] for e in message["events"]]
    if client.frame is not None:
        received += [e["seq"] for e in json.loads(client.take_frame())["events"]]
    total = sum(n for n, _ in ticks)
    expected = list(range(session.event_seq - total + 1, session.event_seq + 1))
    if overflow:
        assert received == sorted(set(received)) and set(received) <= set(expected)
        assert received[-min(total, views.FRAME_EVENTS) :] == expected[-views.FRAME_EVENTS :]
    else:
        assert received == expected


def test_the_frame_has_no_event_log_and_events_after_returns_the_newest_only():
    session = small_session()
    for k in range(40):
        session.note("control", f"line {k}")
    assert "events" not in views.frame(session)
    recent = views.events_after(session, 0)
    assert [e["seq"] for e in recent] == list(range(11, 41))
    assert [e["text"] for e in views.events_after(session, 38)] == ["line 38", "line 39"]
    assert views.events_after(session, session.event_seq) == []
