"""What held in the reliability pass, kept by tests: random WebSocket messages never break
the socket or the loop; a message over 16 MiB closes only its socket; path traversal and
SQL-looking names have no effect."""

from __future__ import annotations

import asyncio
import json
import sqlite3

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from varauto.interfaces.web.background import BackgroundServer, free_port
from varauto.interfaces.web.messages import MESSAGE_TYPES
from varauto.interfaces.web.server import create_app

SID = "room-wheeled"
SAFE = ("subgoal", "action", "joystick", "autonomy", "zone", "pause", "speed", "field", "task")
"""Message types fuzzed with random fields (the rest start jobs or switch sessions)."""

scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.text(max_size=30),
                    st.floats(allow_nan=False, allow_infinity=False, width=32))
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=3)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=8)
fields = st.sampled_from(["via", "dx", "dy", "level", "name", "active", "paused", "speed",
                          "goal", "map", "robot", "learning", "episodes", "x"])
messages = st.one_of(
    st.fixed_dictionaries({"type": st.sampled_from(SAFE)},
                          optional={f: values for f in ("via", "dx", "dy", "level", "name",
                                                        "active", "paused", "speed", "goal")}),
    st.dictionaries(fields, values, max_size=4).map(lambda d: {**d, "type": d.get("x")}),
).map(json.dumps) | st.text(max_size=60) | st.binary(max_size=40)


@pytest.fixture(scope="module")
def socket(room_map, tmp_path_factory):
    from varauto.interfaces.web.config import ServerConfig

    config = ServerConfig(map=str(room_map), db=tmp_path_factory.mktemp("fz") / "s.sqlite",
                          speed=16.0, allowed_hosts=("testserver",), build_first=True)
    with TestClient(create_app(config)) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        yield c, ws


def _drain_until_reply(ws) -> dict:
    """Send a marker and read up to its reply: the socket is alive and the loop runs."""
    ws.send_json({"type": "field", "via": None})
    for _ in range(2000):
        msg = ws.receive_json()
        assert msg["type"] != "error" or msg["error"] != "internal", msg
        if msg["type"] == "field" and msg["via"] is None:
            return msg
    raise AssertionError("no reply")


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(batch=st.lists(messages, min_size=1, max_size=5))
def test_random_messages_never_break_the_socket_or_the_loop(socket, batch) -> None:
    _, ws = socket
    for text in batch:
        (ws.send_bytes if isinstance(text, bytes) else ws.send_text)(text)
    _drain_until_reply(ws)


def test_every_message_type_is_fuzzed_or_tested_elsewhere() -> None:
    assert set(SAFE) | {"step", "reset", "train", "choose"} == set(MESSAGE_TYPES)


def test_a_message_over_16_mib_closes_only_its_socket(make_config) -> None:
    import websockets

    async def go(url: str) -> tuple[int | None, str]:
        async with websockets.connect(url, max_size=2**24) as big, \
                websockets.connect(url, max_size=2**24) as other:
            await big.recv()
            await other.recv()
            await big.send(json.dumps({"type": "task", "goal": "x" * (2**24 + 10)}))
            try:
                while True:
                    await asyncio.wait_for(big.recv(), timeout=10)
            except websockets.ConnectionClosed as closed:
                code = closed.rcvd.code if closed.rcvd else None
            await other.send(json.dumps({"type": "field", "via": None}))
            while True:
                msg = json.loads(await asyncio.wait_for(other.recv(), timeout=10))
                if msg["type"] == "field":
                    return code, msg["type"]

    with BackgroundServer(make_config(port=free_port())) as server:
        code, reply = asyncio.run(go(server.url.replace("http", "ws") + "ws"))
    assert code == 1009 and reply == "field"  # 1009: message too big


@pytest.mark.parametrize("path", ["/static/../../../../etc/passwd", "/static/%2e%2e/%2e%2e/"
                                  "etc/passwd", "/static/..%2f..%2fserver.py"])
def test_path_traversal_reaches_no_file_outside_static(make_config, path: str) -> None:
    with TestClient(create_app(make_config())) as c:
        answer = c.get(path)
        assert answer.status_code == 404 and "root:" not in answer.text


def test_sql_looking_names_have_no_effect(make_config) -> None:
    config = make_config()
    evil = "x'; DROP TABLE sessions; --"
    with TestClient(create_app(config)) as c:
        assert c.get("/api/status", params={"session": evil}).status_code == 404
        assert c.get(f"/api/sessions/{evil}/export").status_code == 404
        assert c.post("/api/task", json={"goal": evil}).status_code == 404
        with c.websocket_connect(f"/ws?session={evil}") as ws:
            assert ws.receive_json()["error"] == "unknown-session"
            ws.send_json({"type": "choose", "map": evil})
            for _ in range(500):
                msg = ws.receive_json()
                if msg["type"] == "error":
                    break
            assert "unknown map" in msg["detail"]
        assert [s["id"] for s in c.get("/api/sessions").json()["sessions"]] == [SID]
    con = sqlite3.connect(config.db)
    try:
        tables = {t for (t,) in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    finally:
        con.close()
    assert {"sessions", "records", "events", "snapshots"} <= tables
