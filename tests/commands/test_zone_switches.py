"""Zones switched at run time (docs/model.md §5.2): refused, with the reason, when they would
cover the start or the goal, cut the goal off from the start, or trap the robot."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "maps"))
from maps_testfiles import ward  # noqa: E402 - the ward map of the map tests

from varauto.commands.session import RobotSession  # noqa: E402
from varauto.commands.types import SubgoalCommand  # noqa: E402
from varauto.commands.zones import ZoneRefused  # noqa: E402
from varauto.learning.qlearning import QLearner  # noqa: E402
from varauto.maps import load_map  # noqa: E402
from varauto.smdp.world import make_world  # noqa: E402


def session_with_zone(tmp_path, cells) -> RobotSession:
    path = tmp_path / "ward.yaml"
    path.write_text(ward(zone=cells).replace("    rect:", "    active: false\n    rect:"))
    world = make_world(load_map(path), "wheeled", cache=False)
    return RobotSession(world, QLearner(world.task(), seed=0))


def run_until(session: RobotSession, done, limit_s: float = 300.0) -> None:
    end = session.time + limit_s
    while session.time < end and not done():
        session.tick(0.05)


@pytest.mark.parametrize(
    ("cells", "words"),
    [
        ([[3, 3], [7, 7]], "would cover the start bed-1"),
        ([[3, 38], [7, 42]], "would cover the goal bed-3"),
        ([[0, 28], [24, 32]], "would cut the goal bed-3 off from the start bed-1"),
    ],
)
def test_a_zone_on_the_start_the_goal_or_across_the_way_is_refused(tmp_path, cells, words):
    s = session_with_zone(tmp_path, cells)
    before = s.world.supervisor
    with pytest.raises(ZoneRefused, match=words):
        s.set_zone("wet-floor", True)
    assert s.world.supervisor is before and not s.world.grid.zones[0].active
    assert any(e.kind == "override" and words in e.text for e in s.events)


def test_a_zone_that_would_trap_the_robot_is_refused_until_it_leaves(tmp_path):
    # Across room 2 below its doors: the way bed-1 -> bed-3 stays open, bed-2 is shut in.
    s = session_with_zone(tmp_path, [[16, 16], [17, 29]])
    s.pause()
    assert s.command(SubgoalCommand("bed-2")).accepted
    s.pause(False)
    run_until(s, lambda: s.at == "bed-2")
    assert s.at == "bed-2"
    with pytest.raises(ZoneRefused, match="would trap the robot at bed-2"):
        s.set_zone("wet-floor", True)
    run_until(s, lambda: s.at == "bed-1" and s.learner.episodes > 0, limit_s=600.0)
    s.reset()
    s.set_zone("wet-floor", True)  # at the start, nothing is trapped any more
    assert s.world.grid.zones[0].active
    assert s.world.supervisor.check_subgoal("bed-1", "bed-3").accepted
    assert s.command(SubgoalCommand("bed-2")).reason.value in ("unreachable", "forbidden-zone")


def test_switching_a_zone_off_is_never_refused_and_a_harmless_one_goes_on(tmp_path):
    s = session_with_zone(tmp_path, [[18, 2], [22, 6]])
    s.set_zone("wet-floor", True)
    assert s.world.grid.zones[0].active
    s.set_zone("wet-floor", False)
    assert not s.world.grid.zones[0].active


def test_the_session_status_says_why_a_task_cannot_be_done(tmp_path):
    from varauto.commands import views

    path = tmp_path / "ward.yaml"
    path.write_text(ward(doors_m=(0.8, 0.4)))
    world = make_world(load_map(path), "wheeled", cache=False)
    s = RobotSession(world, QLearner(world.task(), seed=0))
    problem = views.status(s)["task_problem"]
    assert problem.startswith("the goal bed-3 cannot be reached from the start bed-1")
    assert "safety margin" in problem
    assert views.status(session_with_zone(tmp_path, [[18, 2], [22, 6]]))["task_problem"] is None
