"""The live loop survives failures: nothing recorded is lost, frames keep coming."""

from __future__ import annotations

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
