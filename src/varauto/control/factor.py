"""Sparse factorisations of the grid Laplacian: CHOLMOD when present, SuperLU otherwise.

The harmonic fields (:mod:`varauto.control.harmonic`) need one direct factorisation of the
negative grid Laplacian ``A``, a symmetric positive definite M-matrix. Two backends:

* ``"cholmod"``: the supernodal Cholesky ``A = L L^T`` of SuiteSparse's CHOLMOD, through
  scikit-sparse (optional; ``make install`` builds it against Debian's
  ``libsuitesparse-dev``). About 2x faster than SuperLU on ``building`` and the only one
  that factorises 4000 x 4000 grids (docs/benchmarks.md). Its supernodal module is GPL:
  see the README's licence section.
* ``"superlu"``: SciPy's SuperLU with a symmetric minimum-degree ordering and diagonal
  pivots, always available.

Both keep the property the far field relies on: the factors of an M-matrix have
non-positive off-diagonals, so the triangular solves of a non-negative right-hand side
add only non-negative terms and tiny values keep full relative precision
(docs/control.md, "Harmonic fields").

The backend is chosen by ``$VARAUTO_SOLVER`` (``cholmod`` or ``superlu``) or, unset, the
first available of :data:`BACKENDS`.
"""

from __future__ import annotations

import os
from functools import cache
from typing import Protocol

import numpy as np
import scipy.sparse as sp

BACKENDS = ("cholmod", "superlu")
"""Every backend, fastest first."""

SOLVE_CHUNK = {"cholmod": 16, "superlu": 2}
"""Right-hand sides per solve call: SuperLU's solve slows per column beyond 2-4, CHOLMOD's
does not (measured, docs/benchmarks.md)."""


class Factor(Protocol):
    """A factorisation of ``A``: ``solve(b)`` returns ``A^{-1} b`` for ``(n,)`` or ``(n, k)``."""

    backend: str

    def solve(self, rhs: np.ndarray) -> np.ndarray: ...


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


class _SuperLU:
    backend = "superlu"

    def __init__(self, a: sp.csc_matrix) -> None:
        from scipy.sparse.linalg import splu

        # MMD_AT_PLUS_A in symmetric mode needs about half the fill of COLAMD on grid
        # Laplacians; diagonal pivots are safe because A is diagonally dominant.
        options = {"SymmetricMode": True}
        self._lu = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=options)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._lu.solve(np.asfortranarray(rhs, dtype=np.float64))


class _Cholmod:
    backend = "cholmod"

    def __init__(self, a: sp.csc_matrix) -> None:
        from sksparse.cholmod import cholesky

        self._factor = cholesky(a, mode="supernodal")

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return self._factor.solve_A(np.asfortranarray(rhs, dtype=np.float64))


def factorise(a: sp.csc_matrix, backend: str | None = None) -> Factor:
    """Factorise the symmetric positive definite ``a`` with ``backend`` (default: see above)."""
    name = default_backend() if backend is None else check_backend(backend)
    return _Cholmod(a) if name == "cholmod" else _SuperLU(a)
