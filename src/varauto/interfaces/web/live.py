"""Live sessions: one simulation loop per robot session, broadcasting frames to its viewers.

A :class:`LiveSession` owns a :class:`~varauto.commands.session.RobotSession` and the lock
that protects it. Its loop ticks the session at a fixed rate in wall-clock time and offers
each frame to every connected :class:`Client`; a client sends only the newest frame, so a
slow browser never slows the others. Heavy work (rebuilding the supervisor when a zone
changes, training many episodes, stepping) runs in a worker thread, holding the lock only
for short slices, while the loop keeps sending frames with the job's progress.
The :class:`Hub` opens sessions by map and robot, resuming them from the :class:`Store`.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from varauto.commands.autonomy import SessionSettings
from varauto.commands.joystick import JoystickCommand
from varauto.commands.session import RobotSession, rebuilt_supervisor
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.interfaces.web import messages as m
from varauto.interfaces.web.store import RESUME_EVENTS, Store
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps import builtin_names
from varauto.maps.grid import GridMap
from varauto.rendering.scene import map_scene
from varauto.smdp.world import make_world
from varauto.supervisor.verdicts import Verdict

log = logging.getLogger(__name__)
ROBOTS = ("wheeled", "legged")
FIELD_MAX_CELLS = 160
"""A field overlay is sampled down to at most this many cells per side."""
TRAIN_SLICE_S = 0.01
"""Training holds the session's lock for at most about this long at a time."""


@dataclass(frozen=True)
class ServerConfig:
    """How the web app runs."""

    map: str = "office"
    """The map the server opens first: a built-in name or a map file."""
    robot: str = "wheeled"
    """``wheeled`` or ``legged``."""
    db: str | Path = "varauto-sessions.sqlite"
    """The SQLite file sessions are stored in (``:memory:`` keeps nothing)."""
    host: str = "127.0.0.1"
    port: int = 8000
    token: str | None = None
    """Required on every request when set (it is whenever the host is not loopback)."""
    fps: float = 32.0
    """State frames per second sent to every viewer."""
    speed: float = 1.0
    """Simulation speed of a new session."""
    seed: int = 0
    """Seed of a new session's learner."""
    save_every_s: float = 2.0
    """How often a changed session is written to the store."""
    learn: LearnSettings = field(default_factory=LearnSettings)
    """Learning settings of a new session."""
    session: SessionSettings = field(default_factory=SessionSettings)
    """Settings of a new live session."""


def map_key(source: str) -> str:
    """The name a map is known by: a built-in name, or a map file's stem."""
    return Path(source).stem if source not in builtin_names() else source


def session_id(map_name: str, robot: str) -> str:
    return f"{map_name}-{robot}"


class Client:
    """One browser tab: its own outbox, and the newest frame waiting to be sent."""

    def __init__(self, send: Callable[[str], Any]) -> None:
        self._send = send
        self.outbox: deque[str] = deque(maxlen=256)
        self.frame: str | None = None
        self.wake = asyncio.Event()
        self.frames_sent = 0

    def post(self, message: dict[str, Any]) -> None:
        """Queue a message for this client (never dropped in favour of frames)."""
        self.outbox.append(json.dumps(message))
        self.wake.set()

    def offer_frame(self, text: str) -> None:
        """Replace the waiting frame with a newer one."""
        self.frame = text
        self.wake.set()

    async def pump(self) -> None:
        """Send queued messages, then the newest frame, until the connection fails."""
        try:
            while True:
                await self.wake.wait()
                self.wake.clear()
                while self.outbox:
                    await self._send(self.outbox.popleft())
                if self.frame is not None:
                    text, self.frame = self.frame, None
                    await self._send(text)
                    self.frames_sent += 1
        except Exception:  # noqa: BLE001 - a closed socket ends this client only
            return


def verdict_reply(command: str, verdict: Verdict) -> dict[str, Any]:
    return {"type": "verdict", "command": command, **verdict.to_dict()}


def field_overlay(grid: GridMap, values: np.ndarray) -> dict[str, Any]:
    """A controller's field for the page: the scene's field dict, sampled to stay small.

    Like ``map_scene(grid, field=...)["field"]`` (``values``, ``min_positive``, ``max``),
    plus ``stride``: each value covers ``stride x stride`` cells from the top-left.
    """
    stride = max(1, int(np.ceil(max(grid.shape) / FIELD_MAX_CELLS)))
    sampled = np.asarray(values, dtype=float)[::stride, ::stride]
    sampled = np.where(np.isfinite(sampled), sampled, 0.0)
    positive = sampled[sampled > 0]
    return {
        "values": [[float(f"{v:.3e}") for v in row] for row in sampled],
        "min_positive": float(positive.min()) if positive.size else None,
        "max": float(sampled.max()),
        "stride": stride,
    }


class LiveSession:
    """A robot session that runs, is watched and is commanded, and saves itself."""

    def __init__(
        self, sid: str, map_name: str, robot: str, session: RobotSession, store: Store,
        config: ServerConfig,
    ) -> None:
        self.sid, self.map_name, self.robot = sid, map_name, robot
        self.session, self.store, self.config = session, store, config
        self.lock = threading.RLock()
        self.clients: set[Client] = set()
        self.job: dict[str, Any] | None = None
        self.scene = map_scene(session.world.grid)
        self.frames = 0
        self._saved_seq = session.event_seq
        self._task: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._saving = False

    # ----------------------------------------------------------------- viewers
    def hello(self, maps: list[str]) -> dict[str, Any]:
        with self.lock:
            trail = [list(p) for p in self.session.trail]
        return {
            "type": "hello", "session": self.sid, "map": self.map_name, "robot": self.robot,
            "maps": maps, "robots": list(ROBOTS), "fps": self.config.fps,
            "scene": self.scene, "trail": trail,
        }

    def attach(self, client: Client, maps: list[str]) -> LiveSession:
        self.clients.add(client)
        client.post(self.hello(maps))
        return self

    def detach(self, client: Client) -> None:
        self.clients.discard(client)

    def broadcast(self, message: dict[str, Any]) -> None:
        for client in list(self.clients):
            client.post(message)

    def _broadcast_threadsafe(self, message: dict[str, Any]) -> None:
        if self._loop is not None:
            self._loop.call_soon_threadsafe(self.broadcast, message)

    # -------------------------------------------------------------------- loop
    def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._task = asyncio.create_task(self._run(), name=f"varauto-loop-{self.sid}")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
        await asyncio.get_running_loop().run_in_executor(None, self.save)

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.fps
        last = next_at = loop.time()
        last_save = time.monotonic()
        while True:
            now = loop.time()
            self._tick(min(now - last, 0.25))
            last = now
            if time.monotonic() - last_save >= self.config.save_every_s and not self._saving:
                last_save = time.monotonic()
                self._saving = True
                loop.run_in_executor(None, self.save)
            next_at += period
            delay = next_at - loop.time()
            if delay < -period:  # fell behind (e.g. the machine was busy): do not catch up
                next_at = loop.time()
            await asyncio.sleep(max(0.0, delay))

    def _tick(self, wall_dt: float) -> None:
        with self.lock:
            self.session.advance(wall_dt)
            frame = self.session.frame()
        frame["type"], frame["session"], frame["job"] = "frame", self.sid, self.job
        self.frames += 1
        frame["frame"] = self.frames
        text = json.dumps(frame)
        for client in list(self.clients):
            client.offer_frame(text)

    def save(self) -> None:
        """Write what changed since the last save (journal, events, a snapshot)."""
        try:
            with self.lock:
                s = self.session
                records = s.take_journal()
                events = [asdict(e) for e in s.events if e.seq > self._saved_seq]
                snapshot = s.snapshot()
                self._saved_seq = s.event_seq
            self.store.save(self.sid, records, events, snapshot)
        finally:
            self._saving = False

    # ---------------------------------------------------------------- messages
    async def handle(self, client: Client, text: str | bytes, hub: Hub) -> LiveSession:
        """Execute one message from ``client``; returns the session it now watches."""
        try:
            msg = m.parse_message(text)
        except m.InvalidMessage as err:
            client.post(m.error_reply(err.detail))
            return self
        try:
            return await self._dispatch(client, msg, hub)
        except (ValueError, KeyError) as err:
            client.post(m.error_reply(str(err).strip("'\""), error="rejected"))
        except Exception as err:  # noqa: BLE001 - a failed command must not end the socket
            log.exception("message %s failed", type(msg).__name__)
            client.post(m.error_reply(f"{type(err).__name__}: {err}", error="internal"))
        return self

    async def _dispatch(self, client: Client, msg: Any, hub: Hub) -> LiveSession:
        s = self.session
        if isinstance(msg, m.Subgoal | m.Action):
            cmd = SubgoalCommand(msg.via) if isinstance(msg, m.Subgoal) else ActionCommand(msg.via)
            with self.lock:
                verdict = s.command(cmd)
            client.post(verdict_reply(cmd.name, verdict))
        elif isinstance(msg, m.Joystick):
            stick = JoystickCommand(msg.dx, msg.dy)
            with self.lock:
                verdict = s.command(stick)
            if not verdict.accepted:
                client.post(verdict_reply(stick.name, verdict))
        elif isinstance(msg, m.Task):
            with self.lock:
                verdict = s.set_task(msg.goal)
            client.post(verdict_reply(f"task: reach {msg.goal}", verdict))
        elif isinstance(msg, m.SetAutonomy):
            with self.lock:
                s.set_autonomy(msg.level)
        elif isinstance(msg, m.Pause):
            with self.lock:
                s.pause(not s.paused if msg.paused is None else msg.paused)
        elif isinstance(msg, m.Speed):
            with self.lock:
                s.set_speed(msg.speed)
        elif isinstance(msg, m.Reset):
            with self.lock:
                s.reset(learning=msg.learning)
            self.broadcast({"type": "trail", "trail": []})
        elif isinstance(msg, m.FieldRequest):
            client.post(self._field(msg.via))
        elif isinstance(msg, m.Step):
            await self.run_job("step", 1, lambda progress: self._locked(s.step))
        elif isinstance(msg, m.Train):
            await self.run_job("train", msg.episodes, lambda p: self._train(msg.episodes, p))
        elif isinstance(msg, m.SetZone):
            await self.run_job("zone", 1, lambda p: self._zone(msg.name, msg.active))
            self.broadcast({"type": "scene", "scene": self.scene})
        elif isinstance(msg, m.Choose):
            target = await hub.open(msg.map or self.map_name, msg.robot or self.robot,
                                    notify=client)
            if target is not self:
                self.detach(client)
                return target.attach(client, hub.map_names())
        return self

    def _locked(self, fn: Callable[[], Any]) -> Any:
        with self.lock:
            return fn()

    def _field(self, via: str | None) -> dict[str, Any]:
        if via is None:
            return {"type": "field", "via": None, "field": None}
        with self.lock:
            sup = self.session.world.supervisor
            if via not in sup.grid.via_points:
                raise ValueError(f"no via point {via!r}")
            values, grid = sup.fields.get(via), sup.grid
        if values is None:
            raise ValueError(f"{via} has no controller (it lies in an obstacle or zone)")
        return {"type": "field", "via": via, "field": field_overlay(grid, values)}

    def _zone(self, name: str, active: bool) -> None:
        with self.lock:
            world = self.session.world
        sup = rebuilt_supervisor(world, name, active)  # the slow part, outside the lock
        with self.lock:
            self.session.set_zone(name, active, supervisor=sup)
            self.scene = map_scene(self.session.world.grid)

    def _train(self, episodes: int, progress: Callable[[int], None]) -> None:
        done = reached = 0
        while done < episodes:
            with self.lock:
                t0 = time.perf_counter()
                while done < episodes and time.perf_counter() - t0 < TRAIN_SLICE_S:
                    reached += self.session.train(1)
                    done += 1
            progress(done)
            time.sleep(0)  # let the loop take the lock
        with self.lock:
            s = self.session
            s.note("train", f"trained {episodes} episodes fast, {reached} reached {s.goal}; "
                            f"{s.learner.episodes} episodes in all")

    async def run_job(self, kind: str, total: int,
                      work: Callable[[Callable[[int], None]], Any]) -> None:
        """Run ``work`` in a worker thread, with progress in every frame; one job at a time."""
        if self.job is not None:
            raise ValueError(f"busy: {self.job['kind']} is running; try again when it ends")
        job = {"kind": kind, "done": 0, "total": total}
        self.job = job

        def progress(done: int) -> None:
            job["done"] = done

        self.broadcast({"type": "progress", **job, "finished": False})
        try:
            await asyncio.get_running_loop().run_in_executor(None, work, progress)
        finally:
            job["done"] = total
            self.job = None
            self.broadcast({"type": "progress", **job, "finished": True})


class Hub:
    """The live sessions of one server, opened by map and robot and resumed from the store."""

    def __init__(self, config: ServerConfig, store: Store) -> None:
        self.config, self.store = config, store
        self.maps: dict[str, str] = {name: name for name in builtin_names()}
        self.maps[map_key(config.map)] = config.map
        self.primary = session_id(map_key(config.map), config.robot)
        self.sessions: dict[str, LiveSession] = {}
        self._opening: dict[str, asyncio.Future[LiveSession]] = {}

    def map_names(self) -> list[str]:
        return sorted(self.maps)

    async def open(self, map_name: str, robot: str, notify: Client | None = None) -> LiveSession:
        """The live session of ``map_name`` and ``robot``: running, resumed, or new."""
        if map_name not in self.maps:
            raise ValueError(f"unknown map {map_name!r} (maps: {', '.join(self.map_names())})")
        if robot not in ROBOTS:
            raise ValueError(f"unknown robot {robot!r} (robots: {', '.join(ROBOTS)})")
        sid = session_id(map_name, robot)
        if sid in self.sessions:
            return self.sessions[sid]
        if sid in self._opening:
            return await self._opening[sid]
        loop = asyncio.get_running_loop()
        future: asyncio.Future[LiveSession] = loop.create_future()
        self._opening[sid] = future
        if notify is not None:
            notify.post({"type": "progress", "kind": "open", "done": 0, "total": 1,
                         "finished": False, "text": f"building {map_name} for the {robot} robot"})
        try:
            session = await loop.run_in_executor(None, self._build, sid, map_name, robot)
            live = LiveSession(sid, map_name, robot, session, self.store, self.config)
            live.start()
            self.sessions[sid] = live
            future.set_result(live)
            return live
        except BaseException as err:
            future.set_exception(err)
            future.exception()  # retrieved: waiters get it, nobody is warned twice
            raise
        finally:
            del self._opening[sid]
            if notify is not None:
                notify.post({"type": "progress", "kind": "open", "done": 1, "total": 1,
                             "finished": True})

    async def session_by_id(self, sid: str | None) -> LiveSession:
        """A stored or running session by id (the primary one for ``None``)."""
        sid = sid or self.primary
        if sid in self.sessions:
            return self.sessions[sid]
        info = self.store.session(sid)
        if info is None:
            raise KeyError(f"no session {sid!r}")
        return await self.open(info["map"], info["robot"])

    def _build(self, sid: str, map_name: str, robot: str) -> RobotSession:
        info = self.store.session(sid)
        if info is None:
            settings = {"seed": self.config.seed, "learn": self.config.learn.to_dict(),
                        "session": asdict(self.config.session)}
            self.store.create(sid, map_name, robot, settings)
            info = {"settings": settings}
        session = new_session(self.maps[map_name], robot, info["settings"])
        snapshot = self.store.latest_snapshot(sid)
        if snapshot is None:
            session.speed = self.config.speed
            return session
        try:
            session.restore(snapshot, self.store.events(sid, last=RESUME_EVENTS))
        except (KeyError, ValueError) as err:  # the map changed since: keep it, start anew
            kept = self.store.archive(sid)
            log.warning("session %s no longer fits its map (%s); kept as %s", sid, err, kept)
            return self._build(sid, map_name, robot)
        return session

    async def close(self) -> None:
        for live in list(self.sessions.values()):
            await live.stop()
        self.sessions.clear()


def new_session(source: str, robot: str, settings: dict[str, Any]) -> RobotSession:
    """A fresh robot session of a map and robot with stored settings (for new and replay)."""
    from varauto.commands.autonomy import Autonomy

    world = make_world(source, robot)
    learn = LearnSettings.from_dict(settings.get("learn", {}))
    raw = dict(settings.get("session", {}))
    if "autonomy" in raw:
        raw["autonomy"] = Autonomy(raw["autonomy"])
    learner = QLearner(world.task(), learn, int(settings.get("seed", 0)))
    return RobotSession(world, learner, SessionSettings(**raw))
