"""The supervisor's model of the task: admissible controller activations between via points.

This is the DEDS supervisor's automaton and, at the same time, the SMDP's state and action
structure (docs/model.md §1). States are via points, indexed ``0..S-1``; the action "go to via
point v" is identified by its target index ``v``. Transitions between via points are
deterministic (a controller either converges to its via point or is not admissible), so the
whole SMDP is a few ``(S, S)`` arrays that learning reads by table look-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class SMDPGraph:
    """Admissible controller activations between via points, with their run times."""

    names: tuple[str, ...]
    """Via-point names; ``names[i]`` is state ``i``."""
    admissible: np.ndarray
    """``(S, S)`` bool: ``admissible[s, v]`` when the controller to ``v`` may run from ``s``."""
    tau: np.ndarray
    """``(S, S)`` float: the controller's run time in seconds (``inf`` where not admissible)."""
    length: np.ndarray
    """``(S, S)`` float: the path length in metres (``inf`` where not admissible)."""
    start: int
    goal: int

    @property
    def n_states(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """State index of a via point (``KeyError`` naming the via point if unknown)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"unknown via point {name!r}") from None

    def actions(self, s: int) -> np.ndarray:
        """Admissible actions (target indices) of state ``s``, ascending."""
        return np.flatnonzero(self.admissible[s])

    def with_task(self, start: int, goal: int) -> SMDPGraph:
        return SMDPGraph(self.names, self.admissible, self.tau, self.length, start, goal)

    @classmethod
    def from_edges(
        cls,
        names: list[str] | tuple[str, ...],
        edges: dict[tuple[int, int], float],
        start: int,
        goal: int,
        lengths: dict[tuple[int, int], float] | None = None,
    ) -> SMDPGraph:
        """Build a graph from ``{(s, v): tau}``; lengths default to the taus."""
        n = len(names)
        adm = np.zeros((n, n), dtype=bool)
        tau = np.full((n, n), np.inf)
        length = np.full((n, n), np.inf)
        for (s, v), t in edges.items():
            if s == v:
                raise ValueError(f"self-loop at state {names[s]!r}")
            adm[s, v] = True
            tau[s, v] = t
            length[s, v] = (lengths or edges)[(s, v)]
        return cls(tuple(names), adm, tau, length, start, goal)
