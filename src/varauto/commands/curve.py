"""A session's learning curve in bounded memory: every episode's duration, thinned as it grows.

A long session (the web app's Train, 100,000 episodes at a time) would otherwise keep, and
store in every snapshot, one number per episode: 39 MB a snapshot after five million.
:class:`Curve` keeps at most :data:`MAX_VALUES` values, each the mean duration of
:attr:`Curve.stride` consecutive episodes; when it fills, neighbours are merged in pairs and
the stride doubles. The episodes of a block not yet full wait as a sum and a count. Every
episode still counts, with its weight, in the page's curve (:func:`varauto.commands.views.
learning_curve`), so the page draws the same curve as from every duration, up to rounding.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

MAX_VALUES = 8192
"""Most values a curve keeps (64 KiB of floats; 40 times the page's 200 points)."""


class Curve:
    """The durations of a session's episodes, thinned to at most :data:`MAX_VALUES` means."""

    def __init__(self) -> None:
        self.values: list[float] = []
        """Means of :attr:`stride` consecutive episodes each, oldest first."""
        self.stride = 1
        self.pending_sum, self.pending_n = 0.0, 0
        """The episodes of the block being filled (fewer than :attr:`stride`)."""

    @property
    def episodes(self) -> int:
        return len(self.values) * self.stride + self.pending_n

    def append(self, duration: float) -> None:
        if self.stride == 1:
            self.values.append(float(duration))
        else:
            self.pending_sum += float(duration)
            self.pending_n += 1
            if self.pending_n == self.stride:
                self.values.append(self.pending_sum / self.stride)
                self.pending_sum, self.pending_n = 0.0, 0
        if len(self.values) >= MAX_VALUES:
            self._halve()

    def extend(self, durations: Iterable[float]) -> None:
        for d in durations:
            self.append(d)

    def clear(self) -> None:
        self.values, self.stride = [], 1
        self.pending_sum, self.pending_n = 0.0, 0

    def blocks(self) -> list[tuple[float, int]]:
        """``(mean, episodes)`` of every block, the one being filled last."""
        out = [(v, self.stride) for v in self.values]
        if self.pending_n:
            out.append((self.pending_sum / self.pending_n, self.pending_n))
        return out

    def _halve(self) -> None:
        """Merge neighbours in pairs (the stride doubles); an odd last one becomes pending."""
        v = self.values
        odd = len(v) % 2
        self.values = [(v[i] + v[i + 1]) / 2 for i in range(0, len(v) - odd, 2)]
        self.pending_sum = (v[-1] * self.stride if odd else 0.0) + self.pending_sum
        self.pending_n = (self.stride if odd else 0) + self.pending_n
        self.stride *= 2

    def to_dict(self) -> dict[str, Any]:
        return {"values": list(self.values), "stride": self.stride,
                "pending": [self.pending_sum, self.pending_n]}

    @classmethod
    def from_snapshot(cls, snap: Mapping[str, Any]) -> Curve:
        """The curve a session snapshot holds: ``curve`` (this format) or the old
        ``episode_durations`` (one value per episode)."""
        curve = cls()
        stored = snap.get("curve")
        if stored is None:
            curve.extend(float(d) for d in snap.get("episode_durations", []))
            return curve
        stride, (total, n) = int(stored["stride"]), stored["pending"]
        if stride < 1 or not 0 <= int(n) < max(stride, 1) or len(stored["values"]) > MAX_VALUES:
            raise ValueError("the snapshot's curve is not a curve of this varauto")
        curve.values = [float(v) for v in stored["values"]]
        curve.stride, curve.pending_sum, curve.pending_n = stride, float(total), int(n)
        return curve

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Curve) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]
