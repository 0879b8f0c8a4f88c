"""The Gymnasium environment ``varauto/Navigation-v0``: the SMDP over safe controllers.

Observations are via-point indices, actions the via point whose controller to run
(``Discrete(S)`` both). ``info["action_mask"]`` and :meth:`NavigationEnv.action_masks` (the
sb3-contrib ``MaskablePPO`` convention) mark the admissible set of the current via point; an
inadmissible action is refused by the supervisor and not executed (the robot stays,
``tau = 0``, ``info["smdp"]["overridden"]`` is true with the reason, the reward is
``-refused_penalty``). The reward is the task reward of docs/model.md §2: ``r_goal`` on the
transition into the goal, minus ``time_cost * tau``. Each step's duration is
``info["smdp"]["tau"]`` seconds, for SMDP discounting ``gamma ** tau``.

``reset()`` and ``step()`` give infos with the same keys and value types (strings are ``""``
where there is nothing to name), so recorders such as Minari's ``DataCollector`` can store
them.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np

from varauto.control.robots import Robot
from varauto.maps.grid import GridMap
from varauto.smdp.env_render import HumanWindow, frame_scene
from varauto.smdp.world import World, make_world

Commander = Callable[[str, list[str]], str | None]
"""Optional user: given the current via point and its admissible targets, a target or None."""
Progress = Callable[[str], None]
"""Called with one line of text per step of the build (fields, paths, each motion)."""

MAX_DECISIONS = 100
"""Decisions per episode that ``gym.make`` allows (``max_episode_steps`` of the registration)."""
_SLOW_BUILD_WORK = 2_000_000
"""Cells x via points above which building the controllers takes seconds: say so on stderr."""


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
    """Navigation between via points with harmonic controllers as temporally extended actions.

    Args:
        map: A built-in map name, a map file or a :class:`GridMap`.
        robot: ``"wheeled"``, ``"legged"`` or a :class:`Robot`.
        start: Start via point (default: the map's).
        goal: Goal via point (default: the map's).
        r_goal: Reward on the transition into the goal, > 0.
        time_cost: Reward per second of controller run time charged on every executed
            transition (``-time_cost * tau``), >= 0. With 0 (default) only ``gamma ** tau``
            discounting makes quick routes better; with > 0 an agent that ignores ``tau``
            also learns them.
        refused_penalty: Reward ``-refused_penalty`` for a refused (inadmissible) action,
            >= 0. An agent without masks otherwise sees 0 for a refusal, as for any move
            that is not the last.
        max_decisions: Truncate after this many decisions; ``None`` (default) leaves it to
            ``gym.make``'s ``max_episode_steps`` (100, registered).
        commander: An optional user that may override the agent at every decision.
        render_mode: ``"rgb_array"`` (an ``(H, W, 3)`` image) or ``"human"`` (a matplotlib
            window; where none can open, a ``NoWindowWarning`` says why and nothing is drawn).
        radius: The robot's footprint radius in metres (default: the map's, docs/maps.md).
        progress: ``None`` (default) tells each step of the build on a terminal's stderr
            (one overwritten line) and, elsewhere, a big map's build in two lines;
            ``False`` is silent; a callable gets every step's line instead.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        map: str | Path | GridMap = "office",  # noqa: A002 - the documented keyword
        robot: str | Robot = "wheeled",
        start: str | None = None,
        goal: str | None = None,
        r_goal: float = 100.0,
        time_cost: float = 0.0,
        refused_penalty: float = 0.0,
        max_decisions: int | None = None,
        commander: Commander | None = None,
        render_mode: str | None = None,
        progress: Progress | bool | None = None,
        radius: float | None = None,
    ) -> None:
        _check_settings(r_goal, time_cost, refused_penalty, max_decisions, render_mode)
        self._window = HumanWindow.open() if render_mode == "human" else None
        self.world = _build_world(map, robot, progress, radius)  # radius: the map's by default
        self.graph = self.world.task(start, goal)
        self.r_goal, self.time_cost = float(r_goal), float(time_cost)
        self.refused_penalty, self.max_decisions = float(refused_penalty), max_decisions
        self.commander, self.render_mode = commander, render_mode
        n = self.graph.n_states
        self.observation_space = gym.spaces.Discrete(n)
        self.action_space = gym.spaces.Discrete(n)
        self._state, self._decisions = self.graph.start, 0
        self._trail: list[int] = [self._state]

    # ------------------------------------------------------------------ the MDP
    @property
    def state(self) -> int:
        """The index of the via point the robot is at (the observation)."""
        return int(self._state)

    def action_masks(self) -> np.ndarray:
        """The admissible actions of the current via point, equal to ``info["action_mask"]``."""
        return self.graph.admissible[self._state].astype(np.int8)

    def _info(self, smdp: dict[str, Any]) -> dict[str, Any]:
        return {
            "action_mask": self.action_masks(),
            "via_point": self.graph.names[self._state],
            "smdp": smdp,
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.int64, dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("start")
        self._state = self.graph.index(start) if start else self.graph.start
        self._decisions, self._trail = 0, [self._state]
        self._draw_window()
        return np.int64(self._state), self._info(smdp_info())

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
        truncated = self.max_decisions is not None and self._decisions >= self.max_decisions
        if not verdict.accepted:
            reward = -self.refused_penalty
            smdp = smdp_info(target, commanded_by, reason=str(verdict.reason or ""),
                              detail=verdict.detail, r_task=reward)  # fmt: skip
            self._draw_window()
            return np.int64(self._state), reward, False, truncated, self._info(smdp)
        tau = self.world.supervisor.motion(here, target).tau
        self._state = self.graph.index(target)
        self._trail.append(self._state)
        terminated = self._state == self.graph.goal
        reward = (self.r_goal if terminated else 0.0) - self.time_cost * tau
        smdp = smdp_info(target, commanded_by, executed=target, tau=tau, r_task=reward)
        self._draw_window()
        return np.int64(self._state), float(reward), terminated, truncated, self._info(smdp)

    # ------------------------------------------------------------------ drawing
    def render(self) -> np.ndarray | None:
        """``rgb_array``: the map with the robot and its route this episode, ``(H, W, 3)``
        ``uint8``; ``human``: the same in a window (drawn at every step); else ``None``."""
        if self.render_mode == "rgb_array":
            from varauto.rendering.png import render_rgb  # drawing stays outside step()

            return render_rgb(self._scene())
        self._draw_window()
        return None

    def _scene(self) -> dict[str, Any]:
        names, motion = self.graph.names, self.world.supervisor.motion
        legs = zip(self._trail, self._trail[1:], strict=False)
        driven = [motion(names[a], names[b]).path for a, b in legs]
        return frame_scene(self.world.grid, names[self._state], driven)

    def _draw_window(self) -> None:
        if self._window is not None:
            self._window.draw(self._scene(), self.metadata["render_fps"])

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
            self._window = None
        super().close()


class ActionMasks(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """The outermost wrapper of ``gym.make``: ``env.action_masks()`` on the made env.

    Gymnasium's wrappers do not forward methods, so without it only ``env.unwrapped`` has
    :meth:`NavigationEnv.action_masks`; sb3-contrib finds it either way.
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def action_masks(self) -> np.ndarray:
        """The admissible actions now, equal to ``info["action_mask"]``."""
        return self.env.get_wrapper_attr("action_masks")()


class AdmissibleActions(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """For agents without action masks (DQN, plain PPO): action ``k`` runs the ``k``-th
    admissible controller of the current via point (in index order, ``k`` modulo their
    number), so no action is ever refused and each one moves the robot.

    The action space is ``Discrete(K)``, ``K`` the most admissible controllers any via
    point has; ``info["action_mask"]`` and ``action_masks()`` keep the underlying env's
    meaning (via point indices). The observation is unchanged: the same ``k`` means another
    controller at another via point, which a learner of ``Q(s, k)`` handles as any action.
    """

    def __init__(self, env: gym.Env) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.ActionWrapper.__init__(self, env)
        admissible = cast(NavigationEnv, env.unwrapped).graph.admissible
        self._choices = [np.flatnonzero(row) for row in admissible]
        self.action_space = gym.spaces.Discrete(max(1, max(len(c) for c in self._choices)))

    def action(self, action: Any) -> np.int64:
        at = cast(NavigationEnv, self.env.unwrapped).state
        here = self._choices[at]
        if not len(here):
            return np.int64(at)  # nothing applies here: refused
        return np.int64(here[int(action) % len(here)])


def smdp_info(
    commanded: str = "",
    commanded_by: str = "",
    *,
    executed: str = "",
    reason: str = "",
    detail: str = "",
    tau: float = 0.0,
    r_task: float = 0.0,
) -> dict[str, Any]:
    """The ``info["smdp"]`` record: the same keys and types at reset and at every step."""
    return {
        "commanded": commanded,
        "commanded_by": commanded_by,
        "executed": executed,
        "overridden": bool(commanded) and not executed,
        "reason": reason,
        "detail": detail,
        "tau": float(tau),
        "r_task": float(r_task),
        "r_user": 0.0,
    }


def _check_settings(
    r_goal: float, time_cost: float, refused: float, max_decisions: int | None, mode: str | None
) -> None:
    """Raise ``ValueError`` naming the first bad keyword."""
    problems = {
        "r_goal": None if np.isfinite(r_goal) and r_goal > 0 else "must be a number > 0",
        "time_cost": None if np.isfinite(time_cost) and time_cost >= 0 else "must be >= 0",
        "refused_penalty": None if np.isfinite(refused) and refused >= 0 else "must be >= 0",
        "max_decisions": None if max_decisions is None or max_decisions >= 1 else "must be >= 1",
        "render_mode": None if mode in (None, *NavigationEnv.metadata["render_modes"])
        else f"{mode!r}: choose human, rgb_array or None",
    }
    for name, problem in problems.items():
        if problem is not None:
            raise ValueError(f"NavigationEnv: {name}: {problem}")


def _build_world(source: str | Path | GridMap, robot: str | Robot, progress: Any,
                 radius: float | None) -> World:  # fmt: skip
    """Build the supervisor, telling its progress (see ``NavigationEnv``'s ``progress``)."""
    if progress is False:
        return make_world(source, robot, radius=radius)
    if callable(progress):
        return make_world(source, robot, progress=progress, radius=radius)
    terminal = _terminal_progress()
    if terminal is not None:
        world = make_world(source, robot, progress=terminal, radius=radius)
        sys.stderr.write("\r\033[K")  # the build is done: clear its line
        return world
    return _build_logged(source, robot, radius)


def _build_logged(source: str | Path | GridMap, robot: str | Robot,
                  radius: float | None) -> World:  # fmt: skip
    """Not on a terminal (a notebook, a log): two lines on stderr around a big map's build."""
    from varauto.maps import load_map

    grid = source if isinstance(source, GridMap) else load_map(source)
    if grid.blocked.size * len(grid.via_points) < _SLOW_BUILD_WORK:
        return make_world(grid, robot, radius=radius)
    rows, cols = grid.shape
    _say(f"varauto: building the controllers of {grid.name!r} ({len(grid.via_points)} via "
         f"points, {rows} x {cols} cells; the field cache makes later starts quick) ...")
    began = time.perf_counter()
    world = make_world(grid, robot, radius=radius)
    _say(f"varauto: {grid.name!r} ready in {time.perf_counter() - began:.1f} s: "
         f"{int(world.graph.admissible.sum())} admissible controllers")  # fmt: skip
    return world


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)
