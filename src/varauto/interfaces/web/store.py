"""Sessions persisted in SQLite (stdlib ``sqlite3``): stop the server, start it, resume.

Four tables, one row per thing a user relies on (and two that keep them sound):

* ``sessions``: id, map, robot and settings (learning settings, seed, session settings);
* ``records``: the session's journal in order: commands, transitions, episodes, zone
  toggles, task changes, resets (:meth:`RobotSession.replay` re-applies them);
* ``events``: the event log people read, with the supervisor's overrides and reasons;
* ``snapshots``: the whole session (Q, bias, counts per goal in the agent-file format,
  position, zones, speed); the newest is what a restart resumes from;
* ``bases``: with retention on (:mod:`~varauto.interfaces.web.retention`: records, bytes
  and zone toggles of the journal, bytes of events), the snapshot the oldest kept journal
  record follows: older records are compacted into it, so a replay starts there;
* ``quarantine``: rows that could not be read (corrupt JSON, not an object), moved out of
  their table and logged, so one bad row never stops the server from serving the rest.

One connection, used from any thread under a lock; writes are short transactions.
The file is opened by :func:`~varauto.interfaces.web.store_file.connect`, which checks it
first (not SQLite, damaged, another program's: :class:`StoreError`, the file left alone).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from varauto.interfaces.web.retention import (
    KEEP_BYTES,
    KEEP_RECORDS,
    KEEP_SNAPSHOTS,
    Retention,
    compact,
    trim_events,
)
from varauto.interfaces.web.store_file import StoreError, connect

__all__ = ["KEEP_BYTES", "KEEP_RECORDS", "Store", "StoreError"]

EXPORT_FORMAT = "varauto-session-export"
EXPORT_VERSION = 1
RESUME_EVENTS = 200
"""Events loaded back into a resumed session's log."""
BATCH = 2_000
"""Rows read at a time while streaming an export."""
log = logging.getLogger(__name__)

def _parse(text: Any) -> dict[str, Any]:
    """A stored JSON object; ``ValueError`` if the row does not hold one."""
    try:
        value = json.loads(text)
    except (TypeError, ValueError, RecursionError) as err:
        raise ValueError(f"not JSON ({type(err).__name__}: {str(err)[:80]})") from None
    if not isinstance(value, dict):
        raise ValueError(f"not a JSON object (a {type(value).__name__})")
    return value


class Store:
    """The SQLite file of the web app's sessions."""

    def __init__(self, path: str | Path, keep_records: int | None = KEEP_RECORDS,
                 keep_bytes: int = KEEP_BYTES) -> None:
        """Open (or create) the sessions file ``path``.

        Args:
            path: The file (``:memory:`` keeps nothing).
            keep_records: Journal records (and events) kept per session; ``None`` keeps
                everything, with no cap on a session's size.
            keep_bytes: Bytes of journal kept per session (with ``keep_records`` set).

        Raises:
            StoreError: ``path`` is not SQLite, is damaged, or holds another program's
                tables; nothing was written into it.
        """
        self.path, self.keep_records = Path(path), keep_records
        self.retention = None if keep_records is None else Retention(keep_records, keep_bytes)
        if str(path) != ":memory:":
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = connect(path)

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
            (count,) = self._db.execute(  # numbering goes on past compacted records
                "SELECT MAX(COALESCE((SELECT MAX(seq) FROM records WHERE session = ?), 0), "
                "COALESCE((SELECT records FROM bases WHERE session = ?), 0))", (sid, sid)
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
            if self.retention is not None:
                compact(self._db, sid, count + len(rows), self.retention)
                trim_events(self._db, sid, self.retention)
            self._db.execute("UPDATE sessions SET updated = ? WHERE id = ?", (time.time(), sid))

    def quarantine(self, source: str, sid: str | None, key: Any, data: Any, reason: str) -> None:
        """Move an unreadable row out of the way (it is kept in ``quarantine``) and log it."""
        log.warning("store %s: %s row of session %s (%s) quarantined: %s", self.path, source,
                    sid, key, reason)
        with self._lock, self._db:
            self._db.execute("BEGIN")
            self._db.execute(
                "INSERT INTO quarantine (source, session, key, data, reason, created) "
                "VALUES (?, ?, ?, ?, ?, ?)", (source, sid, str(key), data, reason, time.time()))
            if source == "sessions":
                self._db.execute("UPDATE sessions SET settings = '{}' WHERE id = ?", (sid,))
            elif source == "snapshots":
                self._db.execute("DELETE FROM snapshots WHERE id = ?", (key,))
            elif source == "bases":
                self._db.execute("DELETE FROM bases WHERE session = ?", (sid,))
            else:
                self._db.execute(f"DELETE FROM {source} WHERE session = ? AND seq = ?",
                                 (sid, key))

    def quarantined(self) -> list[dict[str, Any]]:
        """What was put aside: ``{source, session, key, reason, created}`` per row."""
        with self._lock:
            rows = self._db.execute(
                "SELECT source, session, key, reason, created FROM quarantine ORDER BY id"
            ).fetchall()
        return [dict(zip(("source", "session", "key", "reason", "created"), r, strict=True))
                for r in rows]

    def archive(self, sid: str) -> str:
        """Move session ``sid`` (all its rows) to a new id ``sid@<time>``; returns that id.

        Used when a stored session no longer fits its map (the file changed), so that a
        fresh session can start under ``sid`` and nothing stored is lost.
        """
        new = f"{sid}@{time.strftime('%Y%m%dT%H%M%S')}"
        with self._lock, self._db:
            self._db.execute("BEGIN")
            self._db.execute("UPDATE sessions SET id = ? WHERE id = ?", (new, sid))
            for table in ("records", "events", "snapshots", "bases"):
                self._db.execute(f"UPDATE {table} SET session = ? WHERE session = ?", (new, sid))
        return new

    # ------------------------------------------------------------------- reads
    def session(self, sid: str) -> dict[str, Any] | None:
        """``{id, map, robot, settings, created, updated}``, or ``None``.

        Unreadable settings are quarantined and read as ``{}`` (the server's defaults; a
        snapshot's learners carry their own settings).
        """
        with self._lock:
            row = self._db.execute(
                "SELECT id, map, robot, settings, created, updated FROM sessions WHERE id = ?",
                (sid,),
            ).fetchone()
        if row is None:
            return None
        try:
            settings = _parse(row[3])
        except ValueError as err:
            self.quarantine("sessions", sid, "settings", row[3], str(err))
            settings = {}
        return {"id": row[0], "map": row[1], "robot": row[2], "settings": settings,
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
        """The newest readable snapshot (unreadable ones are quarantined), or ``None``."""
        found = self.latest_snapshot_at(sid)
        return None if found is None else found[1]

    def latest_snapshot_at(self, sid: str) -> tuple[int, dict[str, Any]] | None:
        """The newest readable snapshot and the number of journal records it follows."""
        while True:
            with self._lock:
                row = self._db.execute(
                    "SELECT id, records, data FROM snapshots WHERE session = ? "
                    "ORDER BY id DESC LIMIT 1", (sid,)).fetchone()
            if row is None:
                return None
            try:
                return int(row[1]), _parse(row[2])
            except ValueError as err:
                self.quarantine("snapshots", sid, row[0], row[2], str(err))

    def snapshots(self, sid: str) -> list[tuple[int, int, dict[str, Any]]]:
        """Every readable snapshot of ``sid`` as ``(id, records, data)``, newest first
        (unreadable ones are quarantined)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, records, data FROM snapshots WHERE session = ? ORDER BY id DESC",
                (sid,)).fetchall()
        out = []
        for rid, records, data in rows:
            try:
                out.append((int(rid), int(records), _parse(data)))
            except ValueError as err:
                self.quarantine("snapshots", sid, rid, data, str(err))
        return out

    def roll_back(self, sid: str, snapshot_id: int, records: int, reason: str) -> bool:
        """Resume from snapshot ``snapshot_id``: quarantine any newer snapshots and journal
        records after it (their learning is not in the restored state); ``True`` if any."""
        with self._lock:
            newer = self._db.execute(
                "SELECT id, data FROM snapshots WHERE session = ? AND id > ?",
                (sid, snapshot_id)).fetchall()
            later = self._db.execute(
                "SELECT seq, data FROM records WHERE session = ? AND seq > ?",
                (sid, records)).fetchall()
        for rid, data in newer:
            self.quarantine("snapshots", sid, rid, data, reason)
        for seq, data in later:
            self.quarantine("records", sid, seq, data, "after the snapshot resumed from")
        return bool(newer or later)

    def base(self, sid: str) -> dict[str, Any] | None:
        """``{records, snapshot}``: where the kept journal starts, or ``None`` (from the start)."""
        with self._lock:
            row = self._db.execute(
                "SELECT records, data FROM bases WHERE session = ?", (sid,)).fetchone()
        if row is None:
            return None
        try:
            return {"records": int(row[0]), "snapshot": _parse(row[1])}
        except ValueError as err:
            self.quarantine("bases", sid, row[0], row[1], str(err))
            return None

    def records(self, sid: str, after: int = 0, upto: int | None = None) -> list[dict[str, Any]]:
        """The journal records ``after < seq <= upto`` in order."""
        return list(self.iter_rows("records", sid, after, upto))

    def events(self, sid: str, last: int | None = None) -> list[dict[str, Any]]:
        """The session's events in order (only the ``last`` ones if given)."""
        after = 0
        if last is not None:
            with self._lock:
                (top,) = self._db.execute(
                    "SELECT COALESCE(MAX(seq), 0) FROM events WHERE session = ?", (sid,)
                ).fetchone()
            after = max(0, top - last)
        return list(self.iter_rows("events", sid, after))

    def iter_rows(self, table: str, sid: str, after: int = 0,
                  upto: int | None = None) -> Iterator[dict[str, Any]]:
        """Rows of ``records`` or ``events`` in order, read :data:`BATCH` at a time;
        unreadable ones are quarantined and skipped."""
        if table not in ("records", "events"):
            raise ValueError(f"no table {table!r}")
        last = upto if upto is not None else 2**63 - 1
        while True:
            with self._lock:
                rows = self._db.execute(
                    f"SELECT seq, data FROM {table} WHERE session = ? AND seq > ? AND seq <= ? "
                    "ORDER BY seq LIMIT ?", (sid, after, last, BATCH)).fetchall()
            for seq, data in rows:
                try:
                    yield _parse(data)
                except ValueError as err:
                    self.quarantine(table, sid, seq, data, str(err))
            if len(rows) < BATCH:
                return
            after = rows[-1][0]

    def export_parts(self, sid: str) -> dict[str, Any] | None:
        """The head of an export (``session``, ``base``, ``snapshot``) and the record range
        the snapshot follows (``after``, ``upto``), or ``None`` if ``sid`` is unknown."""
        info = self.session(sid)
        if info is None:
            return None
        found, base = self.latest_snapshot_at(sid), self.base(sid)
        return {"session": info, "base": base,
                "snapshot": None if found is None else found[1],
                "after": 0 if base is None else base["records"],
                "upto": None if found is None else found[0]}

    def export_chunks(self, sid: str) -> Iterator[str] | None:
        """The export of :meth:`export` as JSON text in pieces (memory stays bounded)."""
        parts = self.export_parts(sid)
        if parts is None:
            return None

        def dump(value: Any) -> str:
            return json.dumps(value, allow_nan=False, ensure_ascii=True)

        def listed(rows: Iterator[dict[str, Any]]) -> Iterator[str]:
            """``rows`` as the items of a JSON list, :data:`BATCH` to a piece."""
            batch: list[str] = []
            first = True
            for row in rows:
                batch.append(dump(row))
                if len(batch) == BATCH:
                    yield ("" if first else ",") + ",".join(batch)
                    batch, first = [], False
            if batch:
                yield ("" if first else ",") + ",".join(batch)

        def chunks() -> Iterator[str]:
            yield (f'{{"format": {dump(EXPORT_FORMAT)}, "version": {EXPORT_VERSION}, '
                   f'"session": {dump(parts["session"])}, "base": {dump(parts["base"])}, '
                   f'"snapshot": {dump(parts["snapshot"])}, "records": [')
            yield from listed(self.iter_rows("records", sid, parts["after"], parts["upto"]))
            yield '], "events": ['
            yield from listed(self.iter_rows("events", sid))
            yield "]}"

        return chunks()

    def export(self, sid: str) -> dict[str, Any] | None:
        """The whole session as one JSON-able document (``None`` if unknown).

        ``records`` are the journal since ``base`` (``None``: since the start) up to the
        snapshot: a fresh session restored to the base and replaying them reaches it.
        """
        chunks = self.export_chunks(sid)
        return None if chunks is None else json.loads("".join(chunks))
