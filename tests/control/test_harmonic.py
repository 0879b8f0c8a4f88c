"""Harmonic fields: the convention, harmonicity, one factorisation, the cache."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from control_testmaps import ascii_map, rect_map, serpentine_map
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.benchmarks.maps import serpentine
from varauto.control import cache
from varauto.control.harmonic import (
    FAR,
    HarmonicSolver,
    compress_far,
    controller_fields,
    far_log_field,
    paper_convention_field,
)
from varauto.control.paths import descend, discrete_ascent_reaches
from varauto.maps.grid import Zone


def neighbour_mean(field: np.ndarray) -> np.ndarray:
    padded = np.pad(field, 1)
    return (padded[:-2, 1:-1] + padded[2:, 1:-1] + padded[1:-1, :-2] + padded[1:-1, 2:]) / 4


def test_field_is_one_at_goal_zero_at_blocked_and_harmonic_elsewhere(office):
    goal = office.via_points["via-g"].cell
    field = HarmonicSolver(office.blocked).field(goal)
    assert field[goal] == 1.0
    assert np.all(field[office.blocked] == 0.0)
    interior = ~office.blocked
    interior[goal] = False
    assert np.all(field[interior] > 0.0) and np.all(field[interior] < 1.0)
    rel = np.abs(neighbour_mean(field) - field)[interior] / field[interior]
    assert rel.max() < 1e-12


def test_one_factorisation_equals_per_goal_solves(office):
    goals = [vp.cell for vp in office.via_points.values()]
    together = HarmonicSolver(office.blocked).fields(goals)
    for goal, field in zip(goals, together, strict=True):
        alone = HarmonicSolver(office.blocked).field(goal)
        np.testing.assert_allclose(field, alone, rtol=1e-12, atol=0.0)


def test_cells_not_connected_to_the_goal_are_zero():
    grid = rect_map(20, 30, [(0, 14, 20, 3)])  # a wall splits the grid in two
    solver = HarmonicSolver(grid.blocked)
    field = solver.field((10, 5))
    assert np.all(field[:, 16:] == 0.0)
    assert np.all(field[:, :13][~grid.blocked[:, :13]] > 0.0)


def test_far_field_keeps_tiny_values_positive():
    grid = serpentine_map()
    field = HarmonicSolver(grid.blocked).field(grid.via_points["near"].cell)
    assert field[grid.via_points["far"].cell] < 1e-100
    assert np.all(field[~grid.blocked] > 0.0)
    rel = np.abs(neighbour_mean(field) - field)[~grid.blocked] / field[~grid.blocked]
    interior = rel[field[~grid.blocked] < 1.0]
    assert interior.max() < 1e-12


def test_paper_convention_is_the_complement_near_the_goal(office):
    goal = office.via_points["via-c"].cell
    ours = HarmonicSolver(office.blocked).field(goal)
    paper = paper_convention_field(office.blocked, goal)
    assert paper[goal] == 0.0 and np.all(paper[office.blocked] == 1.0)
    np.testing.assert_allclose(paper, 1.0 - ours, atol=1e-12)


def test_blocked_goal_is_rejected_with_its_cell(office):
    with pytest.raises(ValueError, match=r"\(0, 0\) is blocked"):
        HarmonicSolver(office.blocked).field((0, 0))
    with pytest.raises(ValueError, match="outside"):
        HarmonicSolver(office.blocked).field((99, 0))


def test_controller_fields_one_per_via_point_and_zero_inside_an_active_zone(office):
    fields = controller_fields(office)
    assert set(fields) == set(office.via_points)
    for name, vp in office.via_points.items():
        assert fields[name][vp.cell] == 1.0
    r, c = office.via_points["via-g"].cell
    zoned = replace(office, zones=(Zone("z", (r - 1, c - 1, r + 1, c + 1)),))
    zoned_fields = controller_fields(zoned)
    assert np.all(zoned_fields["via-g"] == 0.0)
    assert zoned_fields["via-a"][office.via_points["via-a"].cell] == 1.0


def test_second_start_reads_the_cache(office, monkeypatch):
    first = controller_fields(office)
    files = list(cache.cache_dir().glob("fields-*.npy"))
    assert len(files) == 1

    def no_solver(*args, **kwargs):
        raise AssertionError("solved although cached")

    monkeypatch.setattr("varauto.control.harmonic.HarmonicSolver", no_solver)
    second = controller_fields(office)
    for name in first:
        np.testing.assert_array_equal(first[name], second[name])


def test_corrupt_cache_file_is_ignored_and_rewritten(office):
    expected = controller_fields(office, cache=False)
    controller_fields(office)
    (path,) = cache.cache_dir().glob("fields-*.npy")
    path.write_bytes(b"not an npy file")
    fields = controller_fields(office)
    np.testing.assert_array_equal(fields["via-a"], expected["via-a"])
    assert (
        cache.load_fields(path.stem.removeprefix("fields-"), list(office.via_points), office.shape)
        is not None
    )


def test_a_corrupted_byte_of_a_cached_file_is_a_miss_solved_and_rewritten(office):
    names = list(office.via_points)
    expected = controller_fields(office, cache=False)
    controller_fields(office)
    (path,) = cache.cache_dir().glob("fields-*.npy")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # a byte of one field value (the header is 128 bytes)
    path.write_bytes(bytes(data))
    fields = controller_fields(office)
    for name in names:
        np.testing.assert_array_equal(fields[name], expected[name])
    stored = cache.load_fields(path.stem.removeprefix("fields-"), names, office.shape)
    assert stored is not None, "the corrupted file was not rewritten"
    np.testing.assert_array_equal(stored, np.stack([expected[n] for n in names]))


def test_a_cached_file_without_its_checksum_is_a_miss(office):
    controller_fields(office)
    (path,) = cache.cache_dir().glob("fields-*.npy")
    key, names = path.stem.removeprefix("fields-"), list(office.via_points)
    stored = np.array(cache.load_fields(key, names, office.shape))
    np.save(path, stored, allow_pickle=False)  # the same fields as a bare .npy
    assert cache.load_fields(key, names, office.shape) is None


def test_cache_key_changes_with_map_and_via_points(office):
    names = list(office.via_points)
    cells = [office.via_points[n].cell for n in names]
    key = cache.fields_key(office, names, cells)
    moved = [*cells[:-1], (cells[-1][0], cells[-1][1] + 1)]
    assert cache.fields_key(office, names, moved) != key
    wider = ascii_map(["#" * 5] * 5, robot_radius=0.2)
    assert cache.fields_key(wider, [], []) != cache.fields_key(ascii_map(["#" * 5] * 5), [], [])


def test_a_field_that_underflows_float64_is_solved_again_and_descends_everywhere():
    grid = serpentine(120, 6)  # about 1950 cells of a corridor 4 cells wide
    goal = grid.via_points["goal"].cell
    field = HarmonicSolver(grid.blocked).field(goal)
    free = ~grid.blocked
    log_phi = far_log_field(field, free)
    assert log_phi[free].min() < np.log(1e-320)  # the exact field is below float64's range
    assert np.all(field[free] > 0.0)
    assert discrete_ascent_reaches(field, grid.blocked, goal)[free].all()
    assert descend(grid, field, grid.via_xy("start"), goal).reached


def test_the_far_field_is_the_exact_harmonic_function_in_the_log_domain():
    grid = serpentine(90, 5)
    goal = grid.via_points["goal"].cell
    free = ~grid.blocked
    stored = HarmonicSolver(grid.blocked).field(goal)
    log_phi = far_log_field(stored, free)
    shifts = ((1, 0), (-1, 0), (1, 1), (-1, 1))  # the border is blocked: roll wraps nothing free
    neighbours = np.stack([np.roll(log_phi, s, axis) for s, axis in shifts])
    inner = free.copy()
    inner[goal] = False
    mean_ratio = np.exp(neighbours[:, inner] - log_phi[inner]).sum(axis=0) / 4
    assert np.abs(mean_ratio - 1.0).max() < 1e-10
    above = stored >= FAR
    np.testing.assert_allclose(np.log(stored[above]), log_phi[above], rtol=0, atol=1e-12)
    np.testing.assert_allclose(compress_far(log_phi[~above & free]), stored[~above & free])


@given(st.integers(40, 110), st.integers(3, 9))
@settings(max_examples=12, deadline=None)
def test_descent_reaches_the_goal_from_every_cell_of_any_serpentine(size, width):
    grid = serpentine(size, width)
    goal = grid.via_points["goal"].cell
    field = HarmonicSolver(grid.blocked).field(goal)
    assert discrete_ascent_reaches(field, grid.blocked, goal)[~grid.blocked].all()
