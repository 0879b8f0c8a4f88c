"""Benchmark of the harmonic controllers: speed, scale, memory, correctness, cache.

``varauto bench harmonic`` runs :func:`run`; ``--quick`` shrinks every size so a test can
check the report's fields in seconds. Sections (docs/benchmarks.md, "Harmonic controllers"):

* ``small``: all controllers of each built-in 50 x 50 map from one factorisation, against
  one factorisation per goal (the goal as a Dirichlet cell), as a ratio;
* ``large``: the ``building`` map (1000 x 1000) with 50 random connected via points; every
  connected free cell is checked to reach the goal by discrete steepest ascent (and a
  sample by continuous descent); the paper's convention on the same goals, for contrast;
* ``building``: the same 50 fields with the default backend and with SuperLU, in the same
  run, in alternating order, each backend's best of ``building_rounds`` (target: the
  default >= 1.8x SuperLU);
* ``serpentine``: a 600 x 600 map of one winding corridor (about 840 m at 5 cm) whose field
  falls far below float64's range: the share of cells that descend to the goal, and the
  controllers between its two ends planned end to end (``controller_paths``);
* ``huge``: the building scaled up 2x (2000 x 2000) with 20 via points, in a subprocess so
  its peak resident memory (``ru_maxrss``) is its own;
* ``cache``: cold (solve and write) and warm (read) starts of ``controller_fields``.
"""

from __future__ import annotations

import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage

from varauto.benchmarks import machine_info
from varauto.benchmarks.maps import scaled_map, serpentine
from varauto.control.domains import controller_paths
from varauto.control.factor import default_backend, factorise
from varauto.control.harmonic import (
    HarmonicSolver,
    controller_fields,
    free_index,
    laplacian,
    paper_convention_field,
    stored_log,
)
from varauto.control.paths import descend, discrete_ascent_reaches
from varauto.maps import GridMap, load_map
from varauto.maps.coarsen import at_file_resolution

TARGET_BUILDING_SPEEDUP = 1.8
"""The default backend against SuperLU on ``building`` + 50 via points (issue 8)."""

Progress = Callable[[str], None]


@dataclass(frozen=True)
class HarmonicBench:
    """Sizes of the harmonic benchmark (the defaults are the full run)."""

    small_maps: tuple[str, ...] = ("office", "loop", "mavhome-lab")
    """Built-in 50 x 50 maps timed with all their controllers."""
    small_goals: int = 50
    """Controllers per small map in the one-vs-per-goal comparison (random free cells)."""
    repeats: int = 5
    """Repetitions of the small timings (the median is reported)."""
    large_map: str = "building"
    """The large map (built-in name or file)."""
    large_vias: int = 50
    """Random connected via points on the large map."""
    building_rounds: int = 2
    """Rounds of the default backend against SuperLU on the large map, in alternating order
    (each backend's best round is reported)."""
    check_goals: int = 3
    """Goals whose descent is verified from every connected cell."""
    descent_samples: int = 200
    """Continuous descents per checked goal (random connected starts)."""
    huge_scale: int = 2
    """The large map is scaled up by this factor for the memory run (0 skips it)."""
    huge_vias: int = 20
    """Via points of the huge map."""
    serpentine_size: int = 600
    """Side of the serpentine map in cells (0 skips it)."""
    serpentine_width: int = 20
    """Lane pitch of the serpentine in cells (corridor plus one wall cell)."""
    seed: int = 0
    """Seed of every random choice."""

    @classmethod
    def quick(cls) -> HarmonicBench:
        """Small sizes for tests: seconds, not minutes."""
        return cls(
            small_maps=("office",),
            small_goals=10,
            repeats=1,
            large_map="office",
            large_vias=5,
            building_rounds=1,
            check_goals=1,
            descent_samples=10,
            huge_scale=2,
            huge_vias=3,
            serpentine_size=120,
            serpentine_width=6,
        )

    def steps(self) -> int:
        """Progress steps of :func:`run`."""
        caches = len({*self.small_maps[:1], self.large_map})
        extra = (self.huge_scale > 0) + (self.serpentine_size > 0) + 1  # + the rounds
        return len(self.small_maps) + 1 + self.check_goals + extra + caches


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    value = fn()
    return time.perf_counter() - start, value


def _median_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """The median time of ``repeats`` runs, and the last run's value."""
    times, value = [], None
    for _ in range(max(1, repeats)):
        elapsed, value = _timed(fn)
        times.append(elapsed)
    return statistics.median(times), value


def _connected(blocked: np.ndarray) -> np.ndarray:
    """The largest connected free component."""
    labels, count = ndimage.label(~blocked)
    if count == 0:
        return np.zeros_like(blocked)
    return labels == int(np.argmax(np.bincount(labels.ravel())[1:])) + 1


def _fields(blocked: np.ndarray, goals: list[tuple[int, int]]) -> np.ndarray:
    """The fields of ``goals`` as ``controller_fields`` solves them (goals known first)."""
    return HarmonicSolver(blocked, goals=goals).fields(goals)


def random_goals(blocked: np.ndarray, n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """``n`` distinct free cells of the largest connected free component."""
    cells = np.argwhere(_connected(blocked))
    picks = rng.choice(len(cells), size=min(n, len(cells)), replace=False)
    return [(int(r), int(c)) for r, c in cells[picks]]


def per_goal_field(blocked: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """Our field solved the classic way: one factorisation per goal, the goal as Dirichlet 1."""
    interior = blocked.copy()
    interior[goal] = True
    index = free_index(interior)
    rhs = np.zeros(blocked.shape)
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        r, c = goal[0] + dr, goal[1] + dc
        if 0 <= r < blocked.shape[0] and 0 <= c < blocked.shape[1]:
            rhs[r, c] = 1.0
    field = np.zeros(blocked.shape)
    field[index >= 0] = factorise(laplacian(interior)).solve(rhs[index >= 0])
    field[goal] = 1.0
    return field


def bench_small(name: str, bench: HarmonicBench, rng: np.random.Generator) -> dict[str, Any]:
    """All controllers of one small map: one factorisation against one per goal."""
    grid = load_map(name)
    blocked = grid.blocked
    vias = [vp.cell for vp in grid.via_points.values()]
    extra = [g for g in random_goals(blocked, bench.small_goals, rng) if g not in vias]
    goals = (vias + extra)[: max(bench.small_goals, len(vias))]
    t_vias, _ = _median_time(lambda: _fields(blocked, vias), bench.repeats)
    t_one, one = _median_time(lambda: _fields(blocked, goals), bench.repeats)
    t_each, each = _timed(lambda: [per_goal_field(blocked, g) for g in goals])
    rel = np.abs(one - np.array(each)) / np.maximum(np.array(each), 1e-300)
    return {
        "map": name,
        "shape": list(grid.shape),
        "via_points": len(vias),
        "goals": len(goals),
        "via_fields_s": t_vias,
        "one_factorisation_s": t_one,
        "per_goal_s": t_each,
        "speedup": t_each / t_one,
        "max_rel_diff": float(rel[np.array(each) > 0].max()),
    }


def bench_large(bench: HarmonicBench, rng: np.random.Generator, progress: Progress) -> dict:
    """The large map: time for all fields, descent from every cell, the paper's convention."""
    grid = at_file_resolution(load_map(bench.large_map))  # the solver at the file's 1 M cells
    blocked = grid.blocked
    goals = random_goals(blocked, bench.large_vias, rng)
    progress(f"large map: {len(goals)} fields, default backend against SuperLU")
    rounds, fields = backend_rounds(blocked, goals, bench.building_rounds)
    best = {b: min((r for r in rounds if r["backend"] == b), key=lambda r: r["total_s"])
            for b in {r["backend"] for r in rounds}}
    default = best[rounds[0]["backend"]]
    checks = []
    for k in range(min(bench.check_goals, len(goals))):
        progress(f"large map: checking descent to goal {k + 1}")
        checks.append(_check_goal(grid, fields[k], goals[k], bench, rng))
    return {
        "map": bench.large_map,
        "shape": list(grid.shape),
        "unknowns": int((~blocked).sum()),
        "via_points": len(goals),
        "backend": default["backend"],
        "factorise_s": default["factorise_s"],
        "solve_s": default["solve_s"],
        "total_s": default["total_s"],
        "superlu_s": best["superlu"]["total_s"],
        "superlu_factorise_s": best["superlu"]["factorise_s"],
        "superlu_solve_s": best["superlu"]["solve_s"],
        "per_extra_via_s": default["solve_s"] / max(1, len(goals)),
        "rounds": rounds,
        "checks": checks,
    }


def backend_rounds(
    blocked: np.ndarray, goals: list[tuple[int, int]], rounds: int
) -> tuple[list[dict[str, Any]], np.ndarray]:
    """``HarmonicSolver(blocked, backend, goals).fields(goals)`` timed for the default and
    SuperLU backends, ``rounds`` times in alternating order; also the default's fields.

    The fields' memory is written once before the first round, so that neither backend
    pays for the first touch of fresh pages (about 1 s for 400 MB on this virtual machine).
    """
    names = tuple(dict.fromkeys((default_backend(), "superlu")))  # one, without CHOLMOD
    np.ones((len(goals), *blocked.shape)).sum()
    timings: list[dict[str, Any]] = []
    fields: np.ndarray | None = None
    for r in range(max(1, rounds)):
        for name in names if r % 2 == 0 else names[::-1]:
            t_factor, solver = _timed(partial(HarmonicSolver, blocked, name, goals))
            t_solve, out = _timed(partial(solver.fields, goals))
            fields = out if fields is None and name == names[0] else fields
            del solver, out
            timings.append({"backend": name, "factorise_s": t_factor, "solve_s": t_solve,
                            "total_s": t_factor + t_solve})
    if fields is None:  # round 0 runs names[0] first
        raise RuntimeError("backend_rounds: the default backend did not run")
    return timings, fields


def building_summary(large: dict[str, Any]) -> dict[str, Any]:
    """The ``building`` block: default backend against SuperLU, measured in the same run
    (each backend's best of ``rounds``)."""
    speedup = large["superlu_s"] / large["total_s"]
    return {
        "backend": large["backend"],
        "seconds": large["total_s"],
        "superlu_seconds": large["superlu_s"],
        "speedup": speedup,
        "target_speedup": TARGET_BUILDING_SPEEDUP,
        "met": speedup >= TARGET_BUILDING_SPEEDUP,
        "rounds": sum(r["backend"] == "superlu" for r in large["rounds"]),
    }


def bench_serpentine(bench: HarmonicBench) -> dict[str, Any]:
    """One winding corridor: the field below float64's range, descent, the planned path."""
    grid = serpentine(bench.serpentine_size, bench.serpentine_width)
    blocked, goal = grid.blocked, grid.via_points["goal"].cell
    t_fields, fields = _timed(lambda: controller_fields(grid, cache=False))
    field = fields["goal"]
    free = ~blocked
    log_phi = stored_log(field)
    reach = discrete_ascent_reaches(field, blocked, goal)
    t_plan, paths = _timed(lambda: controller_paths(grid, fields))
    path = paths.get(("start", "goal"))
    return {
        "shape": list(grid.shape),
        "free_cells": int(free.sum()),
        "backend": default_backend(),
        "fields_s": t_fields,
        "min_log10_value": float(log_phi[free].min() / np.log(10)),
        "below_float64_fraction": float((log_phi[free] < np.log(5e-324)).mean()),
        "discrete_reach_fraction": float(reach[free].mean()),
        "plan_s": t_plan,
        "planned": path is not None and path.reached,
        "path_m": float(path.length_m) if path is not None else None,
        "resolution_m": grid.resolution,
    }


def _check_goal(grid: GridMap, field: np.ndarray, goal, bench: HarmonicBench, rng) -> dict:
    blocked = grid.blocked
    labels, _ = ndimage.label(~blocked)
    connected = labels == labels[goal]
    reach = discrete_ascent_reaches(field, blocked, goal)
    starts = np.argwhere(connected)
    starts = starts[rng.choice(len(starts), min(bench.descent_samples, len(starts)), False)]
    t_desc, paths = _timed(
        lambda: [descend(grid, field, grid.cell_to_world(*s), goal) for s in starts]
    )
    t_paper, phi = _timed(lambda: paper_convention_field(blocked, goal))
    paper_reach = discrete_ascent_reaches(-phi, blocked, goal)
    return {
        "goal": list(goal),
        "connected_cells": int(connected.sum()),
        "min_value": float(field[connected].min()),
        "discrete_reach_fraction": float(reach[connected].mean()),
        "descent_samples": len(paths),
        "descent_reach_fraction": float(np.mean([p.reached for p in paths])),
        "descent_mean_s": t_desc / max(1, len(paths)),
        "paper_solve_s": t_paper,
        "paper_stuck_fraction": float(1.0 - paper_reach[connected].mean()),
        "paper_plateau_fraction": float((phi[connected] == 1.0).mean()),
    }


def huge_child(source: str, scale: int, n_vias: int, seed: int) -> None:
    """Run in a subprocess: factorise the scaled map, solve, print JSON with ``ru_maxrss``."""
    grid = scaled_map(at_file_resolution(load_map(source)), scale)
    blocked = grid.blocked
    goals = random_goals(blocked, n_vias, np.random.default_rng(seed))
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t_factor, solver = _timed(lambda: HarmonicSolver(blocked, goals=goals))
    t_solve, fields = _timed(lambda: solver.fields(goals))
    labels, _ = ndimage.label(~blocked)
    connected = labels == labels[goals[0]]
    reach = discrete_ascent_reaches(fields[0], blocked, goals[0])
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(
        json.dumps(
            {
                "shape": list(grid.shape),
                "unknowns": int((~blocked).sum()),
                "via_points": len(goals),
                "backend": solver.backend,
                "factorise_s": t_factor,
                "solve_s": t_solve,
                "total_s": t_factor + t_solve,
                "discrete_reach_fraction": float(reach[connected].mean()),
                "min_value": float(fields[0][connected].min()),
                "peak_rss_gib": rss / 2**20,
                "rss_before_solver_gib": rss_before / 2**20,
            }
        )
    )


def bench_huge(bench: HarmonicBench) -> dict[str, Any]:
    """:func:`huge_child` in a fresh interpreter, so the peak memory is the solver's own."""
    code = (
        "from varauto.benchmarks.harmonic import huge_child; "
        f"huge_child({bench.large_map!r}, {bench.huge_scale}, {bench.huge_vias}, {bench.seed})"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def bench_cache(name: str) -> dict[str, Any]:
    """Cold (solve and write) against warm (read) start of ``controller_fields``."""
    with tempfile.TemporaryDirectory(prefix="varauto-bench-") as tmp:
        grid = at_file_resolution(load_map(name))
        t_cold, _ = _timed(lambda: controller_fields(grid, cache_dir=Path(tmp)))
        t_warm, _ = _timed(lambda: controller_fields(grid, cache_dir=Path(tmp)))
        size = sum(p.stat().st_size for p in Path(tmp).glob("fields-*.npy"))
    return {
        "map": name,
        "via_points": len(grid.via_points),
        "cold_s": t_cold,
        "warm_s": t_warm,
        "file_mib": size / 2**20,
    }


def run(bench: HarmonicBench | None = None, progress: Progress | None = None) -> dict[str, Any]:
    """Run the benchmark and return its JSON-able report."""
    bench = bench or HarmonicBench()
    say = progress or (lambda label: None)
    rng = np.random.default_rng(bench.seed)
    report: dict[str, Any] = {
        "benchmark": "harmonic",
        "machine": machine_info(),
        "settings": asdict(bench),
        "small": [],
    }
    start = time.perf_counter()
    for name in bench.small_maps:
        say(f"small map {name}")
        report["small"].append(bench_small(name, bench, rng))
    say(f"large map {bench.large_map}: {bench.large_vias} fields")
    report["large"] = bench_large(bench, rng, say)
    report["building"] = building_summary(report["large"])
    if bench.serpentine_size > 0:
        say(f"serpentine {bench.serpentine_size} x {bench.serpentine_size}: far field, plan")
        report["serpentine"] = bench_serpentine(bench)
    if bench.huge_scale > 0:
        say(f"{bench.large_map} x{bench.huge_scale}: factorisation and peak memory")
        report["huge"] = bench_huge(bench)
    report["cache"] = []
    for name in dict.fromkeys((*bench.small_maps[:1], bench.large_map)):
        say(f"cache: cold and warm start of {name}")
        report["cache"].append(bench_cache(name))
    report["total_s"] = time.perf_counter() - start
    return report
