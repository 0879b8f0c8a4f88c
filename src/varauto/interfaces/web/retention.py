"""How much of a session the sessions file keeps, and the cap in bytes that gives.

Use must not grow the file without bound: 50 training jobs of 100,000 episodes once took it
to 914 MB and a session's export to 143 MB, past what a replay takes (issue 21). What a
session stores is bounded by these limits, applied at every save (:func:`compact`,
:func:`trim_events`, inside the save's transaction):

* the journal since its base: at most :attr:`Retention.records` records,
  :attr:`Retention.journal_bytes` bytes of JSON and :data:`KEEP_ZONE_TOGGLES` zone toggles.
  Past any of them, the oldest records are folded into the base snapshot: the oldest kept
  snapshot after which the rest fits (the snapshot of the save itself always does);
* the events: the newest :attr:`Retention.records` of them within
  :data:`KEEP_EVENT_BYTES`;
* the last :data:`KEEP_SNAPSHOTS` snapshots and the base, whose size is set by the map
  (its via points and the goals learned), not by use: the learning curve is thinned
  (``commands/curve.py``) and the command logs are cut (``commands/persistence.py``).

So a session's rows hold at most :meth:`Retention.cap` bytes, and its export (base,
snapshot, journal, events) at most :meth:`Retention.export_cap`: with the defaults and the
built-in maps, 14 MB and 6.1 MB, under the 8 MiB a replay takes (docs/web.md,
"Retention").
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass

__all__ = ["KEEP_BYTES", "KEEP_EVENT_BYTES", "KEEP_RECORDS", "KEEP_SNAPSHOTS",
           "KEEP_ZONE_TOGGLES", "Retention", "compact", "trim_events"]

MIB = 1024 * 1024
KEEP_RECORDS = 20_000
"""Default retention: journal records (and events) kept per session; older are compacted."""
KEEP_BYTES = 4 * MIB
"""Default retention: bytes of journal (its records' JSON) kept per session. A record of
a training job lists every via point its episodes visited, at least 3 bytes each, so this
is at most about 1.4 million transitions to learn again in a replay."""
KEEP_ZONE_TOGGLES = 8
"""Zone toggles kept in a session's journal: a replay rebuilds the supervisor for each
(up to 4 s on ``building``)."""
KEEP_EVENT_BYTES = 1 * MIB
"""Bytes of events (their JSON) kept per session, the newest."""
KEEP_SNAPSHOTS = 20
"""Snapshots kept per session (older ones are pruned)."""
HEAD_BYTES = 16 * 1024
"""Room an export's head takes besides its two snapshots (format, the session's id, map,
robot and settings: under 2 KB with the server's settings)."""


@dataclass(frozen=True)
class Retention:
    """The limits of what a session keeps (the module docstring says how they apply)."""

    records: int = KEEP_RECORDS
    journal_bytes: int = KEEP_BYTES

    def fits(self, records: int, journal_bytes: int, zone_toggles: int) -> bool:
        """Is a journal of this many records, bytes and zone toggles within the limits?"""
        return (records <= self.records and journal_bytes <= self.journal_bytes
                and zone_toggles <= KEEP_ZONE_TOGGLES)

    def cap(self, snapshot_bytes: int) -> int:
        """Most bytes a session's journal, events and snapshots hold, with snapshots of at
        most ``snapshot_bytes`` each (its settings row adds about 1 KB)."""
        return self.journal_bytes + KEEP_EVENT_BYTES + (KEEP_SNAPSHOTS + 1) * snapshot_bytes

    def export_cap(self, snapshot_bytes: int) -> int:
        """Most bytes of a session's export: its head, base, snapshot, journal and events."""
        return HEAD_BYTES + 2 * snapshot_bytes + self.journal_bytes + KEEP_EVENT_BYTES


def compact(db: sqlite3.Connection, sid: str, total: int, limits: Retention) -> None:
    """Keep the journal of ``sid`` (``total`` records so far) within ``limits``: fold the
    oldest records into the base snapshot when it is not."""
    row = db.execute("SELECT records FROM bases WHERE session = ?", (sid,)).fetchone()
    start = row[0] if row else 0
    size, zones = db.execute(
        "SELECT COALESCE(SUM(LENGTH(data)), 0), COALESCE(SUM(kind = 'zone'), 0) FROM records "
        "WHERE session = ? AND seq > ?", (sid, start)).fetchone()
    if limits.fits(total - start, size, zones):
        return
    cut = _cut(db, sid, start, total, (size, zones), limits)
    if cut is None:
        return  # no snapshot to fold into yet: the next save brings one
    at, snapshot = cut
    db.execute("INSERT OR REPLACE INTO bases SELECT session, records, data FROM snapshots "
               "WHERE id = ?", (snapshot,))
    db.execute("DELETE FROM records WHERE session = ? AND seq <= ?", (sid, at))


def _cut(db: sqlite3.Connection, sid: str, start: int, total: int, kept: tuple[int, int],
         limits: Retention) -> tuple[int, int] | None:
    """``(records, snapshot id)`` of the oldest snapshot after which the journal fits."""
    rows = db.execute("SELECT seq, LENGTH(data), kind = 'zone' FROM records WHERE session = ? "
                      "AND seq > ? ORDER BY seq", (sid, start)).fetchall()
    snapshots = db.execute("SELECT records, MIN(id) FROM snapshots WHERE session = ? AND "
                           "records > ? GROUP BY records ORDER BY records",
                           (sid, start)).fetchall()
    size, zones = kept
    i = 0
    for at, snapshot in snapshots:
        while i < len(rows) and rows[i][0] <= at:
            size, zones, i = size - rows[i][1], zones - rows[i][2], i + 1
        if limits.fits(total - at, size, zones):
            return at, snapshot
    return None


def trim_events(db: sqlite3.Connection, sid: str, limits: Retention) -> None:
    """Keep the newest events of ``sid``: at most ``limits.records`` of them, and within
    :data:`KEEP_EVENT_BYTES`."""
    db.execute("DELETE FROM events WHERE session = ? AND seq <= "
               "(SELECT MAX(seq) FROM events WHERE session = ?) - ?", (sid, sid, limits.records))
    (size,) = db.execute("SELECT COALESCE(SUM(LENGTH(data)), 0) FROM events WHERE session = ?",
                         (sid,)).fetchone()
    if size <= KEEP_EVENT_BYTES:
        return
    kept = 0
    for seq, length in db.execute("SELECT seq, LENGTH(data) FROM events WHERE session = ? "
                                  "ORDER BY seq DESC", (sid,)).fetchall():
        kept += length
        if kept > KEEP_EVENT_BYTES:
            db.execute("DELETE FROM events WHERE session = ? AND seq <= ?", (sid, seq))
            return
