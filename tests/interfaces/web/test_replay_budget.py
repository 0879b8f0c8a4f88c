"""A replay's work is bounded: a document that asks for more than one request may do is
refused at once, saying which field and what limit; a replay that uses up its CPU time
stops there; one replay runs at a time, and its body is parsed off the event loop."""

from __future__ import annotations

import asyncio
import json
import threading

import pytest
from fastapi.testclient import TestClient

import varauto.interfaces.web.bodies as bodies
import varauto.interfaces.web.messages as m
import varauto.interfaces.web.server as server
from varauto.commands import persistence, views
from varauto.interfaces.web.hub import new_session
from varauto.interfaces.web.retention import KEEP_BYTES
from varauto.interfaces.web.server import create_app

SID = "room-wheeled"


def post(client, doc) -> object:
    text = doc if isinstance(doc, str) else json.dumps(doc)
    return client.post("/api/sessions/replay", content=text,
                       headers={"content-type": "application/json"})


def trained(client, episodes: int) -> dict:
    """The export of the session after a training job of ``episodes``."""
    with client.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": episodes})
        while not ((msg := ws.receive_json())["type"] == "progress" and msg["finished"]):
            pass
    return client.get(f"/api/sessions/{SID}/export").json()


def test_a_replay_with_more_zone_toggles_than_it_applies_is_refused_at_once(
        make_config, monkeypatch) -> None:
    from varauto.supervisor import deds

    builds = []
    rebuild = deds.Supervisor._rebuild
    monkeypatch.setattr(deds.Supervisor, "_rebuild",
                        lambda self, *a, **k: (builds.append(1), rebuild(self, *a, **k)))
    with TestClient(create_app(make_config())) as c:
        doc = c.get(f"/api/sessions/{SID}/export").json()
        doc["records"] = [{"kind": "zone", "name": "hazard", "active": i % 2 == 0}
                          for i in range(m.MAX_REPLAY_ZONE_TOGGLES + 1)]
        before = len(builds)
        answer = post(c, doc)
        assert len(builds) == before  # refused before any work: no supervisor was built
        assert answer.status_code == 422
        assert answer.json()["detail"] == (
            f"field 'records': {m.MAX_REPLAY_ZONE_TOGGLES + 1} zone toggles; a replay applies "
            f"at most {m.MAX_REPLAY_ZONE_TOGGLES} (each rebuilds the supervisor's fields, "
            "seconds on a big map)")
        doc["records"].pop()  # as many as it applies: replayed
        assert post(c, doc).status_code == 200


def test_a_replay_with_more_transitions_than_it_learns_is_refused_at_once(
        make_config, monkeypatch) -> None:
    monkeypatch.setattr(m, "MAX_REPLAY_TRANSITIONS", 1_000)
    with TestClient(create_app(make_config())) as c:
        doc = trained(c, 600)  # at least 2 transitions an episode on the room
        answer = post(c, doc)
        assert answer.status_code == 422
        detail = answer.json()["detail"]
        assert detail.startswith("field 'records': ") and "transitions to learn again" in detail
        assert detail.endswith("a replay learns at most 1,000")


def test_the_default_retention_keeps_fewer_transitions_than_a_replay_learns() -> None:
    assert KEEP_BYTES // 3 <= m.MAX_REPLAY_TRANSITIONS  # a transition takes 3 bytes or more


def test_a_replay_that_uses_up_its_cpu_time_stops_with_where_and_why(make_config) -> None:
    with TestClient(create_app(make_config(max_replay_cpu_s=0.3))) as c:
        doc = trained(c, 100_000)  # about 1.5 s of CPU to replay
        answer = post(c, doc)
        assert answer.status_code == 422, answer.text
        detail = answer.json()["detail"]
        assert detail.endswith("the replay used up its 0.3 s of CPU time "
                               "(ServerConfig.max_replay_cpu_s) and stopped here")
        at = int(detail.removeprefix("journal record ").split()[0])
        # where it stopped depends on this machine's speed; that it stopped does not
        assert doc["records"][at]["kind"] == "train" and at < len(doc["records"]) - 1
        small = c.get(f"/api/sessions/{SID}/export").json()
        small["records"] = small["records"][:1]
        assert post(c, small).status_code == 200  # the next replay runs


def test_a_second_replay_while_one_runs_is_429_before_its_body_is_read(
        make_config, monkeypatch) -> None:
    started, finish = threading.Event(), threading.Event()
    replay = server._replay

    def slow(*args):
        started.set()
        finish.wait(10)
        return replay(*args)

    monkeypatch.setattr(server, "_replay", slow)
    with TestClient(create_app(make_config())) as c:
        doc = c.get(f"/api/sessions/{SID}/export").json()
        first: dict = {}
        runner = threading.Thread(target=lambda: first.update(answer=post(c, doc)))
        runner.start()
        assert started.wait(10)
        second = post(c, "not JSON: a body that is read is a 422")
        finish.set()
        runner.join(10)
        assert second.status_code == 429
        assert second.json() == {"detail": "another replay is running; try again when it ends"}
        assert first["answer"].status_code == 200


def test_a_replay_body_is_parsed_off_the_event_loop(make_config, monkeypatch) -> None:
    on_loop: list[bool] = []
    loads = bodies.strict_loads

    def watched(data):
        try:
            asyncio.get_running_loop()
            on_loop.append(True)
        except RuntimeError:
            on_loop.append(False)
        return loads(data)

    monkeypatch.setattr(bodies, "strict_loads", watched)
    with TestClient(create_app(make_config())) as c:
        doc = trained(c, 20_000)  # a body well over 64 KiB
        assert len(json.dumps(doc)) > bodies.BODY_LIMIT
        assert post(c, doc).json()["matches"] is True
        c.post("/api/task", json={"goal": "c"})  # a small body: parsed where it is
    assert on_loop == [False, True]


def test_a_zone_toggled_back_reuses_the_supervisor_it_left(room_map) -> None:
    s = new_session(str(room_map), "wheeled", {})
    for i in range(6):
        s.set_zone("hazard", i % 2 == 0)
        s.train(20)
    journal = s.take_journal()
    fresh = new_session(str(room_map), "wheeled", {})
    built = []
    with_zone = type(fresh.world.supervisor).with_zone

    def counted(sup, name, active):
        built.append((name, active))
        return with_zone(sup, name, active)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(type(fresh.world.supervisor), "with_zone", counted)
        assert persistence.replay(fresh, journal)["zone"] == 6
    assert built == [("hazard", True)]  # on, then the map without it is the one it left
    assert views.learning_state(fresh) == views.learning_state(s)
