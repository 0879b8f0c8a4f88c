"""Agent files: safe to load, atomic to write, and resuming exactly where they stopped."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from varauto.commands.episodes import train
from varauto.commands.users import parse_users
from varauto.learning import agent_file
from varauto.learning.agent_file import (
    AgentFileError,
    graph_fingerprint,
    load_agent,
    load_patterns,
    save_agent,
)
from varauto.learning.patterns import PatternLearner
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph, random_graph
from varauto.outputs import OutputError
from varauto.supervisor.graph import SMDPGraph

GRAPH = random_graph(9, 2)


def state(learner: QLearner) -> tuple:
    return (learner.q.tobytes(), learner.bias.tobytes(), learner.counts.tobytes(),
            learner.episodes, str(learner.rng.bit_generator.state), learner.command_log,
            learner.settings, learner.seed)


def trained(path: Path | None = None) -> QLearner:
    learner = QLearner(GRAPH, LearnSettings(kappa=2.0, mode="full"), seed=4)
    train(learner, 15, parse_users(["random:0.4"], GRAPH, 1), starts="random")
    if path is not None:
        save_agent(path, learner)
    return learner


def test_save_load_and_go_on_equals_never_stopping(tmp_path: Path) -> None:
    path = tmp_path / "agent.json"
    saved = trained(path)
    loaded = load_agent(path, GRAPH)
    assert state(loaded) == state(saved)
    train(saved, 10, starts="random")
    train(loaded, 10, starts="random")
    assert state(loaded) == state(saved)
    doc = json.loads(path.read_text())
    assert (doc["format"], doc["version"]) == ("varauto-agent", 1)
    assert doc["command_log"][0].keys() == {"episode", "state", "action"}


def test_max_detour_is_saved_and_a_file_from_before_it_keeps_the_papers_bounds(
        tmp_path: Path) -> None:
    path = tmp_path / "agent.json"
    saved = trained(path)
    assert json.loads(path.read_text())["settings"]["max_detour"] == 2.0
    saved.settings = LearnSettings(max_detour=math.inf)
    save_agent(path, saved)
    doc = json.loads(path.read_text())
    assert doc["settings"]["max_detour"] is None  # JSON has no infinity
    assert load_agent(path, GRAPH).settings.max_detour == math.inf
    del doc["settings"]["max_detour"]  # a file written before the setting existed
    path.write_text(json.dumps(doc))
    old = load_agent(path, GRAPH)
    assert old.settings.max_detour == math.inf and old.budget_factor == -1.0
    assert state(old) == state(saved)


def test_the_pattern_learner_travels_in_the_same_file(tmp_path: Path) -> None:
    path = tmp_path / "agent.json"
    patterns = PatternLearner(seed=3)
    patterns.update(("via-001", "via-002"), "straight", -0.2)
    save_agent(path, trained(), patterns=patterns)
    again = load_patterns(path)
    assert again is not None and again.values == patterns.values
    assert again.choose(("via-001", "via-002")) == patterns.choose(("via-001", "via-002"))
    save_agent(path, trained())
    assert load_patterns(path) is None


def test_a_different_graph_is_refused_unless_allowed(tmp_path: Path) -> None:
    path = tmp_path / "agent.json"
    learner = trained(path)
    s, v = (int(x) for x in np.argwhere(GRAPH.admissible)[0])
    adm = GRAPH.admissible.copy()
    adm[s, v] = False
    closed = SMDPGraph(GRAPH.names, adm, GRAPH.tau, GRAPH.length, GRAPH.start, GRAPH.goal)
    assert graph_fingerprint(closed) != graph_fingerprint(GRAPH)
    with pytest.raises(AgentFileError, match="agent.json: field 'graph_fingerprint'"):
        load_agent(path, closed)
    moved = load_agent(path, closed, allow_graph_change=True)
    expected = QLearner(closed, learner.settings)
    expected.q = np.where(adm, learner.q, 0.0)
    expected.set_graph(closed)  # kept where admissible, then the order invariant (model §4.3)
    assert np.array_equal(moved.q, expected.q) and moved.q[s, v] == 0.0
    with pytest.raises(AgentFileError, match="field 'names'"):
        load_agent(path, grid_graph(3, 4))


def corrupt(path: Path, edit) -> None:
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format="something-else"), "field 'format': not a varauto-agent"),
        (lambda d: d.update(version=7), "field 'version': 7 is not supported"),
        (lambda d: d.update(episodes=-1), "field 'episodes'"),
        (lambda d: d["q"].pop(), "field 'q': must be 9 x 9"),
        (lambda d: d["q"][0].__setitem__(0, "x"), "field 'q.0.0'"),
        (lambda d: d["settings"].update(alpha=3.0), "field 'settings': LearnSettings.alpha"),
        (lambda d: d.update(rng_state={"bit_generator": "MT19937"}), "field 'rng_state\\."),
        (lambda d: d.update(start=999), "field 'start': must be the index of a via point"),
        (lambda d: d.update(goal=-5), "field 'goal'"),
        (lambda d: d.update(episodes=1e30), "field 'episodes'"),
        (lambda d: d.update(episodes=10**30), "field 'episodes'"),
        (lambda d: d.update(seed=2**200), "field 'seed'"),
        (lambda d: d["counts"][0].__setitem__(1, 1e30), "field 'counts.0.1'"),
        (lambda d: d["counts"][0].__setitem__(1, 10**30), "field 'counts.0.1'"),
        (lambda d: d["counts"][0].__setitem__(1, -1), "field 'counts.0.1'"),
        (lambda d: d["rng_state"]["state"].update(state=2**200), "field 'rng_state.state.state'"),
        (lambda d: d["bias"][0].__setitem__(1, 1e308), "field 'bias.0.1'"),
        (lambda d: d["q"][0].__setitem__(1, -1e300), "field 'q.0.1'"),
        (lambda d: d["command_log"].append({"episode": 10**30, "state": "x", "action": "y"}),
         "field 'command_log.[0-9]+.episode'"),
        (lambda d: d["command_log"].append({"episode": 0, "state": "x", "action": "via-001"}),
         "field 'command_log.[0-9]+': unknown via point"),
        (lambda d: d.update(pickle="cos\nsystem"), "field 'pickle'"),
    ],
)
def test_bad_fields_are_named(tmp_path: Path, edit, message: str) -> None:
    path = tmp_path / "agent.json"
    trained(path)
    corrupt(path, edit)
    with pytest.raises(AgentFileError, match=rf"agent.json: {message}"):
        load_agent(path, GRAPH)


@pytest.mark.parametrize("text", ["", "{truncated", "[1, 2]", '{"q": NaN}', "\xff\xfe",
                                  "[" * 100_000 + "]" * 100_000])
def test_corrupt_or_foreign_files_give_a_clear_error(tmp_path: Path, text: str) -> None:
    path = tmp_path / "agent.json"
    path.write_text(text, encoding="latin-1")
    with pytest.raises(AgentFileError, match="agent.json: "):
        load_agent(path, GRAPH)
    with pytest.raises(AgentFileError, match="cannot read"):
        load_agent(tmp_path / "missing.json", GRAPH)


def test_a_failed_save_overwrites_nothing(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "agent.json"
    trained(path)
    before = path.read_bytes()
    learner = trained()
    s, v = np.argwhere(GRAPH.admissible)[0]
    learner.q[s, v] = np.nan  # not JSON: the save fails before anything is written
    with pytest.raises(AgentFileError, match="not finite; nothing was written"):
        save_agent(path, learner)
    learner.q[s, v] = 2e15  # JSON, but beyond what load accepts: refused at the save
    with pytest.raises(AgentFileError, match=rf"agent.json: field 'q.{s}.{v}': .*"
                                             r"\(load would refuse it; nothing was written\)"):
        save_agent(path, learner)
    monkeypatch.setattr(agent_file, "MAX_BYTES", 1000)  # more than load reads: refused too
    with pytest.raises(AgentFileError, match="agent.json: over 1,000 bytes, the most an agent "
                                             r"file may hold \(load would refuse it"):
        save_agent(path, trained())
    monkeypatch.undo()

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OutputError, match="agent.json: cannot write: disk full"):
        save_agent(path, trained())
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["agent.json"]  # no temp file left


def test_saving_into_a_missing_folder_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "no-such-folder" / "agent.json"
    with pytest.raises(OutputError, match=f"{path}: cannot write: No such file or directory"):
        save_agent(path, trained())


scales = st.floats(0.01, 1e4) | st.floats(1e4, 1e308)  # ordinary and absurd reward scales


@given(r_goal=scales, time_cost=st.just(0.0) | scales,
       q_init=st.floats(-2.0, 2.0) | st.floats(-1e6, 1e6),
       kappa=st.floats(0.0, 50.0) | st.floats(0.0, 1e6),
       gamma=st.sampled_from([0.5, 0.95, 0.999999]), bounds=st.booleans(),
       seed=st.integers(0, 2**32) | st.integers(2**63 - 2, 2**64))
@example(r_goal=1e308, time_cost=0.0, q_init=1.0, kappa=1.0, gamma=0.95, bounds=True, seed=0)
@example(r_goal=100.0, time_cost=0.0, q_init=1.0, kappa=1.0, gamma=0.95, bounds=True,
         seed=2**64)
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_an_agent_that_can_be_saved_can_be_loaded(tmp_path: Path, r_goal: float,
                                                  time_cost: float, q_init: float, kappa: float,
                                                  gamma: float, bounds: bool, seed: int) -> None:
    """Settings refuse what no file could hold; a save refuses what load would; and a file
    that was written loads back equal (r_goal = 1e308 was saved, then refused by load)."""
    path = tmp_path / "agent.json"
    path.unlink(missing_ok=True)
    try:
        chosen = LearnSettings(r_goal=r_goal, time_cost=time_cost, q_init=q_init, kappa=kappa,
                               gamma=gamma, bounds=bounds)
    except ValueError as err:
        assert str(err).startswith("LearnSettings.") and "at most" in str(err), err
        return
    learner = QLearner(GRAPH, chosen, seed=seed)
    train(learner, 3, parse_users(["random:0.5"], GRAPH, 1), starts="random")
    try:
        save_agent(path, learner)
    except AgentFileError as err:
        assert "agent.json: field '" in str(err) and "nothing was written" in str(err), err
        assert not path.exists()
        return
    assert state(load_agent(path, GRAPH)) == state(learner)


@pytest.mark.parametrize("mask", [0o000, 0o022, 0o077])
def test_agent_files_are_readable_by_their_owner_only(tmp_path: Path, mask: int) -> None:
    """Mode 0600 whatever the umask, as the field cache: an agent holds a user's commands."""
    path = tmp_path / "agent.json"
    path.write_text("{}")
    path.chmod(0o644)  # an older file is replaced, its mode with it
    old = os.umask(mask)
    try:
        save_agent(path, trained())
        save_agent(tmp_path / "new.json", trained())
    finally:
        os.umask(old)
    for saved in (path, tmp_path / "new.json"):
        assert stat.S_IMODE(saved.stat().st_mode) == 0o600, saved.name
