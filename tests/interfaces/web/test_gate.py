"""Who may drive the robot: a foreign Host or Origin gets 403, a missing token 401 / 4401.

Through TestClient (``Host: testserver`` is allowed by the tests' config) and against a real
uvicorn on 127.0.0.1, where a WebSocket refusal is an HTTP status on the wire."""

from __future__ import annotations

import asyncio

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from varauto.interfaces.web.background import BackgroundServer, free_port
from varauto.interfaces.web.gate import host_name
from varauto.interfaces.web.server import create_app

ROUTES = [("GET", "/"), ("GET", "/api/status"), ("POST", "/api/task"),
          ("POST", "/api/command"), ("GET", "/api/sessions"), ("POST", "/api/sessions/replay")]


@pytest.fixture
def client(make_config):
    with TestClient(create_app(make_config())) as c:
        yield c


def test_host_names_are_parsed_with_ports_and_brackets() -> None:
    assert host_name("127.0.0.1:8000") == "127.0.0.1"
    assert host_name("[::1]:8000") == "::1" and host_name("[::1]") == "::1"
    assert host_name("LocalHost") == "localhost" and host_name("evil.example:80") == "evil.example"


@pytest.mark.parametrize("method, path", ROUTES)
def test_a_foreign_host_is_refused_on_every_route(client, method: str, path: str) -> None:
    answer = client.request(method, path, headers={"host": "evil.example"}, json={})
    assert answer.status_code == 403 and "evil.example" in answer.json()["detail"]


@pytest.mark.parametrize("host", ["127.0.0.1:8000", "localhost:8000", "[::1]:8000", "testserver"])
def test_loopback_hosts_and_the_configured_ones_pass(client, host: str) -> None:
    assert client.get("/api/status", headers={"host": host}).status_code == 200


@pytest.mark.parametrize("origin", ["http://evil.example", "null", "http://testserver:9999",
                                    "https://127.0.0.1", "file://", "http://localhost"])
def test_a_foreign_origin_cannot_command_the_robot(client, origin: str) -> None:
    answer = client.post("/api/task", json={"goal": "b"}, headers={"origin": origin})
    assert answer.status_code == 403 and "Origin" in answer.json()["detail"]
    with pytest.raises(WebSocketDisconnect) as closed, \
            client.websocket_connect("/ws", headers={"origin": origin}) as ws:
        ws.receive_json()
    assert closed.value.code == 1008


def test_the_servers_own_page_and_programs_without_origin_pass(client) -> None:
    own = client.post("/api/task", json={"goal": "b"}, headers={"origin": "http://testserver"})
    assert own.status_code == 202
    assert client.post("/api/task", json={"goal": "c"}).status_code == 202
    with client.websocket_connect("/ws", headers={"origin": "http://testserver"}) as ws:
        assert ws.receive_json()["type"] == "hello"


def test_token_mode_checks_the_origin_too(make_config) -> None:
    app = create_app(make_config(host="0.0.0.0", token="s3cret"))
    with TestClient(app) as c:
        given = {"x-varauto-token": "s3cret"}
        assert c.get("/api/status", headers={**given, "host": "any.name"}).status_code == 200
        foreign = c.get("/api/status", headers={**given, "origin": "http://evil.example"})
        assert foreign.status_code == 403
        with pytest.raises(WebSocketDisconnect) as closed, c.websocket_connect(
                "/ws?token=s3cret", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_json()
        assert closed.value.code == 1008


def test_a_named_host_allows_only_itself_and_loopback(make_config) -> None:
    app = create_app(make_config(host="10.1.2.3", token="t", allowed_hosts=("robot.lan",)))
    with TestClient(app) as c:
        given = {"x-varauto-token": "t"}
        for host, status in (("10.1.2.3:8000", 200), ("robot.lan", 200), ("other.lan", 403)):
            assert c.get("/api/status", headers={**given, "host": host}).status_code == status


def _ws(url: str, **kwargs):
    import websockets

    async def go():
        async with websockets.connect(url, **kwargs) as ws:
            return await ws.recv()

    return asyncio.run(go())


def test_on_the_wire_a_foreign_origin_gets_403_and_no_token_closes_with_4401(
        make_config) -> None:
    import websockets

    with BackgroundServer(make_config(port=free_port())) as server:
        ws_url = server.url.replace("http", "ws") + "ws"
        with pytest.raises(websockets.InvalidStatus) as refused:
            _ws(ws_url, origin="http://evil.example")
        assert refused.value.response.status_code == 403
        assert '"hello"' in _ws(ws_url, origin=server.url.rstrip("/"))
    with BackgroundServer(make_config(port=free_port(), token="s3cret")) as server:
        ws_url = server.url.replace("http", "ws") + "ws"
        with pytest.raises(websockets.ConnectionClosed) as closed:
            _ws(ws_url)
        assert closed.value.rcvd.code == 4401
        assert '"hello"' in _ws(ws_url + "?token=s3cret")


def test_every_response_forbids_framing_refusals_included(make_config) -> None:
    with TestClient(create_app(make_config())) as client:
        for response in (client.get("/"), client.get("/api/status"),
                         client.get("/", headers={"host": "evil.example"})):
            assert response.headers["x-frame-options"] == "DENY"
            assert response.headers["content-security-policy"] == "frame-ancestors 'none'"
