"""Descent paths: they reach the goal from every connected cell and never touch a blocked cell."""

from __future__ import annotations

import numpy as np
from control_testmaps import random_maps, rect_map, serpentine_map
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.control.geometry import polyline_free
from varauto.control.harmonic import HarmonicSolver, controller_fields, paper_convention_field
from varauto.control.paths import ascent_direction, descend, discrete_ascent_reaches


def assert_descends(grid, field, goal, start_cell):
    path = descend(grid, field, grid.cell_to_world(*start_cell), goal)
    assert path.reached, f"stuck from {start_cell}"
    np.testing.assert_allclose(path.points[-1], grid.cell_to_world(*goal))
    assert polyline_free(grid, path.points), f"touched a blocked cell from {start_cell}"
    return path


def test_descent_reaches_every_via_point_from_every_free_cell(office):
    fields = controller_fields(office)
    for name, vp in office.via_points.items():
        for cell in np.argwhere(~office.blocked):
            assert_descends(office, fields[name], vp.cell, tuple(cell))


@settings(max_examples=30, deadline=None)
@given(grid=random_maps(), data=st.data())
def test_descent_on_random_maps_reaches_goal_from_every_connected_cell(grid, data):
    free = [tuple(int(x) for x in rc) for rc in np.argwhere(~grid.blocked)]
    goal = data.draw(st.sampled_from(free))
    field = HarmonicSolver(grid.blocked).field(goal)
    for cell in free:
        if field[cell] > 0.0:
            assert_descends(grid, field, goal, cell)
        else:
            assert not descend(grid, field, grid.cell_to_world(*cell), goal).reached


@settings(max_examples=30, deadline=None)
@given(grid=random_maps(), data=st.data())
def test_descent_from_sub_cell_starts(grid, data):
    free = [tuple(int(x) for x in rc) for rc in np.argwhere(~grid.blocked)]
    goal = data.draw(st.sampled_from(free))
    field = HarmonicSolver(grid.blocked).field(goal)
    start = data.draw(st.sampled_from(free))
    di, dj = data.draw(st.tuples(st.floats(-0.49, 0.49), st.floats(-0.49, 0.49)))
    x, y = grid.cell_to_world(start[0] + di, start[1] + dj)
    path = descend(grid, field, (x, y), goal)
    assert path.reached == (field[start] > 0.0)
    assert polyline_free(grid, path.points)


def test_descent_works_with_tiny_far_field_values():
    grid = serpentine_map()
    near, far = grid.via_points["near"].cell, grid.via_points["far"].cell
    field = HarmonicSolver(grid.blocked).field(near)
    assert field[far] < 1e-100
    path = assert_descends(grid, field, near, far)
    assert path.length_m > 20.0  # it really winds through the corridor


def test_unconnected_or_blocked_start_is_not_reached():
    grid = rect_map(20, 30, [(0, 14, 20, 3)])
    field = HarmonicSolver(grid.blocked).field((10, 5))
    assert not descend(grid, field, grid.cell_to_world(10, 25), (10, 5)).reached
    assert not descend(grid, field, grid.cell_to_world(0, 0), (10, 5)).reached


def test_length_limit_stops_long_paths(office):
    field = controller_fields(office)["via-b"]
    start = office.via_xy("via-e")
    full = descend(office, field, start, office.via_points["via-b"].cell)
    cut = descend(office, field, start, office.via_points["via-b"].cell, max_length_m=2.0)
    assert full.reached and full.length_m > 2.0
    assert not cut.reached and cut.length_m <= 2.0 + office.resolution


def test_path_reports_length_and_clearance(office):
    field = controller_fields(office)["via-d"]
    path = descend(office, field, office.via_xy("via-e"), office.via_points["via-d"].cell)
    seg = np.linalg.norm(np.diff(path.points, axis=0), axis=1).sum()
    assert abs(path.length_m - seg) < 1e-9
    assert path.min_clearance_m >= office.robot_radius


def test_discrete_check_agrees_and_paper_convention_gets_stuck():
    grid = serpentine_map()
    near = grid.via_points["near"].cell
    field = HarmonicSolver(grid.blocked).field(near)
    assert discrete_ascent_reaches(field, grid.blocked, near)[~grid.blocked].all()
    paper = paper_convention_field(grid.blocked, near)
    reaches = discrete_ascent_reaches(-paper, grid.blocked, near)[~grid.blocked]
    assert reaches.mean() < 0.5  # 1 - tiny rounds to 1.0: a flat plateau


def test_ascent_direction_points_along_the_path_towards_the_goal(office):
    field = controller_fields(office)["via-d"]
    start = office.via_xy("via-e")
    path = descend(office, field, start, office.via_points["via-d"].cell)
    direction = np.array(ascent_direction(office, field, start))
    first_step = path.points[1] - path.points[0]
    assert abs(np.linalg.norm(direction) - 1.0) < 1e-12
    assert direction @ first_step / np.linalg.norm(first_step) > 0.99


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1),
       ij=st.lists(st.floats(-1.5, 9.5, allow_nan=False), min_size=2, max_size=2))
def test_the_compiled_field_reads_are_bit_equal_to_their_python(seed, ij):
    from varauto.control.paths import _gradient, _value

    field = np.random.default_rng(seed).random((8, 8)) * 10.0 ** -np.arange(8)[:, None]
    i, j = ij
    assert _value(field, i, j) == _value.py_func(field, i, j)
    assert _gradient(field, i, j) == _gradient.py_func(field, i, j)
