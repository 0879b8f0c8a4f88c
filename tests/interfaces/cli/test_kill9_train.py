"""kill -9 of ``varauto train --save`` at random moments: the agent file is always the old
one or the new one, complete and loadable, never half-written."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from varauto.learning.agent_file import load_agent
from varauto.smdp.world import make_world

KILLS = 4


@pytest.mark.slow
def test_kill_9_of_train_save_never_leaves_a_broken_agent_file(tmp_path: Path) -> None:
    env = {**os.environ, "VARAUTO_CACHE_DIR": str(tmp_path / "cache")}
    agent = tmp_path / "agent.json"
    base = [sys.executable, "-m", "varauto", "train", "loop", "--save", str(agent)]
    t0 = time.monotonic()
    subprocess.run([*base, "--episodes", "5"], env=env, check=True, capture_output=True)
    took = time.monotonic() - t0  # one whole run: start, learn, save
    graph = make_world("loop").task()
    rng, episodes = random.Random(40), [load_agent(agent, graph).episodes]
    for _ in range(KILLS):
        proc = subprocess.Popen([*base, "--resume", str(agent), "--episodes", "30"], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.3, 1.1) * took)  # around the moment it saves
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        episodes.append(load_agent(agent, graph).episodes)  # complete and loadable
        assert episodes[-1] in (episodes[-2], episodes[-2] + 30)
    for temp in tmp_path.glob(".agent.json.*"):
        temp.unlink()  # a killed writer cannot clean up; its temp file never is the agent
    assert load_agent(agent, graph).episodes == episodes[-1]
