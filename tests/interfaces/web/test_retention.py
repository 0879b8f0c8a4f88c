"""A session's stored size has a cap whatever the use (retention.py), and every export of a
default server fits the replay limit and replays to a match; a save with nothing new
writes nothing."""

from __future__ import annotations

import json
import sqlite3
from dataclasses import asdict
from pathlib import Path

from fastapi.testclient import TestClient

from varauto.commands import persistence, views
from varauto.commands.curve import MAX_VALUES
from varauto.commands.session import RobotSession
from varauto.interfaces.web.config import ServerConfig
from varauto.interfaces.web.hub import new_session
from varauto.interfaces.web.live import LiveSession
from varauto.interfaces.web.messages import MAX_REPLAY_ZONE_TOGGLES
from varauto.interfaces.web.retention import (
    KEEP_EVENT_BYTES,
    KEEP_ZONE_TOGGLES,
    Retention,
)
from varauto.interfaces.web.server import create_app
from varauto.interfaces.web.store import Store
from varauto.learning.patterns import PATTERNS, PatternLearner

SID = "room-wheeled"


def stored(db: Path, sid: str = SID) -> dict[str, int]:
    """Bytes of JSON each table holds for ``sid``."""
    con = sqlite3.connect(db)
    try:
        return {table: con.execute(f"SELECT COALESCE(SUM(LENGTH(data)), 0) FROM {table} "
                                   "WHERE session = ?", (sid,)).fetchone()[0]
                for table in ("records", "events", "snapshots", "bases")}
    finally:
        con.close()


def save(store: Store, s: RobotSession, saved: list[int]) -> int:
    """Write what ``s`` did since the last save, as the live session does; the snapshot's
    size. ``saved`` holds the last event number written."""
    events = [asdict(e) for e in s.events if e.seq > saved[0]]
    saved[0] = s.event_seq
    snap = persistence.snapshot(s)
    store.save(SID, s.take_journal(), events, snap)
    return len(json.dumps(snap))


def replays_to(store: Store, s: RobotSession, room_map: Path) -> None:
    """The stored session, replayed from its base, learned what ``s`` learned."""
    doc = store.export(SID)
    fresh = new_session(str(room_map), "wheeled", {})
    if doc["base"] is not None:
        persistence.restore(fresh, doc["base"]["snapshot"])
    persistence.replay(fresh, doc["records"])
    assert views.learning_state(fresh) == views.learning_state(s)


def test_a_sessions_stored_size_stays_under_its_cap_however_long_it_trains(
        room_map, tmp_path) -> None:
    keep = 48 * 1024  # the default is 4 MiB: the same rule, sooner
    store = Store(tmp_path / "s.sqlite", keep_bytes=keep)
    store.create(SID, "room", "wheeled", {})
    s, saved, biggest = new_session(str(room_map), "wheeled", {}), [0], 0
    for i in range(40):  # about 20 KB of journal a save: 800 KB in all
        s.train(2_000)
        s.note("control", f"{i} " + "x" * 9_000)  # hostile lengths: 1 MiB of events soon
        biggest = max(biggest, save(store, s, saved))
        sizes = stored(store.path)
        assert sizes["records"] <= keep and sizes["events"] <= KEEP_EVENT_BYTES
        assert sum(sizes.values()) <= Retention(journal_bytes=keep).cap(biggest)
    assert store.base(SID) is not None
    replays_to(store, s, room_map)
    store.close()


def test_zone_toggles_past_what_a_replay_applies_are_folded_into_the_base(
        room_map, tmp_path) -> None:
    store = Store(tmp_path / "s.sqlite")
    store.create(SID, "room", "wheeled", {})
    s, saved = new_session(str(room_map), "wheeled", {}), [0]
    for i in range(3 * KEEP_ZONE_TOGGLES):
        s.set_zone("hazard", i % 2 == 0)
        s.train(5)
        save(store, s, saved)
    zones = [r for r in store.records(SID) if r["kind"] == "zone"]
    assert 0 < len(zones) <= KEEP_ZONE_TOGGLES == MAX_REPLAY_ZONE_TOGGLES
    replays_to(store, s, room_map)
    store.close()


def test_a_heavily_trained_sessions_export_fits_the_replay_limit_and_replays(
        make_config) -> None:
    keep = 64 * 1024  # scaled down from the defaults: 3.6 MB of training, a 64 KiB journal
    limit = Retention(journal_bytes=keep).export_cap(256 * 1024)
    config = make_config(keep_bytes=keep, max_replay_bytes=limit)
    with TestClient(create_app(config)) as c:
        with c.websocket_connect("/ws") as ws:
            ws.receive_json()
            for _ in range(3):
                ws.send_json({"type": "train", "episodes": 100_000})
                while not (m := ws.receive_json())["type"] == "progress" or not m["finished"]:
                    pass
        text = c.get(f"/api/sessions/{SID}/export").text
        assert len(text) <= limit
        doc = json.loads(text)
        assert doc["base"] is not None
        assert doc["snapshot"]["agents"]["c"]["episodes"] >= 300_000
        answer = c.post("/api/sessions/replay", content=text,
                        headers={"content-type": "application/json"})
        assert answer.status_code == 200, answer.text
        assert answer.json()["matches"] is True


def fullest_snapshot(map_name: str) -> int:
    """Bytes of the largest snapshot a session of ``map_name`` can have: every goal
    learned, the curve full, every command log full, a pattern value for every pair."""
    s = new_session(map_name, "wheeled", {})
    for goal in s.names:
        if s.world.supervisor.check_subgoal(s.start, goal).accepted:
            s.switch_task(goal)
    for lrn in s.learners.values():
        lrn.episodes = 10**12
        lrn.command_log.extend([(10**12, 0, 1)] * persistence.SNAPSHOT_COMMANDS)
    s.episode_durations.extend(1 / 3 + k for k in range(2 * MAX_VALUES))
    s.patterns = PatternLearner()
    for a in s.names:
        for b in s.names:
            for p in PATTERNS:
                s.patterns.update((a, b), p, -1 / 3)
    return len(json.dumps(persistence.snapshot(s)))


def test_every_export_of_a_default_server_fits_its_replay_limit() -> None:
    """On ``building``, the built-in map with the most via points (19): the export of its
    fullest session is within what a replay takes."""
    config = ServerConfig()
    biggest = fullest_snapshot("building")
    assert Retention().export_cap(biggest) <= config.max_replay_bytes


def test_a_save_with_nothing_new_writes_nothing(make_config, room_map) -> None:
    store = Store(":memory:")
    store.create(SID, "room", "wheeled", {})
    s = new_session(str(room_map), "wheeled", {})
    live = LiveSession(SID, "room", "wheeled", s, store, make_config())
    s.pause(True)
    s.train(3)
    live.save()
    for _ in range(3):
        live.save()  # paused, nobody commands: the same snapshot
    assert len(store.snapshots(SID)) == 1
    s.train(1)
    live.save()
    assert len(store.snapshots(SID)) == 2
    store.close()


def test_a_snapshot_keeps_the_last_commands_of_each_learner(room_map) -> None:
    s = new_session(str(room_map), "wheeled", {})
    s.learner.command_log.extend((e, 0, 1) for e in range(10_000))
    log = persistence.snapshot(s)["agents"]["c"]["command_log"]
    assert len(log) == persistence.SNAPSHOT_COMMANDS
    assert log[-1]["episode"] == 9_999 and len(s.learner.command_log) == 10_000
