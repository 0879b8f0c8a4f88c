"""The page's side of the server: a tab (:class:`Client`) and what is converted for it.

A :class:`Client` is one browser tab: its outbox, the newest frame waiting to be sent, the
events it has not got and the version of each slow frame part it has
(:mod:`varauto.interfaces.web.frames`). :func:`world_direction` turns a joystick direction
from the page's frame (the map frame) into the world's, :func:`field_overlay` samples a
controller's field for the page, :func:`verdict_reply` is the reply to a command.
"""

from __future__ import annotations

import asyncio
import math
from collections import deque
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from varauto.commands import views
from varauto.interfaces.web.frames import Part, dumps, splice
from varauto.maps.grid import GridMap
from varauto.supervisor.verdicts import Verdict

if TYPE_CHECKING:
    from varauto.interfaces.web.live import LiveSession

FIELD_MAX_CELLS = 160
"""A field overlay is sampled down to at most this many cells per side."""


class Client:
    """One browser tab: its own outbox, and the newest frame waiting to be sent.

    Frames may be replaced before they are sent, events never: the events of replaced
    frames wait in ``events`` and go out, each once, in the next frame sent
    (docs/web.md, "frame"). The slow parts of a frame (``frames.PARTS``) go out only when
    this tab has not got their version yet (``have``).
    """

    def __init__(self, send: Callable[[str], Any]) -> None:
        self._send = send
        self.outbox: deque[str] = deque(maxlen=256)
        self.frame: str | None = None
        self.parts: dict[str, Part] = {}
        self.have: dict[str, int] = {}
        """The version of each slow part this tab was sent last."""
        self.events: deque[dict[str, Any]] = deque(maxlen=views.FRAME_EVENTS)
        self.wake = asyncio.Event()
        self.frames_sent = 0
        self.watching: LiveSession | None = None
        """The session whose frames this tab gets (and which its commands go to)."""
        self.choice = 0
        """Counts the tab's ``choose`` messages: only the newest one switches it."""
        self.choosing: asyncio.Task[None] | None = None

    def post(self, message: dict[str, Any]) -> None:
        """Queue a message for this client (never dropped in favour of frames)."""
        self.outbox.append(dumps(message))
        self.wake.set()

    def offer_frame(self, text: str, events: Sequence[dict[str, Any]] = (),
                    parts: dict[str, Part] | None = None) -> None:
        """Replace the waiting frame with a newer one; ``events`` are new since the last,
        ``parts`` the frame's slow parts (``FrameEncoder.encode``)."""
        self.frame = text
        self.events.extend(events)
        if parts is not None:
            self.parts = parts
        self.wake.set()

    def take_frame(self) -> str:
        """The waiting frame's JSON with the events and parts not yet sent to this tab."""
        text, self.frame = self.frame, None
        if text is None:
            raise RuntimeError("take_frame: no frame is waiting")
        events, self.events = list(self.events), deque(maxlen=views.FRAME_EVENTS)
        return splice(text, self.parts, self.have, events)  # text is a JSON object

    async def pump(self) -> None:
        """Send queued messages, then the newest frame, until the connection fails."""
        try:
            while True:
                await self.wake.wait()
                self.wake.clear()
                while self.outbox:
                    await self._send(self.outbox.popleft())
                if self.frame is not None:
                    await self._send(self.take_frame())
                    self.frames_sent += 1
        except Exception:  # noqa: BLE001 - a closed socket ends this client only
            return


def world_direction(grid: GridMap, dx: float, dy: float) -> tuple[float, float]:
    """A stick direction in the map frame (the page's up is the map's +y) in the world:
    turned by the map's origin yaw (``GridMap.from_map_frame``); the same on unturned maps."""
    if grid.yaw == 0.0:
        return dx, dy
    c, s = math.cos(grid.yaw), math.sin(grid.yaw)
    return c * dx - s * dy, s * dx + c * dy


def verdict_reply(command: str, verdict: Verdict) -> dict[str, Any]:
    return {"type": "verdict", "command": command, **verdict.to_dict()}


def field_overlay(grid: GridMap, values: np.ndarray) -> dict[str, Any]:
    """A controller's field for the page: the scene's field dict, sampled to stay small.

    Like ``map_scene(grid, field=...)["field"]`` (``values``, ``min_positive``, ``max``),
    plus ``stride``: each value covers ``stride x stride`` cells from the top-left.
    """
    stride = max(1, int(np.ceil(max(grid.shape) / FIELD_MAX_CELLS)))
    sampled = np.asarray(values, dtype=float)[::stride, ::stride]
    sampled = np.where(np.isfinite(sampled), sampled, 0.0)
    positive = sampled[sampled > 0]
    return {
        "values": [[float(f"{v:.3e}") for v in row] for row in sampled],
        "min_positive": float(positive.min()) if positive.size else None,
        "max": float(sampled.max()),
        "stride": stride,
    }
