"""Benchmark of the backends: training runs per second in this process, on the process pool
with 1 and 2 workers, and on a local Ray cluster, all in one run on the same cells.

``varauto bench backends`` runs :func:`run`. The cells are a small sweep (``office``, the
10% oracle, ``runs`` seeds of ``episodes`` episodes); every backend runs the same cells and
the report checks that they returned the same results (docs/sweeps.md).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from varauto.benchmarks import machine_info
from varauto.experiments.backends import BackendSettings, open_backend
from varauto.experiments.sweep import Cell, run_cell, seeds_of

Progress = Callable[[str], None]
CASES: tuple[tuple[str, BackendSettings], ...] = (
    ("serial", BackendSettings(kind="serial")),
    ("local, 1 worker", BackendSettings(kind="local", workers=1)),
    ("local, 2 workers", BackendSettings(kind="local", workers=2)),
    ("ray, 2 workers", BackendSettings(kind="ray", workers=2)),
)


def run(runs: int = 160, episodes: int = 2000, progress: Progress | None = None) -> dict[str, Any]:
    """Runs per second of each backend on the same ``runs`` cells (Ray only if installed)."""
    from varauto.smdp.world import make_world

    graphs = {"office": make_world("office").task()}
    cells = [Cell("office", "oracle:0.1", (), k, seed, episodes)
             for k, seed in enumerate(seeds_of(0, runs))]
    results: list[dict[str, Any]] = []
    reference = None
    for label, settings in CASES:
        if settings.kind == "ray" and not _has_ray():
            continue
        if progress is not None:
            progress(f"backends: {label}")
        t0 = time.perf_counter()
        with open_backend(settings) as backend:  # Ray's start-up is counted: a user waits for it
            out = backend.map(run_cell, (graphs, {}), cells)
        seconds = time.perf_counter() - t0
        reference = out if reference is None else reference
        results.append({"backend": label, "seconds": seconds, "runs_per_s": runs / seconds,
                        "same_results": out == reference})
    base = results[0]["runs_per_s"]
    for r in results:
        r["speedup_over_serial"] = r["runs_per_s"] / base
    return {"machine": machine_info(), "runs": runs, "episodes": episodes, "results": results}


def _has_ray() -> bool:
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True
