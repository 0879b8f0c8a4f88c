"""The web app's settings (one frozen dataclass) and how sessions are named."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from varauto.commands.autonomy import SessionSettings
from varauto.interfaces.web.retention import KEEP_BYTES, KEEP_RECORDS
from varauto.learning.settings import LearnSettings
from varauto.maps import builtin_names

ROBOTS = ("wheeled", "legged")


@dataclass(frozen=True)
class ServerConfig:
    """How the web app runs."""

    map: str = "office"
    """The map the server opens first: a built-in name or a map file."""
    robot: str = "wheeled"
    """``wheeled`` or ``legged``."""
    db: str | Path = "varauto-sessions.sqlite"
    """The SQLite file sessions are stored in (``:memory:`` keeps nothing)."""
    host: str = "127.0.0.1"
    port: int = 8000
    token: str | None = None
    """Required on every request when set (it is whenever the host is not loopback)."""
    allowed_hosts: tuple[str, ...] = ()
    """More names a request's ``Host`` may carry, beside loopback and ``host`` (gate.py)."""
    max_replay_bytes: int = 8 * 1024 * 1024
    """Largest replay document ``POST /api/sessions/replay`` takes (bytes; others: 64 KiB)."""
    max_replay_cpu_s: float = 60.0
    """CPU time one replay may use (its worker thread's); past it, the replay stops with
    422. Every export of a server with the default retention replays well within it."""
    fps: float = 32.0
    """State frames per second sent to every viewer."""
    speed: float = 1.0
    """Simulation speed of a new session."""
    seed: int = 0
    """Seed of a new session's learner."""
    save_every_s: float = 2.0
    """How often a changed session is written to the store."""
    keep_records: int | None = KEEP_RECORDS
    """Journal records kept per session; older ones are folded into a base snapshot
    (``None`` keeps everything: no cap on a session's size). Bounds the file and what an
    export returns (``retention.py``)."""
    keep_bytes: int = KEEP_BYTES
    """Bytes of journal kept per session (with ``keep_records`` set); older records are
    folded into the base snapshot too."""
    learn: LearnSettings = field(default_factory=LearnSettings)
    """Learning settings of a new session."""
    session: SessionSettings = field(default_factory=SessionSettings)
    """Settings of a new live session."""
    build_first: bool = False
    """Build the primary session before answering any request (for scripts that call the
    API at once). By default the server answers at once and the page shows the build."""
    progress: Callable[[str], None] | None = field(default=None, compare=False, repr=False)
    """Told each step of building the primary session at start (``varauto serve`` prints
    them); the page shows them too."""


def map_key(source: str) -> str:
    """The name a map is known by: a built-in name, or a map file's stem."""
    return Path(source).stem if source not in builtin_names() else source


def session_id(map_name: str, robot: str) -> str:
    return f"{map_name}-{robot}"
