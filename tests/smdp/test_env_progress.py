"""Building the environment tells its progress: fields, paths and motions, once each step."""

from __future__ import annotations

import gymnasium as gym


def test_make_reports_each_step_of_a_cold_build(tmp_path, monkeypatch):
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path))
    lines: list[str] = []
    env = gym.make("varauto/Navigation-v0", map="loop", progress=lines.append)
    n_motions = int(env.unwrapped.graph.admissible.sum())
    assert lines[0].startswith("harmonic fields: factorising")
    assert any(line.startswith("harmonic fields: solving") for line in lines)
    assert lines[-1].startswith("simulating motion")
    assert sum(line.startswith("simulating motion") for line in lines) >= n_motions
    warm: list[str] = []
    gym.make("varauto/Navigation-v0", map="loop", progress=warm.append)
    assert not any("factorising" in line for line in warm)  # the fields came from the cache
