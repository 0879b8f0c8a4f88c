"""Who may talk to the web app: the Host and Origin checks and the access token (ASGI).

One middleware in front of the whole app, for HTTP and WebSocket alike (docs/web.md,
"Security"):

1. **Host.** The ``Host`` header must name this server: ``127.0.0.1``, ``localhost``,
   ``[::1]``, the configured host or one of ``ServerConfig.allowed_hosts``. This stops DNS
   rebinding (a foreign name that resolves to 127.0.0.1). A server bound to every address
   (``0.0.0.0``, ``::``) needs its token, which a rebinding page cannot know, so there any
   Host is taken.
2. **Origin.** A browser names the page that opened the request. If it is given, it must
   be this server itself (same scheme-less host and port as ``Host``); a page of any other
   origin (``null`` included) is refused, so no web page the user visits can drive the
   robot. Programs that send no ``Origin`` (curl, a home agent) pass.
3. **Token** (when the server has one): ``?token=``, the ``X-Varauto-Token`` header,
   ``Authorization: Bearer`` or the cookie the page sets.

A refused Host or Origin gets HTTP 403 (a WebSocket is refused before its handshake ends,
which is a 403 too); a missing or wrong token gets HTTP 401, and a WebSocket is accepted
and closed at once with code 4401, so a page can tell that it needs the token.
"""

from __future__ import annotations

import hmac
import ipaddress
from collections.abc import Iterable
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

from fastapi.responses import JSONResponse

TOKEN_COOKIE = "varauto_token"
TOKEN_HEADER = "x-varauto-token"
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1")
WILDCARD_HOSTS = ("0.0.0.0", "::", "")
CLOSE_NO_TOKEN = 4401
"""WebSocket close code for a missing or wrong access token."""


def is_loopback(host: str) -> bool:
    """Is ``host`` a loopback address (only this machine can connect)?"""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def host_name(netloc: str) -> str:
    """``'127.0.0.1:8000'`` -> ``'127.0.0.1'``, ``'[::1]:80'`` -> ``'::1'``, lower case."""
    netloc = netloc.strip().lower()
    if netloc.startswith("["):
        return netloc[1 : netloc.find("]")] if "]" in netloc else netloc
    return netloc.rsplit(":", 1)[0] if netloc.count(":") == 1 else netloc


def _same_netloc(a: str, b: str, scheme: str) -> bool:
    """Do two ``host[:port]`` strings name the same place (a default port may be left out)?"""
    default = {"http": "80", "https": "443"}.get(scheme)

    def norm(netloc: str) -> str:
        netloc = netloc.strip().lower()
        return netloc.removesuffix(f":{default}") if default else netloc

    return norm(a) == norm(b)


class AccessGate:
    """ASGI middleware: Host, Origin and token checks before the app sees a request.

    Args:
        app: The ASGI app behind the gate.
        host: The address the server is bound to.
        token: The access token every request must carry, or ``None``.
        allowed_hosts: More names the ``Host`` header may carry (a machine name, a proxy's).
    """

    def __init__(self, app: Any, host: str, token: str | None,
                 allowed_hosts: Iterable[str] = ()) -> None:
        self.app, self.token = app, token
        names = {*LOOPBACK_NAMES, host_name(host), *(host_name(h) for h in allowed_hosts)}
        self.any_host = token is not None and host_name(host) in WILDCARD_HOSTS
        self.hosts = frozenset(names - set(WILDCARD_HOSTS))

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "http":
            send = _not_framed(send)
        headers = _headers(scope)
        refusal = self._foreign(headers)
        if refusal is not None:
            await _refuse(scope, receive, send, 403, "forbidden", refusal)
            return
        if self.token is None:
            await self.app(scope, receive, send)
            return
        given, from_query = _given_token(scope, headers)
        if given is not None and hmac.compare_digest(given.encode(), self.token.encode()):
            if scope["type"] == "http" and from_query:
                send = self._with_cookie(send)
            await self.app(scope, receive, send)
            return
        await _refuse(scope, receive, send, 401, "unauthorized",
                      "this server needs its access token: add ?token=... to the URL, or send "
                      "the X-Varauto-Token header")

    def _foreign(self, headers: dict[str, str]) -> str | None:
        """Why the request comes from a foreign Host or Origin, or ``None`` if it does not."""
        host = headers.get("host", "")
        if not self.any_host and host_name(host) not in self.hosts:
            return (f"Host {host!r} is not this server (allowed: "
                    f"{', '.join(sorted(self.hosts))}; see --allow-host)")
        origin = headers.get("origin")
        if origin is None:
            return None
        parts = urlsplit(origin)
        if parts.scheme not in ("http", "https") or not _same_netloc(parts.netloc, host,
                                                                      parts.scheme):
            return f"Origin {origin!r} is not this server's page"
        return None

    def _with_cookie(self, send: Any) -> Any:
        value = f"{TOKEN_COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict".encode()

        async def wrapped(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"set-cookie", value)]}
            await send(message)

        return wrapped


NO_FRAMING = ((b"x-frame-options", b"DENY"),
              (b"content-security-policy", b"frame-ancestors 'none'"))
"""Sent with every HTTP response, refusals included: no page of another origin (nor of this
one) may show the app in a frame, so no invisible frame can turn a click into a command
(clickjacking). ``X-Frame-Options`` for old browsers, CSP ``frame-ancestors`` for new ones."""


def _not_framed(send: Any) -> Any:
    async def wrapped(message: dict[str, Any]) -> None:
        if message["type"] == "http.response.start":
            message = {**message, "headers": [*message.get("headers", []), *NO_FRAMING]}
        await send(message)

    return wrapped


def _headers(scope: dict[str, Any]) -> dict[str, str]:
    return {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}


def _given_token(scope: dict[str, Any], headers: dict[str, str]) -> tuple[str | None, bool]:
    """The token the request carries and whether it came in the query string."""
    query = parse_qs(scope.get("query_string", b"").decode("latin-1"))
    if "token" in query:
        return query["token"][0], True
    if TOKEN_HEADER in headers:
        return headers[TOKEN_HEADER], False
    auth = headers.get("authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip(), False
    try:
        cookie = SimpleCookie(headers.get("cookie", ""))
    except CookieError:
        return None, False
    if TOKEN_COOKIE in cookie:
        return cookie[TOKEN_COOKIE].value, False
    return None, False


async def _refuse(scope: dict[str, Any], receive: Any, send: Any, status: int, error: str,
                  detail: str) -> None:
    if scope["type"] == "websocket":
        if status == 401:  # accept, then close with a code the page can read
            await receive()  # websocket.connect
            await send({"type": "websocket.accept"})
            await send({"type": "websocket.close", "code": CLOSE_NO_TOKEN,
                        "reason": "access token"})
        else:  # closed before the handshake ends: the client sees HTTP 403
            await send({"type": "websocket.close", "code": 1008})
        return
    await JSONResponse({"error": error, "detail": detail}, status_code=status)(scope, receive, send)
