"""Agent files: safe to load, atomic to write, and resuming exactly where they stopped."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from varauto.commands.episodes import train
from varauto.commands.users import parse_users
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
