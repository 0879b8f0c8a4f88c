"""The web app under load: frames per second per client, and command-to-motion latency.

Starts the server on a free loopback port (uvicorn in a thread, sessions in memory), then
for each client count connects that many WebSocket clients and, for ``seconds``:

* counts the frames each client receives (targets: >= 30 per second each);
* measures, from one of the clients, the time from sending a command to the first frame
  that shows it applied: a joystick sample (``steering`` turns true, from rest) and a
  subgoal (the route or the current leg ends at the subgoal). Target: p95 <= 100 ms.

Bounded: at most ``trials`` commands of each kind per client count, loopback only.

``train_job``: one client makes the session forget what it learned, then sends ``train``
with 100,000 episodes and times it to the job's end (target <= 3 s, issue 8), counting the
frames it gets meanwhile and the longest gap between two (frames still flowing: at most
100 ms).

``frame_cost`` (no server): one frame of a session that has logged 40 events, built and
encoded as the loop does (each event once, each slow part only when it changed,
``interfaces.web.frames``) against every part and the last 30 events in every frame (what
frames carried before); time per frame (median of interleaved rounds) and bytes, on the
still session, with every part changed (the worst case), and while the robot runs at x4.
Targets (issue 8): about 5x cheaper and about 50% smaller.
"""

from __future__ import annotations

import asyncio
import json
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from varauto.benchmarks import machine_info

TARGET_FPS = 30.0
TARGET_P95_MS = 100.0
TARGET_FRAME_SPEEDUP = 5.0
TARGET_FRAME_SIZE = 0.5
TARGET_TRAIN_EPISODES = 100_000
TARGET_TRAIN_S = 3.0
"""A training job of 100,000 episodes in the web app takes at most this long (issue 8)."""


@dataclass(frozen=True)
class WebBench:
    """What to measure."""

    clients: tuple[int, ...] = (1, 10)
    """Client counts, measured in turn."""
    seconds: float = 5.0
    """How long frames are counted for each client count."""
    trials: int = 15
    """Commands of each kind timed per client count."""
    map: str = "office"
    """The map the server runs."""
    frame_rounds: int = 7
    """Interleaved rounds of 300 frames each way in ``frame_cost``."""
    train_episodes: int = TARGET_TRAIN_EPISODES
    """Episodes of the timed training job."""

    @classmethod
    def quick(cls) -> WebBench:
        return cls(clients=(1, 2), seconds=1.0, trials=3, frame_rounds=1, train_episodes=2000)


class _Watcher:
    """One client: counts frames, keeps the newest, and lets a probe wait for a condition."""

    def __init__(self, ws: Any) -> None:
        self.ws, self.frames = ws, 0
        self.last: dict[str, Any] | None = None
        self.counting = False
        self.waiter: tuple[Callable[[dict[str, Any]], bool], asyncio.Future[float]] | None = None

    async def run(self) -> None:
        async for raw in self.ws:
            msg = json.loads(raw)
            if msg.get("type") != "frame":
                continue
            now = time.perf_counter()
            self.last = msg
            if self.counting:
                self.frames += 1
            if self.waiter is not None and self.waiter[0](msg) and not self.waiter[1].done():
                self.waiter[1].set_result(now)

    async def until(self, pred: Callable[[dict[str, Any]], bool], timeout: float = 5.0) -> float:
        future: asyncio.Future[float] = asyncio.get_running_loop().create_future()
        self.waiter = (pred, future)
        try:
            return await asyncio.wait_for(future, timeout)
        finally:
            self.waiter = None


async def _joystick_latency(probe: _Watcher, trials: int) -> list[float]:
    out = []
    for k in range(trials):
        await probe.until(lambda f: not f["steering"])
        sent = time.perf_counter()
        await probe.ws.send(json.dumps({"type": "joystick", "dx": (-1) ** k, "dy": 0.0}))
        seen = await probe.until(lambda f: f["steering"])
        out.append(seen - sent)
    return out


def _unused(text: str) -> None:
    """The ``send`` of a client whose frames are taken, never pumped."""


async def _subgoal_latency(probe: _Watcher, trials: int, names: list[str]) -> list[float]:
    out = []
    for k in range(trials):
        # Controllers start at via points: wait until the robot has one to decide at.
        await probe.until(lambda f: f["decision_at"] is not None and not f["steering"])
        here = (probe.last or {}).get("decision_at")
        target = next(n for n in names[k % len(names):] + names if n != here)

        def applied(f: dict[str, Any], target: str = target) -> bool:
            ends = f["route"][-1] if f["route"] else f["heading_to"]
            return ends == target or f["decision_at"] == target

        sent = time.perf_counter()
        await probe.ws.send(json.dumps({"type": "subgoal", "via": target}))
        out.append(await probe.until(applied) - sent)
        await asyncio.sleep(0.05)
    return out


def _percentiles(values: list[float]) -> dict[str, float]:
    ms = sorted(v * 1e3 for v in values)
    if not ms:
        return {"n": 0}
    p95 = ms[min(len(ms) - 1, int(round(0.95 * (len(ms) - 1))))]
    return {"n": len(ms), "p50_ms": round(statistics.median(ms), 1), "p95_ms": round(p95, 1),
            "max_ms": round(ms[-1], 1)}


async def _measure(port: int, n: int, bench: WebBench) -> dict[str, Any]:
    import websockets

    url = f"ws://127.0.0.1:{port}/ws"
    sockets = [await websockets.connect(url, max_size=2**24) for _ in range(n)]
    try:
        hello = json.loads(await sockets[0].recv())
        for ws in sockets[1:]:
            await ws.recv()
        names = [v["name"] for v in hello["scene"]["via_points"]]
        watchers = [_Watcher(ws) for ws in sockets]
        tasks = [asyncio.create_task(w.run()) for w in watchers]
        await asyncio.sleep(0.5)
        for w in watchers:
            w.counting = True
        t0 = time.perf_counter()
        await asyncio.sleep(bench.seconds)
        elapsed = time.perf_counter() - t0
        for w in watchers:
            w.counting = False
        fps = [w.frames / elapsed for w in watchers]
        joystick = await _joystick_latency(watchers[0], bench.trials)
        subgoal = await _subgoal_latency(watchers[0], bench.trials, names)
        for t in tasks:
            t.cancel()
        return {
            "clients": n,
            "fps_min": round(min(fps), 2),
            "fps_mean": round(sum(fps) / len(fps), 2),
            "joystick_latency": _percentiles(joystick),
            "subgoal_latency": _percentiles(subgoal),
        }
    finally:
        for ws in sockets:
            await ws.close()


def _office_session(map_name: str) -> Any:
    from varauto.commands.session import RobotSession
    from varauto.learning.qlearning import QLearner
    from varauto.smdp.world import make_world

    world = make_world(map_name)
    session = RobotSession(world, QLearner(world.task(), seed=0))
    while session.event_seq < 40 and session.time < 3600:
        session.tick(0.25)
    return session


def _frame_ways(session: Any) -> dict[str, Callable[[], str]]:
    """Build and encode one frame: the old way, as the loop does, and with every part new."""
    from dataclasses import asdict

    from varauto.commands import views
    from varauto.interfaces.web.frames import FrameEncoder
    from varauto.interfaces.web.viewers import Client

    encoder, client = FrameEncoder(), Client(send=_unused)
    extra = {"type": "frame", "session": "bench", "job": None, "task_problem": None,
             "frame": 1}

    def every_frame() -> str:  # before: every part and the last 30 events in every frame
        frame = {**views.frame(session), **extra}
        frame["events"] = [asdict(e) for e in list(session.events)[-views.FRAME_EVENTS :]]
        return json.dumps(frame)

    def once() -> str:  # now: each event once, each slow part when it changed
        text, parts = encoder.encode(session, extra)
        client.offer_frame(text, views.events_after(session, session.event_seq), parts)
        return client.take_frame()

    def all_new() -> str:  # the worst case: every slow part changed since the last frame
        fresh, viewer = FrameEncoder(), Client(send=_unused)
        text, parts = fresh.encode(session, extra)
        viewer.offer_frame(text, views.events_after(session, session.event_seq), parts)
        return viewer.take_frame()

    return {"every_frame": every_frame, "once": once, "all_parts": all_new}


def frame_cost(map_name: str, rounds: int = 7, per_round: int = 300,
               live_frames: int = 640) -> dict[str, Any]:
    """Cost and size of one frame, each way (:func:`_frame_ways`), on a still session
    (median of interleaved rounds) and while the robot runs at x4 (``live_frames`` ticks of
    1/32 s, each way timed on the same states)."""
    session = _office_session(map_name)
    ways = _frame_ways(session)
    times: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(rounds):
        for name, build in ways.items():
            start = time.perf_counter()
            for _ in range(per_round):
                build()
            times[name].append((time.perf_counter() - start) / per_round)
    us = {name: statistics.median(t) * 1e6 for name, t in times.items()}
    size = {name: len(build()) for name, build in ways.items()}
    logged = session.event_seq
    live = _live_cost(session, ways, live_frames)
    return {
        "map": map_name,
        "events_logged": logged,
        "every_frame_us": us["every_frame"],
        "once_us": us["once"],
        "all_parts_us": us["all_parts"],
        "speedup": us["every_frame"] / us["once"],
        "every_frame_bytes": size["every_frame"],
        "once_bytes": size["once"],
        "all_parts_bytes": size["all_parts"],
        "size_ratio": size["once"] / size["every_frame"],
        "live": live,
        "targets": {"speedup": TARGET_FRAME_SPEEDUP, "size_ratio": TARGET_FRAME_SIZE},
    }


def _live_cost(session: Any, ways: dict[str, Callable[[], str]], frames: int) -> dict[str, Any]:
    """Mean cost and size of a frame while the session runs at x4, the old way and now."""
    session.set_speed(4.0)
    spent = {"every_frame": 0.0, "once": 0.0}
    sizes = {"every_frame": 0, "once": 0}
    for _ in range(frames):
        session.advance(1 / 32)
        for name in spent:
            start = time.perf_counter()
            text = ways[name]()
            spent[name] += time.perf_counter() - start
            sizes[name] += len(text)
    old, new = spent["every_frame"] / frames, spent["once"] / frames
    return {"frames": frames, "speed": 4.0, "every_frame_us": old * 1e6, "once_us": new * 1e6,
            "speedup": old / new, "every_frame_bytes": sizes["every_frame"] / frames,
            "once_bytes": sizes["once"] / frames,
            "size_ratio": sizes["once"] / sizes["every_frame"]}


async def _train_job(port: int, episodes: int) -> dict[str, Any]:
    """Time a training job of ``episodes`` episodes from the ``train`` message to its end,
    counting the frames a watching client gets meanwhile and the longest gap between two
    (target: frames still flowing, no gap above ``TARGET_P95_MS``).

    The session forgets what it learned first (**Forget**), so the job starts from scratch
    like a newcomer's first **Train**: its first episodes are the longest.
    """
    import websockets

    async with websockets.connect(f"ws://127.0.0.1:{port}/ws", max_size=2**24) as ws:
        await ws.recv()  # hello
        await ws.send(json.dumps({"type": "reset", "learning": True}))
        while (msg := json.loads(await ws.recv())).get("type") != "frame" or msg["episode"]:
            pass
        start, last, gap, frames, end = time.perf_counter(), None, 0.0, 0, None
        await ws.send(json.dumps({"type": "train", "episodes": episodes}))
        while end is None:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 120))
            now = time.perf_counter()
            if msg.get("type") == "frame":
                frames += 1
                gap, last = max(gap, now - (last or start)), now
            elif msg.get("type") == "progress" and msg.get("kind") == "train" and msg["finished"]:
                end, done = now, msg["done"]
            elif msg.get("type") == "error":
                raise RuntimeError(f"the training job failed: {msg['detail']}")
        seconds = end - start
        return {"episodes": done, "seconds": round(seconds, 3),
                "episodes_per_s": round(done / seconds), "frames": frames,
                "frames_per_s": round(frames / seconds, 1),
                "longest_frame_gap_ms": round(gap * 1e3, 1),
                "targets": {"episodes": TARGET_TRAIN_EPISODES, "seconds": TARGET_TRAIN_S,
                            "gap_ms": TARGET_P95_MS}}


def run(bench: WebBench | None = None,
        progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Measure every client count of ``bench``; a JSON-able report with the machine."""
    bench = bench or WebBench()
    results = []
    from varauto.interfaces.web.background import BackgroundServer, free_port
    from varauto.interfaces.web.config import ServerConfig

    config = ServerConfig(map=bench.map, db=":memory:", port=free_port(), save_every_s=3600,
                          build_first=True)
    with BackgroundServer(config) as server:
        for n in bench.clients:
            if progress is not None:
                progress(f"{n} client(s)")
            results.append(asyncio.run(_measure(server.port, n, bench)))
        if progress is not None:
            progress(f"a training job of {bench.train_episodes} episodes")
        train = asyncio.run(_train_job(server.port, bench.train_episodes))
    return {
        "benchmark": "web",
        "machine": machine_info(),
        "map": bench.map,
        "server_fps": config.fps,
        "seconds": bench.seconds,
        "trials": bench.trials,
        "targets": {"fps": TARGET_FPS, "p95_ms": TARGET_P95_MS},
        "results": results,
        "train_job": train,
        "frame_cost": frame_cost(bench.map, bench.frame_rounds),
    }
