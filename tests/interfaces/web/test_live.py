"""The live loop survives failures: nothing recorded is lost, frames keep coming."""

from __future__ import annotations

import json
from typing import Any

from fastapi.testclient import TestClient

from varauto.interfaces.web.hub import new_session
from varauto.interfaces.web.live import LiveSession
from varauto.interfaces.web.server import create_app
from varauto.interfaces.web.store import Store


class FlakyStore(Store):
    """A store whose first save fails (a full disk, say)."""

    failures = 1

    def save(self, *args: Any, **kwargs: Any) -> None:
        if self.failures:
            self.failures -= 1
            raise OSError("disk full")
        super().save(*args, **kwargs)


def test_a_failed_save_keeps_the_records_for_the_next_one(make_config, room_map) -> None:
    config = make_config()
    store = FlakyStore(":memory:")
    store.create("room-wheeled", "room", "wheeled", {})
    session = new_session(str(room_map), "wheeled", {})
    live = LiveSession("room-wheeled", "room", "wheeled", session, store, config)
    session.train(3)
    live.save()
    assert store.records("room-wheeled") == []
    session.train(2)
    live.save()
    jobs = [r for r in store.records("room-wheeled") if r["kind"] == "train"]
    assert [len(r["lengths"]) for r in jobs] == [3, 2]
    assert store.latest_snapshot("room-wheeled") is not None


def test_an_error_in_a_tick_pauses_the_session_and_the_frames_go_on(make_config) -> None:
    with TestClient(create_app(make_config())) as client, client.websocket_connect("/ws") as ws:
        ws.receive_json()
        live = client.app.app.state.hub.sessions["room-wheeled"]
        real = live.session.advance

        def broken(dt: float) -> None:
            live.session.advance = real
            raise RuntimeError("a bug")

        live.session.advance = broken
        for _ in range(200):
            msg = ws.receive_json()
            if msg["type"] == "error":
                break
        assert msg["error"] == "internal" and "a bug" in msg["detail"]
        frame = next(m for m in iter(ws.receive_json, None) if m["type"] == "frame")
        assert frame["paused"]


def test_a_tab_switched_to_another_session_gets_no_frame_of_the_one_it_left(
    make_config, room_map
) -> None:
    """A frame of the old session still waiting to be sent when the tab switches (``choose``)
    would follow the new session's hello: the page would draw it on the new map."""
    import asyncio

    from varauto.interfaces.web.viewers import Client

    config, store = make_config(), Store(":memory:")
    old, new = (LiveSession(f"room-{robot}", "room", robot,
                            new_session(str(room_map), robot, {}), store, config)
                for robot in ("wheeled", "legged"))
    sent: list[dict] = []

    async def send(text: str) -> None:
        sent.append(json.loads(text))

    async def switch() -> None:
        client = Client(send)
        old.attach(client, [])
        old._tick(0.05)  # its frame waits for the pump, which has not run yet
        old.detach(client)  # what LiveSession._choose does, in one step of the loop
        new.attach(client, [])
        pump = asyncio.create_task(client.pump())
        await settle()  # the pump sends what waits ...
        new._tick(0.05)
        await settle()  # ... then the new session's next frame
        pump.cancel()

    async def settle() -> None:
        for _ in range(5):
            await asyncio.sleep(0)

    asyncio.run(switch())
    kinds = [(m["type"], m["session"]) for m in sent]
    assert kinds[:2] == [("hello", "room-wheeled"), ("hello", "room-legged")], kinds
    assert kinds[2:] == [("frame", "room-legged")], kinds


def test_a_session_stored_before_max_detour_keeps_the_papers_bounds(room_map) -> None:
    """Stored settings without ``max_detour`` were learned under the paper's bounds; a new
    session gets today's default (docs/model.md §4.4)."""
    old = new_session(str(room_map), "wheeled", {"seed": 0, "learn": {"alpha": 0.5}})
    assert old.learner.settings.max_detour == float("inf")
    assert new_session(str(room_map), "wheeled", {}).learner.settings.max_detour == 2.0
    stored = new_session(str(room_map), "wheeled", {"learn": {"max_detour": 3.0}})
    assert stored.learner.settings.max_detour == 3.0
