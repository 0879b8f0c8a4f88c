"""Responsiveness: the tab that started a long training can pause or steer at once, and
doing so interrupts the job (it no longer blocks that tab's socket until the job ends)."""

from __future__ import annotations

import time

import pytest
from fastapi.testclient import TestClient

from varauto.interfaces.web import live
from varauto.interfaces.web.messages import MAX_TRAIN_EPISODES
from varauto.interfaces.web.server import create_app


@pytest.fixture(autouse=True)
def _one_episode_a_slice(monkeypatch: pytest.MonkeyPatch) -> None:
    """A training job that lasts seconds on any machine: one episode a slice. Sliced as the
    server does it (live.next_batch), the compiled loop trains the room's 100,000 episodes
    in ~0.1 s: the first frame with the job came at 12,000-40,000 done and the takeover
    within ~2x of the end; faster kernels or a late frame would end it first."""
    monkeypatch.setattr(live, "next_batch", lambda done, took: 1)


def until(ws, pred, limit: int = 5000) -> dict:
    for _ in range(limit):
        msg = ws.receive_json()
        if pred(msg):
            return msg
    raise AssertionError("no such message arrived")


@pytest.mark.parametrize("takeover", [
    {"type": "pause", "paused": True},
    {"type": "joystick", "dx": 0.5, "dy": 0.0},
    {"type": "subgoal", "via": "b"},
])
def test_pause_or_steer_interrupts_a_long_training(make_config, takeover: dict) -> None:
    with TestClient(create_app(make_config())) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": MAX_TRAIN_EPISODES})
        until(ws, lambda m: m["type"] == "frame" and (m["job"] or {}).get("done", 0) > 0)
        events: list[str] = []  # a tab gets each event once, in whichever frame is next

        def seen(pred):
            def check(m: dict) -> bool:
                if m["type"] == "frame":
                    events.extend(e["text"] for e in m["events"])
                return pred(m)
            return check

        sent = time.monotonic()
        ws.send_json(takeover)
        end = until(ws, seen(lambda m: m["type"] == "progress" and m["finished"]))
        took = time.monotonic() - sent
        assert end["interrupted"] and 0 < end["done"] < MAX_TRAIN_EPISODES, (end, took)
        frame = until(ws, seen(lambda m: m["type"] == "frame" and m["job"] is None))
        assert frame["episode"] < MAX_TRAIN_EPISODES
        assert any("interrupted" in text for text in events)
        if takeover["type"] == "pause":
            assert until(ws, lambda m: m["type"] == "frame")["paused"]
        ws.send_json({"type": "train", "episodes": 3})  # the next job runs normally
        done = until(ws, lambda m: m["type"] == "progress" and m["finished"])
        assert not done["interrupted"] and done["done"] == 3


def test_other_messages_do_not_interrupt_training(make_config) -> None:
    with TestClient(create_app(make_config())) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": MAX_TRAIN_EPISODES})
        until(ws, lambda m: m["type"] == "frame" and (m["job"] or {}).get("done", 0) > 0)
        ws.send_json({"type": "speed", "speed": 4})
        ws.send_json({"type": "autonomy", "level": "supervised"})
        ws.send_json({"type": "train", "episodes": 5})
        busy = until(ws, lambda m: m["type"] == "error")  # still running after both
        assert "busy" in busy["detail"]
        ws.send_json({"type": "pause", "paused": True})
        end = until(ws, lambda m: m["type"] == "progress" and m["finished"])
        assert end["interrupted"] and end["done"] < MAX_TRAIN_EPISODES
