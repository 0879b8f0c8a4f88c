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
``g``. One factorisation of ``A`` (:mod:`varauto.control.factor`: CHOLMOD or SuperLU)
serves every via point; only a change of the blocked cells (map or active zones) needs a
new one. ``A`` is a symmetric diagonally dominant M-matrix, so the triangular solves add
only non-negative terms and keep tiny values to full relative precision: a direct solve,
never an iterative one stopped on a residual tolerance (which leaves the far field
unresolved).

**Far field.** Where the field falls below :data:`FAR` (1e-250; float64 ends at 1e-308)
it is solved again in the log domain (:func:`far_log_field`) and stored compressed by the
increasing map :func:`compress_far`, so it never underflows to 0 and descent reaches the
goal from every connected cell, however long the corridor (docs/control.md, "Far field").
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy import ndimage

from varauto.control.factor import Factor, factorise
from varauto.maps.grid import GridMap

FAR = 1e-250
"""Below this value a field is solved again in the log domain (docs/control.md, "Far field")."""

_LOG_FAR = float(np.log(FAR))

Progress = Callable[[str], None]
"""Told what a long computation is doing, one short line at a time."""


def free_index(blocked: np.ndarray) -> np.ndarray:
    """Index of every free cell in the unknown vector (``-1`` at blocked cells), row-major."""
    index = np.full(blocked.shape, -1, dtype=np.int64)
    free = ~blocked
    index[free] = np.arange(int(free.sum()))
    return index


def laplacian(blocked: np.ndarray) -> sp.csc_matrix:
    """The negative 4-neighbour Laplacian of the free cells, blocked cells as zero boundary.

    Row ``i`` reads ``4 x_i - sum of x_j over free 4-neighbours j``: the discrete Laplace
    equation at cell ``i`` with every blocked (or outside) neighbour at 0. Built in CSC
    directly: column ``i`` holds its up, left, own, right and down entries, already in
    row order because the unknowns are numbered row-major (no COO sort, no duplicates).
    """
    index = free_index(blocked)
    n = int((index >= 0).sum())
    padded = np.pad(index, 1, constant_values=-1)
    rows, cols = index.shape
    free = index >= 0
    around = [padded[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols][free]
              for dr, dc in ((-1, 0), (0, -1), (0, 0), (0, 1), (1, 0))]
    entries = np.stack(around, axis=1)  # (n, 5), -1 where the neighbour is blocked
    present = entries >= 0
    data = np.where(np.arange(5) == 2, 4.0, -1.0)[None, :].repeat(n, axis=0)[present]
    itype = np.int32 if n < 2**31 - 1 else np.int64
    indptr = np.zeros(n + 1, dtype=itype)
    np.cumsum(present.sum(axis=1), out=indptr[1:])
    indices = entries[present].astype(itype)
    return sp.csc_matrix((data, indices, indptr), shape=(n, n))


class HarmonicSolver:
    """Harmonic fields of any goals on one blocked grid, from a single factorisation.

    Args:
        blocked: ``(rows, cols)`` bool, the cells no motion may enter (``GridMap.blocked``).
        backend: ``"cholmod"`` or ``"superlu"`` (default: :func:`~varauto.control.factor.
            default_backend`).
        goals: the cells whose fields will be asked for, if known. CHOLMOD then orders them
            last, and each of their fields costs one backward triangular solve instead of a
            forward and a backward one (:mod:`varauto.control.factor`); other goals work
            as without. SuperLU ignores it.

    Raises:
        ValueError: a goal is outside the grid or blocked.
    """

    def __init__(
        self,
        blocked: np.ndarray,
        backend: str | None = None,
        goals: Iterable[tuple[int, int]] = (),
    ) -> None:
        self.blocked = np.array(blocked, dtype=bool)
        self._index = free_index(self.blocked)
        self._labels, self._components = ndimage.label(~self.blocked)
        self._free_flat = np.flatnonzero(self._index >= 0)
        self._backend = backend
        self._lu: Factor | None = None
        last = np.array([self._index[self._check(g)] for g in dict.fromkeys(goals)], dtype=int)
        if self._free_flat.size:
            self._lu = factorise(laplacian(self.blocked), backend, last)
            rows = self._lu.rows
            # The factor's blocks list the unknowns in ``rows`` order: where each lands.
            self._targets = self._free_flat if rows is None else self._free_flat[rows]
            self._row_of = np.arange(self._free_flat.size)
            if rows is not None:
                self._row_of[rows] = np.arange(rows.size)

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.blocked.shape[0]), int(self.blocked.shape[1]))

    @property
    def backend(self) -> str:
        """The factorisation's backend (``"cholmod"`` or ``"superlu"``)."""
        return "superlu" if self._lu is None else self._lu.backend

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

    def fields(
        self, goals: Iterable[tuple[int, int]], progress: Progress | None = None
    ) -> np.ndarray:
        """Fields of several goals, ``(k, rows, cols)`` float64.

        The factor returns the goals' columns of ``A^{-1}`` in blocks (solved as blocks of
        right-hand sides, or from the goals given to the constructor by backward solves);
        each block is normalised and scattered into the result at once. Only the goals
        whose field falls below :data:`FAR` somewhere get the far-field rounds.
        """
        cells = [self._check(g) for g in goals]
        out = np.zeros((len(cells), *self.shape))
        if not cells or self._lu is None:  # no factor: no free cell, so no goal passed _check
            return out
        flat = out.reshape(len(cells), -1)
        goal_idx = np.array([self._index[c] for c in cells], dtype=np.int64)
        far: list[int] = []
        for start, block in self._lu.columns(goal_idx):
            stop = start + block.shape[1]
            below = self._scatter(cells[start:stop], block, flat[start:stop])
            far.extend(start + int(k) for k in np.flatnonzero(below))
            if progress is not None:
                progress(f"harmonic fields: solving {stop} of {len(cells)}")
        for k in far:
            if progress is not None:
                progress(f"harmonic fields: far field of goal {k + 1} of {len(cells)}")
            self._far_into(cells[k], out[k])
        return out

    def _scatter(
        self, cells: list[tuple[int, int]], block: np.ndarray, flat: np.ndarray
    ) -> np.ndarray:
        """Normalise the columns ``block`` ``(n, k)`` of ``cells`` into ``flat``
        ``(k, rows * cols)``; return, per goal, whether its field falls below :data:`FAR`
        on the goal's component."""
        rows, cols = np.array(cells, dtype=np.int64).reshape(-1, 2).T
        k = np.arange(len(cells))
        by_goal = np.ascontiguousarray(block.T)  # (k, n): one row per goal
        at_goal = by_goal[k, self._row_of[self._index[rows, cols]]]
        np.divide(by_goal, at_goal[:, None], out=by_goal)
        below = by_goal < FAR
        if self._components > 1:  # other components are exactly 0: A is block diagonal
            labels = self._labels.ravel()[self._targets]
            below &= labels[None, :] == self._labels[rows, cols][:, None]
        flat[:, self._targets] = by_goal
        flat[k, rows * self.shape[1] + cols] = 1.0
        return np.asarray(below.any(axis=1))

    def _far_into(self, cell: tuple[int, int], field: np.ndarray) -> None:
        """Replace the values of ``field`` below :data:`FAR` by their far-field solve."""
        component = self._labels == self._labels[cell]
        far = component & (field < FAR)
        field[far] = compress_far(far_log_field(field, component, self._backend)[far])


def far_log_field(
    field: np.ndarray, component: np.ndarray, backend: str | None = None
) -> np.ndarray:
    """``log`` of the exact harmonic field on ``component``, also where it underflows.

    ``field`` is resolved (full relative precision) wherever it is at least :data:`FAR`.
    The rest ``R`` is solved again, rescaled: on ``R`` the field is the harmonic function
    whose boundary values are the resolved cells next to ``R`` (and 0 on blocked cells).
    Divide the boundary values next to each connected part of ``R`` by their largest,
    ``exp(m)``; the solution ``psi`` of ``A_RR psi = b`` is then the field divided by
    ``exp(m)`` (``A_RR`` does not couple the parts), and ``log psi + m`` is its log.
    Where ``psi`` again falls below ``FAR`` the step repeats on the smaller rest; each
    step resolves at least the cells next to the largest boundary value, because such a
    cell is at least a quarter of it (docs/control.md, "Far field"). Cells off
    ``component`` are ``-inf``.
    """
    log_phi = np.full(field.shape, -np.inf)
    resolved = component & (field >= FAR)
    log_phi[resolved] = np.log(field[resolved])
    while True:
        rest = component & ~resolved
        if not rest.any():
            return log_phi
        neighbours = _shifted(np.where(resolved, log_phi, -np.inf))
        parts, count = ndimage.label(rest)
        nearest = np.max(neighbours, axis=0)
        top = ndimage.maximum(nearest, parts, np.arange(1, count + 1))
        m = np.concatenate([[0.0], np.asarray(top, dtype=float)])[parts]
        rhs = np.exp(neighbours - m).sum(axis=0)
        psi = factorise(laplacian(~rest), backend).solve(rhs[rest])
        level = np.zeros(field.shape)
        level[rest] = psi
        new = rest & (level >= FAR)
        log_phi[new] = np.log(level[new]) + m[new]
        resolved |= new


def _shifted(values: np.ndarray) -> np.ndarray:
    """``(4, rows, cols)``: each cell's up, down, left and right neighbour (``-inf`` outside)."""
    padded = np.pad(values, 1, constant_values=-np.inf)
    return np.stack(
        [padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]]
    )


def stored_log(field: np.ndarray) -> np.ndarray:
    """``log`` of the field a stored (possibly compressed) field stands for: the inverse of
    :func:`compress_far` below :data:`FAR`; ``-inf`` where the field is 0."""
    f = np.asarray(field, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(f >= FAR, np.log(np.maximum(f, FAR)), _LOG_FAR + 1.0 - FAR / f)


def compress_far(log_phi: np.ndarray) -> np.ndarray:
    """Stored values of field cells below :data:`FAR`, from their log: ``FAR / (1 - u)``.

    ``u = log(phi / FAR) < 0``. The map is strictly increasing, continuous at ``FAR`` with
    the exact field above it, and positive for every finite ``u``, so the stored field
    orders every pair of cells as the exact field does and never reaches 0: descent, which
    only compares values, reaches the goal from every connected cell.
    """
    return FAR / (1.0 - (np.asarray(log_phi) - _LOG_FAR))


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
    grid: GridMap,
    *,
    cache: bool = True,
    cache_dir: Path | None = None,
    progress: Progress | None = None,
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
    stack = _solve_via_points(grid.blocked, cells, progress)
    if cache:
        disk.save_fields(key, names, stack, cache_dir)
    return dict(zip(names, stack, strict=True))


def _solve_via_points(
    blocked: np.ndarray, cells: list[tuple[int, int]], progress: Progress | None
) -> np.ndarray:
    rows, cols = blocked.shape
    ok = [i for i, (r, c) in enumerate(cells) if 0 <= r < rows and 0 <= c < cols]
    ok = [i for i in ok if not blocked[cells[i]]]
    if not cells:
        return np.zeros((0, rows, cols))
    if ok and progress is not None:
        progress(f"harmonic fields: factorising {int((~blocked).sum()):,} free cells")
    if len(ok) == len(cells):
        return HarmonicSolver(blocked, goals=cells).fields(cells, progress)
    stack = np.zeros((len(cells), rows, cols))
    if ok:
        goals = [cells[i] for i in ok]
        stack[ok] = HarmonicSolver(blocked, goals=goals).fields(goals, progress)
    return stack
