"""Sessions persisted in SQLite (stdlib ``sqlite3``): stop the server, start it, resume.

Four tables, one row per thing a user relies on:

* ``sessions``: id, map, robot and settings (learning settings, seed, session settings);
* ``records``: the session's journal in order: commands, transitions, episodes, zone
  toggles, task changes, resets (:meth:`RobotSession.replay` re-applies them);
* ``events``: the event log people read, with the supervisor's overrides and reasons;
* ``snapshots``: the whole session (Q, bias, counts per goal in the agent-file format,
  position, zones, speed); the newest is what a restart resumes from.

One connection, used from any thread under a lock; writes are short transactions.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

EXPORT_FORMAT = "varauto-session-export"
EXPORT_VERSION = 1
KEEP_SNAPSHOTS = 20
"""Snapshots kept per session (older ones are pruned)."""
RESUME_EVENTS = 200
"""Events loaded back into a resumed session's log."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY, map TEXT NOT NULL, robot TEXT NOT NULL,
    settings TEXT NOT NULL, created REAL NOT NULL, updated REAL NOT NULL);
CREATE TABLE IF NOT EXISTS records (
    session TEXT NOT NULL, seq INTEGER NOT NULL, kind TEXT NOT NULL, data TEXT NOT NULL,
    PRIMARY KEY (session, seq));
CREATE TABLE IF NOT EXISTS events (
    session TEXT NOT NULL, seq INTEGER NOT NULL, kind TEXT NOT NULL, data TEXT NOT NULL,
    PRIMARY KEY (session, seq));
CREATE TABLE IF NOT EXISTS snapshots (
    id INTEGER PRIMARY KEY AUTOINCREMENT, session TEXT NOT NULL, created REAL NOT NULL,
    records INTEGER NOT NULL, data TEXT NOT NULL);
CREATE INDEX IF NOT EXISTS snapshots_by_session ON snapshots (session, id);
"""


class Store:
    """The SQLite file of the web app's sessions."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(_SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # ------------------------------------------------------------------ writes
    def create(self, sid: str, map_name: str, robot: str, settings: Mapping[str, Any]) -> None:
        """Register a new session (nothing happens if ``sid`` exists)."""
        now = time.time()
        with self._lock:
            self._db.execute(
                "INSERT OR IGNORE INTO sessions VALUES (?, ?, ?, ?, ?, ?)",
                (sid, map_name, robot, json.dumps(dict(settings)), now, now),
            )

    def save(
        self,
        sid: str,
        records: Iterable[Mapping[str, Any]],
        events: Iterable[Mapping[str, Any]],
        snapshot: Mapping[str, Any] | None,
    ) -> None:
        """Append journal records and events, and store a snapshot, in one transaction."""
        with self._lock, self._db:
            self._db.execute("BEGIN")
            (count,) = self._db.execute(
                "SELECT COUNT(*) FROM records WHERE session = ?", (sid,)
            ).fetchone()
            rows = [(sid, count + i + 1, r["kind"], json.dumps(dict(r)))
                    for i, r in enumerate(records)]
            self._db.executemany("INSERT INTO records VALUES (?, ?, ?, ?)", rows)
            self._db.executemany(
                "INSERT OR REPLACE INTO events VALUES (?, ?, ?, ?)",
                [(sid, int(e["seq"]), e["kind"], json.dumps(dict(e))) for e in events],
            )
            if snapshot is not None:
                self._db.execute(
                    "INSERT INTO snapshots (session, created, records, data) VALUES (?, ?, ?, ?)",
                    (sid, time.time(), count + len(rows), json.dumps(dict(snapshot))),
                )
                self._db.execute(
                    "DELETE FROM snapshots WHERE session = ? AND id NOT IN (SELECT id FROM "
                    "snapshots WHERE session = ? ORDER BY id DESC LIMIT ?)",
                    (sid, sid, KEEP_SNAPSHOTS),
                )
            self._db.execute("UPDATE sessions SET updated = ? WHERE id = ?", (time.time(), sid))

    def archive(self, sid: str) -> str:
        """Move session ``sid`` (all its rows) to a new id ``sid@<time>``; returns that id.

        Used when a stored session no longer fits its map (the file changed), so that a
        fresh session can start under ``sid`` and nothing stored is lost.
        """
        new = f"{sid}@{time.strftime('%Y%m%dT%H%M%S')}"
        with self._lock, self._db:
            self._db.execute("BEGIN")
            self._db.execute("UPDATE sessions SET id = ? WHERE id = ?", (new, sid))
            for table in ("records", "events", "snapshots"):
                self._db.execute(f"UPDATE {table} SET session = ? WHERE session = ?", (new, sid))
        return new

    # ------------------------------------------------------------------- reads
    def session(self, sid: str) -> dict[str, Any] | None:
        """``{id, map, robot, settings, created, updated}``, or ``None``."""
        with self._lock:
            row = self._db.execute(
                "SELECT id, map, robot, settings, created, updated FROM sessions WHERE id = ?",
                (sid,),
            ).fetchone()
        if row is None:
            return None
        return {"id": row[0], "map": row[1], "robot": row[2], "settings": json.loads(row[3]),
                "created": row[4], "updated": row[5]}

    def sessions(self) -> list[dict[str, Any]]:
        """Every stored session, newest first, with its record count."""
        with self._lock:
            rows = self._db.execute(
                "SELECT s.id, s.map, s.robot, s.created, s.updated, "
                "(SELECT COUNT(*) FROM records r WHERE r.session = s.id) "
                "FROM sessions s ORDER BY s.updated DESC"
            ).fetchall()
        return [{"id": r[0], "map": r[1], "robot": r[2], "created": r[3], "updated": r[4],
                 "records": r[5]} for r in rows]

    def latest_snapshot(self, sid: str) -> dict[str, Any] | None:
        with self._lock:
            row = self._db.execute(
                "SELECT data FROM snapshots WHERE session = ? ORDER BY id DESC LIMIT 1", (sid,)
            ).fetchone()
        return None if row is None else json.loads(row[0])

    def records(self, sid: str) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute(
                "SELECT data FROM records WHERE session = ? ORDER BY seq", (sid,)
            ).fetchall()
        return [json.loads(r[0]) for r in rows]

    def events(self, sid: str, last: int | None = None) -> list[dict[str, Any]]:
        """The session's events in order (only the ``last`` ones if given)."""
        with self._lock:
            if last is None:
                rows = self._db.execute(
                    "SELECT data FROM events WHERE session = ? ORDER BY seq", (sid,)
                ).fetchall()
            else:
                rows = self._db.execute(
                    "SELECT data FROM (SELECT seq, data FROM events WHERE session = ? "
                    "ORDER BY seq DESC LIMIT ?) ORDER BY seq",
                    (sid, last),
                ).fetchall()
        return [json.loads(r[0]) for r in rows]

    def export(self, sid: str) -> dict[str, Any] | None:
        """The whole session as one JSON-able document (``None`` if unknown)."""
        info = self.session(sid)
        if info is None:
            return None
        return {
            "format": EXPORT_FORMAT,
            "version": EXPORT_VERSION,
            "session": info,
            "records": self.records(sid),
            "events": self.events(sid),
            "snapshot": self.latest_snapshot(sid),
        }
