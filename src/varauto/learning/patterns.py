"""The walking robot's movement-pattern learner (docs/model.md §3; paper, "Multi-Level User Input").

Between two via points the walking robot may walk straight, follow the harmonic path or
take a two-segment path around a corner. A value per (via-point pair, pattern) says how well
the pattern matches what the user wants; the robot picks greedily with some exploration.
When the user steers a segment, the executed path is compared with every available
pattern's planned path and each pattern is rewarded by minus that difference, so the
pattern closest to the user's steering gains most. Pure numpy: paths are ``(N, 2)`` arrays
in metres; pattern names are strings (``varauto.control.patterns.Pattern`` members work too).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np

PATTERNS = ("harmonic", "straight", "two-segment")
"""The walking robot's patterns; on equal values the earlier one is preferred."""


@dataclass(frozen=True)
class PatternSettings:
    """How the pattern learner explores and learns."""

    alpha: float = 0.5
    """Step of a pattern's value towards each reward, in (0, 1]."""
    epsilon: float = 0.1
    """Probability of trying a random available pattern, in [0, 1]."""
    samples: int = 64
    """Points each path is resampled to (evenly by arc length) before comparing, >= 2."""

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"PatternSettings.alpha = {self.alpha!r}: must be in (0, 1]")
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"PatternSettings.epsilon = {self.epsilon!r}: must be in [0, 1]")
        if isinstance(self.samples, bool) or not isinstance(self.samples, int) or \
                self.samples < 2:
            raise ValueError(f"PatternSettings.samples = {self.samples!r}: must be an int >= 2")


def resample(path: np.ndarray, samples: int) -> np.ndarray:
    """``samples`` points spread evenly by arc length along a polyline ``(N, 2)``."""
    pts = np.asarray(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise ValueError(f"a path must be an (N, 2) array with N >= 1, got shape {pts.shape}")
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    if arc[-1] == 0.0:
        return np.repeat(pts[:1], samples, axis=0)
    at = np.linspace(0.0, arc[-1], samples)
    return np.column_stack([np.interp(at, arc, pts[:, 0]), np.interp(at, arc, pts[:, 1])])


TIE_DIGITS = 9
"""Pattern values equal to this many decimals (metres) are a tie."""


def path_difference(a: np.ndarray, b: np.ndarray, samples: int = 64) -> float:
    """Symmetric mean closest-point distance between two paths, in metres.

    Both are resampled by arc length; the result is the mean over the points of each path
    of the distance to the nearest point of the other, averaged over both directions. It
    is 0 for identical paths and grows with how far apart they run.
    """
    pa, pb = resample(a, samples), resample(b, samples)
    d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
    return float(0.5 * (d.min(axis=1).mean() + d.min(axis=0).mean()))


def _key(pattern: Any) -> str:
    return str(pattern.value) if isinstance(pattern, Enum) else str(pattern)


class PatternLearner:
    """A value per (via-point pair, movement pattern), learned from the user's steering."""

    def __init__(self, settings: PatternSettings | None = None, seed: int = 0):
        self.settings = settings if settings is not None else PatternSettings()
        self.seed = int(seed)
        self.rng = np.random.default_rng(np.random.SeedSequence(self.seed))
        self.values: dict[tuple[str, str], dict[str, float]] = {}

    def value(self, pair: tuple[str, str], pattern: Any) -> float:
        """Current value of a pattern on a via-point pair (0 before any feedback)."""
        return self.values.get(pair, {}).get(_key(pattern), 0.0)

    def greedy(self, pair: tuple[str, str], available: Iterable[Any] = PATTERNS) -> str:
        """The best available pattern of the pair (the earlier one on equal values).

        Values are compared to the nanometre (``TIE_DIGITS``): two patterns that plan the same
        path (a free straight line is also the best two-segment path) score equal rewards up
        to rounding, and the order of ``available`` then decides, not floating-point noise.
        """
        options = self._options(available)
        return max(options, key=lambda p: (round(self.value(pair, p), TIE_DIGITS),
                                           -options.index(p)))

    def choose(self, pair: tuple[str, str], available: Iterable[Any] = PATTERNS) -> str:
        """Epsilon-greedy: a random available pattern with probability epsilon."""
        options = self._options(available)
        if self.rng.random() < self.settings.epsilon:
            return options[int(self.rng.integers(len(options)))]
        return self.greedy(pair, options)

    def update(self, pair: tuple[str, str], pattern: Any, reward: float) -> float:
        """``V(pair, p) <- V + alpha * (reward - V)``; returns the new value."""
        row = self.values.setdefault(pair, {})
        key = _key(pattern)
        old = row.get(key, 0.0)
        row[key] = old + self.settings.alpha * (float(reward) - old)
        return row[key]

    def learn_from_steering(
        self, pair: tuple[str, str], planned: Mapping[Any, np.ndarray], executed: np.ndarray
    ) -> dict[str, float]:
        """Reward each planned pattern by minus its difference to the steered path.

        Args:
            pair: ``(from, to)`` via-point names of the segment.
            planned: Each available pattern's planned path ``(N, 2)`` in metres.
            executed: The path the robot actually took under the user's steering.

        Returns:
            The reward given to each pattern (``-path_difference``, metres).
        """
        if not planned:
            raise ValueError("learn_from_steering: no planned path to compare with")
        rewards = {_key(p): -path_difference(path, executed, self.settings.samples)
                   for p, path in planned.items()}
        for pattern, reward in rewards.items():
            self.update(pair, pattern, reward)
        return rewards

    @staticmethod
    def _options(available: Iterable[Any]) -> list[str]:
        options = [_key(p) for p in available]
        if not options:
            raise ValueError("no movement pattern is available on this segment")
        return options
