"""The live session: commands through the supervisor, run control, snapshot, replay."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from varauto.commands import persistence, views
from varauto.commands.autonomy import Autonomy
from varauto.commands.joystick import STOP_NOTICE_M, STOP_NOTICE_S, JoystickCommand, StopNotice
from varauto.commands.planning import NoResume, captured_via, resume_motion
from varauto.commands.session import RobotSession
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.control.robots import Pose
from varauto.learning.qlearning import QLearner
from varauto.maps.grid import GridMap, ViaPoint, Zone
from varauto.smdp.world import make_world
from varauto.supervisor.verdicts import Reason


class Clock:
    """A wall clock the test moves by hand (the joystick's dead-man timeout reads it)."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def room() -> GridMap:
    """A walled 4 m x 6 m room; the via point ``nook`` lies in the active zone ``hazard``."""
    occ = np.zeros((16, 24), dtype=bool)
    occ[[0, -1], :] = occ[:, [0, -1]] = True
    vias = {
        "a": ViaPoint("a", (8, 3)),
        "b": ViaPoint("b", (8, 11)),
        "c": ViaPoint("c", (12, 20)),
        "nook": ViaPoint("nook", (3, 20)),
    }
    zone = Zone("hazard", (1, 17, 5, 22), True)
    return GridMap("room", occ, 0.25, via_points=vias, start="a", goal="c",
                   robot_radius=0.2, zones=(zone,))


@pytest.fixture(scope="module")
def grid() -> GridMap:
    return room()


def new_session(grid: GridMap, clock: Clock | None = None) -> RobotSession:
    world = make_world(grid, "wheeled", cache=False)
    return RobotSession(world, QLearner(world.task(), seed=3), clock=clock or Clock())


def run_until(session: RobotSession, done, limit_s: float = 120.0) -> None:
    end = session.time + limit_s
    while session.time < end and not done():
        session.tick(0.05)


def test_accepted_subgoal_drives_the_robot_there_and_learns(grid: GridMap) -> None:
    s = new_session(grid)
    verdict = s.command(SubgoalCommand("b"))
    assert verdict.accepted and verdict.route[0] == "a" and verdict.route[-1] == "b"
    run_until(s, lambda: s.at == "b")
    assert s.at == "b"
    assert np.hypot(s.pose.x - grid.via_xy("b")[0], s.pose.y - grid.via_xy("b")[1]) < 1e-6
    kinds = [r["kind"] for r in s.journal]
    assert "transition" in kinds
    assert any(r["kind"] == "transition" and r["commanded"] for r in s.journal)


def test_an_accepted_subgoal_says_what_its_route_costs_and_whether_it_is_kept(
        grid: GridMap) -> None:
    s = new_session(grid)
    assert s.command(SubgoalCommand("b")).detail.startswith(
        "this route is as fast as the fastest from here")  # b lies on the fastest route
    s = new_session(grid)
    s.set_zone("hazard", False)  # nook, off the way from a to c
    verdict = s.command(SubgoalCommand("nook"))
    cost, tables = verdict.cost, s.learner.tables
    assert cost is not None and cost["kept"] is True and 1.1 < cost["factor"] < 2.0
    assert math.isclose(cost["budget_s"], tables.task_time, abs_tol=1e-3)  # (2 - 1) T_task
    assert verdict.detail == (
        f"this route takes {cost['extra_s']:.1f} s longer, {cost['factor']:.2f}x the fastest "
        f"from here; within max_detour 2x (a command may add up to {cost['budget_s']:.1f} s to "
        "this task): it will be kept")
    assert verdict.to_dict()["cost"] == cost
    assert any(e.text == f"go via nook: accepted: {verdict.detail}" for e in s.events)
    strict = new_session(grid)
    strict.set_zone("hazard", False)
    strict.learner.settings = replace(strict.learner.settings, max_detour=1.0)
    refused_later = strict.command(SubgoalCommand("nook"))
    assert refused_later.accepted and refused_later.cost["kept"] is False
    assert refused_later.detail.endswith(
        "more than max_detour 1x allows (a command may add up to 0.0 s to this task): the "
        "robot will follow it now but return to the fastest route as it learns")
    assert s.command(ActionCommand("a")).cost is None


def test_subgoal_in_an_active_zone_is_refused_and_not_executed(grid: GridMap) -> None:
    s = new_session(grid)
    s.pause()
    verdict = s.command(SubgoalCommand("nook"))
    assert not verdict.accepted and verdict.reason is Reason.FORBIDDEN_ZONE
    assert "hazard" in verdict.detail
    assert s.route == []
    assert s.events[-1].kind == "override" and s.events[-1].reason == "forbidden-zone"


def test_the_autonomous_level_refuses_commands(grid: GridMap) -> None:
    s = new_session(grid)
    s.set_autonomy(Autonomy.AUTONOMOUS)
    verdict = s.command(ActionCommand("b"))
    assert verdict.reason is Reason.AUTONOMY_LEVEL and s.route == []


def test_advance_runs_at_the_session_speed_and_not_while_paused(grid: GridMap) -> None:
    s = new_session(grid)
    s.set_speed(4.0)
    s.advance(0.5)
    assert s.time == pytest.approx(2.0)
    s.pause(True)
    pose = s.pose
    s.advance(1.0)
    assert s.time == pytest.approx(2.0) and s.pose == pose
    with pytest.raises(ValueError, match="speed"):
        s.set_speed(0)


def test_step_runs_exactly_one_transition(grid: GridMap) -> None:
    s = new_session(grid)
    s.pause(True)
    s.step()
    assert s.at is not None and s.at != "a"
    assert sum(r["kind"] == "transition" for r in s.journal) == 1


def test_reset_returns_to_the_start_and_can_forget_learning(grid: GridMap) -> None:
    s = new_session(grid)
    s.train(5)
    s.step()
    s.reset()
    assert s.at == "a" and s.learner.episodes == 5
    s.reset(learning=True)
    assert s.learner.episodes == 0 and s.episode_durations.episodes == 0
    assert np.all(s.learner.bias == 0)


def test_joystick_moves_the_robot_and_release_resumes(grid: GridMap) -> None:
    clock = Clock()
    s = new_session(grid, clock)
    x0 = s.pose.x
    for _ in range(10):
        s.command(JoystickCommand(1.0, 0.0))
        s.tick(0.1)
        clock.now += 0.1
    assert s.steering and s.pose.x > x0 + 0.1
    clock.now += 5.0  # the stream stops: the dead-man timeout ends it
    s.tick(0.1)
    assert not s.steering and s.leg is not None  # driving back to a via point


def test_tasks_keep_one_learner_per_goal(grid: GridMap) -> None:
    s = new_session(grid)
    assert s.set_task("nowhere").reason is Reason.UNKNOWN_VIA_POINT
    assert s.set_task("nook").reason is Reason.FORBIDDEN_ZONE
    s.train(3)
    assert s.set_task("b").accepted and s.goal == "b" and s.learner.episodes == 0
    s.set_task("c")
    assert s.learner.episodes == 3


def test_snapshot_restore_resumes_the_same_learning_and_place(grid: GridMap) -> None:
    s = new_session(grid)
    s.train(20)
    s.command(SubgoalCommand("b"))
    run_until(s, lambda: s.at == "b")
    s.set_zone("hazard", False)
    snap = persistence.snapshot(s)
    events = [e.__dict__ for e in s.events]

    t = new_session(grid)
    persistence.restore(t, snap, events)
    assert views.learning_state(t) == views.learning_state(s)
    assert t.at == "b" and t.learner.episodes == 20
    assert [z.active for z in t.world.grid.zones] == [False]
    assert [e.seq for e in t.events][: len(events)] == [e["seq"] for e in events]
    assert t.learner.rng.bit_generator.state == s.learner.rng.bit_generator.state


def test_replaying_the_journal_reproduces_q_bias_and_episodes(grid: GridMap) -> None:
    s = new_session(grid)
    s.train(10)
    s.command(SubgoalCommand("b"))
    run_until(s, lambda: s.at == "b")
    s.set_zone("hazard", False)
    s.set_task("nook")
    s.train(5)
    s.set_task("c")
    for _ in range(400):
        s.tick(0.1)
    fresh = new_session(grid)
    applied = persistence.replay(fresh, s.take_journal())
    assert applied["transition"] > 0 and applied["zone"] == 1
    assert views.learning_state(fresh) == views.learning_state(s)
    assert s.journal == []


def test_replay_names_a_record_that_does_not_fit(grid: GridMap) -> None:
    fresh = new_session(grid)
    with pytest.raises(ValueError, match="record 0"):
        persistence.replay(
            fresh, [{"kind": "transition", "s": "a", "a": "elsewhere", "commanded": False}]
        )


def test_frame_and_status_are_json_for_viewers(grid: GridMap) -> None:
    import json

    s = new_session(grid)
    s.step()
    frame = json.loads(json.dumps(views.frame(s)))
    assert frame["goal"] == "c" and frame["start"] == "a"
    assert {"q", "r_user", "lower", "upper"} <= set(frame["actions"][0])
    status = views.status(s)
    assert status["last_via"] == s.at
    policy = views.policy(s)
    assert {row["via"] for row in policy["states"]} == set(grid.via_points)


def test_a_subgoal_whose_route_passes_the_goal_is_carried_into_the_next_episode(
    grid: GridMap,
) -> None:
    s = new_session(replace(grid, start="b"))  # a - b - c: the task is b -> c
    assert s.command(ActionCommand("c")).accepted
    s.tick(0.05)
    assert s.leg is not None and s.leg.motion.target == "c"
    assert s.command(SubgoalCommand("a")).route == ("c", "b", "a")
    run_until(s, lambda: s.learner.episodes == 1)
    assert s.at == "b" and s.route[-1] == "a"
    run_until(s, lambda: s.at == "a")
    assert s.at == "a" and s.learner.episodes == 1


def test_the_walking_robot_learns_the_pattern_closest_to_the_users_steering(
    grid: GridMap,
) -> None:
    clock = Clock()
    world = make_world(grid, "legged", cache=False)
    s = RobotSession(world, QLearner(world.task(), seed=3), clock=clock)
    assert s.patterns is not None
    for _ in range(200):  # steer straight east from a to b
        if s.at == "b":
            break
        s.command(JoystickCommand(1.0, 0.0))
        s.tick(0.1)
        clock.now += 0.1
    assert s.at == "b"
    values = s.patterns.values[("a", "b")]
    assert set(values) == {p.value for p in world.supervisor.motions[("a", "b")]}
    assert any(e.kind == "pattern" for e in s.events)

    t = RobotSession(make_world(grid, "legged", cache=False), QLearner(world.task(), seed=3))
    persistence.restore(t, persistence.snapshot(s))
    assert views.pattern_values(t) == views.pattern_values(s)
    u = RobotSession(make_world(grid, "legged", cache=False), QLearner(world.task(), seed=3))
    persistence.replay(u, s.take_journal())
    assert views.pattern_values(u) == views.pattern_values(s)
    u.reset(learning=True)
    assert views.pattern_values(u) == []


def test_capture_picks_the_via_point_within_the_radius_other_than_the_source(
    grid: GridMap,
) -> None:
    bx, by = grid.via_xy("b")
    near_b = Pose(bx + 0.3, by, 0.0)
    assert captured_via(grid, grid.via_points, near_b, "a", 0.35) == "b"
    assert captured_via(grid, grid.via_points, near_b, "b", 0.35) is None
    assert captured_via(grid, grid.via_points, near_b, "a", 0.25) is None


def test_resume_plans_a_safe_motion_to_the_strongest_field_or_says_why_not(
    grid: GridMap,
) -> None:
    world = make_world(grid, "wheeled", cache=False)
    ax, ay = grid.via_xy("a")
    motion = resume_motion(world, Pose(ax + 0.5, ay, 0.0), "a")
    assert not isinstance(motion, NoResume)
    assert motion.source == "a" and motion.target in grid.via_points
    assert world.supervisor.check_motion(motion.trajectory.poses[:, :2]).accepted
    outside = resume_motion(world, Pose(-5.0, -5.0, 0.0), "a")
    assert outside == NoResume(None, Reason.UNREACHABLE)


def test_a_zone_toggle_or_the_autonomous_level_drops_a_subgoal_and_says_so(
    grid: GridMap,
) -> None:
    s = new_session(grid)
    s.pause()
    assert s.command(SubgoalCommand("c")).accepted and s.route
    s.set_zone("hazard", False)
    dropped = [e for e in s.events if e.kind == "override" and e.commanded == "c"]
    assert s.route == [] and dropped and "dropped" in dropped[-1].text
    assert s.command(SubgoalCommand("b")).accepted
    s.set_autonomy(Autonomy.AUTONOMOUS)
    assert s.route == [] and any("go via b dropped" in e.text for e in s.events)


def test_a_zone_is_not_switched_on_around_the_robot(grid: GridMap) -> None:
    s = new_session(grid)
    s.set_zone("hazard", False)
    s.command(SubgoalCommand("nook"))
    run_until(s, lambda: s.at == "nook")
    assert s.at == "nook"
    with pytest.raises(ValueError, match="robot is inside zone 'hazard'"):
        s.set_zone("hazard", True)
    assert not s.world.grid.zones[0].active
    s.command(SubgoalCommand("a"))
    run_until(s, lambda: s.at == "a")
    s.set_zone("hazard", True)
    assert s.world.grid.zones[0].active


WORLD = make_world(room(), "wheeled", cache=False)
"""Shared by the examples of the wall test (built once; its sessions toggle no zone)."""


def test_a_subgoal_to_where_the_robot_is_driving_is_accepted_not_already_there() -> None:
    s = new_session(room())  # a fresh world: this one is not shared
    run_until(s, lambda: s.leg is not None)
    target = s.leg.motion.target
    verdict = s.command(SubgoalCommand(target))
    assert verdict.accepted and verdict.reason is None, verdict
    assert "driving to" in verdict.detail and s.route == []
    run_until(s, lambda: s.at is not None)
    assert s.at == target
    refused = s.command(SubgoalCommand(target))  # now it is there
    assert not refused.accepted and refused.reason == "already-there"


@given(dts=st.lists(st.floats(0.005, 0.06), min_size=10, max_size=40),
       angle=st.sampled_from([180.0, 170.0, 190.0]))
@settings(max_examples=30, deadline=None)
def test_pushing_into_a_wall_logs_one_stop_however_the_ticks_fall(dts, angle) -> None:
    clock = Clock()
    s = RobotSession(WORLD, QLearner(WORLD.task(), seed=3), clock=clock)
    stick = JoystickCommand(math.cos(math.radians(angle)), math.sin(math.radians(angle)))
    k = 0
    while s.time < 4.0:  # from a, 0.9 m from the wall, in uneven ticks like the web loop's
        s.command(stick)
        clock.now += dts[k % len(dts)]
        s.tick(dts[k % len(dts)])
        k += 1
    stops = [e for e in s.events if e.kind == "override" and e.reason == "collision-imminent"]
    assert 1 <= len(stops) <= 1 + int(s.time // STOP_NOTICE_S), [(e.t, e.text) for e in stops]


@given(t=st.floats(0, 100), dt=st.floats(0, 10), dx=st.floats(-1, 1),
       reason=st.sampled_from(["collision-imminent", "forbidden-zone"]))
@example(t=1.5132010346885942, dt=3.0, dx=0.0, reason="collision-imminent")
@settings(deadline=None)
def test_a_stop_repeats_only_for_the_same_reason_soon_and_near(t, dt, dx, reason) -> None:
    last = StopNotice(t, 1.0, 1.0, "collision-imminent")
    now, x = t + dt, 1.0 + dx
    again = last.repeats(now, Pose(x, 1.0, 0.0), reason)
    # the elapsed time and distance as floats see them ((t + 3.0) - t can be 2.9999999999999996)
    expected = (reason == "collision-imminent" and now - t < STOP_NOTICE_S
                and abs(x - 1.0) < STOP_NOTICE_M)
    assert again == expected


@given(durations=st.lists(st.floats(0.0, 1e4), max_size=2000), points=st.integers(1, 300))
@settings(deadline=None)
def test_the_learning_curve_covers_every_episode_in_at_most_points_bins(durations, points):
    curve = views.learning_curve(durations, points)
    k, values = curve["stride"], curve["durations"]
    assert curve["episodes"] == len(durations) and len(values) <= points
    assert len(values) == -(-len(durations) // k)  # every episode is in a bin
    for i, v in enumerate(values):
        part = durations[i * k:(i + 1) * k]
        assert v == pytest.approx(sum(part) / len(part), abs=1e-3)
