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
