"""Opening a session tells the page how far the build is: each step, counted where it can."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.interfaces.web.hub import _progress_to, step_count


@given(done=st.integers(0, 10**7), total=st.integers(1, 10**7))
@settings(deadline=None)
def test_a_counted_step_gives_its_count(done, total) -> None:
    assert step_count(f"simulating motion {done} of {total}") == {"done": done, "total": total}
    assert step_count(f"harmonic fields: solving {done:,} of {total:,}") == {
        "done": done, "total": total}


def test_a_step_without_a_count_is_zero_of_zero() -> None:
    assert step_count("harmonic fields: factorising 1,234 free cells") == {"done": 0, "total": 0}


def test_every_new_step_is_told_and_a_fast_count_is_thinned(monkeypatch) -> None:
    import varauto.interfaces.web.hub as hub

    told: list[dict] = []
    calls = iter(range(10**6))  # a clock of its own, whatever the machine's load: each call
    # takes 1/1024 s (about 1 ms, exact in binary), so a count is told every 103 calls
    monkeypatch.setattr(hub, "time", SimpleNamespace(monotonic=lambda: 100 + next(calls) / 1024))

    async def run() -> None:
        progress = _progress_to(asyncio.get_running_loop(), told.append, "opening map m")
        progress("harmonic fields: factorising 10 free cells")
        for k in range(1, 501):  # ~1000 a second: told at most every 0.1 s
            progress(f"simulating motion {k} of 500")
        progress("controller paths between 3 via points")
        await asyncio.sleep(0)

    asyncio.run(run())
    assert [m["text"].removeprefix("opening map m: ") for m in told] == [
        "harmonic fields: factorising 10 free cells",
        *(f"simulating motion {k} of 500" for k in (1, 104, 207, 310, 413)),
        "controller paths between 3 via points"]
    assert all(m["type"] == "progress" and m["kind"] == "open" for m in told)


def test_a_later_choice_wins_and_the_tab_stays_where_it_chose(make_config) -> None:
    import time

    from fastapi.testclient import TestClient

    from varauto.interfaces.web.server import create_app

    with TestClient(create_app(make_config())) as http, http.websocket_connect("/ws") as ws:
        assert ws.receive_json()["session"] == "room-wheeled"
        ws.send_json({"type": "choose", "robot": "legged"})  # built in a worker thread...
        ws.send_json({"type": "choose", "robot": "wheeled"})  # ...while the tab goes back
        seen: list[dict] = []
        deadline, frames_after = time.monotonic() + 60, None
        while time.monotonic() < deadline and frames_after != 0:
            msg = ws.receive_json()
            if msg["type"] != "frame":
                seen.append(msg)
            elif frames_after is not None:
                frames_after -= 1
            elif (any(m["type"] == "hello" for m in seen)  # the second choice's ...
                  and "room-legged" in http.get("/api/maps").json()["running"]):
                frames_after = 5  # ... and the abandoned session is open: had the tab
                # followed it, its hello would come before the next frames
        hellos = [m["session"] for m in seen if m["type"] == "hello"]
        assert hellos == ["room-wheeled"], seen
        opening = [m for m in seen if m["type"] == "progress" and m["kind"] == "open"]
        assert opening and opening[-1]["finished"], seen
        assert msg["type"] == "frame" and msg["session"] == "room-wheeled"


def test_the_server_answers_while_its_map_is_built_and_the_page_sees_the_build(
        make_config, monkeypatch) -> None:
    import threading

    from fastapi.testclient import TestClient

    import varauto.interfaces.web.hub as hub
    from varauto.interfaces.web.server import create_app

    release, building = threading.Event(), threading.Event()
    real = hub.make_world

    def slow_world(source, robot, progress=None):  # a big map: the build takes a while
        progress("harmonic fields: factorising 1,000,000 free cells")
        building.set()
        assert release.wait(30)
        return real(source, robot, progress=progress)

    monkeypatch.setattr(hub, "make_world", slow_world)
    lines: list[str] = []
    config = make_config(progress=lines.append, build_first=False)  # as `varauto serve`
    with TestClient(create_app(config)) as http:
        assert building.wait(30)
        assert http.get("/").status_code == 200  # the page loads before the map is built
        assert http.get("/api/maps").json()["running"] == []
        with http.websocket_connect("/ws") as ws:
            first = ws.receive_json()  # a tab that comes meanwhile hears the latest step
            assert first["type"] == "progress" and first["kind"] == "open"
            assert first["text"].endswith("factorising 1,000,000 free cells")
            release.set()
            seen = [ws.receive_json()]
            while seen[-1]["type"] != "hello":
                seen.append(ws.receive_json())
            assert seen[-1]["session"] == "room-wheeled"
            assert any(m["type"] == "progress" and m["finished"] for m in seen), seen
    assert lines[0] == "opening map room for the wheeled robot"
    assert "opening map room for the wheeled robot: harmonic fields: factorising 1,000,000 " \
           "free cells" in lines
