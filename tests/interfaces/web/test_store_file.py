"""The sessions file: created private to the user, whatever the umask; another's mode kept."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from varauto.interfaces.web.store import Store


def modes(db: Path) -> dict[str, int]:
    """The mode of the file and of SQLite's files beside it (``-wal``, ``-shm``)."""
    files = [db, db.with_name(db.name + "-wal"), db.with_name(db.name + "-shm")]
    return {p.name: stat.S_IMODE(p.stat().st_mode) for p in files if p.exists()}


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o000], ids=lambda m: f"umask {m:03o}")
def test_a_new_sessions_file_is_created_0600(tmp_path: Path, mask: int) -> None:
    db = tmp_path / "sessions.sqlite"
    old = os.umask(mask)
    try:
        store = Store(db)
        store.create("loop-wheeled", "loop", "wheeled", {"seed": 1})  # the WAL files too
        written = modes(db)
        store.close()
    finally:
        os.umask(old)
    assert len(written) == 3 and set(written.values()) == {0o600}, written


def test_an_existing_file_keeps_its_mode(tmp_path: Path) -> None:
    db = tmp_path / "shared.sqlite"
    Store(db).close()
    db.chmod(0o640)  # the user's choice: shared with a group
    Store(db).close()
    assert modes(db)[db.name] == 0o640


def test_the_write_ahead_log_is_cut_back_after_a_checkpoint(tmp_path: Path) -> None:
    from varauto.interfaces.web.store_file import WAL_LIMIT

    db = tmp_path / "sessions.sqlite"
    store = Store(db, keep_records=None)
    store.create("loop-wheeled", "loop", "wheeled", {})
    big = [{"kind": "note", "pad": "x" * 100_000} for _ in range(3 * WAL_LIMIT // 100_000)]
    store.save("loop-wheeled", big, [], None)  # one transaction of 3 x the limit
    store._db.execute("PRAGMA wal_checkpoint(PASSIVE)")
    store.save("loop-wheeled", [{"kind": "note"}], [], None)  # the log starts over
    assert db.with_name(db.name + "-wal").stat().st_size <= WAL_LIMIT
    store.close()
