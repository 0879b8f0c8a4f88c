"""The Gymnasium environment varauto/Navigation-v0."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import varauto  # noqa: F401  (registers the environment)
from varauto.smdp.env_render import NoWindowWarning
from varauto.supervisor.plans import shortest_route


@pytest.fixture(scope="module")
def env() -> gym.Env:
    return gym.make("varauto/Navigation-v0", map="office", robot="wheeled")


def test_passes_the_full_gymnasium_env_checker_with_rendering() -> None:
    # No skips: check_env also builds the env in every declared render mode (human included,
    # which warns on a machine without a display) and calls render().
    env = gym.make("varauto/Navigation-v0", map="loop", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoWindowWarning)
        check_env(env.unwrapped)


def test_spaces_and_mask_describe_the_admissible_set(env: gym.Env) -> None:
    obs, info = env.reset(seed=0)
    graph = env.unwrapped.graph
    assert env.observation_space.n == env.action_space.n == graph.n_states
    assert obs == graph.start
    assert info["action_mask"].tolist() == graph.admissible[graph.start].astype(int).tolist()


def test_optimal_route_reaches_goal_with_goal_reward(env: gym.Env) -> None:
    _, _ = env.reset(seed=0)
    graph = env.unwrapped.graph
    route = shortest_route(graph, graph.start, graph.goal)
    total, terminated = 0.0, False
    for target in route[1:]:
        obs, reward, terminated, truncated, info = env.step(target)
        assert obs == target and not info["smdp"]["overridden"]
        assert info["smdp"]["tau"] == pytest.approx(
            graph.tau[route[route.index(target) - 1], target]
        )
        assert info["smdp"]["commanded_by"] == "agent"
        total += reward
    assert terminated and total == pytest.approx(100.0)


def test_inadmissible_action_is_refused_and_not_executed(env: gym.Env) -> None:
    obs, info = env.reset(seed=0)
    bad = int(np.flatnonzero(info["action_mask"] == 0)[0])
    obs2, reward, terminated, _, info = env.step(bad)
    assert obs2 == obs and reward == 0.0 and not terminated
    assert info["smdp"]["overridden"] and info["smdp"]["reason"] in {"not-applicable"}
    assert info["smdp"]["tau"] == 0.0 and info["smdp"]["executed"] == ""
    assert info["smdp"]["detail"]


def test_user_commander_overrides_the_agent_and_is_reported() -> None:
    env = gym.make("varauto/Navigation-v0", map="loop", commander=lambda here, options: options[-1])
    env.reset(seed=0)
    graph = env.unwrapped.graph
    _, _, _, _, info = env.step(int(graph.actions(graph.start)[0]))
    assert info["smdp"]["commanded_by"] == "user"
    assert (
        info["smdp"]["executed"]
        == env.unwrapped.world.supervisor.admissible(graph.names[graph.start])[-1]
    )


def test_time_cost_is_charged_per_second() -> None:
    env = gym.make("varauto/Navigation-v0", map="office", time_cost=0.5)
    _, info = env.reset(seed=0)
    a = int(np.flatnonzero(info["action_mask"])[0])
    _, reward, terminated, _, info = env.step(a)
    expected = (100.0 if terminated else 0.0) - 0.5 * info["smdp"]["tau"]
    assert reward == pytest.approx(expected)


@pytest.mark.parametrize("action", [-1, 12, 2.5])
def test_an_action_outside_the_space_is_an_error_naming_it(env: gym.Env, action) -> None:
    # -1 used to run the controller to the last via point (Python's negative indexing).
    env.reset(seed=0)
    with pytest.raises(ValueError, match=f"action {action!r} is not a via point index in 0..11"):
        env.unwrapped.step(action)
