"""The training job: slices that keep frames flowing, one journal record per slice that
replays (and exports) as the transitions and episodes it stands for."""

from __future__ import annotations

import functools
import time

import pytest
from fastapi.testclient import TestClient
from hypothesis import example, given, settings
from hypothesis import strategies as st

from varauto.commands import persistence, training, views
from varauto.commands.session import RobotSession
from varauto.commands.training import trained_records
from varauto.commands.types import SubgoalCommand
from varauto.interfaces.web.live import TRAIN_SLICE_S, next_batch
from varauto.interfaces.web.messages import MAX_TRAIN_EPISODES
from varauto.interfaces.web.server import create_app
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.smdp.world import make_world


@functools.cache
def _world(path: str):
    return make_world(path, "wheeled")


def session(room_map, seed: int = 0, learn: dict | None = None) -> RobotSession:
    """A fresh session of the room map (one world for all: these tests toggle no zone)."""
    world = _world(str(room_map))
    return RobotSession(world, QLearner(world.task(), LearnSettings.from_dict(learn or {}),
                                        seed))


def routes(rec: dict) -> list[list[int]]:
    """The episodes of a ``train`` record, each the via points (indices) it visited."""
    out, start = [], 0
    for k in rec["lengths"]:
        out.append(rec["states"][start:start + k])
        start += k
    return out


STEPS = st.lists(st.one_of(st.tuples(st.just("train"), st.integers(1, 30)),
                           st.tuples(st.just("tick"), st.integers(1, 80)),
                           st.tuples(st.just("subgoal"), st.sampled_from("ab"))),
                 min_size=1, max_size=8)


@given(steps=STEPS, seed=st.integers(0, 5))
@settings(max_examples=25, deadline=None)
def test_a_journal_with_training_jobs_replays_to_the_same_learning(room_map, steps, seed):
    s = session(room_map, seed)
    for kind, arg in steps:
        if kind == "train":
            s.train(arg)
        elif kind == "tick":
            for _ in range(arg):
                s.tick(0.1)
        else:
            s.command(SubgoalCommand(arg))
    journal = s.take_journal()
    fresh = session(room_map, seed)
    persistence.replay(fresh, journal)
    assert views.learning_state(fresh) == views.learning_state(s)
    assert fresh.episode_durations == s.episode_durations
    trained = sum(len(r["lengths"]) for r in journal if r["kind"] == "train")
    assert trained == sum(arg for kind, arg in steps if kind == "train")


@given(jobs=st.lists(st.integers(1, 40), min_size=1, max_size=4), seed=st.integers(0, 9),
       alpha=st.sampled_from([0.1, 0.5, 1.0]), mode=st.sampled_from(["guidance", "full"]))
@settings(max_examples=20, deadline=None)
def test_the_compiled_job_journals_and_learns_what_the_python_loop_does(
    room_map, jobs, seed, alpha, mode
) -> None:
    learn = {"alpha": alpha, "mode": mode}
    fast, slow = session(room_map, seed, learn), session(room_map, seed, learn)
    applies = training_applies()
    assert applies(fast.learner)
    for n in jobs:
        assert fast.train(n) == python_train(slow, n)
    assert fast.take_journal() == slow.take_journal()
    assert views.learning_state(fast) == views.learning_state(slow)
    assert fast.episode_durations == slow.episode_durations
    assert fast.learner.rng.bit_generator.state == slow.learner.rng.bit_generator.state


def training_applies():
    from varauto.learning.episode_loop import compiled_loop_applies

    return compiled_loop_applies


def python_train(session, n: int) -> int:
    """``session.train(n)`` through the Python episode loop (``run_episode`` step by step)."""
    import varauto.commands.episodes as episodes
    import varauto.learning.episode_loop as loop

    real = loop.compiled_loop_applies
    loop.compiled_loop_applies = episodes.compiled_loop_applies = lambda learner: False
    try:
        return training.train_session(session, n)
    finally:
        loop.compiled_loop_applies = episodes.compiled_loop_applies = real


def test_a_train_record_expands_to_its_transitions_and_episodes(room_map) -> None:
    s = session(room_map)
    s.train(4)
    (rec,) = s.take_journal()
    parts = list(trained_records(session(room_map), rec))
    assert [p["kind"] for p in parts].count("episode") == 4
    names = rec["via_points"]
    steps = [(names[a], names[b]) for r in routes(rec) for a, b in zip(r, r[1:], strict=False)]
    assert len(routes(rec)) == 4 and all(len(r) >= 2 for r in routes(rec))
    assert [(p["s"], p["a"]) for p in parts if p["kind"] == "transition"] == steps
    assert [p["duration"] for p in parts if p["kind"] == "episode"] == s.episode_durations.values
    assert not any(p.get("commanded") for p in parts)


@pytest.mark.parametrize("bad, why", [
    ({"via_points": ["x", "y"]}, "via points are not this map's"),
    ({"states": [0, 99], "lengths": [2]}, "via point indices"),
    ({"states": [0, -1], "lengths": [2]}, "via point indices"),
    ({"states": [0, True], "lengths": [2]}, "via point indices"),
    ({"states": "0 1", "lengths": [2]}, "via point indices"),
    ({"states": [0, 1], "lengths": [3]}, "add up"),
    ({"states": [0, 1], "lengths": [2, 0]}, "positive"),
    ({"states": [0, 1], "lengths": [1.0, 1]}, "positive"),
])
def test_a_train_record_that_does_not_fit_the_map_is_named(room_map, bad, why) -> None:
    s = session(room_map)
    s.train(2)
    (rec,) = s.take_journal()
    with pytest.raises(ValueError, match=rf"record 0 \(train\): .*{why}"):
        persistence.replay(session(room_map), [{**rec, **bad}])


@given(done=st.integers(1, 10**6), took=st.floats(0, 10))
@example(done=453790, took=0.007124465810288471)  # k * took / done is 0.010000000000000002
@settings(deadline=None)
def test_a_slice_grows_at_most_twice_and_fills_the_slice_at_the_last_rate(done, took) -> None:
    k = next_batch(done, took)
    assert 1 <= k <= 2 * done
    if took > 0 and 1 < k < 2 * done:  # it would fill at most the slice (up to rounding)
        assert k * took / done <= TRAIN_SLICE_S * (1 + 1e-12)


def test_a_training_job_journals_one_record_per_slice_and_frames_flow(make_config,
                                                                     monkeypatch) -> None:
    # Every slice also sleeps 0.4 of a slice: slices start at one episode and double while
    # they take at most half a slice, so the job lasts >= 17 slices x 4 ms (two frame
    # periods) on a machine of any speed (100,000 episodes alone take about 0.1 s here),
    # and frames must flow between them.
    real_train = RobotSession.train

    def slow_train(self: RobotSession, episodes: int) -> int:
        time.sleep(0.4 * TRAIN_SLICE_S)
        return real_train(self, episodes)

    monkeypatch.setattr(RobotSession, "train", slow_train)
    app = create_app(make_config(save_every_s=3600))  # the journal stays in the session
    with TestClient(app) as c, c.websocket_connect("/ws") as ws:
        ws.receive_json()
        ws.send_json({"type": "train", "episodes": MAX_TRAIN_EPISODES})
        frames = 0
        while True:
            msg = ws.receive_json()
            frames += msg["type"] == "frame" and msg["job"] is not None
            if msg["type"] == "progress" and msg["finished"]:
                break
        assert msg["done"] == MAX_TRAIN_EPISODES and not msg["interrupted"] and frames >= 1
        live = c.app.app.state.hub.sessions["room-wheeled"]
        with live.lock:
            jobs = [r for r in live.session.journal if r["kind"] == "train"]
            assert sum(len(r["lengths"]) for r in jobs) == MAX_TRAIN_EPISODES
            # slices of at most about TRAIN_SLICE_S (from one episode, at most doubling:
            # >= 17 for 100,000), not one record per episode
            assert 17 <= len(jobs) < 1000
            assert live.session.learner.episodes >= MAX_TRAIN_EPISODES
