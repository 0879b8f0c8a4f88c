"""``varauto serve [MAP]``: the interactive web app (docs/web.md).

Checks everything first (map, robot, speed, the token file, the sessions file, and that the
address can be bound: the port is free and the host is an address of this machine), then
prints the URL (with the access token when the host is not loopback) and runs until Ctrl-C
on the socket it already holds. Bad input is one ``error:`` line and exit code 2, before
anything is printed. The token comes from ``--token``, ``--token-file`` (its first line:
the command line, which ``ps`` shows everyone, then holds no secret) or ``$VARAUTO_TOKEN``;
one shorter than :data:`~varauto.interfaces.web.server.SHORT_TOKEN` gets a warning line.
"""

from __future__ import annotations

import errno
import os
import socket
import sqlite3
from pathlib import Path
from typing import TYPE_CHECKING, Annotated
from urllib.parse import quote

import typer

from varauto.interfaces.cli.common import RobotKind, bad_input, fail_on_bad_input
from varauto.interfaces.cli.compile_cmd import say_if_cold

if TYPE_CHECKING:
    from varauto.interfaces.web.store import Store


def default_db() -> Path:
    """The sessions file in the user's data folder (platformdirs; on Linux
    ``$XDG_DATA_HOME/varauto/sessions.sqlite``, default ``~/.local/share/varauto/...``)."""
    import platformdirs

    return platformdirs.user_data_path("varauto") / "sessions.sqlite"


def check_db(path: Path, *, given: bool = True) -> Path:
    """Open (creating the file if needed) the sessions file now, so a bad ``--db`` fails
    before serving. A ``--db`` given in a missing folder is refused: only the default
    folder is created.

    Raises:
        typer.Exit: code 2 after one line naming the file and why it cannot be used.
    """
    if given and not path.parent.is_dir():
        missing = "is not a folder" if path.parent.exists() else "does not exist"
        raise bad_input(str(path), f"folder {path.parent} {missing}", "--db")
    open_db(path).close()
    return path


def open_db(path: Path) -> Store:
    """The sessions file ``path``, open, as ``serve`` and ``export`` use it.

    Raises:
        typer.Exit: code 2 after one line naming the file and what is wrong with it (not
            SQLite, damaged, another program's; it is left as it was) or why it cannot be
            opened.
    """
    from varauto.interfaces.web.store import Store, StoreError

    try:
        return Store(path)
    except StoreError as err:
        raise bad_input(str(path), f"{err.reason}; move it aside or name another file",
                        "--db") from None  # fmt: skip
    except (OSError, sqlite3.Error) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise bad_input(str(path), f"cannot open the sessions file ({reason})", "--db") from None


def listen_socket(host: str, port: int) -> socket.socket:
    """Bind ``host:port`` now and return the socket the server will serve on.

    Raises:
        typer.Exit: code 2 after one line: the port is in use (suggesting ``--port``), the
            host is no address of this machine, or binding is not allowed.
    """
    try:
        if not host.strip():
            raise socket.gaierror("empty")
        family, kind, proto, _, address = socket.getaddrinfo(
            host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )[0]
    except (socket.gaierror, UnicodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise bad_input(host or "''", f"not a host name or address ({reason})", "--host") from None
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn; a busy port fails
    try:
        sock.bind(address)
    except OSError as exc:
        sock.close()
        raise _bind_error(host, port, exc) from None
    return sock


def _bind_error(host: str, port: int, exc: OSError) -> typer.Exit:
    where = f"{host}:{port}"
    if exc.errno == errno.EADDRINUSE:
        other = port + 1 if port < 65535 else 8000
        reason = f"port {port} is in use by another program; choose a free one with --port"
        return bad_input(where, f"{reason} (e.g. --port {other})", "--port")
    if exc.errno == errno.EADDRNOTAVAIL:
        return bad_input(where, "not an address of this machine", "--host")
    if exc.errno == errno.EACCES:
        return bad_input(where, f"not allowed to listen on port {port} (ports below 1024 "
                         "need privileges); choose another with --port", "--port")  # fmt: skip
    return bad_input(where, f"cannot listen there ({exc.strerror or exc})", "--host")


def read_token_file(path: Path) -> str:
    """The access token in ``path``: its first line, stripped.

    Raises:
        typer.Exit: code 2 after one line naming the file: it cannot be read, is not UTF-8
            text, or its first line is empty.
    """
    try:
        with path.open(encoding="utf-8") as file:
            first = file.readline()
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not UTF-8 text"
        raise bad_input(str(path), f"cannot read the token ({reason})", "--token-file") from None
    if not first.strip():
        raise bad_input(str(path), "its first line is empty; write the token there",
                        "--token-file")  # fmt: skip
    return first.strip()


def given_token(token: str | None, token_file: Path | None) -> tuple[str | None, str]:
    """The token the user gave and where (``--token``, the file or ``VARAUTO_TOKEN``), for
    the messages; ``(None, "")`` when none was given.

    Raises:
        typer.Exit: code 2 after one line: both options given, or an empty ``--token``.
    """
    if token is not None and token_file is not None:
        raise bad_input("--token-file", "give --token or --token-file, not both")
    if token_file is not None:
        return read_token_file(token_file), str(token_file)
    if token is not None:
        if not token.strip():
            raise bad_input("--token", "is empty; give a token or leave --token out")
        return token, "--token"
    from_env = os.environ.get("VARAUTO_TOKEN") or None  # empty counts as unset
    return from_env, "VARAUTO_TOKEN" if from_env else ""


def _warn_if_short(token: str | None, where: str) -> None:
    from varauto.interfaces.web.server import SHORT_TOKEN

    if token is not None and len(token) < SHORT_TOKEN:
        typer.echo(f"warning: {where}: {len(token)} characters is short for an access token "
                   f"(it can be guessed); use {SHORT_TOKEN} or more, or leave it out for a "
                   "new one", err=True)  # fmt: skip


def _refuse_impossible_task(grid) -> None:
    """Exit 1 when the map's own task cannot be done: its goal is cut off from its start."""
    from varauto.maps.reach import task_reason

    names = list(grid.via_points)
    start, goal = grid.start or names[0], grid.goal or names[-1]
    problem = task_reason(grid, start, goal) if start != goal else None
    if problem is not None:
        typer.echo(f"error: {grid.source}: {problem}", err=True)
        raise typer.Exit(1)


def serve(
    map_source: Annotated[
        str, typer.Argument(metavar="MAP", help="A built-in map name or a map file.")
    ] = "office",
    robot: Annotated[RobotKind, typer.Option(help="Which robot moves.")] = RobotKind.WHEELED,
    host: Annotated[
        str, typer.Option(help="Address to bind; off loopback an access token is required.")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(min=1, max=65535, help="Port to listen on.")] = 8000,
    db: Annotated[
        Path | None, typer.Option(
            help="SQLite file of the sessions, in an existing folder (default: "
                 "~/.local/share/varauto/sessions.sqlite on Linux)."
        )
    ] = None,
    token: Annotated[
        str | None,
        typer.Option(help="Access token to require (default: $VARAUTO_TOKEN, else a new one "
                     "when the host is not loopback). Visible in ps: prefer --token-file."),
    ] = None,
    token_file: Annotated[
        Path | None,
        typer.Option(help="File whose first line is the access token (kept out of ps)."),
    ] = None,
    speed: Annotated[
        float, typer.Option(help="Simulation speed of a new session (simulated s per s), "
                            "in (0, 100].")
    ] = 1.0,
    keep_records: Annotated[
        int, typer.Option(min=0, help="Journal records kept per session (older ones are folded "
                          "into a base snapshot; 0 keeps everything).")
    ] = 20_000,
    allow_host: Annotated[
        list[str] | None, typer.Option(
            "--allow-host", help="Another name the Host header may carry (repeatable): this "
            "machine's name, a proxy's. Loopback names and --host are always allowed.")
    ] = None,
) -> None:
    """Start the web app: watch the robot learn on MAP and command it from the browser."""
    import uvicorn

    from varauto.interfaces.web.config import ServerConfig
    from varauto.interfaces.web.server import create_app, is_loopback, token_for
    from varauto.maps import load_map
    from varauto.maps.budget import check_budget

    if not 0 < speed <= 100:
        raise bad_input("--speed", f"{speed:g}: must be > 0 and <= 100")
    token, token_from = given_token(token, token_file)
    with fail_on_bad_input():
        grid = load_map(map_source)
        check_budget(grid)  # the page's sessions solve it; $VARAUTO_MEMORY_BUDGET_GB goes ahead
    _refuse_impossible_task(grid)
    say_if_cold()
    db = check_db(db, given=True) if db is not None else check_db(_default_folder(), given=False)
    sock = listen_socket(host, port)
    access = token_for(host, token)
    _warn_if_short(token, token_from)
    config = ServerConfig(map=map_source, robot=str(robot), db=db, host=host,
                          port=port, token=access, speed=speed,
                          allowed_hosts=tuple(allow_host or ()),
                          keep_records=keep_records or None,
                          progress=lambda line: typer.echo(line, err=True))
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/" + (f"?token={quote(access, safe='')}" if access else "")
    typer.echo(f"varauto web app on {map_source} ({robot}): {url}")
    typer.echo(f"sessions: {config.db}")
    if not is_loopback(host):
        typer.echo("access token required (not a loopback address): keep the URL private")
    server = uvicorn.Server(uvicorn.Config(create_app(config), log_level="warning"))
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()


def _default_folder() -> Path:
    path = default_db()
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
