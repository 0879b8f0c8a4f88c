"""A real building from cold: time and memory to the first learned route, against one
plain CHOLMOD factorisation of the same grid (issue "real buildings", section 4).

Both run in fresh interpreters so that each peak memory is that process's own
(``ru_maxrss``):

* the reference reads the map, builds the 5-point Laplacian of the free cells of the
  file's own grid (its resolution, before varauto coarsens it; each free cell coupled to
  its four neighbours, Dirichlet zero at every blocked cell) with SciPy
  and factorises it once with scikit-sparse's CHOLMOD (``cholesky``), timing the
  factorisation alone: what any harmonic planner on that grid must pay at least once;
* varauto runs ``python -m varauto train MAP --episodes N`` with an empty field cache: loading
  (deriving the via points of a bare ROS map), the fields, the controllers, their motions,
  and the learning, timed from the interpreter's start to the learned route.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np
from scipy import sparse

from varauto.benchmarks import machine_info
from varauto.maps import load_map


def laplacian(free: np.ndarray) -> sparse.csc_matrix:
    """The 5-point Laplacian of the free cells (Dirichlet zero outside them), SPD."""
    index = np.full(free.shape, -1, dtype=np.int64)
    index[free] = np.arange(int(free.sum()))
    rows, cols = [], []
    for dr, dc in ((0, 1), (1, 0)):
        a = index[: free.shape[0] - dr, : free.shape[1] - dc]
        b = index[dr:, dc:]
        both = (a >= 0) & (b >= 0)
        rows.append(a[both])
        cols.append(b[both])
    r, c = np.concatenate(rows), np.concatenate(cols)
    n = int(free.sum())
    off = sparse.coo_matrix((-np.ones(len(r)), (r, c)), shape=(n, n))
    return (sparse.identity(n, format="csc") * 4.0 + off + off.T).tocsc()


def factorise_child(source: str) -> None:
    """In a fresh interpreter: factorise ``source``'s Laplacian once; print JSON."""
    from sksparse.cholmod import cholesky

    grid = load_map(source)
    free = ~(grid if grid.fine is None else grid.fine).blocked  # the file's own grid
    matrix = laplacian(free)
    t0 = time.perf_counter()
    factor = cholesky(matrix)
    seconds = time.perf_counter() - t0
    print(json.dumps({"unknowns": matrix.shape[0], "factorise_s": seconds,
                      "nnz_factor": int(factor.L().nnz), "peak_rss_mib": _peak_mib()}))


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child(argv: list[str], env: dict[str, str]) -> tuple[str, float, float]:
    """Run ``argv``; its standard output, wall seconds and peak memory in MiB (the child's
    own ``ru_maxrss``, from ``wait4``, so no other child's peak is mixed in)."""
    with tempfile.TemporaryFile(mode="w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=err, text=True, env=env)
        out = proc.stdout.read() if proc.stdout is not None else ""
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
        if proc.returncode != 0:
            err.seek(0)
            raise RuntimeError(f"benchmark child {' '.join(argv[:5])} failed: "
                               f"{err.read().strip()[-2000:]}")
    return out, wall, usage.ru_maxrss / 1024.0


def run(source: str, episodes: int = 300) -> dict[str, Any]:
    """Both children on ``source``; the ratios of time and peak memory."""
    with tempfile.TemporaryDirectory(prefix="varauto-bench-cold-") as cache:
        env = {**os.environ, "VARAUTO_CACHE_DIR": cache}
        code = f"from varauto.benchmarks.building import factorise_child; " \
               f"factorise_child({source!r})"
        out, ref_wall, _ = _child([sys.executable, "-c", code], env)
        ref = {**json.loads(out.strip().splitlines()[-1]), "wall_s": ref_wall}
        argv = [sys.executable, "-m", "varauto", "train", source, "--episodes", str(episodes),
                "--allow-big-map"]
        _, wall, peak = _child(argv, env)
    grid = load_map(source)
    file_grid = grid if grid.fine is None else grid.fine
    return {
        "benchmark": "building",
        "machine": machine_info(),
        "map": source,
        "cells": int(file_grid.occupied.size),
        "resolution_m": file_grid.resolution,
        "grid_cells": int(grid.occupied.size),
        "grid_resolution_m": grid.resolution,
        "via_points": len(grid.via_points),
        "episodes": episodes,
        "reference": ref,
        "varauto": {"wall_s": wall, "peak_rss_mib": peak},
        "time_ratio": wall / ref["factorise_s"],
        "memory_ratio": peak / ref["peak_rss_mib"],
        "targets": {"time_ratio": 1.5, "memory_ratio": 1.25},
    }
