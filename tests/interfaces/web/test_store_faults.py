"""One bad database row never stops the server: it is quarantined, logged, and the rest is
served. The journal is bounded (retention folds old records into a base snapshot) and the
export is streamed; a compacted export still replays to a match. A file that is damaged,
not SQLite or another program's is refused at open, one line, and left as it was."""

from __future__ import annotations

import socket
import sqlite3
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.interfaces.web.server import create_app
from varauto.interfaces.web.store import Store

SID = "room-wheeled"


def until(ws, pred, limit: int = 3000) -> dict:
    for _ in range(limit):
        msg = ws.receive_json()
        if pred(msg):
            return msg
    raise AssertionError("no such message arrived")


def learn(config, episodes: int = 30, seconds: float = 1.2) -> None:
    """Run the server: train, let it save a few snapshots, stop it."""
    with TestClient(create_app(config)) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": episodes})
        until(ws, lambda m: m["type"] == "progress" and m["finished"])
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            ws.receive_json()


def sql(db: Path, query: str, *args) -> list[tuple]:
    con = sqlite3.connect(db)
    try:
        with con:
            return con.execute(query, args).fetchall()
    finally:
        con.close()


def replay_matches(client) -> dict:
    doc = client.get(f"/api/sessions/{SID}/export").json()
    answer = client.post("/api/sessions/replay", json=doc)
    assert answer.status_code == 200, answer.text
    assert answer.json()["matches"] is True, answer.json()
    return doc


@pytest.mark.parametrize("bad", ["{truncated", "[1, 2]", '{"format": "varauto-session", '
                                 '"version": 1, "agents": 5, "goal": "c"}', b"\x00\xff"])
def test_a_bad_newest_snapshot_is_quarantined_and_an_older_one_resumes(
        make_config, bad, caplog) -> None:
    config = make_config()
    learn(config)
    snaps = sql(config.db, "SELECT id, records FROM snapshots WHERE session = ? ORDER BY id",
                SID)
    assert len(snaps) >= 2
    sql(config.db, "UPDATE snapshots SET data = ? WHERE id = ?", bad, snaps[-1][0])
    with TestClient(create_app(config)) as c:
        status = c.get("/api/status").json()
        assert status["episode"] > 0  # an older snapshot's learning, not a fresh start
        replay_matches(c)
    store = Store(config.db)
    put_aside = store.quarantined()
    store.close()
    assert any(q["source"] == "snapshots" and q["key"] == str(snaps[-1][0]) for q in put_aside)
    assert "quarantined" in caplog.text


def test_bad_settings_records_and_events_are_put_aside_and_the_rest_served(
        make_config, caplog) -> None:
    config = make_config()
    learn(config)
    sql(config.db, "UPDATE sessions SET settings = 'not json' WHERE id = ?", SID)
    (first,) = sql(config.db, "SELECT MIN(seq) FROM records WHERE session = ?", SID)[0]
    sql(config.db, "UPDATE records SET data = x'00ff' WHERE session = ? AND seq = ?", SID, first)
    sql(config.db, "UPDATE events SET data = '7' WHERE session = ? AND seq = "
        "(SELECT MIN(seq) FROM events WHERE session = ?)", SID, SID)
    with TestClient(create_app(config)) as c:
        assert c.get("/api/status").status_code == 200
        doc = c.get(f"/api/sessions/{SID}/export").json()
        assert doc["records"] and doc["events"]
    store = Store(config.db)
    sources = {q["source"] for q in store.quarantined()}
    store.close()
    assert {"sessions", "records", "events"} <= sources
    assert caplog.text.count("quarantined") >= 3


def test_the_journal_is_compacted_into_a_base_snapshot_and_still_replays(make_config) -> None:
    config = make_config(keep_records=5)  # a training job is a few records (one a slice)
    learn(config, episodes=60)
    with TestClient(create_app(config)) as c:
        with c.websocket_connect("/ws") as ws:
            ws.receive_json()
            ws.send_json({"type": "train", "episodes": 20})
            until(ws, lambda m: m["type"] == "progress" and m["finished"])
        doc = replay_matches(c)
        assert doc["base"] is not None and doc["base"]["records"] > 0
        assert 0 < len(doc["records"]) <= 5  # the kept tail
    (kept,) = sql(config.db, "SELECT COUNT(*) FROM records WHERE session = ?", SID)[0]
    (top,) = sql(config.db, "SELECT MAX(seq) FROM records WHERE session = ?", SID)[0]
    assert kept < top and kept <= 5
    seqs = [s for (s,) in sql(config.db, "SELECT seq FROM records WHERE session = ? "
                              "ORDER BY seq", SID)]
    assert seqs == list(range(top - len(seqs) + 1, top + 1))  # no gaps, no reuse


def test_an_export_is_streamed_in_batches(make_config, monkeypatch) -> None:
    import varauto.interfaces.web.store as store_module

    monkeypatch.setattr(store_module, "BATCH", 2)
    config = make_config(keep_records=None)
    learn(config, episodes=15, seconds=0.5)
    store = Store(config.db, keep_records=None)
    try:
        chunks = list(store.export_chunks(SID))
        whole = store.export(SID)
    finally:
        store.close()
    (stored,) = sql(config.db, "SELECT COUNT(*) FROM records WHERE session = ?", SID)[0]
    assert whole["base"] is None and len(whole["records"]) == stored > 2
    pieces = -(-len(whole["records"]) // 2) + -(-len(whole["events"]) // 2)  # ceil
    assert len(chunks) == pieces + 3  # the head, the two lists 2 rows a piece, the tail


def a_sessions_file(path: Path) -> Path:
    """A sessions file of ``loop-wheeled`` with enough journal to fill several pages."""
    store = Store(path)
    store.create("loop-wheeled", "loop", "wheeled", {})
    store.save("loop-wheeled", [{"kind": "reset", "i": i} for i in range(300)], [], {"x": 1})
    store.close()
    return path


def garbage_pages(path: Path) -> None:
    data = bytearray(a_sessions_file(path).read_bytes())
    data[4096:3 * 4096] = bytes(range(256)) * 32  # pages 2 and 3 of 4096 bytes
    path.write_bytes(bytes(data))


def foreign(*statements: str) -> Callable[[Path], None]:
    def make(path: Path) -> None:
        con = sqlite3.connect(path)
        with con:
            for statement in statements:
                con.execute(statement)
        con.close()
    return make


DAMAGES = {
    "garbage pages": (garbage_pages, "damaged"),
    "another program's tables": (
        foreign("CREATE TABLE moz_places (id INTEGER PRIMARY KEY, url TEXT)",
                "INSERT INTO moz_places (url) VALUES ('https://example.org')"),
        "another program's database (tables moz_places), not varauto's sessions"),
    "a sessions table of another shape": (
        foreign("CREATE TABLE sessions (name TEXT, value BLOB)"),
        "table sessions has the columns name, value, not varauto's id, map, robot, settings, "
        "created, updated"),
    "not SQLite": (lambda path: path.write_text("hello, a text file\n" * 200),
                   "not an SQLite database"),
}


def serve_args(db: Path) -> list[str]:
    with socket.socket() as s:  # a free port: a refusal must be the database's
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return ["serve", "loop", "--port", str(port), "--db", str(db)]


COMMANDS = {
    "serve": serve_args,
    "export minari": lambda db: ["export", "minari", "loop-wheeled", "--db", str(db),
                                 "--out", str(db.parent)],
}


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("command", COMMANDS)
def test_a_damaged_or_foreign_database_exits_2_naming_it_and_is_left_alone(
        command: str, damage: str, tmp_path: Path, monkeypatch) -> None:
    import uvicorn

    def served(*args, **kwargs):
        raise AssertionError("the server started on a database it cannot use")

    monkeypatch.setattr(uvicorn.Server, "run", served)
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
    db = tmp_path / "sessions.sqlite"
    make, why = DAMAGES[damage]
    make(db)
    before = db.read_bytes()
    result = CliRunner().invoke(app, COMMANDS[command](db))
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2, (result.output, result.exception)
    assert len(lines) == 1 and "Traceback" not in result.output, result.output
    assert lines[0].startswith(f"error: {db}: --db: {why}"), lines[0]
    assert db.read_bytes() == before  # another program's file is not written into
