"""The page in a real browser: Debian's chromium driven by Playwright against a real server.

Each test starts the app in a thread on a free loopback port (``BackgroundServer``) and
stops it at the end.
Screenshots go to ``artifacts/`` (git-ignored).
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from varauto.commands.joystick import STOP_NOTICE_S
from varauto.interfaces.web.background import BackgroundServer, free_port
from varauto.interfaces.web.config import ServerConfig

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]
ARTIFACTS = Path(__file__).resolve().parents[3] / "artifacts"

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium (/usr/bin/chromium) "
                       "is not installed: run `make browser`"),
]


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        yield b
        b.close()


@pytest.fixture
def open_page(browser: Any) -> Iterator[Callable[[str], Any]]:
    pages: list[Any] = []
    errors: list[str] = []

    def open_(url: str, first_frame: bool = True) -> Any:
        """The page at ``url``, once its first frame came (``first_frame``) or at once."""
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.on("pageerror", lambda err: errors.append(str(err)))
        page.goto(url)
        if first_frame:
            page.wait_for_function("window.varauto && window.varauto.state.frame !== null")
        pages.append(page)
        return page

    yield open_
    for page in pages:
        page.close()
    assert errors == [], f"the page raised: {errors}"


def shot(page: Any, name: str) -> None:
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"{name}.png"))


def frame(page: Any) -> dict[str, Any]:
    return page.evaluate("window.varauto.state.frame")


def click_via(page: Any, name: str) -> None:
    """Click the via point ``name`` on the map, where it is once the layout has settled.

    The view lays the map out again at its next draw when the page's layout changed (a
    field's scale shown, a banner): the via point is clicked where two animation frames in
    a row put it, not where it was a frame before its move."""
    xy = page.evaluate("""async (name) => {
      const at = () => new Promise((done) => requestAnimationFrame(
        () => done(JSON.stringify(window.varauto.view.screenOf(name)))));
      for (let last = await at(), now = await at(); ; last = now, now = await at()) {
        if (now === last) return JSON.parse(now);
      }
    }""", name)
    page.mouse.click(xy["x"], xy["y"])


def click_nook_in_the_active_zone(page: Any) -> Any:
    """Switch the zone ``hazard`` on, click ``nook`` inside it; the refusal's toast.

    The robot is paused back at the start first: driving on, it reaches the zone (at x3 from
    about 11 s after the server started; a loaded machine gets here later), and switching
    the zone on under it is refused. It stays paused: resume it with ``#pause``."""
    page.click("#pause")
    page.wait_for_function("window.varauto.state.frame.paused")
    page.click("#reset")
    page.wait_for_function("window.varauto.state.frame.at === 'a'")
    page.check("input[data-zone=hazard]")
    page.wait_for_function("window.varauto.state.frame.zones[0].active")
    click_via(page, "nook")
    return page.wait_for_selector("#toast.refused")


def test_click_a_subgoal_and_watch_the_robot_go_there(make_config, open_page) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=3.0)) as server:
        page = open_page(server.url)
        page.click("#pause")
        page.wait_for_function("window.varauto.state.frame.paused")
        here = frame(page)["decision_at"]
        target = "b" if here != "b" else "a"
        click_via(page, target)
        page.wait_for_selector(f"#toast.accepted:has-text('go via {target}: accepted')")
        page.click("#pause")  # run
        page.wait_for_function(
            f"window.varauto.state.frame.heading_to === {target!r}", timeout=20000)
        page.wait_for_selector(f"#events li:has-text('-> {target} (user)')", timeout=20000)
        shot(page, "web-subgoal")
        assert target in page.inner_text("#events")


def test_a_subgoal_in_a_forbidden_zone_is_shown_refused_and_not_executed(
    make_config, open_page
) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=3.0)) as server:
        page = open_page(server.url)
        toast = click_nook_in_the_active_zone(page)
        assert "forbidden-zone" in toast.inner_text() and "hazard" in toast.inner_text()
        shot(page, "web-refused")
        page.click("#pause")  # run: the robot drives on, never to nook
        page.wait_for_function("!window.varauto.state.frame.paused")
        for _ in range(10):
            f = frame(page)
            assert "nook" not in f["route"] and f["heading_to"] != "nook"
            page.wait_for_timeout(100)
        # the refusal's event comes in a frame after the verdict (each event once)
        page.wait_for_selector("#events li:has-text('forbidden-zone')", timeout=10000)


# Each change of the job's text, and the hello of the next session, with the number of the
# last frame the page had then (frames come at 32 Hz, so a gap between the two shows as
# frames, whatever the machine's load does to the time between them).
WATCH_JOB_TEXT = """() => {
  const job = document.getElementById("job-text"), sid = document.getElementById("session-id");
  const last = () => window.varauto.state.frame.frame;
  window.jobText = { changes: [], hello: null };
  new MutationObserver(() => window.jobText.changes.push([last(), job.textContent]))
    .observe(job, { childList: true, characterData: true, subtree: true });
  new MutationObserver(() => { window.jobText.hello ??= last(); })
    .observe(sid, { childList: true, characterData: true, subtree: true });
}"""


def test_choosing_another_robot_or_map_shows_its_progress_then_its_session(
    make_config, open_page
) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=3.0)) as server:
        page = open_page(server.url)
        click_nook_in_the_active_zone(page)
        page.select_option("#robot-select", "legged")
        page.wait_for_function("window.varauto.state.hello.robot === 'legged'", timeout=60000)
        assert page.inner_text("#session-id").endswith("-legged")
        page.wait_for_selector("#toast.hidden", state="attached", timeout=2000)
        assert page.input_value("#robot-select") == "legged"
        page.evaluate(WATCH_JOB_TEXT)
        page.select_option("#map-select", "office")  # takes a while to build: the page says so
        page.wait_for_function("window.varauto.state.hello.map === 'office'", timeout=120000)
        seen = page.evaluate("window.jobText")
        texts = [text for _, text in seen["changes"]]
        assert texts[0].startswith("opening map office for the legged robot"), seen
        assert texts[-1] == "", seen
        cleared = next(n for n, text in seen["changes"] if text == "")
        assert seen["hello"] == cleared, f"the progress went before the session came: {seen}"


def test_the_page_shows_the_first_maps_build_while_the_server_already_answers(
    make_config, open_page, monkeypatch
) -> None:
    import threading

    import varauto.interfaces.web.hub as hub

    release, real = threading.Event(), hub.make_world

    def slow_world(source, robot, progress=None):  # a big map: the build takes a while
        progress("harmonic fields: factorising 1,000,000 free cells")
        assert release.wait(60)
        return real(source, robot, progress=progress)

    monkeypatch.setattr(hub, "make_world", slow_world)
    with BackgroundServer(make_config(port=free_port(), build_first=False)) as server:
        page = open_page(server.url, first_frame=False)  # it loads, and says what is built
        page.wait_for_function("document.getElementById('job-text').textContent"
                               ".includes('factorising 1,000,000 free cells')", timeout=20000)
        assert page.is_visible("#job-progress") and page.is_disabled("#train")
        release.set()
        page.wait_for_function("window.varauto.state.hello !== null"
                               " && window.varauto.state.hello !== undefined", timeout=60000)
        page.wait_for_function("document.getElementById('job-text').textContent === ''",
                               timeout=10000)
        assert page.inner_text("#session-id") == "session room-wheeled"
        assert page.is_enabled("#train")
        page.wait_for_function("window.varauto.state.frame !== null", timeout=10000)


def test_arrow_keys_steer_the_robot_even_when_a_control_has_the_focus(
    make_config, open_page
) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=1.0)) as server:
        page = open_page(server.url)
        page.focus("#speed")  # a slider would normally take the arrow keys
        y0 = frame(page)["pose"]["y"]
        page.keyboard.down("ArrowUp")
        page.wait_for_function("window.varauto.state.frame.steering", timeout=5000)
        page.wait_for_function(f"window.varauto.state.frame.pose.y > {y0} + 0.3", timeout=10000)
        # the panel follows the frames at 8 Hz: wait for its text (of a steering frame)
        page.wait_for_function("document.getElementById('status-heading').textContent"
                               " === 'steered by you'", timeout=10000)
        page.keyboard.up("ArrowUp")
        page.wait_for_function("!window.varauto.state.frame.steering", timeout=5000)
        assert frame(page)["speed"] == 1.0 and page.input_value("#speed") == "0"


def test_a_restarted_server_resumes_the_session_in_the_page(tmp_path, open_page) -> None:
    config = ServerConfig(map="office", db=tmp_path / "sessions.sqlite", port=free_port(),
                          speed=2.0, save_every_s=0.5)
    with BackgroundServer(config) as server:
        page = open_page(server.url)
        page.fill("#train-n", "150")
        page.click("#train")
        page.wait_for_function("window.varauto.state.frame.episode >= 150", timeout=20000)
        before = frame(page)["episode"]
    page.wait_for_selector("#connection.bad", timeout=10000)
    with BackgroundServer(config):
        page.wait_for_selector("#connection.good", timeout=15000)
        page.wait_for_selector("#events li:has-text('session resumed')", timeout=10000)
        assert frame(page)["episode"] >= before  # the resumed session's frame, not a fresh one
        # the panel follows at 8 Hz (until then it shows the last frame before the restart)
        page.wait_for_function("document.getElementById('status-episode').textContent"
                               " === String(window.varauto.state.frame.episode + 1)",
                               timeout=10000)  # the episode running now
        page.select_option("#field-select", "room-se")
        page.wait_for_function("window.varauto.view.field !== null")
        page.evaluate("window.varauto.state.lastVerdict = null")
        click_via(page, "cubicle")
        page.wait_for_function("window.varauto.state.lastVerdict !== null", timeout=10000)
        verdict = page.evaluate("window.varauto.state.lastVerdict")
        assert verdict["accepted"], verdict
        page.wait_for_selector("#toast.accepted")
        page.wait_for_timeout(1500)
        shot(page, "web")
        assert re.match(r"\d+", page.inner_text("#status-episode"))


# ----------------------------------------------------------- the page for a newcomer
def test_a_fresh_session_says_it_is_exploring_and_train_fills_the_curve(
    make_config, open_page
) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=0.25)) as server:
        page = open_page(server.url)
        hint = page.wait_for_selector("#learn-hint:visible")
        assert "exploring" in hint.inner_text() and frame(page)["curve"]["episodes"] == 0
        shot(page, "web-hint")
        page.fill("#train-n", "60")
        page.click("#hint-train")
        page.wait_for_function("window.varauto.state.frame.curve.episodes >= 60", timeout=20000)
        page.wait_for_selector("#learn-hint", state="hidden")


def test_the_learning_curve_covers_every_episode_downsampled(make_config, open_page) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=0.25)) as server:
        page = open_page(server.url)
        page.fill("#train-n", "1000")
        page.click("#train")
        page.wait_for_function("window.varauto.state.frame.curve.episodes >= 1000", timeout=30000)
        curve = frame(page)["curve"]
        assert curve["stride"] == 5 and len(curve["durations"]) == 200
        assert curve["episodes"] == frame(page)["episode"]
        shot(page, "web-curve")


OPEN_WATCH = """() => {
  window.opens = [];
  const ws = window.varauto.state;
  setInterval(() => { if (ws.opening) window.opens.push([ws.opening.done, ws.opening.total,
    ws.opening.text]); }, 20);
}"""


def test_opening_a_map_shows_its_progress_and_choosing_again_cancels_it(
    make_config, open_page
) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=1.0)) as server:
        page = open_page(server.url)
        page.evaluate(OPEN_WATCH)
        page.select_option("#map-select", "office")  # tens of controllers to check
        page.wait_for_function(
            "window.opens.some(([d, t, text]) => 1 < d && d < t && text.includes(d + ' of ' + t))",
            timeout=60000)
        assert page.is_disabled("#train")
        page.select_option("#map-select", "room")  # changed my mind: back to this one
        page.wait_for_function("window.varauto.state.opening === null", timeout=30000)
        assert page.is_enabled("#train") and page.inner_text("#job-text") == ""
        page.wait_for_function("""async () => (await (await fetch('/api/maps')).json())
            .running.includes('office-wheeled')""", polling=200, timeout=60000)
        page.wait_for_timeout(300)
        assert frame(page)["session"] == "room-wheeled"
        assert page.input_value("#map-select") == "room"
        assert page.evaluate("window.varauto.state.opening") is None


def test_the_field_overlay_follows_a_zone_toggle(make_config, open_page) -> None:
    in_zone = "window.varauto.view.field && window.varauto.view.field.values[3][19]"
    with BackgroundServer(make_config(port=free_port(), speed=0.25)) as server:
        page = open_page(server.url)
        page.select_option("#field-select", "c")
        page.wait_for_function(f"{in_zone} > 0")
        page.check("input[data-zone=hazard]")
        page.wait_for_function(f"{in_zone} === 0", timeout=20000)  # the zone cuts a hole
        # the frame that says the zone is on may come after the new field: wait for it, or
        # it would set the box back to on just after the click below
        page.wait_for_function(
            "document.querySelector('input[data-zone=hazard]').dataset.server === 'true'")
        page.uncheck("input[data-zone=hazard]")
        page.wait_for_function(f"{in_zone} > 0", timeout=20000)  # and the hole goes again
        assert page.is_visible("#field-scale")


def test_rows_and_boxes_are_updated_in_place(make_config, open_page) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=16.0)) as server:
        page = open_page(server.url)
        # the panel follows the frames at 8 Hz: wait for its rows, not for the frame
        go = page.wait_for_selector("#actions tbody button")
        box = page.query_selector("input[data-zone=hazard]")
        # Every change of the table's rows, as the browser saw it: a table drawn again
        # would remove and add rows in the same update; one updated in place only grows
        # or shrinks (to none when the robot heads into the goal, where it has no action).
        page.evaluate("""() => {
          const body = document.querySelector('#actions tbody');
          window.rowLog = { redrawn: 0, emptied: 0, changed: 0 };
          new MutationObserver((records) => {
            const added = records.some((r) => r.addedNodes.length);
            const removed = records.some((r) => r.removedNodes.length);
            window.rowLog.changed += 1;
            if (added && removed) window.rowLog.redrawn += 1;
            if (body.rows.length === 0) window.rowLog.emptied += 1;
          }).observe(body, { childList: true });
        }""")
        seen = {frame(page)["decision_at"]}
        for _ in range(300):  # the robot drives on: the table shows other via points
            page.wait_for_timeout(100)
            seen.add(frame(page)["decision_at"])
            if len(seen) >= 3:
                break
        assert len(seen) >= 3, seen
        log = page.evaluate("window.rowLog")
        assert log["redrawn"] == 0, log
        assert go.evaluate("el => el.isConnected") or log["emptied"] > 0, log
        assert box.evaluate("el => el.isConnected")
        box.click()  # switched on, or refused if the robot is in or heading into the zone
        page.wait_for_function("window.varauto.state.frame.zones[0].active"
                               " || window.varauto.state.lastError !== null", timeout=20000)
        page.wait_for_function("!document.querySelector('input[data-zone=hazard]').disabled")
        active = frame(page)["zones"][0]["active"]
        assert box.evaluate("el => el.isConnected") and box.is_checked() == active


def test_steering_into_a_wall_logs_one_stop(make_config, open_page) -> None:
    with BackgroundServer(make_config(map="office", port=free_port(), speed=1.0)) as server:
        page = open_page(server.url)
        page.keyboard.down("ArrowLeft")  # it turns as it drives south: it hits the wall askew
        page.wait_for_selector("#events li:has-text('collision-imminent')", timeout=10000)
        page.wait_for_timeout(2500)
        page.keyboard.up("ArrowLeft")
        log = page.evaluate("""() => [...document.querySelectorAll('#events li')].reverse()
            .map((li) => [Number(li.querySelector('.t').textContent), li.textContent])""")
        stops = [i for i, (_, text) in enumerate(log) if "collision-imminent" in text]
        assert stops, log
        # One line per push into the wall: the same stop again only after the stick was
        # released in between (a loaded machine can delay the page's samples past the
        # release time), or STOP_NOTICE_S later (a loaded machine holds the stick longer
        # than 2.5 s of simulated time); the log shows times to 0.1 s.
        for a, b in itertools.pairwise(stops):
            released = any("joystick released" in text for _, text in log[a:b])
            assert released or log[b][0] - log[a][0] >= STOP_NOTICE_S - 0.1, log


def test_messages_a_newcomer_reads(make_config, open_page) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=0.5)) as server:
        page = open_page(server.url)
        page.fill("#train-n", "0")
        page.click("#train")
        assert "Train at least 1 episode" in page.wait_for_selector("#toast.refused").inner_text()
        assert page.evaluate("window.varauto.state.lastError") is None  # nothing was sent
        page.wait_for_function("window.varauto.state.frame.heading_to !== null", timeout=20000)
        target = frame(page)["heading_to"]
        click_via(page, target)  # where it is driving, not yet there
        toast = page.wait_for_selector(f"#toast.accepted:has-text('go via {target}')")
        assert "already" not in toast.inner_text()
        page.select_option("#field-select", "c")
        scale = page.wait_for_selector("#field-scale:visible")
        assert "near the via point" in scale.inner_text() and "log scale" in scale.inner_text()
        shot(page, "web-messages")
        page.keyboard.press("Escape")
        page.wait_for_selector("#field-scale", state="hidden")


def test_a_task_that_cannot_be_done_is_said_in_a_banner(
    make_config, open_page, room_text, tmp_path
) -> None:
    walled = [r[:17] + "#" + r[18:] if r.startswith("  #.") else r for r in room_text.split("\n")]
    path = tmp_path / "cut.yaml"  # a wall from top to bottom: c lies beyond it
    path.write_text("\n".join(walled), encoding="utf-8")
    with BackgroundServer(make_config(map=str(path), port=free_port())) as server:
        page = open_page(server.url)
        banner = page.wait_for_selector("#task-problem:visible")
        assert "cannot be done" in banner.inner_text() and "walls cut it off" in banner.inner_text()
        assert page.is_hidden("#learn-hint")  # no "press Train": it would not help
        shot(page, "web-task-problem")


def test_a_server_that_wants_another_token_makes_the_page_ask_for_it(tmp_path, open_page) -> None:
    config = ServerConfig(map="office", db=tmp_path / "sessions.sqlite", port=free_port(),
                          token="first-token")
    with BackgroundServer(config) as server:
        page = open_page(f"{server.url}?token=first-token")
    page.wait_for_selector("#connection.bad", timeout=10000)
    with BackgroundServer(replace(config, token="second-token")):  # restarted, another token
        box = page.wait_for_selector("#token-box:visible", timeout=15000)
        assert "access token" in box.inner_text() and page.is_visible("#token-refused")
        page.fill("#token-input", "wrong")
        page.press("#token-input", "Enter")
        page.wait_for_selector("#token-box:visible", timeout=15000)  # refused: asked again
        page.fill("#token-input", "second-token")
        page.click("#token-go")
        page.wait_for_selector("#connection.good", timeout=15000)
        page.wait_for_function("window.varauto.state.frame.frame > 0")
        assert "token=second-token" in page.url and page.is_hidden("#token-box")


def test_on_a_turned_map_the_robot_is_drawn_where_its_via_point_is(
    make_config, room_text, tmp_path, open_page
) -> None:
    path = tmp_path / "turned.yaml"
    path.write_text(room_text.replace("resolution: 0.25\n",
                                      "resolution: 0.25\norigin: [2.0, -3.0, 2.0]\n"))
    with BackgroundServer(make_config(map=str(path), port=free_port())) as server:
        page = open_page(server.url)
        page.click("#pause")
        page.wait_for_function("window.varauto.state.frame.paused")
        page.click("#step")  # to the next via point, and it stays there
        page.wait_for_function("window.varauto.state.frame.at && !window.varauto.state.frame.job")
        robot, via = page.evaluate("""() => {
            const v = window.varauto.view, f = window.varauto.state.frame;
            const at = v.vias[f.at];
            return [v.worldToScreen(f.pose.x, f.pose.y), v.toScreen(at.x, at.y)];
        }""")
        assert abs(robot[0] - via[0]) < 1.0 and abs(robot[1] - via[1]) < 1.0, (robot, via)


def test_the_page_keeps_the_parts_frames_no_longer_repeat(make_config, open_page) -> None:
    with BackgroundServer(make_config(port=free_port())) as server:
        page = open_page(server.url)
        page.click("#pause")
        page.wait_for_function("window.varauto.state.frame.paused")
        page.click("#step")  # at a via point: the panel has rows
        page.wait_for_function("window.varauto.state.frame.at && !window.varauto.state.frame.job")
        with page.expect_websocket(timeout=15000) as opened:
            page.reload()  # a new socket, whose frames this test reads
        sizes: list[bool] = []
        opened.value.on("framereceived", lambda payload: sizes.append(
            '"type": "frame"' in str(payload) and '"actions"' not in str(payload)))
        page.wait_for_function("window.varauto.state.frame && window.varauto.state.frame.paused")
        for _ in range(300):  # 10 frames take 0.3 s at 32 Hz, longer on a loaded machine
            if sum(sizes) >= 10:
                break
            page.wait_for_timeout(100)
        assert sum(sizes) >= 10  # frames without the action panel arrived ...
        f = frame(page)  # ... and the page still has every part
        assert f["actions"] and f["policy"] and "durations" in f["curve"]
        page.wait_for_function(  # the panel (drawn at 8 Hz) shows them
            "document.querySelectorAll('#actions tbody tr').length"
            " === window.varauto.state.frame.actions.length", timeout=10000)


CANVAS_AT_CELL = """([r, c]) => {
  const v = window.varauto.view, s = v.scene;
  const x = s.origin[0] + (c + 0.5) * s.resolution;
  const y = s.origin[1] + (s.size.rows - r - 0.5) * s.resolution;
  const [px, py] = v.toScreen(x, y);
  return Array.from(v.ctx.getImageData(Math.round(px * v.dpr), Math.round(py * v.dpr), 1, 1).data);
}"""


def test_a_keepout_mask_zone_is_drawn_as_its_cells_not_its_box(
    make_config, mask_room_map, open_page
) -> None:
    with BackgroundServer(make_config(map=str(mask_room_map), port=free_port())) as server:
        page = open_page(server.url)
        page.click("#pause")
        page.wait_for_function("window.varauto.state.frame.paused")
        page.click("#reset")
        page.wait_for_function("window.varauto.state.frame.at === 'a'")
        page.check("input[data-zone=hazard]")
        page.wait_for_function("window.varauto.state.frame.zones[0].active")
        page.evaluate("() => new Promise((done) => requestAnimationFrame(() => done()))")
        inside = page.evaluate(CANVAS_AT_CELL, [5, 22])  # in the L, away from every label
        cut_out = page.evaluate(CANVAS_AT_CELL, [2, 18])  # in its box, not in the L
        free = page.evaluate(CANVAS_AT_CELL, [12, 8])  # open floor
        assert inside[0] - inside[1] > 30, inside  # tinted red
        assert max(abs(a - b) for a, b in zip(cut_out, free, strict=True)) <= 2, (cut_out, free)
        shot(page, "web-keepout-mask")


def test_a_page_of_another_origin_cannot_show_the_app_in_a_frame(browser, make_config,
                                                                  tmp_path) -> None:
    """Clickjacking: a foreign page frames the app invisibly; the browser must refuse to
    load it there, so a click on that page can never reach the app's buttons."""
    import http.server
    import threading

    with BackgroundServer(make_config(port=free_port())) as server:
        (tmp_path / "frame.html").write_text(
            f'<html><body><iframe id="app" src="{server.url}" width="900" height="600" '
            f'style="opacity:0.01"></iframe></body></html>')
        handler = lambda *a, **k: http.server.SimpleHTTPRequestHandler(  # noqa: E731
            *a, directory=str(tmp_path), **k)
        other = http.server.ThreadingHTTPServer(("127.0.0.1", free_port()), handler)
        threading.Thread(target=other.serve_forever, daemon=True).start()
        try:
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{other.server_address[1]}/frame.html")
            page.wait_for_load_state("load")
            child = page.frames[1]
            # a refused frame holds Chromium's error page, never the app and its script
            assert child.url != server.url and not child.url.startswith(server.url)
            assert child.evaluate("typeof window.varauto") == "undefined"
            page.close()
        finally:
            other.shutdown()
            other.server_close()


def test_a_newcomer_sees_what_the_map_shows_and_what_the_robot_waits_for(
    make_config, open_page
) -> None:
    with BackgroundServer(make_config(port=free_port(), speed=1.0)) as server:
        page = open_page(server.url)
        legend = page.inner_text("#draw-legend")
        for words in ("the robot", "while you steer it", "where it went", "the path of the "
                      "controller", "learned policy", "your command still", "start", "goal",
                      "too close to a wall", "forbidden zone"):
            assert words in legend, legend
        page.click("#explain summary")
        explained = " ".join(page.inner_text("#explain").split())
        assert "Q what the robot expects to earn" in explained
        assert "no command can ever make the robot go round in a loop" in explained
        assert page.inner_text("#actions thead th:last-child") == "command"
        page.wait_for_function("document.getElementById('status-done').textContent"
                               " === `(${window.varauto.state.frame.episode} done)`")
        assert page.inner_text("#status-episode") == str(frame(page)["episode"] + 1)
        # supervised: at a via point the robot says it waits, and how long it still will
        page.click("input[value=supervised]")  # (the frames set the radios: no page.check)
        page.wait_for_function("window.varauto.state.frame.autonomy === 'supervised'")
        waits = "document.getElementById('status-heading').textContent"
        page.wait_for_function(f"{waits}.startsWith('waiting for your command')", timeout=30000)
        first = float(re.search(r"in ([\d.]+) s", page.inner_text("#status-heading"))[1])
        page.wait_for_function(f"(/in ([\\d.]+) s/.exec({waits}) || [0, 99])[1] < {first}",
                               timeout=10000)
        # autonomous: a held arrow key is refused again and again, and logged once, counted
        page.click("input[value=autonomous]")
        page.wait_for_function("window.varauto.state.frame.autonomy === 'autonomous'")
        page.keyboard.down("ArrowUp")
        page.wait_for_function("[...document.querySelectorAll('#events li')].some((li) =>"
                               " li.textContent.includes('autonomous') && Number("
                               "li.dataset.times || 1) >= 3)", timeout=10000)
        page.keyboard.up("ArrowUp")
        lines = page.eval_on_selector_all("#events li", "els => els.map((e) => e.textContent)")
        refused = [t for t in lines if "refused, the robot is autonomous" in t]
        assert len(refused) == 1 and "×" in refused[0], lines
        shot(page, "web-newcomer-1280")
        page.set_viewport_size({"width": 800, "height": 900})  # a narrow window
        page.wait_for_function("document.getElementById('map').clientWidth >= 700")
        shot(page, "web-newcomer-800")
