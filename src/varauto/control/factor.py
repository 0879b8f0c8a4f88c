"""Sparse factorisations of the grid Laplacian: CHOLMOD when present, SuperLU otherwise.

The harmonic fields (:mod:`varauto.control.harmonic`) need one direct factorisation of the
negative grid Laplacian ``A``, a symmetric positive definite M-matrix. Two backends:

* ``"cholmod"``: the supernodal Cholesky ``A = L L^T`` of SuiteSparse's CHOLMOD, through
  scikit-sparse (optional; ``make install`` builds it against Debian's
  ``libsuitesparse-dev``). 2.1-2.5x faster than SuperLU on ``building`` with 50 goals
  and the only one that factorises 4000 x 4000 grids (docs/benchmarks.md). Its supernodal
  module is GPL:
  see the README's licence section.
* ``"superlu"``: SciPy's SuperLU with a symmetric minimum-degree ordering and diagonal
  pivots, always available.

Both keep the property the far field relies on: the factors of an M-matrix have
non-positive off-diagonals, so the triangular solves of a non-negative right-hand side
add only non-negative terms and tiny values keep full relative precision
(docs/control.md, "Harmonic fields").

**Fields of known goals** (:meth:`Factor.columns`). A goal's field is the column
``A^{-1} e_g``. Solved from ``e_g`` it costs a forward and a backward triangular solve
over the whole factor. Told the goals in advance (``factorise(a, last=goals)``), CHOLMOD
orders them last: with ``P A P^T = L L^T`` and the goals in the last ``K`` positions ``Q``,
``L^{-1} e_q`` lives on ``Q`` for every ``q`` in ``Q``, so ``A^{-1} P^T E_Q = W M`` with
``W = L^{-T} E_Q`` (one *backward* solve per goal) and ``M = L_QQ^{-1} = W_Q^T`` read off
``W``'s own last rows (a small in-place triangular product). ``W`` and ``M`` are
non-negative (``L^{-1}`` of an M-matrix factor is), so the product adds only non-negative
terms and keeps the relative precision (docs/control.md, "Harmonic fields").

The backend is chosen by ``$VARAUTO_SOLVER`` (``cholmod`` or ``superlu``) or, unset, the
first available of :data:`BACKENDS`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from functools import cache
from typing import Protocol

import numpy as np
import scipy.sparse as sp

BACKENDS = ("cholmod", "superlu")
"""Every backend, fastest first."""

SOLVE_CHUNK = {"cholmod": 16, "superlu": 2}
"""Right-hand sides per solve call: SuperLU's solve slows per column beyond 2-4, CHOLMOD's
does not (measured, docs/benchmarks.md)."""

BLOCK_BYTES = 2**29
"""Size of a block of right-hand sides solved backward in one call (then at least
``SOLVE_CHUNK`` columns): one call writes the result in place of a copy, and fresh memory
is slow to touch (docs/benchmarks.md)."""

Block = tuple[int, np.ndarray]
"""``(start, X)``: ``X[:, j]`` is the column ``A^{-1} e_u`` of ``unknowns[start + j]``."""


class Factor(Protocol):
    """A factorisation of ``A``: ``solve(b)`` returns ``A^{-1} b`` for ``(n,)`` or ``(n, k)``.

    ``columns(unknowns)`` yields blocks of ``A^{-1}``'s columns whose rows are ordered as
    ``rows`` (the unknown of each row; ``None`` for the natural order).
    """

    backend: str
    size: int
    rows: np.ndarray | None

    def solve(self, rhs: np.ndarray) -> np.ndarray: ...

    def columns(self, unknowns: np.ndarray) -> Iterator[Block]: ...


@cache
def available() -> tuple[str, ...]:
    """The backends that can run here, fastest first."""
    try:
        import sksparse.cholmod  # noqa: F401
    except ImportError:
        return ("superlu",)
    return BACKENDS


def default_backend() -> str:
    """``$VARAUTO_SOLVER`` if set, else the fastest available backend.

    Raises:
        ValueError: ``$VARAUTO_SOLVER`` names an unknown or unavailable backend.
    """
    name = os.environ.get("VARAUTO_SOLVER", "").strip().lower()
    return check_backend(name) if name else available()[0]


def check_backend(name: str) -> str:
    """``name`` if it is an available backend, else a ``ValueError`` that says why."""
    if name not in BACKENDS:
        raise ValueError(f"solver {name!r}: must be one of {', '.join(BACKENDS)}")
    if name != "superlu" and name not in available():  # superlu never imports CHOLMOD
        raise ValueError(
            f"solver {name!r} is not installed (scikit-sparse with Debian's "
            "libsuitesparse-dev; `make install` builds it); available: superlu"
        )
    return name


def unit_rhs(n: int, positions: np.ndarray) -> np.ndarray:
    """``(n, k)`` Fortran-ordered unit vectors: column ``j`` is ``e_{positions[j]}``."""
    rhs = np.zeros((n, len(positions)), order="F")
    rhs[positions, np.arange(len(positions))] = 1.0
    return rhs


class _SuperLU:
    backend = "superlu"
    rows: np.ndarray | None = None

    def __init__(self, a: sp.csc_matrix) -> None:
        from scipy.sparse.linalg import splu

        # MMD_AT_PLUS_A in symmetric mode needs about half the fill of COLAMD on grid
        # Laplacians; diagonal pivots are safe because A is diagonally dominant.
        options = {"SymmetricMode": True}
        self._lu = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=options)
        self.size = a.shape[0]

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._lu.solve(np.asfortranarray(rhs, dtype=np.float64))

    def columns(self, unknowns: np.ndarray) -> Iterator[Block]:
        size = SOLVE_CHUNK[self.backend]
        for start in range(0, len(unknowns), size):
            yield start, self.solve(unit_rhs(self.size, unknowns[start : start + size]))


class _Cholmod:
    backend = "cholmod"

    def __init__(self, a: sp.csc_matrix, last: np.ndarray) -> None:
        from sksparse.cholmod import analyze, cholesky

        self.size = a.shape[0]
        self.rows: np.ndarray | None = None
        self._last = {int(u): k for k, u in enumerate(last)}
        if not len(last):
            self._factor = cholesky(a, mode="supernodal")
            return
        # CHOLMOD's own fill-reducing ordering (AMD, postordered), the goals moved last;
        # "natural" keeps exactly this order (its P is the identity).
        order = analyze(a, mode="supernodal").P()
        self.rows = np.concatenate([order[~np.isin(order, last)], last])
        self._position = np.empty_like(self.rows)
        self._position[self.rows] = np.arange(self.size)
        self._factor = cholesky(
            a[self.rows][:, self.rows], mode="supernodal", ordering_method="natural"
        )
        if not np.array_equal(self._factor.P(), np.arange(self.size)):  # reordered anyway:
            self._last = {}  # solve_A stays right, the goals are no longer last

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if self.rows is None:
            return self._solve_a(rhs)
        x = np.empty_like(rhs, dtype=np.float64)
        x[self.rows] = self._solve_a(rhs[self.rows])
        return x

    def _solve_a(self, rhs: np.ndarray) -> np.ndarray:
        return self._factor.solve_A(np.asfortranarray(rhs, dtype=np.float64))

    def columns(self, unknowns: np.ndarray) -> Iterator[Block]:
        unknowns = np.asarray(unknowns, dtype=np.int64)
        if self.rows is not None and all(int(u) in self._last for u in unknowns):
            return self._backward(np.array([self._last[int(u)] for u in unknowns], dtype=int))
        return self._full(unknowns)

    def _full(self, unknowns: np.ndarray) -> Iterator[Block]:
        """Forward and backward solves of unit right-hand sides, in the factor's order."""
        positions = unknowns if self.rows is None else self._position[unknowns]
        size = SOLVE_CHUNK[self.backend]
        for start in range(0, len(positions), size):
            yield start, self._solve_a(unit_rhs(self.size, positions[start : start + size]))

    def _backward(self, goals: np.ndarray) -> Iterator[Block]:
        """``W M`` from the first requested goal's position on (the module docstring)."""
        from scipy.linalg.blas import dtrmm

        n, first = self.size, int(goals.min())
        positions = np.arange(n - len(self._last) + first, n)
        size = max(SOLVE_CHUNK[self.backend], BLOCK_BYTES // (8 * n))
        parts = [self._factor.solve_Lt(unit_rhs(n, positions[s : s + size]), False)
                 for s in range(0, len(positions), size)]
        w = parts[0] if len(parts) == 1 else np.asfortranarray(np.hstack(parts))
        del parts
        m = np.array(w[positions, :].T, order="F")  # L_QQ^{-1}: lower triangular
        x = dtrmm(1.0, m, w, side=1, lower=1, overwrite_b=1)
        picked = goals - first
        contiguous = np.array_equal(picked, np.arange(len(picked)))
        yield 0, x[:, : len(picked)] if contiguous else x[:, picked]


def factorise(
    a: sp.csc_matrix, backend: str | None = None, last: np.ndarray | None = None
) -> Factor:
    """Factorise the symmetric positive definite ``a`` with ``backend`` (default: see above).

    ``last``: distinct unknowns whose columns of ``A^{-1}`` will be asked for (the goals);
    CHOLMOD orders them last so each costs one backward solve. SuperLU ignores it.
    """
    name = default_backend() if backend is None else check_backend(backend)
    if name == "superlu":
        return _SuperLU(a)
    return _Cholmod(a, np.zeros(0, dtype=np.int64) if last is None else np.asarray(last))
