"""The hub: the live sessions of one server, opened by map and robot, resumed from the store."""

from __future__ import annotations

import asyncio
import json
import logging
import re
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

from varauto.commands import persistence
from varauto.commands.autonomy import Autonomy, SessionSettings
from varauto.commands.session import RobotSession
from varauto.interfaces.web import messages as m
from varauto.interfaces.web.config import ROBOTS, ServerConfig, map_key, session_id
from varauto.interfaces.web.live import LiveSession
from varauto.interfaces.web.store import RESUME_EVENTS, Store
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps import builtin_names
from varauto.smdp.world import make_world

log = logging.getLogger(__name__)
RESTORE_TRIES = 3
"""Snapshots tried, newest first, before a session that cannot be restored is kept aside."""
PROGRESS_EVERY_S = 0.1
"""Opening a session tells its progress at most this often."""
Notify = Callable[[dict[str, Any]], None]
"""Where the progress of opening a session goes (a tab's ``Client.post``, say)."""
BuildProgress = Callable[[str], None]
"""``make_world``'s progress: one line per step of the build."""
_COUNT = re.compile(r"(\d[\d,]*) of (\d[\d,]*)")


class Hub:
    """The live sessions of one server, opened by map and robot and resumed from the store."""

    def __init__(self, config: ServerConfig, store: Store) -> None:
        self.config, self.store = config, store
        self.maps: dict[str, str] = {name: name for name in builtin_names()}
        self.maps[map_key(config.map)] = config.map
        self.primary = session_id(map_key(config.map), config.robot)
        self.sessions: dict[str, LiveSession] = {}
        self._opening: dict[str, asyncio.Future[LiveSession]] = {}
        self._watching: dict[str, list[Notify]] = {}
        """Who hears the progress of each session being opened."""
        self._latest: dict[str, dict[str, Any]] = {}
        """The last progress message of each session being opened, for a late watcher."""

    def map_names(self) -> list[str]:
        return sorted(self.maps)

    async def open(self, map_name: str, robot: str, notify: Notify | None = None) -> LiveSession:
        """The live session of ``map_name`` and ``robot``: running, resumed, or new.

        ``notify`` gets ``progress`` messages (``kind: "open"``) while a session is built,
        also when another caller started the build (it hears the latest step at once).
        """
        if map_name not in self.maps:
            raise ValueError(f"unknown map {map_name!r} (maps: {', '.join(self.map_names())})")
        if robot not in ROBOTS:
            raise ValueError(f"unknown robot {robot!r} (robots: {', '.join(ROBOTS)})")
        sid = session_id(map_name, robot)
        if sid in self.sessions:
            return self.sessions[sid]
        if sid in self._opening:
            return await self._join(sid, notify)
        loop = asyncio.get_running_loop()
        future: asyncio.Future[LiveSession] = loop.create_future()
        self._opening[sid] = future
        self._watching[sid] = [] if notify is None else [notify]
        text = f"opening map {map_name} for the {robot} robot"

        def tell(message: dict[str, Any]) -> None:
            self._latest[sid] = message
            for watcher in list(self._watching.get(sid, ())):
                watcher(message)

        tell({"type": "progress", "kind": "open", "done": 0, "total": 1, "finished": False,
              "text": text})
        progress = _progress_to(loop, tell, text)
        try:
            session = await loop.run_in_executor(None, self._build, sid, map_name, robot,
                                                 progress)
            live = LiveSession(sid, map_name, robot, session, self.store, self.config)
            live.start()
            self.sessions[sid] = live
            future.set_result(live)
            return live
        except BaseException as err:
            if not future.done():
                future.set_exception(err)
                future.exception()  # retrieved: waiters get it, nobody is warned twice
            raise
        finally:
            del self._opening[sid]
            tell({"type": "progress", "kind": "open", "done": 1, "total": 1, "finished": True})
            del self._watching[sid], self._latest[sid]

    async def _join(self, sid: str, notify: Notify | None) -> LiveSession:
        """Wait for the session being opened; ``notify`` hears its latest step at once."""
        if notify is not None:
            self._watching[sid].append(notify)
            notify(self._latest[sid])
        return await asyncio.shield(self._opening[sid])  # a waiter that goes stops no build

    async def session_by_id(self, sid: str | None, notify: Notify | None = None) -> LiveSession:
        """A stored or running session by id (the primary one for ``None``); ``notify``
        hears the progress of opening it (:meth:`open`)."""
        sid = sid or self.primary
        if sid in self.sessions:
            return self.sessions[sid]
        if sid in self._opening:  # the server's start, or another tab, is building it
            return await self._join(sid, notify)
        info = self.store.session(sid)
        if info is None:
            raise KeyError(f"no session {sid!r}")
        return await self.open(info["map"], info["robot"], notify=notify)

    def _build(self, sid: str, map_name: str, robot: str,
               progress: BuildProgress | None = None) -> RobotSession:
        info = self.store.session(sid)
        if info is None:
            self.store.create(sid, map_name, robot, self._settings())
            info = {"settings": self._settings()}
        try:
            session = new_session(self.maps[map_name], robot, info["settings"], progress)
        except (TypeError, ValueError) as err:  # stored settings this varauto cannot use
            self.store.quarantine("sessions", sid, "settings", json.dumps(info["settings"]),
                                  f"unusable settings: {err}")
            info = {"settings": self._settings()}
            session = new_session(self.maps[map_name], robot, info["settings"], progress)
        snapshots = self.store.snapshots(sid)
        if not snapshots:
            session.speed = self.config.speed
            return session
        events = self.store.events(sid, last=RESUME_EVENTS)
        errors = []
        for rid, records, snapshot in snapshots[:RESTORE_TRIES]:
            try:
                persistence.restore(session, snapshot, events)
            except (KeyError, ValueError, TypeError, AttributeError, IndexError) as err:
                errors.append(f"{type(err).__name__}: {m.error_text(err)}")
                session = new_session(self.maps[map_name], robot, info["settings"], progress)
                continue
            why = errors[0] if errors else "newer than the snapshot resumed from"
            if self.store.roll_back(sid, rid, records, f"could not be restored: {why}"):
                log.warning("session %s resumed from an older snapshot (%s)", sid, why)
            return session
        kept = self.store.archive(sid)  # the map changed since: keep it, start anew
        log.warning("session %s no longer fits its map (%s); kept as %s", sid, errors[0], kept)
        return self._build(sid, map_name, robot, progress)

    def _settings(self) -> dict[str, Any]:
        """A new session's settings: the server's seed, learning and session settings."""
        return {"seed": self.config.seed, "learn": self.config.learn.to_dict(),
                "session": asdict(self.config.session)}

    async def close(self) -> None:
        for live in list(self.sessions.values()):
            await live.stop()
        self.sessions.clear()


def new_session(source: str, robot: str, settings: dict[str, Any],
                progress: BuildProgress | None = None) -> RobotSession:
    """A fresh robot session of a map and robot with stored settings (for new and replay)."""
    world = make_world(source, robot, progress=progress)
    # stored before max_detour existed: the paper's bounds it learned with (LearnSettings)
    learn = LearnSettings.from_saved(settings["learn"]) if "learn" in settings else \
        LearnSettings()
    raw = dict(settings.get("session", {}))
    if "autonomy" in raw:
        raw["autonomy"] = Autonomy(raw["autonomy"])
    learner = QLearner(world.task(), learn, int(settings.get("seed", 0)))
    return RobotSession(world, learner, SessionSettings(**raw))


def _progress_to(loop: asyncio.AbstractEventLoop, tell: Notify, text: str) -> BuildProgress:
    """A build's progress callback (called in a worker thread) that tells ``tell`` on
    ``loop``: each new step, and how far a counted step is at most every
    :data:`PROGRESS_EVERY_S` seconds."""
    last_t, last_step = 0.0, ""

    def progress(stage: str) -> None:
        nonlocal last_t, last_step
        now, step = time.monotonic(), re.sub(r"[\d,]+", "#", stage)  # a new step: tell at once
        if now - last_t < PROGRESS_EVERY_S and step == last_step:
            return
        last_t, last_step = now, step
        loop.call_soon_threadsafe(tell, {"type": "progress", "kind": "open",
                                         **step_count(stage), "finished": False,
                                         "text": f"{text}: {stage}"})

    return progress


def step_count(stage: str) -> dict[str, int]:
    """``done`` and ``total`` of a build step saying "k of n" (0 of 0 when it says none)."""
    found = _COUNT.search(stage)
    if found is None:
        return {"done": 0, "total": 0}
    done, total = (int(g.replace(",", "")) for g in found.groups())
    return {"done": done, "total": total}
