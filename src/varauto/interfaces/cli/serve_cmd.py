"""``varauto serve [MAP]``: the interactive web app (docs/web.md).

Starts the server, prints the URL (with the access token when the host is not loopback)
and runs until Ctrl-C; sessions are kept in a SQLite file and resume on the next start.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from varauto.interfaces.cli.common import fail_on_bad_input


def default_db() -> Path:
    """``$XDG_DATA_HOME/varauto/sessions.sqlite`` (default ``~/.local/share/varauto/...``)."""
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "varauto" / "sessions.sqlite"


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
) -> None:
    """Start the web app: watch the robot learn on MAP and command it from the browser."""
    import uvicorn

    from varauto.interfaces.web.config import ROBOTS, ServerConfig
    from varauto.interfaces.web.server import create_app, is_loopback, token_for
    from varauto.maps import load_map

    with fail_on_bad_input():
        if robot not in ROBOTS:
            raise ValueError(f"--robot {robot!r}: choose one of {', '.join(ROBOTS)}")
        if not (0 < speed <= 100):
            raise ValueError(f"--speed {speed}: must be in (0, 100]")
        load_map(map_source)
    access = token_for(host, token)
    config = ServerConfig(map=map_source, robot=robot, db=db or default_db(), host=host,
                          port=port, token=access, speed=speed)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{port}/" + (f"?token={access}" if access else "")
    typer.echo(f"varauto web app on {map_source} ({robot}): {url}")
    typer.echo(f"sessions: {config.db}")
    if not is_loopback(host):
        typer.echo("access token required (not a loopback address): keep the URL private")
    uvicorn.run(create_app(config), host=host, port=port, log_level="warning")
