"""The DEDS supervisor: admissible motions are safe; every bad command is refused, with why."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from varauto.control.patterns import Pattern
from varauto.control.robots import LeggedRobot, WheeledRobot
from varauto.maps import load_map
from varauto.supervisor.deds import Supervisor
from varauto.supervisor.plans import shortest_route
from varauto.supervisor.safety import first_unsafe_cell
from varauto.supervisor.verdicts import Reason

ZONED = """\
name: zoned
resolution: 0.25
grid: |
{rows}
via_points:
  a: {{cell: [3, 3]}}
  b: {{cell: [3, 16]}}
  c: {{cell: [16, 16]}}
  d: {{cell: [16, 3]}}
start: a
goal: c
forbidden:
  - name: pit
    rect: {{cell: [[13, 13], [18, 18]]}}
    active: false
"""


def zoned_map(tmp_path: Path):
    rows = ["#" * 20] + ["#" + "." * 18 + "#" for _ in range(18)] + ["#" * 20]
    path = tmp_path / "zoned.yaml"
    path.write_text(ZONED.format(rows="\n".join("  " + r for r in rows)))
    return load_map(path)


@pytest.fixture(scope="module")
def office() -> Supervisor:
    return Supervisor(load_map("office"), WheeledRobot(), cache=False)


def test_every_admissible_motion_is_safe_and_converges(office: Supervisor) -> None:
    grid = office.grid
    assert office.motions, "the office map has admissible controllers"
    for (_, dst), by_pattern in office.motions.items():
        motion = by_pattern[Pattern.HARMONIC]
        assert motion.trajectory.reached and not motion.trajectory.collided
        assert first_unsafe_cell(grid, motion.trajectory.poses[:, :2]) is None
        assert motion.trajectory.min_clearance_m >= grid.robot_radius
        end = motion.trajectory.poses[-1, :2]
        assert np.hypot(*(end - grid.via_xy(dst))) < grid.resolution


def test_graph_mirrors_motions(office: Supervisor) -> None:
    g = office.graph
    for (src, dst), by_pattern in office.motions.items():
        i, j = g.index(src), g.index(dst)
        assert g.admissible[i, j]
        assert g.tau[i, j] == pytest.approx(by_pattern[Pattern.HARMONIC].tau)
    assert int(g.admissible.sum()) == len(office.motions)
    assert not np.isfinite(g.tau[~g.admissible]).any()


def test_navigation_needs_sequences_of_via_points(office: Supervisor) -> None:
    g = office.graph
    assert not g.admissible[g.start, g.goal]
    route = shortest_route(g, g.start, g.goal)
    assert route is not None and len(route) >= 3


def test_unknown_via_point_is_refused_naming_it(office: Supervisor) -> None:
    verdict = office.check_action("room-nw", "via-999")
    assert not verdict.accepted and verdict.reason is Reason.UNKNOWN_VIA_POINT
    assert "via-999" in verdict.detail


def test_action_not_applicable_here_is_refused_with_the_options(office: Supervisor) -> None:
    verdict = office.check_action("room-nw", "room-se")
    assert not verdict.accepted and verdict.reason is Reason.NOT_APPLICABLE
    for option in office.admissible("room-nw"):
        assert option in verdict.detail


def test_admissible_action_is_accepted(office: Supervisor) -> None:
    target = office.admissible("room-nw")[0]
    verdict = office.check_action("room-nw", target)
    assert verdict.accepted and verdict.route == ("room-nw", target)


def test_subgoal_is_planned_as_shortest_safe_route(office: Supervisor) -> None:
    verdict = office.check_subgoal("room-nw", "cubicle")
    g = office.graph
    expected = shortest_route(g, g.index("room-nw"), g.index("cubicle"))
    assert verdict.accepted
    assert list(verdict.route) == [g.names[i] for i in expected]
    for a, b in zip(verdict.route, verdict.route[1:], strict=False):
        assert office.check_action(a, b).accepted


def test_commands_between_via_points_are_refused(office: Supervisor) -> None:
    assert office.check_action(None, "hall-w").reason is Reason.NOT_AT_VIA_POINT
    assert office.check_subgoal(None, "hall-w").reason is Reason.NOT_AT_VIA_POINT


def test_zone_toggle_recomputes_admissible_sets(tmp_path: Path) -> None:
    sup = Supervisor(zoned_map(tmp_path), WheeledRobot(), cache=False)
    assert sup.check_subgoal("a", "c").accepted
    sup.set_zone("pit", True)
    verdict = sup.check_subgoal("a", "c")
    assert not verdict.accepted and verdict.reason is Reason.FORBIDDEN_ZONE
    assert "pit" in verdict.detail
    assert not sup.graph.admissible[:, sup.graph.index("c")].any()
    zone = sup.grid.zone_mask()
    for by_pattern in sup.motions.values():
        cells = sup.grid.world_to_cells(by_pattern[Pattern.HARMONIC].trajectory.poses[:, :2])
        assert not zone[cells[:, 0], cells[:, 1]].any()
    sup.set_zone("pit", False)
    assert sup.check_subgoal("a", "c").accepted


def test_unreachable_subgoal_is_refused(tmp_path: Path) -> None:
    rows = ["#" * 20] + ["#" + "." * 8 + "##" + "." * 8 + "#" for _ in range(18)] + ["#" * 20]
    text = ZONED.format(rows="\n".join("  " + r for r in rows)).split("forbidden:")[0]
    path = tmp_path / "split.yaml"
    path.write_text(text)
    sup = Supervisor(load_map(path), WheeledRobot(), cache=False)
    verdict = sup.check_subgoal("a", "b")
    assert not verdict.accepted and verdict.reason is Reason.UNREACHABLE


def test_joystick_motion_into_a_wall_or_zone_is_refused(tmp_path: Path) -> None:
    sup = Supervisor(zoned_map(tmp_path), WheeledRobot(), cache=False)
    a = np.array(sup.grid.via_xy("a"))
    assert sup.check_motion(np.array([a, a + [0.5, 0.0]])).accepted
    wall = sup.check_motion(np.array([a, [0.1, a[1]]]))
    assert wall.reason is Reason.COLLISION_IMMINENT
    sup.set_zone("pit", True)
    c_near = np.array(sup.grid.cell_to_world(11, 16))
    into_zone = sup.check_motion(np.array([c_near, sup.grid.via_xy("c")]))
    assert into_zone.reason is Reason.FORBIDDEN_ZONE


def test_legged_robot_gets_movement_patterns() -> None:
    sup = Supervisor(load_map("mavhome-lab"), LeggedRobot(), cache=False)
    patterns = {p for by_pattern in sup.motions.values() for p in by_pattern}
    assert Pattern.STRAIGHT in patterns and Pattern.HARMONIC in patterns
    for by_pattern in sup.motions.values():
        for motion in by_pattern.values():
            assert first_unsafe_cell(sup.grid, motion.trajectory.poses[:, :2]) is None


def test_with_zone_builds_a_new_supervisor_and_leaves_the_old_one_serving(tmp_path: Path) -> None:
    sup = Supervisor(zoned_map(tmp_path), WheeledRobot(), cache=False)
    zoned = sup.with_zone("pit", True)
    assert not zoned.check_subgoal("a", "c").accepted
    assert sup.check_subgoal("a", "c").accepted
    assert not sup.grid.zones[0].active and zoned.grid.zones[0].active
    with pytest.raises(ValueError, match="no forbidden zone 'lava' \\(zones: pit\\)"):
        sup.with_zone("lava", True)
