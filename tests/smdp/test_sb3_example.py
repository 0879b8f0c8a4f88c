"""The README's MaskablePPO example runs (with fewer steps) wherever sb3-contrib is installed."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

pytest.importorskip("sb3_contrib")

README = Path(__file__).resolve().parents[2] / "README.md"


def _example() -> str:
    text = README.read_text(encoding="utf-8")
    section = text[text.index("### Stable-Baselines3: MaskablePPO"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


@pytest.mark.slow
def test_the_readme_maskable_ppo_example_runs_and_only_picks_admissible_actions(capsys) -> None:
    code = _example()
    assert "total_timesteps=5_000" in code
    code = code.replace("total_timesteps=5_000", "total_timesteps=256")
    ppo = 'MaskablePPO("MlpPolicy", env,'
    code = code.replace(ppo, ppo + " n_steps=128,")
    scope: dict = {}
    exec(compile(code, str(README), "exec"), scope)  # noqa: S102 - our own README
    env = scope["env"]
    printed = capsys.readouterr().out.strip()
    assert printed.startswith("room-nw -> ") and printed.endswith(" s")
    obs, _ = env.reset(seed=1)
    for _ in range(20):
        mask = env.action_masks()
        action, _ = scope["model"].predict(obs, action_masks=mask)
        assert mask[int(action)] == 1
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
