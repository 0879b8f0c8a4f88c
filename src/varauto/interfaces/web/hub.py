"""The hub: the live sessions of one server, opened by map and robot, resumed from the store."""

from __future__ import annotations

import asyncio
import json
import logging
from dataclasses import asdict
from typing import Any

from varauto.commands import persistence
from varauto.commands.autonomy import Autonomy, SessionSettings
from varauto.commands.session import RobotSession
from varauto.interfaces.web import messages as m
from varauto.interfaces.web.config import ROBOTS, ServerConfig, map_key, session_id
from varauto.interfaces.web.live import Client, LiveSession
from varauto.interfaces.web.store import RESUME_EVENTS, Store
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps import builtin_names
from varauto.smdp.world import make_world

log = logging.getLogger(__name__)
RESTORE_TRIES = 3
"""Snapshots tried, newest first, before a session that cannot be restored is kept aside."""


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
            text = f"opening map {map_name} for the {robot} robot"
            notify.post({"type": "progress", "kind": "open", "done": 0, "total": 1,
                         "finished": False, "text": text})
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
            self.store.create(sid, map_name, robot, self._settings())
            info = {"settings": self._settings()}
        try:
            session = new_session(self.maps[map_name], robot, info["settings"])
        except (TypeError, ValueError) as err:  # stored settings this varauto cannot use
            self.store.quarantine("sessions", sid, "settings", json.dumps(info["settings"]),
                                  f"unusable settings: {err}")
            info = {"settings": self._settings()}
            session = new_session(self.maps[map_name], robot, info["settings"])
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
                session = new_session(self.maps[map_name], robot, info["settings"])
                continue
            why = errors[0] if errors else "newer than the snapshot resumed from"
            if self.store.roll_back(sid, rid, records, f"could not be restored: {why}"):
                log.warning("session %s resumed from an older snapshot (%s)", sid, why)
            return session
        kept = self.store.archive(sid)  # the map changed since: keep it, start anew
        log.warning("session %s no longer fits its map (%s); kept as %s", sid, errors[0], kept)
        return self._build(sid, map_name, robot)

    def _settings(self) -> dict[str, Any]:
        """A new session's settings: the server's seed, learning and session settings."""
        return {"seed": self.config.seed, "learn": self.config.learn.to_dict(),
                "session": asdict(self.config.session)}

    async def close(self) -> None:
        for live in list(self.sessions.values()):
            await live.stop()
        self.sessions.clear()


def new_session(source: str, robot: str, settings: dict[str, Any]) -> RobotSession:
    """A fresh robot session of a map and robot with stored settings (for new and replay)."""
    world = make_world(source, robot)
    learn = LearnSettings.from_dict(settings.get("learn", {}))
    raw = dict(settings.get("session", {}))
    if "autonomy" in raw:
        raw["autonomy"] = Autonomy(raw["autonomy"])
    learner = QLearner(world.task(), learn, int(settings.get("seed", 0)))
    return RobotSession(world, learner, SessionSettings(**raw))
