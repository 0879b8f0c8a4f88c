"""Minari datasets (Farama's offline-RL format) from varauto's runs.

Two sources, one dataset layout (the Gymnasium env's: observations and actions are
via-point indices, rewards the task reward ``r_goal`` on arrival minus ``time_cost * tau``,
infos exactly the env's, ``infos["smdp"]`` included):

* an **agent file** (``varauto train --save``): the trained agent's policy is rolled out in
  ``varauto/Navigation-v0`` (its exploration policy by default, or greedy), nothing learned;
* a **web session** (the SQLite store of ``varauto serve``): its journal is replayed on a
  fresh session, so every recorded transition, the user's commanded ones marked
  ``commanded_by == "user"``, becomes a step with the user reward the learner gave it
  (``infos["smdp"]["r_user"]``). An episode ends where the robot reached the goal
  (terminated) or where the journal breaks it: a reset, a task switch, a zone toggle or a
  jump of position (truncated).

The dataset's environment spec recreates the env (``dataset.recover_environment()``).
Minari is optional: ``pip install 'varauto[minari]'``.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from varauto.commands.session import RobotSession
from varauto.learning.qlearning import QLearner
from varauto.outputs import writing
from varauto.smdp.env import smdp_info
from varauto.supervisor.graph import SMDPGraph

ENV_ID = "varauto/Navigation-v0"
NAMESPACE = "varauto"
POLICIES = ("explore", "greedy")
_BREAKS = {"reset", "task", "zone"}
"""Journal records after which the next transition starts a new episode."""


class ExportError(ValueError):
    """Input that cannot become a dataset; the message names the source and the reason."""


@dataclass
class Episode:
    """One episode in Minari's buffer layout (``observations`` one longer than ``actions``)."""

    observations: list[int]
    infos: list[dict[str, Any]]
    actions: list[int] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminations: list[bool] = field(default_factory=list)
    truncations: list[bool] = field(default_factory=list)

    def add(self, action: int, reward: float, terminated: bool, info: dict[str, Any]) -> None:
        self.actions.append(action)
        self.observations.append(action)
        self.rewards.append(float(reward))
        self.terminations.append(bool(terminated))
        self.truncations.append(False)
        self.infos.append(info)


@dataclass(frozen=True)
class Exported:
    """What was written."""

    dataset_id: str
    path: Path
    episodes: int
    steps: int
    users_steps: int


def step_info(graph: SMDPGraph, state: int, smdp: dict[str, Any]) -> dict[str, Any]:
    """The env's info at via point ``state`` (same keys and types as ``NavigationEnv``)."""
    return {"action_mask": graph.admissible[state].astype(np.int8),
            "via_point": graph.names[state], "smdp": smdp}  # fmt: skip


def task_reward(learner: QLearner, s: int, a: int) -> tuple[float, float]:
    """``(reward, tau)`` of the env for the transition ``s -> a`` under ``learner``'s task."""
    graph, settings = learner.graph, learner.settings
    tau = float(graph.tau[s, a])
    reward = (settings.r_goal if a == graph.goal else 0.0) - settings.time_cost * tau
    return reward, tau


# --------------------------------------------------------------------------- sessions
def journal_episodes(session: RobotSession, records: Iterable[Mapping[str, Any]]) -> list[Episode]:
    """Replay a session journal on ``session`` (fresh) and cut its transitions into episodes.

    Raises:
        ExportError: naming the first record that does not fit the session's map.
    """
    from varauto.commands.persistence import replay
    from varauto.commands.training import trained_records

    done: list[Episode] = []
    current: Episode | None = None
    for i, record in enumerate(records):
        kind = record.get("kind")
        try:  # a training job's record stands for its transitions and episodes
            for rec in trained_records(session, record) if kind == "train" else [record]:
                current = _step(session, rec, current, done, replay)
        except (KeyError, ValueError, TypeError) as err:
            raise ExportError(f"journal record {i} ({kind}): {err}") from None
    if current is not None:
        _close(current, done)
    return done


def _step(session: RobotSession, rec: Mapping[str, Any], current: Episode | None,
          done: list[Episode], replay: Any) -> Episode | None:
    """Apply one journal record, cutting the transitions into episodes."""
    kind = rec.get("kind")
    if kind == "transition":
        return _transition(session, rec, current, done)
    if current is not None and (kind == "episode" or kind in _BREAKS):
        if kind == "episode":
            goal = session.learner.graph.goal
            current.terminations[-1] = current.observations[-1] == goal
        _close(current, done)
        current = None
    replay(session, [rec])
    return current


def _transition(session: RobotSession, rec: Mapping[str, Any], current: Episode | None,
                done: list[Episode]) -> Episode:  # fmt: skip
    learner = session.learner
    graph = learner.graph
    s, a, commanded = graph.index(str(rec["s"])), graph.index(str(rec["a"])), bool(rec["commanded"])
    if current is not None and current.observations[-1] != s:
        _close(current, done)
        current = None
    if current is None:
        current = Episode([s], [step_info(graph, s, smdp_info())])
    reward, tau = task_reward(learner, s, a)
    update = learner.update(s, a, commanded=commanded)
    smdp = smdp_info(graph.names[a], "user" if commanded else "agent", executed=graph.names[a],
                     tau=tau, r_task=reward)  # fmt: skip
    smdp["r_user"] = float(update.r_user) if update is not None else 0.0
    current.add(a, reward, a == graph.goal, step_info(graph, a, smdp))
    return current


def _close(episode: Episode, done: list[Episode]) -> None:
    """Finish ``episode`` (truncated unless it terminated) and keep it if it has steps."""
    if episode.actions:
        episode.truncations[-1] = not episode.terminations[-1]
        done.append(episode)
    return None


# --------------------------------------------------------------------------- agents
def rollout_episodes(env: gym.Env, learner: QLearner, episodes: int, *, policy: str = "explore",
                     seed: int = 0) -> list[Episode]:  # fmt: skip
    """Run ``learner``'s policy in ``env`` (a ``gym.make`` of the navigation env) without
    learning: ``"explore"`` its exploration rule at its current epsilon, ``"greedy"`` the
    greedy policy."""
    choose = learner.greedy if policy == "greedy" else learner.choose
    out = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed if k == 0 else None)
        episode = Episode([int(obs)], [info])
        finished = False
        while not finished:
            action = choose(int(obs))
            obs, reward, terminated, truncated, info = env.step(action)
            episode.add(int(action), float(reward), terminated, info)
            episode.observations[-1] = int(obs)
            episode.truncations[-1] = bool(truncated) and not terminated
            finished = terminated or truncated
        out.append(episode)
    return out


# --------------------------------------------------------------------------- writing
def dataset_name(text: str) -> str:
    """A Minari dataset name from free text (letters, digits, ``-`` and ``_``)."""
    name = re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-_")
    return name or "run"


def env_spec(map_source: str, robot: str, start: str, goal: str, *, r_goal: float,
             time_cost: float) -> gym.envs.registration.EnvSpec:  # fmt: skip
    """The registered env's spec with this task's map, robot, start, goal and reward."""
    kwargs = {"map": map_source, "robot": robot, "start": start, "goal": goal,
              "r_goal": float(r_goal), "time_cost": float(time_cost), "progress": False}
    return replace(gym.spec(ENV_ID), kwargs=kwargs)


@contextmanager
def _datasets_path(out: Path) -> Iterator[None]:
    """Point Minari at ``out`` (it reads ``MINARI_DATASETS_PATH``) for the duration."""
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(out)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = before


def _stack(infos: list[Any]) -> Any:
    """A list of (nested) info dicts as one dict of lists, Minari's buffer layout."""
    if isinstance(infos[0], dict):
        return {key: _stack([info[key] for info in infos]) for key in infos[0]}
    return infos


def write_dataset(out: Path, dataset_id: str, episodes: list[Episode],
                  env: gym.envs.registration.EnvSpec | gym.Env, *, algorithm: str,
                  description: str) -> Exported:  # fmt: skip
    """Write ``episodes`` as the Minari dataset ``dataset_id`` under the folder ``out``
    (created if missing); ``env`` (a spec, or an env made from one) is what
    ``recover_environment()`` rebuilds.

    Raises:
        ExportError: no episodes, or a dataset of that id already in ``out``.
        OSError: ``out`` cannot be created.
        OutputError: the dataset could not be written (a full disk); nothing of it is left,
            as after any exception while writing (Ctrl-C too).
    """
    import warnings

    import minari
    from minari.data_collector import EpisodeBuffer

    out = Path(out).expanduser().resolve()  # minari writes a relative path doubled
    if not episodes:
        raise ExportError("nothing to export: no transition was recorded")
    if (out / dataset_id).exists():
        raise ExportError(f"{out / dataset_id}: a dataset of that name exists; choose "
                          "another --name or --out")  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    buffers = [
        EpisodeBuffer(id=i, observations=ep.observations, actions=ep.actions,
                      rewards=ep.rewards, terminations=ep.terminations,
                      truncations=ep.truncations, infos=_stack(ep.infos))  # fmt: skip
        for i, ep in enumerate(episodes)
    ]
    target = out / dataset_id
    try:
        with writing(target), _datasets_path(out), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=".*(author|code_permalink).*")
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, eval_env=env, algorithm_name=algorithm,
                description=description,
                requirements=["varauto"],
            )  # fmt: skip
    except BaseException:
        shutil.rmtree(target, ignore_errors=True)  # it did not exist: half a dataset goes
        raise
    users = sum(info["smdp"]["commanded_by"] == "user" for ep in episodes for info in ep.infos)
    steps = sum(len(ep.actions) for ep in episodes)
    return Exported(dataset_id, target, len(episodes), steps, users)
