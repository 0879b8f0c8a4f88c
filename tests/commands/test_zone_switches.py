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


# ------------------------------------------------ the same refusals for a keepout mask
def session_with_mask(tmp_path, polygon, res=0.07, corner=(-0.13, -0.05)) -> RobotSession:
    """The ward with an inactive zone given as a nav2 keepout mask: a black polygon (world
    metres) on a white image of another resolution and origin than the ward's 0.2 m grid."""
    from PIL import Image, ImageDraw

    width, height = int(9.6 / res), int(5.4 / res)
    img = Image.new("L", (width, height), 255)
    pixels = [((x - corner[0]) / res, height - (y - corner[1]) / res) for x, y in polygon]
    ImageDraw.Draw(img).polygon(pixels, fill=0)
    img.save(tmp_path / "wet.png")
    (tmp_path / "wet.yaml").write_text(
        f"image: wet.png\nresolution: {res}\norigin: [{corner[0]}, {corner[1]}, 0.0]\n"
        "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    path = tmp_path / "ward.yaml"
    path.write_text(ward() + "forbidden:\n  - name: wet-floor\n    mask: wet.yaml\n"
                    "    active: false\n")  # fmt: skip
    world = make_world(load_map(path), "wheeled", cache=False)
    assert world.grid.zones[0].mask is not None
    return RobotSession(world, QLearner(world.task(), seed=0))


# The ward's via points: bed-1 at x 1.1, y 3.9 m; bed-2 at x 4.5, y 0.9 m; bed-3 at x 8.1,
# y 3.9 m; room 2 spans x 3.2..6.0 m, its doors y 1.8..3.4 m.
@pytest.mark.parametrize(
    ("polygon", "words"),
    [
        ([(0.7, 3.9), (1.1, 4.4), (1.6, 3.8), (1.1, 3.3)], "would cover the start bed-1"),
        ([(7.9, 3.5), (8.5, 3.7), (8.2, 4.3)], "would cover the goal bed-3"),
        ([(5.5, -0.2), (6.0, -0.2), (6.7, 5.2), (6.2, 5.2)],
         "would cut the goal bed-3 off from the start bed-1"),
    ],
)
def test_a_mask_on_the_start_the_goal_or_across_the_way_is_refused(tmp_path, polygon, words):
    s = session_with_mask(tmp_path, polygon)
    before = s.world.supervisor
    with pytest.raises(ZoneRefused, match=words):
        s.set_zone("wet-floor", True)
    assert s.world.supervisor is before and not s.world.grid.zones[0].active
    assert any(e.kind == "override" and words in e.text for e in s.events)


def test_a_mask_that_would_trap_the_robot_is_refused_until_it_leaves(tmp_path):
    # A slanted band across room 2 below its doors, wall to wall: bed-2 is shut in.
    s = session_with_mask(tmp_path, [(3.0, 1.35), (6.2, 1.5), (6.2, 1.75), (3.0, 1.6)])
    s.pause()
    assert s.command(SubgoalCommand("bed-2")).accepted
    s.pause(False)
    run_until(s, lambda: s.at == "bed-2")
    assert s.at == "bed-2"
    with pytest.raises(ZoneRefused, match="would trap the robot at bed-2"):
        s.set_zone("wet-floor", True)
    run_until(s, lambda: s.at == "bed-1" and s.learner.episodes > 0, limit_s=600.0)
    s.reset()
    s.set_zone("wet-floor", True)
    assert s.world.grid.zones[0].active
    assert s.world.supervisor.check_subgoal("bed-1", "bed-3").accepted
    assert s.command(SubgoalCommand("bed-2")).reason.value in ("unreachable", "forbidden-zone")


def test_a_harmless_mask_goes_on_and_off_and_keeps_the_robot_out(tmp_path):
    # A triangle round bed-2: the way bed-1 -> bed-3 stays open, bed-2 is forbidden.
    s = session_with_mask(tmp_path, [(4.0, 0.5), (5.0, 0.6), (4.5, 1.4)])
    s.set_zone("wet-floor", True)
    assert s.world.grid.zones[0].active
    verdict = s.command(SubgoalCommand("bed-2"))
    assert not verdict.accepted and verdict.reason.value == "forbidden-zone"
    assert "wet-floor" in verdict.detail
    s.set_zone("wet-floor", False)
    assert not s.world.grid.zones[0].active
    assert s.command(SubgoalCommand("bed-2")).accepted
