"""The web app through FastAPI's TestClient: WebSocket protocol, REST API, token, SQLite."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from varauto.interfaces.web.config import ServerConfig
from varauto.interfaces.web.server import STATIC_DIR, create_app, token_for

SID = "room-wheeled"


def until(ws: Any, pred: Callable[[dict[str, Any]], bool], limit: int = 2000) -> dict[str, Any]:
    """The first message (of at most ``limit``) for which ``pred`` holds."""
    for _ in range(limit):
        msg = ws.receive_json()
        if pred(msg):
            return msg
    raise AssertionError("no such message arrived")


def frame(ws: Any, pred: Callable[[dict[str, Any]], bool] = lambda f: True) -> dict[str, Any]:
    return until(ws, lambda m: m["type"] == "frame" and pred(m))


def arrived(via: str) -> Callable[[dict[str, Any]], bool]:
    """A frame whose event log shows an arrival at ``via``."""
    return lambda f: any(e["kind"] == "arrival" and e["executed"] == via for e in f["events"])


def reply(ws: Any, kind: str) -> dict[str, Any]:
    return until(ws, lambda m: m["type"] == kind)


@pytest.fixture
def client(make_config: Callable[..., ServerConfig]) -> Any:
    with TestClient(create_app(make_config())) as c:
        yield c


def test_page_and_assets_come_from_the_package_and_nothing_from_the_internet(client) -> None:
    page = client.get("/")
    assert page.status_code == 200 and "/static/app.js" in page.text
    for name in ("app.js", "mapview.js", "curve.js", "style.css"):
        assert client.get(f"/static/{name}").status_code == 200
    for path in STATIC_DIR.rglob("*"):
        if path.is_file():
            text = path.read_text(encoding="utf-8")
            assert "http://" not in text and "https://" not in text, path.name
    assert client.get("/docs").status_code == 200
    assert "/api/task" in client.get("/openapi.json").json()["paths"]


def test_hello_then_frames_at_the_loop_rate(client) -> None:
    with client.websocket_connect("/ws") as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and hello["session"] == SID
        assert {v["name"] for v in hello["scene"]["via_points"]} == {"a", "b", "c", "nook"}
        first, later = frame(ws), None
        for _ in range(5):
            later = frame(ws)
        assert later["frame"] > first["frame"] and later["t"] > first["t"]


@pytest.mark.parametrize(
    "bad, detail",
    [
        ("not json", "message"),
        ('{"type": "fly"}', "type"),
        ('{"type": "joystick", "dx": 5, "dy": 0}', "dx"),
        ('{"type": "subgoal"}', "via"),
        ('{"type": "speed", "speed": -1}', "speed"),
        ('{"type": "train", "episodes": 0}', "episodes"),
        ('{"type": "zone", "name": "nowhere", "active": true}', "nowhere"),
        ('{"type": "field", "via": "nowhere"}', "nowhere"),
    ],
)
def test_an_invalid_message_gets_an_error_and_the_loop_keeps_running(
    client, bad: str, detail: str
) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        before = frame(ws)
        ws.send_text(bad)
        error = reply(ws, "error")
        assert detail in error["detail"]
        after = frame(ws)
        assert after["t"] > before["t"]
        ws.send_json({"type": "subgoal", "via": "b"})
        assert reply(ws, "verdict")["accepted"]


def test_binary_messages_are_refused(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_bytes(b"\x00\x01")
        assert reply(ws, "error")["error"] == "invalid-message"


def test_a_subgoal_in_an_active_zone_is_refused_with_its_reason(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "zone", "name": "hazard", "active": True})
        scene = reply(ws, "scene")["scene"]
        assert scene["zones"][0]["active"]
        ws.send_json({"type": "subgoal", "via": "nook"})
        verdict = reply(ws, "verdict")
        assert not verdict["accepted"] and verdict["reason"] == "forbidden-zone"
        # each event comes once, in the next frame sent after it was logged: a frame that was
        # waiting when the command came still goes out after the verdict, without it
        f = frame(ws, lambda f: any(e["reason"] == "forbidden-zone" for e in f["events"]))
        assert "nook" not in f["route"] and f["heading_to"] != "nook"


def test_several_tabs_watch_and_command_the_same_session(client) -> None:
    with client.websocket_connect("/ws") as one, client.websocket_connect("/ws") as two:
        one.receive_json()
        two.receive_json()
        one.send_json({"type": "pause", "paused": True})
        here = frame(two, lambda f: f["paused"])["decision_at"]
        there = "b" if here != "b" else "a"
        two.send_json({"type": "subgoal", "via": there})
        assert reply(two, "verdict")["accepted"]
        seen = frame(one, lambda f: f["route"] and f["route"][-1] == there)
        assert seen["paused"]


def test_training_runs_in_the_background_with_progress(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": 300})
        done = until(ws, lambda m: m["type"] == "progress" and m["finished"])
        assert done["done"] == 300
        f = frame(ws)
        curve = f["curve"]  # every episode, in bins of 2
        assert f["episode"] >= 300 and curve["episodes"] >= 300 and curve["stride"] == 2
        assert len(curve["durations"]) == -(-curve["episodes"] // 2)


def test_step_pause_speed_and_reset(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "pause", "paused": True})
        ws.send_json({"type": "speed", "speed": 3})
        paused = frame(ws, lambda f: f["paused"] and f["speed"] == 3)
        ws.send_json({"type": "step"})
        until(ws, lambda m: m["type"] == "progress" and m["finished"])
        stepped = frame(ws)
        assert stepped["at"] not in (None, paused["at"]) and stepped["t"] > paused["t"]
        ws.send_json({"type": "reset"})
        assert frame(ws, lambda f: f["at"] == "a")["t"] == stepped["t"]


def test_a_field_overlay_is_the_scene_field_of_a_controller(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "field", "via": "c"})
        field = reply(ws, "field")
        assert field["via"] == "c" and field["field"]["max"] == pytest.approx(1.0)
        assert len(field["field"]["values"]) == 16 and field["field"]["stride"] == 1


def test_a_rejected_message_names_what_is_unknown_in_plain_words(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "field", "via": "attic"})
        error = reply(ws, "error")
        assert error["error"] == "rejected" and error["detail"].startswith("no via point 'attic'")
    with client.websocket_connect("/ws?session=attic-wheeled") as ws:
        error = reply(ws, "error")
        assert error["error"] == "unknown-session"
        assert error["detail"] == "no session 'attic-wheeled'"
    missing = client.get("/api/status?session=attic-wheeled")
    assert missing.status_code == 404 and missing.json()["detail"] == "no session 'attic-wheeled'"


def test_rest_status_policy_task_and_command(client) -> None:
    status = client.get("/api/status").json()
    assert status["session"] == SID and status["goal"] == "c" and "pose" in status
    policy = client.get("/api/policy").json()
    assert {row["via"] for row in policy["states"]} == {"a", "b", "c", "nook"}
    unknown = client.post("/api/task", json={"goal": "attic"})
    assert unknown.status_code == 404 and unknown.json()["detail"]["reason"] == "unknown-via-point"
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "zone", "name": "hazard", "active": True})
        reply(ws, "scene")
    unsafe = client.post("/api/task", json={"goal": "nook"})
    assert unsafe.status_code == 409 and unsafe.json()["detail"]["reason"] == "forbidden-zone"
    ok = client.post("/api/task", json={"goal": "b"})
    assert ok.status_code == 202 and client.get("/api/status").json()["goal"] == "b"
    assert client.post("/api/task", json={"where": "b"}).status_code == 422
    cmd = client.post("/api/command", json={"type": "subgoal", "via": "nook"})
    assert cmd.status_code == 409

    assert client.get("/api/status", params={"session": "nope"}).status_code == 404


def test_an_accepted_subgoal_says_what_it_costs(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "zone", "name": "hazard", "active": False})
        reply(ws, "scene")
    ok = client.post("/api/command", json={"type": "subgoal", "via": "nook"})
    assert ok.status_code == 200 and ok.json()["accepted"], ok.json()
    cost = ok.json()["cost"]  # what the route costs against the fastest, and the verdict
    assert set(cost) == {"route_s", "fastest_s", "extra_s", "factor", "budget_s", "kept"}
    assert ok.json()["detail"].startswith("this route takes")
    assert ok.json()["detail"].endswith(("it will be kept", "as it learns"))


def test_token_rule() -> None:
    assert token_for("127.0.0.1") is None and token_for("::1") is None
    assert token_for("0.0.0.0") and token_for("192.168.1.5") != token_for("192.168.1.5")


def test_with_a_token_every_request_needs_it(make_config) -> None:
    with TestClient(create_app(make_config(host="0.0.0.0", token="s3cret"))) as c:
        assert c.get("/").status_code == 401
        assert c.get("/api/status").status_code == 401
        assert c.get("/api/status", headers={"X-Varauto-Token": "wrong"}).status_code == 401
        assert c.get("/api/status", headers={"X-Varauto-Token": "s3cret"}).status_code == 200
        assert c.get("/api/status", headers={"Authorization": "Bearer s3cret"}).status_code == 200
        page = c.get("/", params={"token": "s3cret"})
        assert page.status_code == 200 and "varauto_token" in page.headers["set-cookie"]
        assert c.get("/static/app.js").status_code == 200  # the cookie now carries the token
        c.cookies.clear()
        with pytest.raises(WebSocketDisconnect) as closed, c.websocket_connect("/ws") as ws:
            ws.receive_json()
        assert closed.value.code == 4401
        with c.websocket_connect("/ws?token=s3cret") as ws:
            assert ws.receive_json()["type"] == "hello"


def test_a_restarted_server_resumes_the_session(make_config) -> None:
    config = make_config()
    with TestClient(create_app(config)) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": 40})
        until(ws, lambda m: m["type"] == "progress" and m["finished"])
        ws.send_json({"type": "subgoal", "via": "b"})
        reply(ws, "verdict")
        frame(ws, arrived("b"))
        ws.send_json({"type": "pause", "paused": True})
        last_seq = frame(ws, lambda f: f["paused"])["event_seq"]
        before_policy = c.get("/api/policy").json()
        before = c.get("/api/status").json()
    with TestClient(create_app(config)) as c, c.websocket_connect("/ws") as ws:
        hello = ws.receive_json()
        f = frame(ws)
        assert hello["session"] == SID
        assert f["episode"] == before["episode"] >= 40
        assert f["at"] == before["last_via"] and f["paused"]
        assert c.get("/api/policy").json()["states"] == before_policy["states"]
        seqs = [e["seq"] for e in f["events"]]
        assert last_seq in seqs and "session resumed" in f["events"][-1]["text"]
        assert c.get("/api/sessions").json()["sessions"][0]["id"] == SID


def test_export_and_replay_reproduce_the_learning(client) -> None:
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": 30})
        until(ws, lambda m: m["type"] == "progress" and m["finished"])
        ws.send_json({"type": "zone", "name": "hazard", "active": True})
        reply(ws, "scene")
        ws.send_json({"type": "subgoal", "via": "b"})
        reply(ws, "verdict")
        at_b = frame(ws, arrived("b"))
        frame(ws, lambda f: f["episode"] > at_b["episode"])  # on from b to the goal c
    doc = client.get(f"/api/sessions/{SID}/export").json()
    kinds = {r["kind"] for r in doc["records"]}
    assert {"transition", "episode", "zone", "command"} <= kinds
    assert any(e["kind"] == "command" for e in doc["events"])
    result = client.post("/api/sessions/replay", json=json.loads(json.dumps(doc))).json()
    assert result["matches"] is True and result["applied"]["zone"] == 1
    doc["snapshot"]["agents"]["c"]["episodes"] += 1
    assert client.post("/api/sessions/replay", json=doc).json()["matches"] is False
    assert client.post("/api/sessions/replay", json={"format": "x"}).status_code == 422
    assert client.get("/api/sessions/nope/export").status_code == 404


def test_choosing_another_map_switches_the_tab_to_that_session(client) -> None:
    with client.websocket_connect("/ws") as ws:
        assert ws.receive_json()["session"] == SID
        ws.send_json({"type": "choose", "map": "mavhome-lab", "robot": "legged"})
        hello = reply(ws, "hello")
        assert hello["session"] == "mavhome-lab-legged" and hello["robot"] == "legged"
        assert frame(ws, lambda f: f["session"] == "mavhome-lab-legged")["goal"] == "via-005"
        ws.send_json({"type": "choose", "map": "atlantis"})
        assert "unknown map" in reply(ws, "error")["detail"]
    assert "mavhome-lab-legged" in client.get("/api/maps").json()["running"]


def test_a_stored_session_that_no_longer_fits_its_map_is_kept_aside(
    make_config, tmp_path, room_text: str
) -> None:
    path = tmp_path / "room.yaml"
    path.write_text(room_text, encoding="utf-8")
    config = make_config(map=str(path))
    with TestClient(create_app(config)) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": 5})
        until(ws, lambda m: m["type"] == "progress" and m["finished"])
    path.write_text(room_text.replace("  b: {cell", "  bee: {cell"), encoding="utf-8")
    with TestClient(create_app(config)) as c:
        assert c.get("/api/status").json()["episode"] == 0
        ids = [s["id"] for s in c.get("/api/sessions").json()["sessions"]]
        assert SID in ids and any(i.startswith(f"{SID}@") for i in ids)


def test_the_walking_robots_learned_patterns_are_exported_and_replayed(make_config) -> None:
    with TestClient(create_app(make_config(robot="legged"))) as c:
        with c.websocket_connect("/ws") as ws:
            ws.receive_json()
            for _ in range(400):  # hold the stick east: from a to b
                ws.send_json({"type": "joystick", "dx": 1.0, "dy": 0.0})
                f = frame(ws)
                if any(e["kind"] == "pattern" for e in f["events"]):
                    break
            assert any(e["kind"] == "pattern" for e in f["events"])
        doc = c.get("/api/sessions/room-legged/export").json()
        assert doc["snapshot"]["patterns"]["values"]
        result = c.post("/api/sessions/replay", json=doc).json()
        assert result["matches"] is True and result["patterns"]["matches"] is True


def test_a_keepout_mask_zone_is_sent_as_its_cells_and_refuses_like_a_rectangle(
    make_config, mask_room_map
) -> None:
    with TestClient(create_app(make_config(map=str(mask_room_map)))) as c:
        with c.websocket_connect("/ws") as ws:
            zone = ws.receive_json()["scene"]["zones"][0]
            assert zone["name"] == "hazard" and zone["mask"] and zone["cells"] == [1, 17, 5, 22]
            area = sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in zone["rects"]) / 0.25**2
            assert round(area) == 5 * 6 - 3 * 3 and len(zone["outline"]) == 6  # an L: 6 sides
            ws.send_json({"type": "zone", "name": "hazard", "active": True})
            assert reply(ws, "scene")["scene"]["zones"][0]["active"]
            ws.send_json({"type": "subgoal", "via": "nook"})
            verdict = reply(ws, "verdict")
            assert not verdict["accepted"] and verdict["reason"] == "forbidden-zone"
