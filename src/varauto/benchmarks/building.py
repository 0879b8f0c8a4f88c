"""A real building from cold: time and memory to the first learned route, against one
plain CHOLMOD factorisation of the same grid (issue "real buildings", section 4).

Both run in fresh interpreters so that each peak memory is that process's own
(``ru_maxrss``):

* the reference reads the map, builds the 5-point Laplacian of its free cells (each free
  cell coupled to its four neighbours, Dirichlet zero at every blocked cell) with SciPy
  and factorises it once with scikit-sparse's CHOLMOD (``cholesky``), timing the
  factorisation alone: what any harmonic planner on that grid must pay at least once;
* varauto runs ``varauto train MAP --episodes N`` with an empty field cache: loading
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

    free = ~load_map(source).blocked
    matrix = laplacian(free)
    t0 = time.perf_counter()
    factor = cholesky(matrix)
    seconds = time.perf_counter() - t0
    print(json.dumps({"unknowns": matrix.shape[0], "factorise_s": seconds,
                      "nnz_factor": int(factor.L().nnz), "peak_rss_mib": _peak_mib()}))


def train_child(source: str, episodes: int) -> None:
    """In a fresh interpreter: ``varauto train`` as a user runs it; print JSON."""
    from varauto.interfaces.cli.app import main

    sys.argv = ["varauto", "train", source, "--episodes", str(episodes), "--allow-big-map"]
    try:
        main()
    except SystemExit as exc:
        if exc.code not in (0, None):
            raise
    print(json.dumps({"peak_rss_mib": _peak_mib()}))


def _peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _child(code: str, env: dict[str, str]) -> tuple[dict[str, Any], float]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=False)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"benchmark child failed: {out.stderr.strip()[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1]), wall


def run(source: str, episodes: int = 300) -> dict[str, Any]:
    """Both children on ``source``; the ratios of time and peak memory."""
    with tempfile.TemporaryDirectory(prefix="varauto-bench-cold-") as cache:
        env = {**os.environ, "VARAUTO_CACHE_DIR": cache}
        ref, ref_wall = _child(
            f"from varauto.benchmarks.building import factorise_child; "
            f"factorise_child({source!r})", env)
        ours, wall = _child(
            f"from varauto.benchmarks.building import train_child; "
            f"train_child({source!r}, {episodes})", env)
    grid = load_map(source)
    return {
        "benchmark": "building",
        "machine": machine_info(),
        "map": source,
        "cells": int(grid.occupied.size),
        "resolution_m": grid.resolution,
        "via_points": len(grid.via_points),
        "episodes": episodes,
        "reference": {**ref, "wall_s": ref_wall},
        "varauto": {**ours, "wall_s": wall},
        "time_ratio": wall / ref["factorise_s"],
        "memory_ratio": ours["peak_rss_mib"] / ref["peak_rss_mib"],
        "targets": {"time_ratio": 1.5, "memory_ratio": 1.25},
    }
