"""Harmonic potential fields, one per via point, from one sparse factorisation.

Harmonic path control (Connolly & Grupen 1993) drives the robot along the gradient of a
harmonic function: the solution of Laplace's equation on free space with Dirichlet values
on obstacles and goal. A harmonic function has no local extrema inside its domain, so the
gradient leads to the goal from every connected free point (docs/control.md).

**Convention (complement of the paper's).** The paper fixes obstacles at 1 and the goal at
0. Here blocked cells (obstacles, border, active zones) are 0 and the goal is 1: the field
is the probability that a random walk started at a cell hits the goal before any blocked
cell. Far from the goal that probability is tiny (1e-100 and below) but still representable
in float64, whereas ``1 - tiny`` rounds to exactly 1.0 and the paper's field turns flat
(:func:`paper_convention_field` is kept for the benchmark that shows this).

**One factorisation.** With ``A`` the negative 4-neighbour Laplacian of the free cells
(blocked neighbours are the zero boundary), the solution of ``A x = e_g`` is harmonic at
every free cell except ``g`` and zero on the boundary, so ``x / x[g]`` is the field of goal
``g``. One LU of ``A`` serves every via point; only a change of the blocked cells (map or
active zones) needs a new one. ``A`` is a symmetric diagonally dominant M-matrix, so the
triangular solves add only non-negative terms and keep tiny values to full relative
precision: a direct solve, never an iterative one stopped on a residual tolerance (which
leaves the far field unresolved).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.sparse.linalg import SuperLU, splu

from varauto.maps.grid import GridMap

SOLVE_CHUNK = 2
"""Goals per multi-column solve: SuperLU's solve slows per column beyond 2-4 (measured)."""


def free_index(blocked: np.ndarray) -> np.ndarray:
    """Index of every free cell in the unknown vector (``-1`` at blocked cells), row-major."""
    index = np.full(blocked.shape, -1, dtype=np.int64)
    free = ~blocked
    index[free] = np.arange(int(free.sum()))
    return index


def laplacian(blocked: np.ndarray) -> sp.csc_matrix:
    """The negative 4-neighbour Laplacian of the free cells, blocked cells as zero boundary.

    Row ``i`` reads ``4 x_i - sum of x_j over free 4-neighbours j``: the discrete Laplace
    equation at cell ``i`` with every blocked (or outside) neighbour at 0.
    """
    index = free_index(blocked)
    n = int((index >= 0).sum())
    rows, cols, vals = [np.arange(n)], [np.arange(n)], [np.full(n, 4.0)]
    for dr, dc in ((0, 1), (1, 0)):
        a = index[: index.shape[0] - dr, : index.shape[1] - dc]
        b = index[dr:, dc:]
        both = (a >= 0) & (b >= 0)
        rows += [a[both], b[both]]
        cols += [b[both], a[both]]
        vals += [np.full(int(both.sum()), -1.0)] * 2
    data = (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols)))
    return sp.csc_matrix(data, shape=(n, n))


def factorise(a: sp.csc_matrix) -> SuperLU:
    """Sparse LU with a symmetric minimum-degree ordering and diagonal pivots.

    ``MMD_AT_PLUS_A`` in SuperLU's symmetric mode needs about half the fill of ``COLAMD``
    on grid Laplacians (measured: 5.0 GB vs 8.9 GB peak on 3.1M unknowns, see
    docs/benchmarks.md); diagonal pivots are safe because ``A`` is diagonally dominant.
    """
    options = {"SymmetricMode": True}
    return splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=options)


class HarmonicSolver:
    """Harmonic fields of any goals on one blocked grid, from a single factorisation.

    Args:
        blocked: ``(rows, cols)`` bool, the cells no motion may enter (``GridMap.blocked``).
    """

    def __init__(self, blocked: np.ndarray) -> None:
        self.blocked = np.array(blocked, dtype=bool)
        self._index = free_index(self.blocked)
        self._labels, _ = ndimage.label(~self.blocked)
        self._lu = factorise(laplacian(self.blocked)) if (self._index >= 0).any() else None

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.blocked.shape[0]), int(self.blocked.shape[1]))

    def _check(self, goal: tuple[int, int]) -> tuple[int, int]:
        r, c = int(goal[0]), int(goal[1])
        rows, cols = self.shape
        if not (0 <= r < rows and 0 <= c < cols):
            raise ValueError(f"goal cell {(r, c)} lies outside the {rows}x{cols} grid")
        if self.blocked[r, c]:
            raise ValueError(f"goal cell {(r, c)} is blocked (obstacle margin or active zone)")
        return (r, c)

    def field(self, goal: tuple[int, int]) -> np.ndarray:
        """The field of one goal: 1 at the goal, 0 at blocked cells and unconnected cells."""
        return self.fields([goal])[0]

    def fields(self, goals: Iterable[tuple[int, int]]) -> np.ndarray:
        """Fields of several goals, ``(k, rows, cols)`` float64, solved as multi-column RHS."""
        cells = [self._check(g) for g in goals]
        out = np.zeros((len(cells), *self.shape))
        for start in range(0, len(cells), SOLVE_CHUNK):
            chunk = cells[start : start + SOLVE_CHUNK]
            self._solve_into(chunk, out[start : start + len(chunk)])
        return out

    def _solve_into(self, cells: list[tuple[int, int]], out: np.ndarray) -> None:
        goal_idx = np.array([self._index[c] for c in cells], dtype=np.int64)
        rhs = np.zeros((int((self._index >= 0).sum()), len(cells)), order="F")
        rhs[goal_idx, np.arange(len(cells))] = 1.0
        x = self._lu.solve(rhs)
        free = self._index >= 0
        for k, cell in enumerate(cells):
            values = x[:, k] / x[goal_idx[k], k]
            field = out[k]
            field[free] = values
            field[self._labels != self._labels[cell]] = 0.0
            field[cell] = 1.0


def paper_convention_field(blocked: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """The paper's field: blocked cells at 1, the goal at 0, harmonic in between.

    Only for the benchmark's comparison: far from the goal the values round to exactly 1.0
    in float64, so descent stalls on flat plateaus. Solved directly (goal as a Dirichlet
    cell), so the failure is rounding, not the solver. Unconnected cells are 1.
    """
    blocked = np.asarray(blocked, dtype=bool)
    interior = blocked.copy()
    interior[goal] = True
    index = free_index(interior)
    # Each blocked 4-neighbour (or outside cell) contributes its boundary value 1.
    padded = np.pad(blocked, 1, constant_values=True).astype(float)
    boundary = padded[:-2, 1:-1] + padded[2:, 1:-1] + padded[1:-1, :-2] + padded[1:-1, 2:]
    phi = np.ones(blocked.shape)
    phi[goal] = 0.0
    if (index >= 0).any():
        x = factorise(laplacian(interior)).solve(boundary[index >= 0])
        phi[index >= 0] = x
    return phi


def controller_fields(
    grid: GridMap, *, cache: bool = True, cache_dir: Path | None = None
) -> dict[str, np.ndarray]:
    """The harmonic field of every via point's controller, keyed by via-point name.

    One factorisation of ``grid.blocked`` serves all via points. With ``cache`` the fields
    are kept on disk (:mod:`varauto.control.cache`; in ``cache_dir``, default
    ``$VARAUTO_CACHE_DIR`` or ``~/.cache/varauto``) keyed by ``grid.content_key`` and the
    via cells, so a second start is a file read. A via point inside a blocked cell (e.g. an
    active forbidden zone) gets an all-zero field: its controller applies nowhere.
    """
    from varauto.control import cache as disk

    names = list(grid.via_points)
    cells = [grid.via_points[n].cell for n in names]
    key = disk.fields_key(grid, names, cells)
    if cache:
        stored = disk.load_fields(key, names, grid.shape, cache_dir)
        if stored is not None:
            return dict(zip(names, stored, strict=True))
    stack = _solve_via_points(grid.blocked, cells)
    if cache:
        disk.save_fields(key, names, stack, cache_dir)
    return dict(zip(names, stack, strict=True))


def _solve_via_points(blocked: np.ndarray, cells: list[tuple[int, int]]) -> np.ndarray:
    rows, cols = blocked.shape
    ok = [i for i, (r, c) in enumerate(cells) if 0 <= r < rows and 0 <= c < cols]
    ok = [i for i in ok if not blocked[cells[i]]]
    if len(ok) == len(cells):
        return HarmonicSolver(blocked).fields(cells)
    stack = np.zeros((len(cells), rows, cols))
    if ok:
        stack[ok] = HarmonicSolver(blocked).fields([cells[i] for i in ok])
    return stack
