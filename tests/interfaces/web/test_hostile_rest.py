"""Hostile REST bodies and WebSocket fields: 422 (or 413) for every malformed one, never a
500, and every answer strictly valid JSON."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from varauto.interfaces.web.bodies import MAX_DEPTH, strict_loads
from varauto.interfaces.web.messages import MAX_REPLAY_ZONE_TOGGLES
from varauto.interfaces.web.server import create_app

SID = "room-wheeled"


@pytest.fixture
def client(make_config):
    with TestClient(create_app(make_config()), raise_server_exceptions=False) as c:
        yield c


def _post(client, path: str, text: str):
    return client.post(path, content=text, headers={"content-type": "application/json"})


def _strict(answer) -> dict:
    return json.loads(answer.text, parse_constant=lambda name: pytest.fail(f"{name} in JSON"))


@pytest.mark.parametrize("body", [
    '{"goal": "\\ud800"}', '{"goal": NaN}', '{"goal": Infinity}', '{"goal": 1e400}',
    '{"goal": ' + "9" * 5000 + "}", "[" * 5000 + "]" * 5000, '{"goal": "b"', "\xff",
    '{"goal": ["b"]}', '{"goal": ""}', '{"goal": "b", "extra": 1}', "null",
])
def test_a_malformed_task_body_is_422_in_strict_json(client, body: str) -> None:
    answer = _post(client, "/api/task", body)
    assert answer.status_code == 422, answer.text
    assert _strict(answer)["detail"]


def test_strict_json_refuses_what_rfc_8259_does_not_allow() -> None:
    assert strict_loads('{"a": [1, 2.5, "x"]}') == {"a": [1, 2.5, "x"]}
    nested = json.dumps(json.loads("[" * (MAX_DEPTH + 2) + "]" * (MAX_DEPTH + 2)))
    for text in ('{"a": NaN}', '[-Infinity]', "[1e999]", '["\\udfff"]', nested):
        with pytest.raises(json.JSONDecodeError):
            strict_loads(text)


def test_bodies_over_the_limit_get_413_unread(client, make_config) -> None:
    big = json.dumps({"goal": "b" * 70_000})
    assert _post(client, "/api/task", big).status_code == 413
    assert _post(client, "/api/command", big).status_code == 413
    small = make_config(max_replay_bytes=1000)
    with TestClient(create_app(small)) as c:
        doc = c.get(f"/api/sessions/{SID}/export").json()
        doc["events"] = [{"pad": "x" * 2000}]
        answer = _post(c, "/api/sessions/replay", json.dumps(doc))
        assert answer.status_code == 413 and "1000 bytes" in answer.json()["detail"]


@pytest.mark.parametrize("edit", [
    lambda d: d.update(snapshot=[1, 2]),
    lambda d: d.update(snapshot={"agents": 5}),
    lambda d: d.update(snapshot={"agents": {"c": {"q": 1}}}),
    lambda d: d["session"]["settings"].update(seed=2**70),
    lambda d: d["session"]["settings"].update(seed=-1),
    lambda d: d["session"]["settings"]["learn"].update(alpha=5),
    lambda d: d["session"]["settings"]["learn"].update(nonsense=1),
    lambda d: d["session"].update(robot="hover"),
    lambda d: d.update(records=[{"kind": "transition", "s": "zz", "a": "b", "commanded": 0}]),
    lambda d: d.update(records=[{"kind": "zone", "name": "nowhere", "active": True}]),
    lambda d: d.update(records=[{"kind": "zone", "name": "hazard", "active": True}]
                       * (MAX_REPLAY_ZONE_TOGGLES + 1)),
    lambda d: d.update(records=[5]),
])
def test_a_malformed_replay_document_is_422(client, edit) -> None:
    doc = client.get(f"/api/sessions/{SID}/export").json()
    edit(doc)
    answer = _post(client, "/api/sessions/replay", json.dumps(doc))
    assert answer.status_code == 422, answer.text
    _strict(answer)


def test_a_seed_that_overflows_is_422(client) -> None:
    doc = client.get(f"/api/sessions/{SID}/export").json()
    text = json.dumps(doc).replace('"seed": 0', '"seed": 1e400')
    assert '"seed": 1e400' in text
    assert _post(client, "/api/sessions/replay", text).status_code == 422


def test_a_replay_with_tables_of_another_shape_does_not_match(client) -> None:
    doc = client.get(f"/api/sessions/{SID}/export").json()
    for agent in doc["snapshot"]["agents"].values():
        agent["q"] = [[0.0]]
    answer = _post(client, "/api/sessions/replay", json.dumps(doc))
    assert answer.status_code == 200 and _strict(answer)["matches"] is False


@pytest.mark.parametrize("message, field", [
    ({"type": "joystick", "dx": "1", "dy": 0}, "dx"),
    ({"type": "zone", "name": "hazard", "active": "yes"}, "active"),
    ({"type": "zone", "name": "hazard", "active": 1}, "active"),
    ({"type": "train", "episodes": "5"}, "episodes"),
    ({"type": "train", "episodes": 5.5}, "episodes"),
    ({"type": "speed", "speed": "2"}, "speed"),
    ({"type": "reset", "learning": "true"}, "learning"),
    ({"type": "pause", "paused": 0}, "paused"),
])
def test_websocket_fields_are_strict(client, message: dict, field: str) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_text(json.dumps(message))
        for _ in range(500):
            got = ws.receive_json()
            if got["type"] == "error":
                break
        assert got["error"] == "invalid-message" and field in got["detail"]


def test_strict_websocket_fields_still_take_what_the_page_sends(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        for message in ({"type": "joystick", "dx": 1, "dy": -0.5},
                        {"type": "autonomy", "level": "supervised"},
                        {"type": "pause", "paused": True}, {"type": "speed", "speed": 2}):
            ws.send_text(json.dumps(message))
        for _ in range(500):
            frame = ws.receive_json()
            assert frame["type"] != "error", frame
            if frame["type"] == "frame" and frame["paused"] and frame["speed"] == 2:
                break
        assert frame["autonomy"] == "supervised"
