"""The web app served by uvicorn in a thread on loopback, for the benchmark and the tests.

``varauto serve`` runs uvicorn in the foreground instead; this is for programs that drive
the app while it runs (``varauto bench web``, the browser tests).
"""

from __future__ import annotations

import socket
import threading
import time

from varauto.interfaces.web.config import ServerConfig


def free_port() -> int:
    """A loopback TCP port that is free now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class BackgroundServer:
    """``with BackgroundServer(config) as server:`` the app answers at ``server.url``.

    Args:
        config: The server settings; it binds 127.0.0.1 on ``config.port``.
        start_timeout_s: How long to wait for the server to start before giving up.
    """

    def __init__(self, config: ServerConfig, start_timeout_s: float = 60.0) -> None:
        import uvicorn

        from varauto.interfaces.web.server import create_app

        self.config, self.port = config, config.port
        self.url = f"http://127.0.0.1:{config.port}/"
        self.start_timeout_s = start_timeout_s
        self.server = uvicorn.Server(uvicorn.Config(
            create_app(config), host="127.0.0.1", port=config.port, log_level="warning"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> BackgroundServer:
        self.thread.start()
        deadline = time.monotonic() + self.start_timeout_s
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"the web server did not start on port {self.port}")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)
