"""Agents without action masks (DQN, plain PPO): the AdmissibleActions wrapper."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import varauto  # noqa: F401  (registers the environment)
from varauto.smdp.env import AdmissibleActions, NavigationEnv
from varauto.supervisor.plans import shortest_route

OFFICE = NavigationEnv("office", progress=False)


def test_the_wrapped_env_passes_the_gymnasium_checker() -> None:
    check_env(AdmissibleActions(NavigationEnv("office", progress=False, render_mode="rgb_array")))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(0, 40), min_size=1, max_size=60))
def test_no_action_is_ever_refused_and_each_one_moves_the_robot(actions) -> None:
    env = AdmissibleActions(OFFICE)
    env.reset(seed=0)
    for k in actions:
        here = env.unwrapped.graph.names[env.unwrapped.state]
        _, _, terminated, _, info = env.step(k % env.action_space.n)
        assert info["smdp"]["executed"] and info["smdp"]["executed"] != here
        assert info["smdp"]["tau"] > 0
        if terminated:
            env.reset()


def _learned_route(env: gym.Env) -> list[str]:
    """Tabular Q-learning, epsilon-greedy over every action and no mask, as DQN explores;
    then its greedy route from the start."""
    env = gym.wrappers.TimeLimit(env, max_episode_steps=100)
    rng = np.random.default_rng(0)
    q = np.zeros((env.observation_space.n, env.action_space.n))
    for _ in range(300):
        s, _ = env.reset(seed=int(rng.integers(1 << 30)))
        done = False
        while not done:
            a = int(rng.integers(env.action_space.n)) if rng.random() < 0.2 else int(q[s].argmax())
            s2, r, terminated, truncated, info = env.step(a)
            target = r + (0.0 if terminated else 0.95 ** info["smdp"]["tau"] * q[s2].max())
            q[s, a] += 0.5 * (target - q[s, a])
            s, done = s2, terminated or truncated
    s, _ = env.reset(seed=0)
    graph = env.unwrapped.graph
    route = [graph.names[s]]
    for _ in range(len(graph.names)):
        s, _, terminated, _, _ = env.step(int(q[s].argmax()))
        route.append(graph.names[s])
        if terminated:
            break
    return route


def test_an_unmasked_learner_that_stays_at_the_start_learns_the_route_through_the_wrapper():
    plain = _learned_route(NavigationEnv("office", progress=False))
    assert set(plain) == {"room-nw"}  # its greedy choice is refused, again and again
    route = _learned_route(AdmissibleActions(NavigationEnv("office", progress=False)))
    graph = OFFICE.graph
    assert route[-1] == graph.names[graph.goal], route
    best = shortest_route(graph, graph.start, graph.goal)
    assert len(route) <= len(best) + 2, (route, [graph.names[k] for k in best])
