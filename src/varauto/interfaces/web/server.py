"""The web app (FastAPI): the page, the WebSocket of every tab, and a REST API for agents.

* ``GET /`` the page, ``/static/...`` its files (all served from the package, nothing from
  the internet); ``GET /docs`` a local page describing the REST API from ``/openapi.json``
  (FastAPI's Swagger UI would load its JavaScript from a CDN, so it is off).
* ``WS /ws?session=ID`` state frames out, commands in (``docs/web.md``, "Protocol").
* ``/api/...`` status, policy, tasks and commands for a higher-level agent; sessions'
  export and replay.

Every request passes :class:`~varauto.interfaces.web.gate.AccessGate` first: a foreign
Host or Origin is refused, and on a non-loopback host the access token is needed.
"""

from __future__ import annotations

import asyncio
import logging
import re
import secrets
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from fastapi import FastAPI, HTTPException, Query, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, StreamingResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import iterate_in_threadpool

import varauto
from varauto.commands import persistence, views
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.interfaces.web import messages as m
from varauto.interfaces.web.bodies import (
    BodyLimit,
    OneAtATime,
    StrictJSONResponse,
    StrictRoute,
    validation_failed,
)
from varauto.interfaces.web.config import ServerConfig
from varauto.interfaces.web.gate import AccessGate, is_loopback
from varauto.interfaces.web.hub import Hub, new_session
from varauto.interfaces.web.live import LiveSession
from varauto.interfaces.web.store import Store
from varauto.interfaces.web.viewers import Client
from varauto.supervisor.verdicts import Reason, Verdict

log = logging.getLogger(__name__)
STATIC_DIR = Path(str(resources.files("varauto.interfaces.web") / "static"))


SHORT_TOKEN = 16
"""A given token with fewer characters than this gets a warning from ``varauto serve``: a new
one has 24 (18 random bytes), and anyone who reaches the port can try tokens."""


def token_for(host: str, token: str | None = None) -> str | None:
    """The access token a server on ``host`` needs: none on loopback, else ``token`` or new."""
    if is_loopback(host) and token is None:
        return None
    return token or secrets.token_urlsafe(18)


# ------------------------------------------------------------------------ the app
SessionParam = Annotated[str | None, Query(description="session id (default: the server's first)",
                                           max_length=400)]
NO_SESSION: dict[int | str, dict[str, Any]] = {404: {"description": "no such session"}}
REFUSED: dict[int | str, dict[str, Any]] = {
    404: {"description": "unknown session or via point"},
    409: {"description": "refused by the supervisor (reason inside)"},
    413: {"description": "the body is larger than 64 KiB"}}

STATUS_OF_REASON = {
    Reason.UNKNOWN_VIA_POINT: 404,
    Reason.FORBIDDEN_ZONE: 409,
    Reason.UNREACHABLE: 409,
    Reason.NOT_APPLICABLE: 409,
    Reason.NOT_AT_VIA_POINT: 409,
    Reason.COLLISION_IMMINENT: 409,
    Reason.AUTONOMY_LEVEL: 409,
}


def _refusal(command: str, verdict: Verdict) -> HTTPException:
    status = STATUS_OF_REASON.get(verdict.reason, 409) if verdict.reason else 409
    return HTTPException(status, detail={"command": command, **verdict.to_dict()})


def create_app(config: ServerConfig | None = None) -> Any:
    """The ASGI app of the web interface, behind the Host, Origin and token gate."""
    config = config or ServerConfig()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(config.db, keep_records=config.keep_records,
                      keep_bytes=config.keep_bytes)
        hub = Hub(config, store)
        app.state.store, app.state.hub = store, hub
        # The primary session is built while the server already answers: a big map takes a
        # while, and the page shows the build's progress (docs/web.md).
        opening = asyncio.create_task(hub.open(*_primary(hub), notify=_told(config.progress)))
        opening.add_done_callback(_log_failure)
        if config.build_first:
            await asyncio.shield(opening)
        try:
            yield
        finally:
            if not opening.done():
                opening.cancel()
            await asyncio.gather(opening, return_exceptions=True)
            await hub.close()
            store.close()

    app = FastAPI(
        title="varauto",
        version=varauto.__version__,
        summary="Watch a robot learn its task, and command it safely at every level.",
        docs_url=None,
        redoc_url=None,
        lifespan=lifespan,
        default_response_class=StrictJSONResponse,
    )
    app.router.route_class = StrictRoute
    app.add_exception_handler(RequestValidationError, validation_failed)
    app.state.config = config
    _routes(app)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.add_middleware(BodyLimit, limits={"/api/sessions/replay": config.max_replay_bytes})
    app.add_middleware(OneAtATime, paths={"/api/sessions/replay"},  # outside: before the body
                       detail="another replay is running; try again when it ends")
    return AccessGate(app, config.host, config.token, config.allowed_hosts)


def _told(progress: Callable[[str], None] | None) -> Callable[[dict[str, Any]], None] | None:
    """The primary session's build progress as lines for ``progress`` (the terminal of
    ``varauto serve``): each new step once."""
    if progress is None:
        return None
    last = ""

    def tell(message: dict[str, Any]) -> None:
        nonlocal last
        step = re.sub(r"[\d,]+", "#", message.get("text", ""))
        if message.get("text") and step != last:
            last = step
            progress(message["text"])

    return tell


def _log_failure(task: asyncio.Task[Any]) -> None:
    if not task.cancelled() and task.exception() is not None:
        log.error("building the primary session failed", exc_info=task.exception())


def _primary(hub: Hub) -> tuple[str, str]:
    name, robot = hub.primary.rsplit("-", 1)
    return name, robot


def _hub(app: FastAPI) -> Hub:
    return app.state.hub


def _routes(app: FastAPI) -> None:  # noqa: C901 - one place that lists every route
    @app.get("/", include_in_schema=False)
    async def page() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html")

    @app.get("/docs", include_in_schema=False)
    async def api_docs() -> FileResponse:
        return FileResponse(STATIC_DIR / "api.html")

    @app.websocket("/ws")
    async def socket(websocket: WebSocket, session: str | None = None) -> None:
        await websocket.accept()
        hub = _hub(app)
        client = Client(websocket.send_text)
        pump = asyncio.create_task(client.pump())
        try:
            live = await hub.session_by_id(session, notify=client.post)
        except (KeyError, ValueError) as err:
            client.post(m.error_reply(m.error_text(err), error="unknown-session"))
            live = await hub.session_by_id(None, notify=client.post)
        live.attach(client, hub.map_names())
        try:
            while True:
                message = await websocket.receive()
                if message["type"] == "websocket.disconnect":
                    break
                text = message.get("text")
                data = text if text is not None else message.get("bytes") or b""
                live = client.watching or live  # a `choose` may have switched it
                await live.handle(client, data, hub)
        finally:
            (client.watching or live).detach(client)
            pump.cancel()

    @app.get("/api/maps", summary="Maps and robots the server offers")
    async def maps() -> dict[str, Any]:
        hub = _hub(app)
        return {"maps": hub.map_names(), "robots": ["wheeled", "legged"],
                "primary": hub.primary, "running": sorted(hub.sessions)}

    @app.get("/api/status", summary="Pose, via point, episode and autonomy level",
             responses=NO_SESSION)
    async def status(session: SessionParam = None) -> Any:
        live = await _live(app, session)
        with live.lock:
            out = views.status(live.session)
        return {"session": live.sid, "map": live.map_name, "robot": live.robot, **out}

    @app.get("/api/policy", summary="Greedy next via point and Q-values per via point",
             responses=NO_SESSION)
    async def policy(session: SessionParam = None) -> Any:
        live = await _live(app, session)
        with live.lock:
            out = views.policy(live.session)
        return {"session": live.sid, **out}

    @app.post("/api/task", status_code=202, summary="Hand the robot a task: reach this goal",
              responses=REFUSED)
    async def task(body: m.TaskBody,
                   session: SessionParam = None) -> Any:
        live = await _live(app, session)
        with live.lock:
            verdict = live.session.set_task(body.goal)
        if not verdict.accepted:
            raise _refusal(f"task: reach {body.goal}", verdict)
        return {"session": live.sid, "goal": body.goal, **verdict.to_dict()}

    @app.post("/api/command", summary="A subgoal or action command, checked by the supervisor",
              responses=REFUSED)
    async def command(body: m.CommandBody,
                      session: SessionParam = None) -> Any:
        live = await _live(app, session)
        cmd = SubgoalCommand(body.via) if body.type == "subgoal" else ActionCommand(body.via)
        with live.lock:
            verdict = live.session.command(cmd)
        if not verdict.accepted:
            raise _refusal(cmd.name, verdict)
        return {"session": live.sid, "command": cmd.name, **verdict.to_dict()}

    @app.get("/api/sessions", summary="Stored sessions")
    async def sessions() -> Any:
        return {"sessions": app.state.store.sessions()}

    @app.get("/api/sessions/{sid}/export", summary="The whole session as JSON",
             responses=NO_SESSION)
    async def export(sid: str) -> Any:
        hub = _hub(app)
        if sid in hub.sessions:
            await asyncio.get_running_loop().run_in_executor(None, hub.sessions[sid].save)
        chunks = app.state.store.export_chunks(sid)
        if chunks is None:
            raise HTTPException(404, detail=f"no session {sid!r}")
        return StreamingResponse(iterate_in_threadpool(chunks), media_type="application/json")

    @app.post("/api/sessions/replay", summary="Replay an export on a fresh session and compare",
              responses={413: {"description": "the document is larger than the limit"},
                         422: {"description": "not an export, it does not fit its map, it "
                               "is more work than a replay may do, or the replay used up its "
                               "CPU time"},
                         429: {"description": "another replay is running"}})
    async def replay(doc: m.ExportBody) -> Any:
        hub = _hub(app)
        if doc.session.map not in hub.maps:
            raise HTTPException(422, detail=f"unknown map {doc.session.map!r}")
        problem = doc.work_problem()
        if problem is not None:
            raise HTTPException(422, detail=problem)
        try:
            return await asyncio.get_running_loop().run_in_executor(
                None, _replay, hub, doc, app.state.config.max_replay_cpu_s)
        except (KeyError, TypeError, ValueError, OverflowError, AttributeError) as err:
            raise HTTPException(422, detail=m.error_text(err)) from None


async def _live(app: FastAPI, session: str | None) -> LiveSession:
    try:
        return await _hub(app).session_by_id(session)
    except (KeyError, ValueError) as err:
        raise HTTPException(404, detail=m.error_text(err)) from None


def _replay(hub: Hub, body: m.ExportBody, cpu_s: float) -> dict[str, Any]:
    """Apply an export's journal to a fresh session; compare with the export's snapshot.

    Runs in a worker thread, and stops (``ValueError``) once it has used ``cpu_s`` seconds
    of that thread's CPU time: building the session, restoring the base, the journal.
    """
    check = cpu_budget(cpu_s)
    doc = body.model_dump()
    info = doc["session"]
    fresh = new_session(hub.maps[info["map"]], info["robot"], info.get("settings", {}))
    if doc.get("base") is not None:  # the journal before it was compacted into this snapshot
        persistence.restore(fresh, doc["base"]["snapshot"])
    check()
    applied = persistence.replay(fresh, doc.get("records", []), check)
    replayed = views.learning_state(fresh)
    snapshot = doc.get("snapshot")
    if snapshot is None:
        return {"session": info.get("id"), "applied": applied, "matches": None, "goals": {}}
    goals: dict[str, Any] = {}
    matches = set(replayed) == set(snapshot["agents"])
    for goal, agent in snapshot["agents"].items():
        mine = replayed.get(goal)
        if mine is None:
            goals[goal] = {"missing": True}
            continue
        dq = _max_diff(mine["q"], agent["q"])
        db = _max_diff(mine["bias"], agent["bias"])
        same = (mine["episodes"] == agent["episodes"] and dq is not None and dq <= 1e-9
                and db is not None and db <= 1e-9
                and mine["counts"] == agent["counts"])
        matches = matches and same
        goals[goal] = {"episodes": {"replayed": mine["episodes"], "exported": agent["episodes"]},
                       "max_q_diff": dq, "max_bias_diff": db, "matches": same}
    result = {"session": info.get("id"), "applied": applied, "matches": matches, "goals": goals}
    exported = (snapshot.get("patterns") or {}).get("values")
    replayed_patterns = views.pattern_values(fresh)
    if exported is not None or replayed_patterns is not None:
        same = (replayed_patterns or []) == (exported or [])
        result["patterns"] = {"matches": same, "pairs": len(replayed_patterns or [])}
        result["matches"] = bool(matches) and same
    return result


def cpu_budget(seconds: float) -> Callable[[], None]:
    """A check that raises ``ValueError`` once the calling thread has used ``seconds`` of
    CPU time from now (time waiting for other threads or processes does not count)."""
    end = time.thread_time() + seconds

    def check() -> None:
        if time.thread_time() > end:
            raise ValueError(f"the replay used up its {seconds:g} s of CPU time "
                             "(ServerConfig.max_replay_cpu_s) and stopped here")

    return check


def _max_diff(a: list[list[float]], b: list[list[float]]) -> float | None:
    """The largest difference of two tables; ``None`` if their shapes differ."""
    import numpy as np

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        return None
    diff = float(np.abs(x - y).max(initial=0.0))
    return diff if np.isfinite(diff) else None
