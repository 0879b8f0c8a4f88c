"""``varauto serve [MAP]``: the interactive web app (docs/web.md).

Starts the server, prints the URL (with the access token when the host is not loopback)
and runs until Ctrl-C; sessions are kept in a SQLite file and resume on the next start.
"""

from __future__ import annotations

import os
import sqlite3
from pathlib import Path
from typing import Annotated

import typer

from varauto.interfaces.cli.common import fail_on_bad_input


def default_db() -> Path:
    """``$XDG_DATA_HOME/varauto/sessions.sqlite`` (default ``~/.local/share/varauto/...``)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "varauto" / "sessions.sqlite"


def check_db(path: Path) -> Path:
    """Open (creating if needed) the sessions file now, so a bad ``--db`` fails before serving.

    Raises:
        ValueError: naming the file and why it cannot be used.
    """
    from varauto.interfaces.web.store import Store

    try:
        Store(path).close()
    except (OSError, sqlite3.Error) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ValueError(f"--db {path}: cannot open the sessions file ({reason})") from None
    return path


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
    robot: Annotated[str, typer.Option(help="wheeled or legged.")] = "wheeled",
    host: Annotated[
        str, typer.Option(help="Address to bind; off loopback an access token is required.")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="Port to listen on.")] = 8000,
    db: Annotated[
        Path | None, typer.Option(
            help="SQLite file of the sessions (default: ~/.local/share/varauto/sessions.sqlite)."
        )
    ] = None,
    token: Annotated[
        str | None,
        typer.Option(envvar="VARAUTO_TOKEN", help="Access token to require (default: a new one "
                     "when the host is not loopback)."),
    ] = None,
    speed: Annotated[float, typer.Option(help="Simulation speed of a new session.")] = 1.0,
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

    from varauto.interfaces.web.config import ROBOTS, ServerConfig
    from varauto.interfaces.web.server import create_app, is_loopback, token_for
    from varauto.maps import load_map
    from varauto.maps.budget import check_budget

    with fail_on_bad_input():
        if robot not in ROBOTS:
            raise ValueError(f"--robot {robot!r}: choose one of {', '.join(ROBOTS)}")
        if not (0 < speed <= 100):
            raise ValueError(f"--speed {speed}: must be in (0, 100]")
        if not (1 <= port <= 65535):
            raise ValueError(f"--port {port}: must be in 1..65535")
        grid = load_map(map_source)
        check_budget(grid)  # the page's sessions solve it; $VARAUTO_MEMORY_BUDGET_GB goes ahead
        db = check_db(db or default_db())
    _refuse_impossible_task(grid)
    access = token_for(host, token)
    config = ServerConfig(map=map_source, robot=robot, db=db, host=host,
                          port=port, token=access, speed=speed,
                          allowed_hosts=tuple(allow_host or ()),
                          keep_records=keep_records or None)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/" + (f"?token={access}" if access else "")
    typer.echo(f"varauto web app on {map_source} ({robot}): {url}")
    typer.echo(f"sessions: {config.db}")
    if not is_loopback(host):
        typer.echo("access token required (not a loopback address): keep the URL private")
    uvicorn.run(create_app(config), host=host, port=port, log_level="warning")
