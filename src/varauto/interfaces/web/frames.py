"""Frames for the page, encoded once per tick for every viewer; the slow parts only on change.

A frame (:func:`varauto.commands.views.frame`) is mostly the same from one tick to the next:
the action panel, the greedy policy, the learning curve and the current leg's path change
only when the robot learns, arrives, finishes an episode or starts a leg. :class:`FrameEncoder`
builds the quick part of each frame and keeps each slow part (:data:`PARTS`) encoded with a
*version*, re-encoded only when its key (what it is computed from: the learner, its tables,
the bytes of Q, bias and counts, the decision point, the leg's motion) has changed. A viewer
(``viewers.Client``) is sent a part only when its version differs from the one it has
(docs/web.md, "frame"), and the page keeps the parts it has.

Everything sent over the WebSocket is strict JSON (:func:`dumps`): a non-finite number,
which a bug or a setting could let into a message, goes out as ``null``, never as
``NaN`` or ``Infinity`` (which browsers' ``JSON.parse`` refuses).
"""

from __future__ import annotations

import itertools
import json
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from varauto.commands import views
from varauto.commands.session import RobotSession

log = logging.getLogger(__name__)
PARTS = ("path", "policy", "actions", "curve")
"""The parts of a frame sent only when they changed (the page keeps the last one it got)."""
_VERSIONS = itertools.count(1)
"""Part versions, unique across every session, so a tab switched to another session never
takes that session's part for the one it has."""


def _finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None``."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def dumps(message: Any) -> str:
    """``message`` as strict JSON (RFC 8259): a non-finite float becomes ``null``."""
    try:
        return json.dumps(message, allow_nan=False)
    except ValueError:
        log.warning("a WebSocket message held a non-finite number; sent as null")
        return json.dumps(_finite(message), allow_nan=False)


@dataclass(frozen=True)
class Part:
    """One slow part of a frame, encoded: what it was computed from, its version, its JSON."""

    key: tuple[Any, ...]
    version: int
    text: str


def _same(a: tuple[Any, ...], b: tuple[Any, ...]) -> bool:
    """Keys are equal: objects compared by identity (kept alive by the key), data by value."""
    return len(a) == len(b) and all(
        x is y or (isinstance(x, bytes | str | int | float | tuple | None) and x == y)
        for x, y in zip(a, b, strict=True)
    )


def _learner_bytes(session: RobotSession) -> tuple[Any, ...]:
    lrn = session.learner
    return (lrn, lrn.tables, lrn.q.tobytes())


def _panel_key(session: RobotSession, here: str | None) -> tuple[Any, ...]:
    lrn = session.learner
    key = (*_learner_bytes(session), here, lrn.bias.tobytes(), lrn.counts.tobytes(),
           session.world.supervisor)
    if session.patterns is None or here is None:
        return key
    values = session.patterns.values  # the walking robot's preferred pattern per leg
    return (*key, session.patterns, tuple(tuple(sorted(v.items())) for (a, _), v
                                          in sorted(values.items()) if a == here))


def _curve_key(session: RobotSession) -> tuple[Any, ...]:
    d = session.episode_durations
    return (d, d.episodes, d.stride, d.values[-1] if d.values else None, d.pending_sum)


_SOURCES: dict[str, tuple[Callable[[RobotSession, str | None], tuple[Any, ...]],
                          Callable[[RobotSession, str | None], Any]]] = {
    "path": (lambda s, here: (s.leg.motion if s.leg else None,), lambda s, here: views.leg_path(s)),
    "policy": (lambda s, here: _learner_bytes(s), lambda s, here: views.policy_arrows(s)),
    "actions": (_panel_key, lambda s, here: views.action_panel(s, here) if here else []),
    "curve": (lambda s, here: _curve_key(s),
              lambda s, here: views.learning_curve(s.episode_durations)),
}


class FrameEncoder:
    """Encodes one session's frames: the quick part each time, a slow part when it changed."""

    def __init__(self) -> None:
        self.parts: dict[str, Part] = {}

    def encode(self, session: RobotSession, extra: dict[str, Any]) -> tuple[str, dict[str, Part]]:
        """The frame without its slow parts (JSON, plus ``extra``), and every slow part.

        The returned dict is new whenever a part changed, so a viewer can keep a reference
        to the parts of the frame it was offered.
        """
        here = session.decision_point()
        fresh: dict[str, Part] = {}
        for name, (key_of, compute) in _SOURCES.items():
            key, old = key_of(session, here), self.parts.get(name)
            if old is None or not _same(key, old.key):
                fresh[name] = Part(key, next(_VERSIONS), dumps(compute(session, here)))
        if fresh:
            self.parts = {**self.parts, **fresh}
        return dumps({**views.frame_state(session, here), **extra}), self.parts


def splice(text: str, parts: dict[str, Part], have: dict[str, int],
           events: list[dict[str, Any]]) -> str:
    """A frame's JSON for one viewer: the parts it has not got (``have`` is updated) and
    ``events``, added to ``text`` (a JSON object)."""
    pieces = [text[:-1]]
    for name, part in parts.items():
        if have.get(name) != part.version:
            pieces.append(f', "{name}": {part.text}')
            have[name] = part.version
    pieces.append(f', "events": {dumps(events)}}}')
    return "".join(pieces)
