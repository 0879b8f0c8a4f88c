"""Live sessions: one simulation loop per robot session, broadcasting frames to its viewers.

A :class:`LiveSession` owns a :class:`~varauto.commands.session.RobotSession` and the lock
that protects it. Its loop ticks the session at a fixed rate in wall-clock time and offers
each frame to every connected :class:`Client`; a client sends only the newest frame, so a
slow browser never slows the others. Heavy work (rebuilding the supervisor when a zone
changes, training many episodes, stepping) runs in a worker thread, holding the lock only
for short slices, while the loop keeps sending frames with the job's progress.
The hub (:mod:`varauto.interfaces.web.hub`) opens them by map and robot.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import TYPE_CHECKING, Any

from varauto.commands import persistence, training, views
from varauto.commands.joystick import JoystickCommand
from varauto.commands.session import RobotSession
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.interfaces.web import messages as m
from varauto.interfaces.web.config import ROBOTS, ServerConfig
from varauto.interfaces.web.frames import FrameEncoder
from varauto.interfaces.web.store import Store
from varauto.interfaces.web.viewers import Client, field_overlay, verdict_reply, world_direction
from varauto.rendering.scene import map_scene

if TYPE_CHECKING:
    from varauto.interfaces.web.hub import Hub

log = logging.getLogger(__name__)
TRAIN_SLICE_S = 0.01
"""Training holds the session's lock for at most about this long at a time."""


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
        self._interrupt = threading.Event()
        self._job_task: asyncio.Task[None] | None = None
        self.scene = map_scene(session.world.grid)
        self.frames = 0
        self.encoder = FrameEncoder()
        self._task_key: tuple[Any, ...] | None = None
        self.task_problem: str | None = None
        """Why the current task cannot be done (``World.task_problem``), or ``None``."""
        self._saved_seq = session.event_seq
        self._sent_seq = session.event_seq  # events up to here are in the viewers' queues
        self._task: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._saving = False
        self._saved_snapshot: dict[str, Any] | None = None
        """The snapshot last written: a save with nothing new writes nothing."""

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
        with self.lock:
            client.events.clear()  # a new viewer starts with the recent log
            recent = views.events_after(self.session, 0)
            client.events.extend(e for e in recent if e["seq"] <= self._sent_seq)
            client.have.clear()  # its first frame of this session carries every part
        client.frame = None  # a frame of the session it watched until now would follow hello
        self.clients.add(client)
        client.watching = self
        client.post(self.hello(maps))
        return self

    def detach(self, client: Client) -> None:
        self.clients.discard(client)
        if client.watching is self:
            client.watching = None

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
        self._loop.run_in_executor(None, training.warm_up, self.session)  # off the loop

    async def stop(self) -> None:
        self._interrupt.set()
        if self._job_task is not None:
            await asyncio.gather(self._job_task, return_exceptions=True)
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
            try:
                self._tick(min(now - last, 0.25))
            except Exception as err:  # noqa: BLE001 - the loop must outlive a bug in a tick
                log.exception("session %s: tick failed; paused", self.sid)
                with self.lock:
                    self.session.paused = True
                self.broadcast(m.error_reply(f"the simulation stopped on an error and was "
                                             f"paused: {type(err).__name__}: {err}", "internal"))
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
        self.frames += 1
        with self.lock:
            self.session.advance(wall_dt)
            self._check_task()
            extra = {"type": "frame", "session": self.sid, "job": self.job,
                     "task_problem": self.task_problem, "frame": self.frames}
            text, parts = self.encoder.encode(self.session, extra)
            events = views.events_after(self.session, self._sent_seq)
            self._sent_seq = self.session.event_seq
        for client in list(self.clients):
            client.offer_frame(text, events, parts)

    def _check_task(self) -> None:
        """Ask again whether the task can be done, when the task or a zone has changed
        (38 ms on the building map, so not every frame)."""
        s = self.session
        task = (s.start, s.goal, tuple(z.active for z in s.world.grid.zones))
        if task != self._task_key:
            self._task_key = task
            self.task_problem = s.world.task_problem(s.start, s.goal)

    def save(self) -> None:
        """Write what changed since the last save (journal, events, a snapshot); nothing
        when nothing did (a paused session that nobody commands)."""
        records: list[dict[str, Any]] = []
        saved_seq = self._saved_seq
        try:
            with self.lock:
                s = self.session
                records = s.take_journal()
                events = [asdict(e) for e in s.events if e.seq > self._saved_seq]
                snapshot = persistence.snapshot(s)
                self._saved_seq = s.event_seq
            if records or events or snapshot != self._saved_snapshot:
                self.store.save(self.sid, records, events, snapshot)
                self._saved_snapshot = snapshot
        except Exception:  # noqa: BLE001 - keep what was not written for the next save
            log.exception("session %s: saving failed; will retry", self.sid)
            with self.lock:
                self.session.journal[:0] = records
                self._saved_seq = saved_seq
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
            client.post(m.error_reply(m.error_text(err), error="rejected"))
        except Exception as err:  # noqa: BLE001 - a failed command must not end the socket
            log.exception("message %s failed", type(msg).__name__)
            client.post(m.error_reply(f"{type(err).__name__}: {err}", error="internal"))
        return self

    async def _dispatch(self, client: Client, msg: Any, hub: Hub) -> LiveSession:
        s = self.session
        if isinstance(msg, INTERRUPTS) and self.job is not None and self.job["kind"] == "train":
            self._interrupt.set()  # the user takes over: the training stops at its next slice
        if isinstance(msg, m.Subgoal | m.Action):
            cmd = SubgoalCommand(msg.via) if isinstance(msg, m.Subgoal) else ActionCommand(msg.via)
            with self.lock:
                verdict = s.command(cmd)
            client.post(verdict_reply(cmd.name, verdict))
        elif isinstance(msg, m.Joystick):
            stick = JoystickCommand(*world_direction(s.world.grid, msg.dx, msg.dy))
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
            self.run_job("step", 1, lambda progress: self._locked(s.step), client)
        elif isinstance(msg, m.Train):
            self.run_job("train", msg.episodes, lambda p: self._train(msg.episodes, p), client)
        elif isinstance(msg, m.SetZone):
            self.run_job("zone", 1, lambda p: self._zone(msg.name, msg.active), client,
                         then=lambda: self.broadcast({"type": "scene", "scene": self.scene}))
        elif isinstance(msg, m.Choose):
            client.choice += 1
            client.choosing = asyncio.create_task(self._choose(client, msg, hub, client.choice))
        return self

    async def _choose(self, client: Client, msg: m.Choose, hub: Hub, choice: int) -> None:
        """Switch ``client`` to the chosen session once it is open, unless it chose again.

        Opening runs aside (a big map takes a while), so the tab keeps watching and
        commanding this session meanwhile, and a later choice (going back, say) wins: the
        tab then hears nothing more of this one.
        """
        def tell(message: dict[str, Any]) -> None:
            if client.choice == choice:
                client.post(message)

        try:
            target = await hub.open(msg.map or self.map_name, msg.robot or self.robot,
                                    notify=tell)
        except (ValueError, KeyError) as err:
            tell(m.error_reply(m.error_text(err), error="rejected"))
            return
        except Exception as err:  # noqa: BLE001 - a failed build must not go unseen
            log.exception("opening %s/%s failed", msg.map, msg.robot)
            tell(m.error_reply(f"{type(err).__name__}: {err}", error="internal"))
            return
        if client.choice != choice or client.watching is None:
            return  # chosen again meanwhile, or the tab has gone
        tell({"type": "progress", "kind": "open", "done": 1, "total": 1, "finished": True})
        client.watching.detach(client)
        target.attach(client, hub.map_names())  # hello again, even to the same session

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
            current = self.session.world.supervisor
        sup = current.with_zone(name, active)  # the slow part, outside the lock
        with self.lock:
            self.session.set_zone(name, active, supervisor=sup)
            self.scene = map_scene(self.session.world.grid)

    def _train(self, episodes: int, progress: Callable[[int], None]) -> None:
        """Train ``episodes`` autonomous episodes in slices of about :data:`TRAIN_SLICE_S`
        under the lock, so frames go on; a user who takes over stops it at the next slice.

        Each slice is one ``session.train(k)`` (the compiled episode loop when it applies,
        ``commands.episodes.train``; one journal record), ``k`` adapted to fill the slice.
        """
        done = reached = 0
        batch = 1
        while done < episodes and not self._interrupt.is_set():
            k = min(batch, episodes - done)
            with self.lock:
                t0 = time.perf_counter()
                reached += self.session.train(k)
                took = time.perf_counter() - t0
            done += k
            progress(done)
            batch = next_batch(k, took)
            time.sleep(0)  # let the loop take the lock
        with self.lock:
            s = self.session
            how = "fast" if done == episodes else f"of {episodes} (interrupted: you took over)"
            s.note("train", f"trained {done} episodes {how}, {reached} reached {s.goal}; "
                            f"{s.learner.episodes} episodes in all")

    def run_job(self, kind: str, total: int, work: Callable[[Callable[[int], None]], Any],
                client: Client | None = None, then: Callable[[], None] | None = None) -> None:
        """Start ``work`` in a worker thread, with progress in every frame; one job at a time.

        The job runs as a task, so the socket that started it goes on reading: a pause or a
        steering command interrupts a training job (:data:`INTERRUPTS`). An error of the
        job is sent to ``client``; ``then`` runs when the job has succeeded.
        """
        if self.job is not None:
            raise ValueError(f"busy: {self.job['kind']} is running; try again when it ends")
        job: dict[str, Any] = {"kind": kind, "done": 0, "total": total}
        self.job = job
        self._interrupt.clear()

        def progress(done: int) -> None:
            job["done"] = done

        self.broadcast({"type": "progress", **job, "finished": False})
        self._job_task = asyncio.create_task(self._run_job(job, work, progress, client, then))

    async def _run_job(self, job: dict[str, Any], work: Callable[..., Any],
                       progress: Callable[[int], None], client: Client | None,
                       then: Callable[[], None] | None) -> None:
        try:
            await asyncio.get_running_loop().run_in_executor(None, work, progress)
            if then is not None:
                then()
        except (ValueError, KeyError) as err:
            if client is not None:
                client.post(m.error_reply(m.error_text(err), error="rejected"))
        except Exception as err:  # noqa: BLE001 - a failed job must not end the session
            log.exception("job %s failed", job["kind"])
            if client is not None:
                client.post(m.error_reply(f"{type(err).__name__}: {err}", error="internal"))
        finally:
            interrupted = job["done"] < job["total"] and self._interrupt.is_set()
            job["done"] = job["done"] if interrupted else job["total"]
            self.job = None
            self.broadcast({"type": "progress", **job, "finished": True,
                            "interrupted": interrupted})


def next_batch(done: int, took: float, slice_s: float = TRAIN_SLICE_S) -> int:
    """Episodes for the next training slice: what fills ``slice_s`` at the rate of the last
    one (``done`` episodes in ``took`` seconds), at most twice as many, at least 1."""
    if took * 2 <= slice_s:
        return 2 * done
    return max(1, min(2 * done, int(done * slice_s / took)))


INTERRUPTS = (m.Pause, m.Joystick, m.Subgoal, m.Action, m.Reset)
"""Messages that stop a running training job: the user takes over."""
