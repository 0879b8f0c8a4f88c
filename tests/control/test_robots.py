"""Robot kinematics and path following: limits respected, blocked cells never entered."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from control_testmaps import random_maps
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.control.follow import follow_path
from varauto.control.geometry import segment_free
from varauto.control.harmonic import HarmonicSolver, controller_fields
from varauto.control.paths import Path, descend
from varauto.control.robots import (
    LeggedRobot,
    Pose,
    Velocity,
    WheeledRobot,
    fit_robot,
    for_robot,
    joystick_step,
    joystick_step_time,
    robot_named,
    step,
)

ROBOTS = [WheeledRobot(), LeggedRobot()]


def test_step_saturates_speed_and_turn_rate():
    robot = WheeledRobot()
    pose = step(robot, Pose(0.0, 0.0, 0.0), Velocity(10.0, 10.0), 1.0)
    assert pose.x == pytest.approx(robot.max_speed) and pose.y == pytest.approx(0.0)
    assert pose.theta == pytest.approx(robot.max_turn_rate)
    legged = LeggedRobot()
    pose = step(legged, Pose(0.0, 0.0, math.pi / 2), Velocity(1.0, -9.0), 0.5)
    assert pose.y == pytest.approx(legged.speed * 0.5)
    assert pose.theta == pytest.approx(math.pi / 2 - 0.5 / legged.turn_cost_s_per_rad)


def test_heading_stays_wrapped():
    pose = step(WheeledRobot(), Pose(0.0, 0.0, 3.0), Velocity(0.0, 1.5), 1.0)
    assert -math.pi < pose.theta <= math.pi
    assert pose.theta == pytest.approx(4.5 - 2 * math.pi)


def test_joystick_step_walks_a_fixed_distance_in_the_commanded_direction():
    robot = LeggedRobot()
    pose = joystick_step(robot, Pose(1.0, 2.0, 0.0), math.pi / 2)
    assert (pose.x, pose.y, pose.theta) == pytest.approx(
        (1.0, 2.0 + robot.joystick_step_m, math.pi / 2)
    )
    expected = (math.pi / 2) * robot.turn_cost_s_per_rad + robot.joystick_step_m / robot.speed
    assert joystick_step_time(robot, Pose(1.0, 2.0, 0.0), math.pi / 2) == pytest.approx(expected)


def test_the_maps_radius_is_the_footprint_and_the_robots_only_the_default(office):
    # This map gives robot.radius 0.1: the legged robot (0.2 m by default) takes it.
    grid, legged = fit_robot(office, LeggedRobot())
    assert grid.robot_radius == legged.radius == office.robot_radius == 0.1
    assert for_robot(office, LeggedRobot()) is office
    # A map without robot.radius takes the robot kind's radius; --radius overrides both.
    bare = replace(office, robot_radius=None)
    assert fit_robot(bare, LeggedRobot())[0].robot_radius == LeggedRobot().radius
    wider, robot = fit_robot(office, LeggedRobot(), radius=0.4)
    assert wider.robot_radius == robot.radius == 0.4
    assert wider.blocked.sum() > office.blocked.sum()
    assert robot.speed == LeggedRobot().speed  # the kind keeps its dynamics
    with pytest.raises(ValueError, match="--radius"):
        fit_robot(office, LeggedRobot(), radius=-0.1)
    assert robot_named("legged") == LeggedRobot()
    with pytest.raises(ValueError, match="unknown robot 'cart'"):
        robot_named("cart")


@pytest.mark.parametrize("robot", ROBOTS, ids=["wheeled", "legged"])
def test_robots_follow_every_controller_path_without_collision(office, robot):
    grid = for_robot(office, robot)
    fields = controller_fields(grid)
    followed = 0
    for name, vp in grid.via_points.items():
        for other in grid.via_points:
            if other == name or fields[name][grid.via_points[other].cell] == 0.0:
                continue
            path = descend(grid, fields[name], grid.via_xy(other), vp.cell)
            assert path.reached
            traj = follow_path(robot, grid, path)
            assert traj.reached and not traj.collided
            np.testing.assert_allclose(traj.poses[-1, :2], grid.via_xy(name), atol=1e-9)
            assert traj.min_clearance_m >= grid.robot_radius
            assert_steps_free(grid, traj.poses)
            followed += 1
    assert followed >= 12


def assert_steps_free(grid, poses):
    for a, b in zip(poses[:-1, :2], poses[1:, :2], strict=True):
        assert segment_free(grid, tuple(a), tuple(b))


def test_legged_duration_is_walking_plus_turning_cost(office):
    robot = LeggedRobot()
    pts = np.array([office.via_xy("via-d"), office.via_xy("via-e")])
    corner = (pts[1, 0], pts[0, 1])
    path = Path.from_points(office, np.array([pts[0], corner, pts[1]]), reached=True)
    traj = follow_path(robot, office, path, theta0=math.pi)
    first = math.atan2(corner[1] - pts[0, 1], corner[0] - pts[0, 0])
    second = math.atan2(pts[1, 1] - corner[1], pts[1, 0] - corner[0])
    turns = abs(math.remainder(first - math.pi, 2 * math.pi))
    turns += abs(math.remainder(second - first, 2 * math.pi))
    expected = path.length_m / robot.speed + turns * robot.turn_cost_s_per_rad
    assert traj.reached and traj.duration_s == pytest.approx(expected, rel=1e-9)


def test_wheeled_robot_is_not_slower_than_its_path_at_full_speed(office):
    robot = WheeledRobot()
    fields = controller_fields(office)
    path = descend(office, fields["via-f"], office.via_xy("via-c"), office.via_points["via-f"].cell)
    traj = follow_path(robot, office, path)
    assert traj.reached
    assert traj.duration_s <= 1.2 * path.length_m / robot.max_speed


def test_a_path_through_a_wall_stops_the_robot(office):
    path = Path.from_points(
        office, np.array([office.via_xy("via-a"), office.via_xy("via-b")]), True
    )
    for robot in ROBOTS:
        traj = follow_path(robot, office, path)
        assert traj.collided and not traj.reached
        assert_steps_free(office, traj.poses)


@settings(max_examples=25, deadline=None)
@given(grid=random_maps(), data=st.data())
def test_robots_never_enter_blocked_cells_on_descent_paths(grid, data):
    free = [tuple(int(x) for x in rc) for rc in np.argwhere(~grid.blocked)]
    goal = data.draw(st.sampled_from(free))
    field = HarmonicSolver(grid.blocked).field(goal)
    start = data.draw(st.sampled_from(free))
    path = descend(grid, field, grid.cell_to_world(*start), goal)
    theta0 = data.draw(st.floats(-math.pi, math.pi))
    for robot in ROBOTS:
        traj = follow_path(robot, grid, path, theta0=theta0)
        assert not traj.collided
        if path.reached:
            assert traj.reached
        assert_steps_free(grid, traj.poses)
