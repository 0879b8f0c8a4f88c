"""The Gymnasium env as libraries use it: masks, infos, limits, penalties, rendering, progress."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import varauto  # noqa: F401  (registers the environment)
from varauto.smdp.env import MAX_DECISIONS, NavigationEnv
from varauto.smdp.env_render import NoWindowWarning


@pytest.fixture(scope="module")
def office() -> gym.Env:
    return gym.make("varauto/Navigation-v0", map="office")


def _shape(value: Any) -> Any:
    """Keys and value types, recursively: what a recorder needs to be constant."""
    if isinstance(value, dict):
        return {k: _shape(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return ("ndarray", value.dtype.str, value.shape)
    return type(value).__name__


@settings(max_examples=30, deadline=None)
@given(actions=st.lists(st.integers(0, 11), min_size=1, max_size=40))
def test_masks_and_infos_hold_along_any_action_stream(office: gym.Env, actions) -> None:
    env = office.unwrapped
    obs, info = office.reset(seed=0)
    reference = _shape(info)
    for action in actions:
        mask = office.action_masks()  # on what gym.make returns, as on the env itself
        assert np.array_equal(mask, info["action_mask"]) and mask.dtype == np.int8
        assert np.array_equal(env.action_masks(), mask)
        obs2, _, terminated, _, info = office.step(action)
        assert _shape(info) == reference  # reset() and step() infos: same keys and types
        if mask[action]:
            assert obs2 == action and info["smdp"]["executed"] == info["via_point"]
            assert info["smdp"]["tau"] > 0 and not info["smdp"]["overridden"]
        else:
            assert obs2 == obs and info["smdp"]["overridden"] and info["smdp"]["reason"]
        obs = obs2
        if terminated:
            obs, info = office.reset()


def test_registration_truncates_at_max_episode_steps() -> None:
    env = gym.make("varauto/Navigation-v0", map="loop")
    assert env.spec.max_episode_steps == MAX_DECISIONS
    env.reset(seed=0)
    refused = int(np.flatnonzero(env.unwrapped.action_masks() == 0)[0])
    steps = truncated = 0
    while not truncated:
        _, _, _, truncated, _ = env.step(refused)
        steps += 1
    assert steps == MAX_DECISIONS
    short = gym.make("varauto/Navigation-v0", map="loop", max_episode_steps=7)
    short.reset(seed=0)
    assert [short.step(refused)[3] for _ in range(7)] == [False] * 6 + [True]


def test_refused_penalty_is_charged_only_for_a_refusal() -> None:
    env = gym.make("varauto/Navigation-v0", map="office", refused_penalty=2.5, time_cost=0.1)
    _, info = env.reset(seed=0)
    bad = int(np.flatnonzero(info["action_mask"] == 0)[0])
    good = int(np.flatnonzero(info["action_mask"])[0])
    _, reward, *_ = env.step(bad)
    assert reward == -2.5
    _, reward, terminated, _, info = env.step(good)
    assert reward == pytest.approx((100.0 if terminated else 0.0) - 0.1 * info["smdp"]["tau"])


@pytest.mark.parametrize(
    ("keyword", "value", "message"),
    [
        ("r_goal", 0.0, "r_goal: must be a number > 0"),
        ("time_cost", -1.0, "time_cost: must be >= 0"),
        ("refused_penalty", float("nan"), "refused_penalty: must be >= 0"),
        ("max_decisions", 0, "max_decisions: must be >= 1"),
        ("render_mode", "ansi", "render_mode: 'ansi': choose human, rgb_array or None"),
    ],
)
def test_bad_settings_are_refused_naming_the_keyword(keyword, value, message) -> None:
    with pytest.raises(ValueError, match=f"NavigationEnv: {message}"):
        NavigationEnv(map="loop", **{keyword: value})


def test_rgb_array_is_an_image_of_the_map() -> None:
    env = gym.make("varauto/Navigation-v0", map="loop", render_mode="rgb_array")
    _, info = env.reset(seed=0)
    first = env.render()
    assert first.ndim == 3 and first.shape[2] == 3 and first.dtype == np.uint8
    assert first.shape[0] > 100 and first.shape[1] > 100
    env.step(int(np.flatnonzero(info["action_mask"])[0]))
    moved = env.render()
    assert moved.shape == first.shape and not np.array_equal(moved, first)
    plain = gym.make("varauto/Navigation-v0", map="loop")
    plain.reset(seed=0)
    assert plain.render() is None


def test_human_mode_without_a_display_says_why_and_still_runs(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    with pytest.warns(NoWindowWarning, match="no display .*DISPLAY.*rgb_array"):
        env = gym.make("varauto/Navigation-v0", map="loop", render_mode="human")
    _, info = env.reset(seed=0)
    env.step(int(np.flatnonzero(info["action_mask"])[0]))
    assert env.render() is None
    env.close()


def test_human_mode_draws_in_a_window_when_one_can_open(monkeypatch) -> None:
    import matplotlib.pyplot as plt

    from varauto.smdp import env_render

    monkeypatch.setattr(env_render, "window_problem", lambda: None)
    monkeypatch.setattr(plt, "pause", lambda interval: None)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoWindowWarning)
        env = gym.make("varauto/Navigation-v0", map="loop", render_mode="human")
    window = env.unwrapped._window
    env.reset(seed=0)
    assert window.figure.axes and window.figure.axes[0].get_title() == "loop"
    env.close()
    assert env.unwrapped._window is None and not plt.fignum_exists(window.figure.number)


def test_a_big_build_off_a_terminal_is_said_in_two_lines(monkeypatch, capsys) -> None:
    from varauto.smdp import env as env_module

    monkeypatch.setattr(env_module, "_SLOW_BUILD_WORK", 0)  # loop counts as big here
    gym.make("varauto/Navigation-v0", map="loop")
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 2
    assert "building the controllers of 'loop'" in lines[0] and "via points" in lines[0]
    assert "ready in" in lines[1] and "admissible controllers" in lines[1]
    gym.make("varauto/Navigation-v0", map="loop", progress=False)
    assert capsys.readouterr().err == ""


def test_a_small_map_builds_silently_by_default(capsys) -> None:
    gym.make("varauto/Navigation-v0", map="loop")
    assert capsys.readouterr().err == ""
