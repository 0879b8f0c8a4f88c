"""How the REST API reads bodies and writes answers: bounded, strictly valid JSON, never a 500.

* :class:`BodyLimit` (ASGI) refuses a body over its route's limit with 413 before the app
  reads it: :data:`BODY_LIMIT` for commands, ``ServerConfig.max_replay_bytes`` for a replay.
* :class:`OneAtATime` (ASGI) answers 429 to a request on a route that is already busy
  (a replay), before its body is read.
* :class:`StrictRoute` parses a body as strict JSON (RFC 8259): no ``NaN`` or
  ``Infinity``, no number that overflows to infinity (``1e400``), no lone surrogate
  (``"\\ud800"``), nothing nested deeper than :data:`MAX_DEPTH`. Such a body is malformed:
  422, like one that fits no schema. A body over :data:`BODY_LIMIT` (a replay's, up to
  8 MiB: about a second) is parsed in a worker thread, so the loop goes on sending frames.
* :func:`validation_failed` answers 422 with ``loc``, ``msg`` and ``type`` of each problem
  and never echoes the input (which may not even be representable as JSON).
* :class:`StrictJSONResponse` writes every answer with ``allow_nan=False`` in ASCII.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import APIRoute
from starlette.concurrency import run_in_threadpool

BODY_LIMIT = 64 * 1024
"""Largest body of a command or task request, in bytes."""
MAX_DEPTH = 64
"""Deepest nesting of arrays and objects a body may have."""


class StrictJSONResponse(JSONResponse):
    """An answer in strictly valid JSON (no NaN or Infinity), ASCII-escaped."""

    def render(self, content: Any) -> bytes:
        return json.dumps(content, ensure_ascii=True, allow_nan=False,
                          separators=(",", ":")).encode("ascii")


class BodyLimit:
    """ASGI middleware: a request body over its route's limit gets 413, unread.

    Args:
        app: The app behind it.
        limits: ``{path: bytes}`` for routes with their own limit.
        default: The limit of every other route.
    """

    def __init__(self, app: Any, limits: dict[str, int], default: int = BODY_LIMIT) -> None:
        self.app, self.limits, self.default = app, limits, default

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.limits.get(scope.get("path", ""), self.default)
        declared = dict(scope.get("headers", [])).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            await _too_large(scope, receive, send, limit)
            return
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] != "http.request":
                break
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                await _too_large(scope, receive, send, limit)
                return
            chunks.append(chunk)
            more = message.get("more_body", False)
        body, sent = b"".join(chunks), False

        async def replayed() -> dict[str, Any]:
            nonlocal sent
            if sent:
                return await receive()
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}

        await self.app(scope, replayed, send)


class OneAtATime:
    """ASGI middleware: while a request on one of ``paths`` runs, another on that path gets
    429 at once, its body unread (two replays would parse and work side by side).

    Args:
        app: The app behind it.
        paths: The routes that take one request at a time.
        detail: What the 429 says.
    """

    def __init__(self, app: Any, paths: set[str], detail: str) -> None:
        self.app, self.paths, self.detail = app, frozenset(paths), detail
        self.running: set[str] = set()

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        path = scope.get("path", "")
        if scope["type"] != "http" or path not in self.paths:
            await self.app(scope, receive, send)
            return
        if path in self.running:
            await StrictJSONResponse({"detail": self.detail}, status_code=429)(
                scope, receive, send)
            return
        self.running.add(path)
        try:
            await self.app(scope, receive, send)
        finally:
            self.running.discard(path)


async def _too_large(scope: dict[str, Any], receive: Any, send: Any, limit: int) -> None:
    response = StrictJSONResponse(
        {"error": "too-large", "detail": f"the body exceeds this route's limit of {limit} bytes"},
        status_code=413)
    await response(scope, receive, send)


def strict_loads(data: bytes | str) -> Any:
    """Parse strict JSON (see the module docstring).

    Raises:
        json.JSONDecodeError: saying what is not allowed.
    """
    text = data.decode("utf-8") if isinstance(data, bytes) else data

    def refuse(what: str) -> Any:
        raise json.JSONDecodeError(f"{what} is not valid JSON", text, 0)

    def number(literal: str) -> float:
        value = float(literal)
        return value if math.isfinite(value) else refuse(f"{literal[:20]} (overflows)")

    try:
        value = json.loads(text, parse_constant=refuse, parse_float=number)
    except RecursionError:
        refuse("nesting this deep")
    except json.JSONDecodeError:
        raise
    except ValueError as err:  # e.g. an integer of more than 4300 digits
        raise json.JSONDecodeError(str(err)[:200], text, 0) from None
    _check(value, text, 0)
    return value


def _check(value: Any, text: str, depth: int) -> None:
    if depth > MAX_DEPTH:
        raise json.JSONDecodeError(f"nesting deeper than {MAX_DEPTH}", text, 0)
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise json.JSONDecodeError("a lone surrogate in a string", text, 0) from None
    elif isinstance(value, dict):
        for key, item in value.items():
            _check(key, text, depth + 1)
            _check(item, text, depth + 1)
    elif isinstance(value, list):
        for item in value:
            _check(item, text, depth + 1)


class _StrictRequest(Request):
    async def json(self) -> Any:
        if not hasattr(self, "_json"):
            body = await self.body()
            try:
                if len(body) > BODY_LIMIT:  # a replay's: aside, so that frames go on
                    self._json = await run_in_threadpool(strict_loads, body)
                else:
                    self._json = strict_loads(body)
            except UnicodeDecodeError as err:
                raise json.JSONDecodeError(f"not UTF-8 ({err.reason})", "", 0) from None
        return self._json


class StrictRoute(APIRoute):
    """A route whose JSON body is parsed by :func:`strict_loads`."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def strict(request: Request) -> Response:
            return await handler(_StrictRequest(request.scope, request.receive))

        return strict


async def validation_failed(request: Request, exc: Exception) -> Response:
    """422 listing each problem's ``loc``, ``msg`` and ``type`` (never the input)."""
    errors = exc.errors() if isinstance(exc, RequestValidationError) else []
    detail = [{"loc": [p if isinstance(p, int) else _safe(str(p)) for p in e.get("loc", ())],
               "msg": _safe(str(e.get("msg", ""))) + _context(e), "type": str(e.get("type"))}
              for e in errors]
    return StrictJSONResponse({"detail": detail}, status_code=422)


def _context(error: dict[str, Any]) -> str:
    reason = (error.get("ctx") or {}).get("error")
    return f": {_safe(str(reason))}" if error.get("type") == "json_invalid" and reason else ""


def _safe(text: str) -> str:
    return text.encode("utf-8", "replace").decode("utf-8")[:300]
