"""Factorisation backends: the Laplacian in CSC, CHOLMOD and SuperLU give the same fields."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from control_testmaps import random_maps
from hypothesis import given, settings
from hypothesis import strategies as st

from varauto.benchmarks.maps import serpentine
from varauto.control import factor
from varauto.control.harmonic import FAR, HarmonicSolver, free_index, laplacian

BACKENDS = factor.available()


def reference_laplacian(blocked: np.ndarray) -> sp.csc_matrix:
    """The Laplacian built the slow, obvious way: 4 on the diagonal, -1 per free pair."""
    index = free_index(blocked)
    n = int((index >= 0).sum())
    a = sp.lil_matrix((n, n))
    rows, cols = blocked.shape
    for r, c in np.argwhere(index >= 0):
        a[index[r, c], index[r, c]] = 4.0
        for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and index[nr, nc] >= 0:
                a[index[r, c], index[nr, nc]] = -1.0
    return a.tocsc()


@given(random_maps(max_size=16))
@settings(max_examples=25, deadline=None)
def test_laplacian_is_built_in_csc_exactly(grid):
    built = laplacian(grid.blocked)
    assert built.format == "csc" and built.has_sorted_indices
    assert (built != reference_laplacian(grid.blocked)).nnz == 0


@pytest.mark.skipif(len(BACKENDS) < 2, reason="CHOLMOD (scikit-sparse) is not installed")
@given(random_maps())
@settings(max_examples=20, deadline=None)
def test_cholmod_and_superlu_give_the_same_fields(grid):
    goals = [tuple(int(x) for x in rc) for rc in np.argwhere(~grid.blocked)[:5]]
    fields = [HarmonicSolver(grid.blocked, b).fields(goals) for b in ("cholmod", "superlu")]
    np.testing.assert_allclose(fields[0], fields[1], rtol=1e-11, atol=0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_each_backend_solves_the_system(backend, office):
    a = laplacian(office.blocked)
    b = np.random.default_rng(0).random((a.shape[0], 3))
    x = factor.factorise(a, backend).solve(b)
    np.testing.assert_allclose(a @ x, b, rtol=1e-10, atol=1e-12)
    assert HarmonicSolver(office.blocked, backend).backend == backend


def test_the_default_is_the_fastest_available_and_the_environment_can_choose(monkeypatch):
    monkeypatch.delenv("VARAUTO_SOLVER", raising=False)
    assert factor.default_backend() == BACKENDS[0]
    monkeypatch.setenv("VARAUTO_SOLVER", "superlu")
    assert factor.default_backend() == "superlu"
    monkeypatch.setenv("VARAUTO_SOLVER", "umfpack")
    with pytest.raises(ValueError, match="'umfpack': must be one of cholmod, superlu"):
        factor.default_backend()


def test_an_unavailable_backend_is_named_with_how_to_install_it(monkeypatch):
    monkeypatch.setattr(factor, "available", lambda: ("superlu",))
    with pytest.raises(ValueError, match="'cholmod' is not installed.*make install"):
        factor.check_backend("cholmod")


@pytest.mark.parametrize("backend", BACKENDS)
@given(grid=random_maps(), data=st.data())
@settings(max_examples=15, deadline=None)
def test_a_block_of_goals_gives_the_fields_of_each_goal_alone(backend, grid, data):
    free = [tuple(int(x) for x in rc) for rc in np.argwhere(~grid.blocked)]
    goals = data.draw(st.lists(st.sampled_from(free), min_size=1, max_size=40))
    known = data.draw(st.sampled_from([[], goals, goals[::-1], goals[: len(goals) // 2]]))
    alone = HarmonicSolver(grid.blocked, backend)
    together = HarmonicSolver(grid.blocked, backend, goals=known).fields(goals)
    assert together.shape == (len(goals), *grid.shape)
    for goal, field in zip(goals, together, strict=True):
        np.testing.assert_allclose(field, alone.field(goal), rtol=1e-12, atol=0.0)


class BackwardOnly:
    """A CHOLMOD factor that can only solve with ``L^T``."""

    def __init__(self, factor):
        self._factor = factor

    def solve_Lt(self, rhs, use_ldlt):
        return self._factor.solve_Lt(rhs, use_ldlt)


@pytest.mark.skipif(len(BACKENDS) < 2, reason="CHOLMOD (scikit-sparse) is not installed")
def test_goals_known_in_advance_are_solved_backward_only(office, monkeypatch):
    goals = [vp.cell for vp in office.via_points.values()]
    solver = HarmonicSolver(office.blocked, "cholmod", goals=goals)
    assert solver._lu.rows is not None  # the goals' unknowns come last
    monkeypatch.setattr(solver._lu, "_factor", BackwardOnly(solver._lu._factor))
    expected = HarmonicSolver(office.blocked, "cholmod").fields(goals)
    np.testing.assert_allclose(solver.fields(goals), expected, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(solver.fields(goals[3:5]), expected[3:5], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_block_mixing_far_and_near_fields_gives_each_goal_its_own(backend):
    grid = serpentine(120, 6)
    free = np.argwhere(~grid.blocked)
    middle = tuple(int(x) for x in free[len(free) // 2])
    goals = [grid.via_points["start"].cell, middle, grid.via_points["goal"].cell, middle]
    solver = HarmonicSolver(grid.blocked, backend)
    together = solver.fields(goals)
    assert together[0][goals[2]] < FAR and together[2][goals[0]] < FAR  # far rounds ran
    for goal, field in zip(goals, together, strict=True):
        np.testing.assert_allclose(field, solver.field(goal), rtol=1e-12, atol=0.0)


def test_without_cholmod_the_solver_falls_back_to_superlu(monkeypatch, office):
    monkeypatch.delenv("VARAUTO_SOLVER", raising=False)
    monkeypatch.setattr(factor, "available", lambda: ("superlu",))
    solver = HarmonicSolver(office.blocked)
    assert solver.backend == "superlu"
    goal = office.via_points["via-a"].cell
    assert solver.field(goal)[goal] == 1.0
