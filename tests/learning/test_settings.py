"""LearnSettings: every decision is a validated field (docs/model.md §2-§4)."""

from __future__ import annotations

import pytest

from varauto.learning.settings import LearnSettings


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("alpha", 0.0), ("alpha", 1.5), ("gamma", 1.0), ("gamma", 0.0), ("discount", "per-step"),
        ("r_goal", 0.0), ("time_cost", -1.0), ("exploration", "greedy"), ("epsilon", 1.2),
        ("epsilon_decay", 0.0), ("temperature", 0.0), ("kappa", -1.0), ("user_reward", "log"),
        ("margin", -0.1), ("mode", "auto"), ("max_decisions", 0), ("max_decisions", 2.5),
        ("max_decisions", 1_000_001), ("r_goal", 1e308), ("time_cost", 2e9), ("q_init", -1e4),
        ("kappa", 1e4),
        ("bounds", "yes"), ("alpha", float("nan")), ("q_init", float("inf")),
        ("max_detour", 0.5), ("max_detour", float("nan")), ("max_detour", "2"),
        ("max_detour", True), ("max_detour", None), ("max_detour", -float("inf")),
    ],
)
def test_bad_values_are_rejected_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=rf"LearnSettings\.{field} = "):
        LearnSettings(**{field: value})


def test_epsilon_min_cannot_exceed_epsilon() -> None:
    with pytest.raises(ValueError, match="epsilon_min"):
        LearnSettings(epsilon=0.1, epsilon_min=0.2)


def test_epsilon_decays_per_episode_down_to_its_floor() -> None:
    s = LearnSettings(epsilon=0.4, epsilon_decay=0.5, epsilon_min=0.05)
    assert [s.epsilon_at(k) for k in range(5)] == [0.4, 0.2, 0.1, 0.05, 0.05]


def test_round_trip_and_unknown_fields() -> None:
    s = LearnSettings(alpha=0.3, mode="training", max_decisions=17, user_reward="normalised")
    assert LearnSettings.from_dict(s.to_dict()) == s
    with pytest.raises(ValueError, match="unknown field.*colour"):
        LearnSettings.from_dict({**s.to_dict(), "colour": "red"})


def test_default_episode_length_is_four_decisions_per_state() -> None:
    assert LearnSettings().decisions_limit(12) == 48
    assert LearnSettings(max_decisions=200).decisions_limit(12) == 200


def test_max_detour_inf_is_null_in_json_and_comes_back() -> None:
    paper = LearnSettings(max_detour=float("inf"))
    assert paper.to_dict()["max_detour"] is None
    assert LearnSettings.from_dict(paper.to_dict()) == paper
    assert LearnSettings.from_dict({"max_detour": 1}).max_detour == 1
    with pytest.raises(ValueError, match=r"max_detour = 0.9: must be >= 1"):
        LearnSettings(max_detour=0.9)


def test_settings_saved_before_max_detour_get_the_papers_bounds() -> None:
    assert LearnSettings.from_saved({"alpha": 0.3}) == LearnSettings(alpha=0.3,
                                                                     max_detour=float("inf"))
    assert LearnSettings.from_saved(LearnSettings().to_dict()) == LearnSettings()
