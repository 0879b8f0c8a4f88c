"""The Gymnasium environment ``varauto/Navigation-v0``: the SMDP over safe controllers.

Observations are via-point indices, actions the via point whose controller to run
(``Discrete(S)`` both). ``info["action_mask"]`` marks the admissible set of the current via
point; an inadmissible action is refused by the supervisor and not executed (the robot stays,
``tau = 0``, ``info["smdp"]["overridden"]`` is true with the reason). The reward is the task
reward of MODEL.md §2: ``R_goal`` on the transition into the goal, minus ``time_cost * tau``.
Each step's duration is ``info["smdp"]["tau"]``, for SMDP discounting ``gamma ** tau``.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from varauto.control.robots import Robot
from varauto.maps.grid import GridMap
from varauto.smdp.world import make_world

Commander = Callable[[str, list[str]], str | None]
"""Optional user: given the current via point and its admissible targets, a target or None."""


def _terminal_progress() -> Callable[[str], None] | None:
    """Building a large map's controllers takes a while the first time: say each step on a
    terminal's stderr (one overwritten line), nothing when stderr is not a terminal."""
    if not sys.stderr.isatty():
        return None

    def say(line: str) -> None:
        sys.stderr.write(f"\r\033[Kvarauto: {line}")
        sys.stderr.flush()

    return say


class NavigationEnv(gym.Env[np.int64, np.int64]):
    """Navigation between via points with harmonic controllers as temporally extended actions."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        map: str | Path | GridMap = "office",  # noqa: A002 - the documented keyword
        robot: str | Robot = "wheeled",
        start: str | None = None,
        goal: str | None = None,
        r_goal: float = 100.0,
        time_cost: float = 0.0,
        max_decisions: int = 100,
        commander: Commander | None = None,
        render_mode: str | None = None,
        progress: Callable[[str], None] | None = None,
        radius: float | None = None,
    ) -> None:
        say = progress or _terminal_progress()
        self.world = make_world(map, robot, progress=say, radius=radius)  # radius: the map's
        if progress is None and say is not None:
            sys.stderr.write("\r\033[K")  # the build is done: clear its line
        self.graph = self.world.task(start, goal)
        self.r_goal, self.time_cost, self.max_decisions = r_goal, time_cost, max_decisions
        self.commander, self.render_mode = commander, render_mode
        n = self.graph.n_states
        self.observation_space = gym.spaces.Discrete(n)
        self.action_space = gym.spaces.Discrete(n)
        self._state, self._decisions = self.graph.start, 0

    def _info(self, smdp: dict[str, Any] | None = None) -> dict[str, Any]:
        info: dict[str, Any] = {
            "action_mask": self.graph.admissible[self._state].astype(np.int8),
            "via_point": self.graph.names[self._state],
        }
        if smdp is not None:
            info["smdp"] = smdp
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("start")
        self._state = self.graph.index(start) if start else self.graph.start
        self._decisions = 0
        return np.int64(self._state), self._info()

    def step(self, action: Any) -> tuple[np.int64, float, bool, bool, dict[str, Any]]:
        index = int(action)
        if index != action or not 0 <= index < self.graph.n_states:
            raise ValueError(
                f"action {action!r} is not a via point index in 0..{self.graph.n_states - 1}"
            )
        here = self.graph.names[self._state]
        target, commanded_by = self.graph.names[index], "agent"
        if self.commander is not None:
            wish = self.commander(here, self.world.supervisor.admissible(here))
            if wish is not None:
                target, commanded_by = wish, "user"
        verdict = self.world.supervisor.check_action(here, target)
        self._decisions += 1
        truncated = self._decisions >= self.max_decisions
        smdp: dict[str, Any] = {
            "commanded": target,
            "commanded_by": commanded_by,
            "overridden": not verdict.accepted,
            "reason": verdict.reason.value if verdict.reason else None,
            "detail": verdict.detail,
        }
        if not verdict.accepted:
            smdp.update(executed=None, tau=0.0, r_task=0.0, r_user=0.0)
            return np.int64(self._state), 0.0, False, truncated, self._info(smdp)
        tau = self.world.supervisor.motion(here, target).tau
        self._state = self.graph.index(target)
        terminated = self._state == self.graph.goal
        reward = (self.r_goal if terminated else 0.0) - self.time_cost * tau
        smdp.update(executed=target, tau=tau, r_task=reward, r_user=0.0)
        return np.int64(self._state), float(reward), terminated, truncated, self._info(smdp)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from varauto.rendering.png import render_rgb  # drawing stays outside step()
        from varauto.rendering.scene import map_scene

        grid = self.world.grid
        x, y = grid.via_xy(self.graph.names[self._state])
        return render_rgb(map_scene(grid, robot={"x": x, "y": y, "theta": 0.0}))
