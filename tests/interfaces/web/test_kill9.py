"""kill -9 of the server at random moments, while it learns and saves: the database stays
sound (integrity check), the journal has no gaps, and a restarted server resumes and its
export replays to a match."""

from __future__ import annotations

import asyncio
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from varauto.interfaces.web.background import free_port

SID = "room-wheeled"
KILLS = 2


def start(room_map: Path, db: Path, port: int) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, "-m", "varauto", "serve", str(room_map), "--port", str(port),
         "--db", str(db), "--speed", "16"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        try:
            # /api/status answers once the primary session is built (serve builds it in
            # the background), so the drive below starts on a running session
            urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status", timeout=60).read()
            return proc
        except OSError:
            if proc.poll() is not None:
                raise AssertionError(proc.stderr.read().decode()) from None
            time.sleep(0.2)
    proc.kill()
    raise AssertionError("the server did not start")


async def drive(port: int, seconds: float, rng: random.Random) -> None:
    """Train and command over the WebSocket for ``seconds`` (the kill comes after)."""
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}/ws", max_size=2**24) as ws:
        await ws.recv()
        await ws.send(json.dumps({"type": "subgoal", "via": rng.choice("abc")}))
        await ws.send(json.dumps({"type": "train", "episodes": rng.randint(200, 5000)}))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                await asyncio.wait_for(ws.recv(), timeout=0.5)
            except TimeoutError:
                pass


def rest(port: int, path: str, body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data,
                                     headers={"content-type": "application/json"})
    with urllib.request.urlopen(request, timeout=60) as answer:
        return json.loads(answer.read())


@pytest.mark.slow
def test_kill_9_of_the_server_loses_no_consistency(room_map: Path, tmp_path: Path) -> None:
    db, rng = tmp_path / "sessions.sqlite", random.Random(9)
    for _ in range(KILLS):
        port = free_port()
        proc = start(room_map, db, port)
        asyncio.run(drive(port, rng.uniform(2.5, 4.5), rng))  # saves come every 2 s
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        con = sqlite3.connect(db)
        try:
            assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
            seqs = [s for (s,) in con.execute(
                "SELECT seq FROM records WHERE session = ? ORDER BY seq", (SID,))]
        finally:
            con.close()
        assert seqs == list(range(1, len(seqs) + 1))  # no gaps
    port = free_port()
    proc = start(room_map, db, port)
    try:
        status = rest(port, "/api/status")
        doc = rest(port, f"/api/sessions/{SID}/export")
        assert status["episode"] > 0 and doc["records"]
        replay = rest(port, "/api/sessions/replay", doc)
        assert replay["matches"] is True, replay
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
