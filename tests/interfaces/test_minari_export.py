"""``varauto export minari``: agent files and web sessions as Minari datasets, loaded back."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

minari = pytest.importorskip("minari")

from varauto.commands import views  # noqa: E402
from varauto.commands.types import ActionCommand  # noqa: E402
from varauto.interfaces.cli.app import app  # noqa: E402
from varauto.interfaces.minari_export import journal_episodes  # noqa: E402
from varauto.interfaces.web.hub import new_session  # noqa: E402
from varauto.interfaces.web.store import Store  # noqa: E402
from varauto.learning.agent_file import save_agent  # noqa: E402
from varauto.learning.qlearning import QLearner  # noqa: E402
from varauto.smdp.world import make_world  # noqa: E402

SETTINGS = {"seed": 4}
README = Path(__file__).resolve().parents[2] / "README.md"


def _load(out: Path, dataset_id: str, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    return minari.load_dataset(dataset_id)


def _text(values) -> list[str]:
    return [v.decode() if isinstance(v, bytes) else str(v) for v in values]


def _transitions(records) -> list[dict]:
    """Every transition of a journal: its own records and the episodes of its training jobs."""
    out = []
    for r in records:
        if r["kind"] == "transition":
            out.append(r)
        elif r["kind"] == "train":
            names, start = r["via_points"], 0
            for k in r["lengths"]:
                route, start = r["states"][start:start + k], start + k
                out += [{"s": names[s], "a": names[a], "commanded": False}
                        for s, a in zip(route, route[1:], strict=False)]
    return out


def _export_session(db: Path, tmp_path: Path, monkeypatch):
    """``varauto export minari loop-wheeled``, checked to succeed, and the dataset loaded."""
    out = tmp_path / "datasets"
    out.mkdir()
    result = CliRunner().invoke(app, ["export", "minari", "loop-wheeled", "--db", str(db),
                                      "--out", str(out)])
    assert result.exit_code == 0, result.output
    return _load(out, "varauto/loop/session-loop-wheeled-v0", monkeypatch)


def _check_layout(dataset) -> None:
    for ep in dataset.iterate_episodes():
        n = len(ep.actions)
        assert len(ep.observations) == n + 1 == len(ep.infos["via_point"])
        assert ep.infos["action_mask"].shape == (n + 1, dataset.action_space.n)
        assert ep.terminations[-1] != ep.truncations[-1]  # it ends one way
        assert not ep.terminations[:-1].any() and not ep.truncations[:-1].any()
        executed = _text(ep.infos["smdp"]["executed"])
        assert executed[0] == "" and all(executed[1:])


@pytest.fixture()
def session_db(tmp_path: Path):
    """A web session on loop: user commands, live steps, a training job and a reset."""
    s = new_session("loop", "wheeled", SETTINGS)
    here = s.at
    target = s.world.supervisor.admissible(here)[0]
    assert s.command(ActionCommand(target)).accepted
    s.step()
    s.step()
    s.train(6)
    s.reset()
    s.step()
    db = tmp_path / "sessions.sqlite"
    store = Store(db)
    store.create("loop-wheeled", "loop", "wheeled", SETTINGS)
    store.save("loop-wheeled", s.take_journal(), [], None)
    store.close()
    return db, s


@pytest.mark.slow
def test_a_session_becomes_a_dataset_with_every_transition(session_db, tmp_path, monkeypatch):
    db, live = session_db
    records = Store(db).records("loop-wheeled")
    data = _export_session(db, tmp_path, monkeypatch)
    transitions = _transitions(records)
    assert any(r["kind"] == "train" for r in records)
    assert data.total_steps == len(transitions)
    _check_layout(data)
    steps = [(int(o), int(a)) for ep in data.iterate_episodes()
             for o, a in zip(ep.observations[:-1], ep.actions, strict=True)]
    names = live.world.graph.names
    assert [(names[s], names[a]) for s, a in steps] == [(r["s"], r["a"]) for r in transitions]
    by = [b for ep in data.iterate_episodes() for b in _text(ep.infos["smdp"]["commanded_by"])[1:]]
    assert by == ["user" if r["commanded"] else "agent" for r in transitions]
    goal = live.learner.graph.goal
    for ep in data.iterate_episodes():
        arrived = ep.actions == goal
        assert np.array_equal(ep.rewards == 100.0, arrived)
        assert ep.terminations[-1] == (ep.observations[-1] == goal)
    assert data.total_episodes >= 7  # six trained episodes, the live start, after the reset
    env = data.recover_environment()
    assert env.unwrapped.graph.names == names


def test_replaying_the_journal_learns_what_the_session_learned(session_db) -> None:
    db, live = session_db
    fresh = new_session("loop", "wheeled", SETTINGS)
    journal_episodes(fresh, Store(db).records("loop-wheeled"))
    assert views.learning_state(fresh) == views.learning_state(live)


@pytest.mark.slow
def test_an_agent_file_is_rolled_out_and_replays_in_the_recovered_env(tmp_path, monkeypatch):
    world = make_world("loop")
    learner = QLearner(world.task(), seed=1)
    from varauto.commands.episodes import train

    train(learner, 40, [])
    agent = tmp_path / "agent.json"
    save_agent(agent, learner)
    out = tmp_path / "datasets"
    out.mkdir()
    args = ["export", "minari", str(agent), "--out", str(out), "--episodes", "5"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "5 episodes" in result.output
    data = _load(out, "varauto/loop/agent-explore-v0", monkeypatch)
    assert data.total_episodes == 5
    _check_layout(data)
    env = data.recover_environment()
    for k, ep in enumerate(data.iterate_episodes()):
        obs, _ = env.reset(seed=0 if k == 0 else None)
        assert obs == ep.observations[0]
        for t, action in enumerate(ep.actions):
            obs, reward, terminated, truncated, _ = env.step(int(action))
            assert (obs, reward, terminated) == (
                ep.observations[t + 1], ep.rewards[t], ep.terminations[t])
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 2 and "exists" in again.output


@pytest.mark.parametrize(
    ("args", "message"),
    [(["nobody", "--db", "{db}"], "no session of that id"),
     (["nobody", "--db", "{tmp}/none.sqlite"], "--db: no file"),
     (["loop-wheeled", "--db", "{db}", "--out", "{tmp}/bad.json"], "--out: is not a folder"),
     (["loop-wheeled", "--db", "{db}", "--out", "{tmp}/bad.json/d"], "bad.json is not a folder"),
     (["{tmp}/bad.json", "--map", "loop"], "not a varauto agent file")],
)
def test_bad_sources_exit_2_with_one_line(session_db, tmp_path, args, message) -> None:
    db, _ = session_db
    (tmp_path / "bad.json").write_text('{"format": "other"}')
    filled = [a.format(db=db, tmp=tmp_path) for a in args]
    if "--out" not in filled:
        filled += ["--out", str(tmp_path)]
    result = CliRunner().invoke(app, ["export", "minari", *filled])
    assert result.exit_code == 2 and message in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_the_env_infos_pass_minaris_own_consistency_check() -> None:
    import gymnasium as gym
    from minari.data_collector.data_collector import _check_infos_same_shape

    env = gym.make("varauto/Navigation-v0", map="loop")
    _, first = env.reset(seed=0)
    for action in range(env.action_space.n):
        _, _, terminated, _, info = env.step(action)
        assert _check_infos_same_shape(first, info)
        if terminated:
            env.reset()


def test_without_minari_the_command_says_how_to_install_it(monkeypatch, tmp_path) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "minari", None)  # import minari now fails
    result = CliRunner().invoke(app, ["export", "minari", "x", "--out", str(tmp_path)])
    assert result.exit_code == 1
    assert "error: minari: not installed; pip install 'varauto[minari]'" in result.output


def test_a_compacted_session_starts_from_its_base_snapshot(tmp_path, monkeypatch) -> None:
    from varauto.commands.persistence import snapshot

    s = new_session("loop", "wheeled", SETTINGS)
    db = tmp_path / "sessions.sqlite"
    first = Store(db, keep_records=None)
    first.create("loop-wheeled", "loop", "wheeled", SETTINGS)
    s.train(4)
    first.save("loop-wheeled", s.take_journal(), [], snapshot(s))
    first.close()
    s.train(3)
    later = s.take_journal()
    store = Store(db, keep_records=len(later))  # keeps the second batch only
    store.save("loop-wheeled", later, [], snapshot(s))
    assert store.base("loop-wheeled") is not None  # the first batch was folded away
    store.close()
    data = _export_session(db, tmp_path, monkeypatch)
    assert data.total_steps == len(_transitions(later))
    assert data.total_episodes == 3
    from varauto.commands.persistence import restore

    doc = Store(db).export("loop-wheeled")
    fresh = new_session("loop", "wheeled", SETTINGS)
    restore(fresh, doc["base"]["snapshot"])
    journal_episodes(fresh, doc["records"])
    assert views.learning_state(fresh) == views.learning_state(s)


def _readme_minari_block() -> list[str]:
    """The README's fenced sh block of the Minari export, one command a line (no comments)."""
    blocks = re.findall(r"^```sh\n(.*?)^```", README.read_text(encoding="utf-8"), re.M | re.S)
    (block,) = [b for b in blocks if "varauto export minari" in b and "load_dataset" in b]
    return [line.strip() for line in block.splitlines() if line.strip()]


@pytest.mark.slow
@pytest.mark.parametrize("made", [False, True], ids=["no-folder", "after-mkdir"])
def test_the_readmes_minari_commands_work_as_written(made, tmp_path, monkeypatch) -> None:
    """``--out datasets/``, relative, created unless ``made``; the README's load line reads it."""
    lines = _readme_minari_block()
    exports = [shlex.split(line, comments=True) for line in lines
               if line.startswith("varauto export minari")]  # fmt: skip
    (load,) = [line for line in lines if "load_dataset" in line]
    assert [args[3] for args in exports] == ["agent.json", "office-wheeled"]
    monkeypatch.chdir(tmp_path)
    if made:
        (tmp_path / "datasets").mkdir()
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))  # varauto serve's sessions file
    from varauto.commands.episodes import train

    learner = QLearner(make_world("office").task(), seed=1)
    train(learner, 20, [])
    save_agent(tmp_path / "agent.json", learner)  # as `varauto train office ... --save agent.json`
    session = new_session("office", "wheeled", SETTINGS)
    session.train(3)
    (tmp_path / "data" / "varauto").mkdir(parents=True)
    store = Store(tmp_path / "data" / "varauto" / "sessions.sqlite")
    store.create("office-wheeled", "office", "wheeled", SETTINGS)
    store.save("office-wheeled", session.take_journal(), [], None)
    store.close()
    for args in exports:
        result = CliRunner().invoke(app, args[1:])
        assert result.exit_code == 0, f"{shlex.join(args)}: {result.output}"
    env_words = shlex.split(load)
    assert env_words[:2] == ["MINARI_DATASETS_PATH=datasets", "python"]
    done = subprocess.run([sys.executable, *env_words[2:]], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300,
                          env={**os.environ, "MINARI_DATASETS_PATH": "datasets"})  # fmt: skip
    assert done.returncode == 0 and "MinariDataset" in done.stdout, done.stderr
    datasets = tmp_path / "datasets"
    assert _load(datasets, "varauto/office/agent-explore-v0", monkeypatch).total_episodes == 100
    assert _load(datasets, "varauto/office/session-office-wheeled-v0", monkeypatch).total_steps
