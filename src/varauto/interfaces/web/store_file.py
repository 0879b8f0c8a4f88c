"""The sessions file itself: its tables, and how it is opened.

:func:`connect` checks a file before anything is written into it: one that is not SQLite,
that SQLite finds damaged (``PRAGMA quick_check``), or that holds another program's tables
(none of :data:`SCHEMA`'s, or one of them with other columns) raises :class:`StoreError`
naming the file and what is wrong, and is left as it was. A file without some of the
tables (new, or from an older version) gets them. A new file is private to the user (mode
0600, whatever the umask, like the field cache: sessions hold what people commanded), and
so are SQLite's ``-wal`` and ``-shm`` files beside it, which take its mode; an existing
file keeps its own.
"""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path

SCHEMA = """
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
CREATE TABLE IF NOT EXISTS bases (
    session TEXT PRIMARY KEY, records INTEGER NOT NULL, data TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS quarantine (
    id INTEGER PRIMARY KEY AUTOINCREMENT, source TEXT NOT NULL, session TEXT, key TEXT,
    data, reason TEXT NOT NULL, created REAL NOT NULL);
"""


class StoreError(ValueError):
    """A sessions file that cannot be used: :attr:`path` and :attr:`reason`, one line."""

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"{path}: {reason}")
        self.path, self.reason = path, reason


def _columns(db: sqlite3.Connection) -> dict[str, list[str]]:
    """Each table of ``db`` (SQLite's own left out) with its columns, in order."""
    names = [n for (n,) in db.execute("SELECT name FROM sqlite_master WHERE type = 'table' "
                                      "AND name NOT LIKE 'sqlite_%' ORDER BY name")]
    return {n: [row[1] for row in db.execute(f"PRAGMA table_info({_quoted(n)})")] for n in names}


def _quoted(name: str) -> str:
    """``name`` as an SQL identifier (another program's table may be named anything)."""
    return '"' + name.replace('"', '""') + '"'


def _schema_columns() -> dict[str, list[str]]:
    """The tables of :data:`SCHEMA` and their columns (from an empty in-memory database)."""
    db = sqlite3.connect(":memory:")
    try:
        db.executescript(SCHEMA)
        return _columns(db)
    finally:
        db.close()


_OURS = _schema_columns()


def _problem(db: sqlite3.Connection) -> str | None:
    """What makes ``db`` no sessions file of this version, or ``None`` (an empty file is
    one: its tables are created; so is one that lacks a table an older version had not)."""
    tables = _columns(db)
    damage = [row[0] for row in db.execute("PRAGMA quick_check")
              if not str(row[0]).startswith("*** in database")]  # a header, not a problem
    if damage != ["ok"]:
        return f"damaged ({' '.join(' '.join(map(str, damage)).split())[:200]})"
    if tables and not set(tables) & set(_OURS):
        return (f"another program's database (tables {', '.join(sorted(tables))[:200]}), "
                "not varauto's sessions")
    for name, columns in tables.items():
        if name in _OURS and columns != _OURS[name]:
            return (f"table {name} has the columns {', '.join(columns)}, not varauto's "
                    f"{', '.join(_OURS[name])}")
    return None


def _reason(err: sqlite3.DatabaseError) -> str:
    """SQLite's error at open in words a person acts on."""
    text = str(err)
    if "not a database" in text:
        return "not an SQLite database"
    if "malformed" in text or "corrupt" in text:
        return f"damaged ({text})"
    return f"cannot open it ({text})"


def connect(path: str | Path) -> sqlite3.Connection:
    """A connection to the sessions file ``path`` (``":memory:"`` too), checked, in WAL
    mode, with every table of :data:`SCHEMA`; for any thread (the store locks).

    Raises:
        StoreError: ``path`` is not SQLite, is damaged, or holds another program's tables;
            nothing was written into it.
        sqlite3.Error: the file cannot be opened at all (a folder, no permission).
    """
    if str(path) != ":memory:":
        _create_private(Path(path))
    db = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None)
    try:
        problem = _problem(db)
        if problem is not None:
            raise StoreError(Path(path), problem)
        db.execute("PRAGMA journal_mode=WAL")
        db.execute(f"PRAGMA journal_size_limit={WAL_LIMIT}")
        db.execute("PRAGMA synchronous=NORMAL")
        db.executescript(SCHEMA)
    except sqlite3.DatabaseError as err:
        db.close()
        raise StoreError(Path(path), _reason(err)) from None
    except BaseException:
        db.close()
        raise
    return db


WAL_LIMIT = 4 * 1024 * 1024
"""Bytes the write-ahead log is cut back to after each checkpoint (SQLite otherwise keeps
it at the largest it ever was: 13.5 MB after heavy training)."""
MODE = 0o600
"""The mode of a new sessions file (SQLite gives its ``-wal`` and ``-shm`` files the same)."""


def _create_private(path: Path) -> None:
    """Create ``path`` empty with :data:`MODE` if nothing is there (an empty file is an
    empty database to SQLite, which would create it 0644 less the umask)."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, MODE)
    except FileExistsError:
        return
    try:
        os.fchmod(fd, MODE)  # the umask cannot widen 0600, but it can narrow it
    finally:
        os.close(fd)
