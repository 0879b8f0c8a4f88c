"""The training job: slices that keep frames flowing, one journal record per slice that
replays (and exports) as the transitions and episodes it stands for."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.commands import persistence, views
from varauto.commands.types import SubgoalCommand
from varauto.interfaces.web.hub import new_session
from varauto.interfaces.web.live import TRAIN_SLICE_S, next_batch
from varauto.interfaces.web.server import create_app

STEPS = st.lists(st.one_of(st.tuples(st.just("train"), st.integers(1, 30)),
                           st.tuples(st.just("tick"), st.integers(1, 80)),
                           st.tuples(st.just("subgoal"), st.sampled_from("ab"))),
                 min_size=1, max_size=8)


@given(steps=STEPS, seed=st.integers(0, 5))
@settings(max_examples=25, deadline=None)
def test_a_journal_with_training_jobs_replays_to_the_same_learning(room_map, steps, seed):
    s = new_session(str(room_map), "wheeled", {"seed": seed})
    for kind, arg in steps:
        if kind == "train":
            s.train(arg)
        elif kind == "tick":
            for _ in range(arg):
                s.tick(0.1)
        else:
            s.command(SubgoalCommand(arg))
    journal = s.take_journal()
    fresh = new_session(str(room_map), "wheeled", {"seed": seed})
    persistence.replay(fresh, journal)
    assert views.learning_state(fresh) == views.learning_state(s)
    assert fresh.episode_durations == s.episode_durations
    trained = sum(len(r["routes"]) for r in journal if r["kind"] == "train")
    assert trained == sum(arg for kind, arg in steps if kind == "train")


def test_a_train_record_expands_to_its_transitions_and_episodes(room_map) -> None:
    s = new_session(str(room_map), "wheeled", {})
    s.train(4)
    (rec,) = s.take_journal()
    parts = list(persistence.trained_records(new_session(str(room_map), "wheeled", {}), rec))
    assert [p["kind"] for p in parts].count("episode") == 4
    names = rec["via_points"]
    steps = [(names[a], names[b]) for r in rec["routes"] for a, b in zip(r, r[1:], strict=False)]
    assert [(p["s"], p["a"]) for p in parts if p["kind"] == "transition"] == steps
    assert [p["duration"] for p in parts if p["kind"] == "episode"] == s.episode_durations
    assert not any(p.get("commanded") for p in parts)


@pytest.mark.parametrize("bad, why", [
    ({"via_points": ["x", "y"]}, "via points are not this map's"),
    ({"routes": [[0, 99]]}, "via point indices"),
    ({"routes": [[0, -1]]}, "via point indices"),
    ({"routes": [[0, True]]}, "via point indices"),
    ({"routes": [[]]}, "via point indices"),
    ({"routes": "0 1"}, "via point indices"),
])
def test_a_train_record_that_does_not_fit_the_map_is_named(room_map, bad, why) -> None:
    s = new_session(str(room_map), "wheeled", {})
    s.train(2)
    (rec,) = s.take_journal()
    with pytest.raises(ValueError, match=rf"record 0 \(train\): .*{why}"):
        persistence.replay(new_session(str(room_map), "wheeled", {}), [{**rec, **bad}])


@given(done=st.integers(1, 10**6), took=st.floats(0, 10))
def test_a_slice_grows_at_most_twice_and_fills_the_slice_at_the_last_rate(done, took) -> None:
    k = next_batch(done, took)
    assert 1 <= k <= 2 * done
    if took > 0 and 1 < k < 2 * done:
        assert k * took / done <= TRAIN_SLICE_S  # it would fill at most the slice


def test_a_training_job_journals_one_record_per_slice_and_frames_flow(make_config) -> None:
    with TestClient(create_app(make_config())) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": 3000})
        frames = 0
        while True:
            msg = ws.receive_json()
            frames += msg["type"] == "frame" and msg["job"] is not None
            if msg["type"] == "progress" and msg["finished"]:
                break
        assert msg["done"] == 3000 and not msg["interrupted"] and frames >= 1
        live = c.app.app.state.hub.sessions["room-wheeled"]
        with live.lock:
            jobs = [r for r in live.session.journal if r["kind"] == "train"]
            assert sum(len(r["routes"]) for r in jobs) == 3000
            assert 1 <= len(jobs) < 3000  # slices, not one record per episode
            assert live.session.learner.episodes >= 3000
