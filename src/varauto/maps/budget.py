"""Maps too big for the machine: estimate the solve's memory from the grid size, and refuse.

The controllers' fields come from one sparse factorisation of the grid Laplacian
(docs/control.md, "Harmonic fields"), whose fill grows like ``N log2 N`` for ``N`` cells,
plus ``k`` float64 fields of ``N`` values for ``k`` via points. The estimate is

    bytes = 64 N log2(N) + 8 (k + 4) N

with ``N = rows x cols`` (every cell counted as free: the worst case, known before any
work). Measured (docs/benchmarks.md, SuperLU with ``MMD_AT_PLUS_A``): an empty
2000 x 2000 grid with 20 via points peaked at 5.6 GiB (6.0 GB); the formula gives 6.4 GB.
The budget is half the machine's physical memory, or ``$VARAUTO_MEMORY_BUDGET_GB``.

An image map is checked before it is decoded, from its header's size
(:func:`image_problem`): a PNG of one colour compresses 13000 x 13000 pixels into 194 KB,
and loading them took 6 GB. Loading costs about :data:`LOAD_BYTES_PER_PIXEL` bytes a pixel.
"""

from __future__ import annotations

import math
import os

from varauto.maps.grid import GridMap

BYTES_PER_FILL = 64.0
"""Bytes per ``N log2 N`` of the factorisation (fitted to the 2000 x 2000 measurement)."""
LOAD_BYTES_PER_PIXEL = 56.0
"""Peak bytes per pixel of loading an image map (decoding, occupancy, coarsening, checks):
measured on 6000 x 6000 pixels, 34 at the file's grid and 51 merged 3 x 3, rounded up."""
BUDGET_ENV = "VARAUTO_MEMORY_BUDGET_GB"
GO_AHEAD = "--allow-big-map"
"""The option of the commands that solve fields anyway."""


class MapTooBig(ValueError):
    """The map's solve would need more memory than the budget (the message says how much)."""


def solve_bytes(rows: int, cols: int, via_points: int) -> float:
    """The estimate above, in bytes."""
    n = max(2, int(rows) * int(cols))
    return BYTES_PER_FILL * n * math.log2(n) + 8.0 * (via_points + 4) * n


def memory_budget() -> float:
    """Bytes a solve may use: ``$VARAUTO_MEMORY_BUDGET_GB`` or half the physical memory.

    Raises:
        ValueError: naming the variable when it is not a positive number.
    """
    text = os.environ.get(BUDGET_ENV)
    if text:
        try:
            value = float(text)
        except ValueError:
            value = -1.0
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{BUDGET_ENV}={text!r}: must be a positive number of GB")
        return value * 1e9
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2.0
    except (ValueError, OSError, AttributeError):
        return 8e9


def budget_problem(grid: GridMap) -> str | None:
    """A sentence saying that and why the map is too big to solve here, or ``None``."""
    rows, cols = grid.shape
    need, budget = solve_bytes(rows, cols, len(grid.via_points)), memory_budget()
    if need <= budget:
        return None
    return (
        f"{grid.source}: the map is too big to solve here: {rows} x {cols} cells with "
        f"{len(grid.via_points)} via points need about {need / 1e9:.3g} GB "
        f"(64 N log2 N + 8 (k + 4) N bytes), over the budget of {budget / 1e9:.3g} GB; "
        f"use {GO_AHEAD} (or set {BUDGET_ENV}) to go ahead, or coarsen the map"
    )


def image_problem(rows: int, cols: int, solve: tuple[int, int] | None = None,
                  via_points: int = 0) -> str | None:
    """Why an image of ``rows x cols`` pixels is too big to load here, or ``None``; known
    from its header, before any pixel is decoded.

    Args:
        rows, cols: The image's size in pixels.
        solve: The cells of the grid the map is solved on (the image's pixels merged as
            the loader merges them, docs/maps.md), or ``None`` for a keepout mask, which
            is not solved.
        via_points: The via points the map gives.

    The larger of the two estimates decides: loading (:data:`LOAD_BYTES_PER_PIXEL` a pixel)
    and solving (:func:`solve_bytes` of ``solve``).
    """
    load, budget = LOAD_BYTES_PER_PIXEL * int(rows) * int(cols), memory_budget()
    need = 0.0 if solve is None else solve_bytes(*solve, via_points)
    if max(load, need) <= budget:
        return None
    if solve is not None and need > load:
        what = (f"solving them as {solve[0]} x {solve[1]} cells with {via_points} via points "
                f"needs about {need / 1e9:.3g} GB (64 N log2 N + 8 (k + 4) N bytes)")
    else:
        what = (f"loading them needs about {load / 1e9:.3g} GB "
                f"({LOAD_BYTES_PER_PIXEL:g} bytes a pixel)")
    return (f"{rows} x {cols} pixels are too big for this machine: {what}, over the budget "
            f"of {budget / 1e9:.3g} GB; use {GO_AHEAD} (or set {BUDGET_ENV}) to go ahead, "
            f"or use a smaller image")


def check_budget(grid: GridMap, *, go_ahead: bool = False) -> None:
    """Refuse, before any work, a map whose solve would exceed the budget.

    Raises:
        MapTooBig: with the estimate and how to go ahead, unless ``go_ahead``.
    """
    problem = None if go_ahead else budget_problem(grid)
    if problem is not None:
        raise MapTooBig(problem)
