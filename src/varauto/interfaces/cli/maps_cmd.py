"""``varauto maps``: list, check and render maps.

Bad input never shows a traceback: a map problem prints one line per problem to stderr,
in the style of every command (``error: FILE: FIELD: reason``,
:mod:`varauto.interfaces.cli.errors`), and exits with code 2.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer

from varauto.interfaces.cli.common import BAD_INPUT, output_problem
from varauto.maps import GridMap, MapError, builtin_names, check_map, load_map, summarize
from varauto.maps.budget import budget_problem
from varauto.maps.builtin import describe

app = typer.Typer(help="List, check and render maps.", no_args_is_help=True)

MAP_HELP = "A map file, or the name of a built-in map."


def _fail(lines: list[str]) -> typer.Exit:
    """Print each line as ``error: LINE`` on stderr (``LINE`` is ``FILE: FIELD: reason``);
    the exit (code 2) to raise."""
    for line in lines:
        typer.echo(f"error: {line}", err=True)
    return typer.Exit(BAD_INPUT)


def _load(source: str) -> GridMap:
    try:
        return load_map(source)
    except MapError as exc:
        raise _fail([str(p) for p in exc.problems]) from None


@app.command("list")
def list_maps() -> None:
    """List the built-in maps with their size and what they are for."""
    for name in builtin_names():
        grid = load_map(name)
        rows, cols = grid.shape
        w, h = grid.size_m
        typer.echo(f"{name:<12} {rows} x {cols} cells, {w:g} x {h:g} m   {describe(name)}")


@app.command("check")
def check(
    source: Annotated[str, typer.Argument(help=MAP_HELP)],
    radius: Annotated[
        float | None,
        typer.Option(min=0.0, help="Check for this footprint radius, m (default: the map's)."),
    ] = None,
) -> None:
    """Check a map file: print its summary and warnings, or every problem (exit code 2).

    A via point too close to a wall is refused with the clearance its cell keeps and the
    clearance the robot needs; a map too big to solve here is a warning with the estimate.
    """
    grid = _load(source)
    if radius is not None:
        grid = replace(grid, robot_radius=radius)
        try:
            check_map(grid)
        except MapError as exc:
            raise _fail([f"{p} (--radius {radius:g})" for p in exc.problems]) from None
    typer.echo(summarize(grid))
    for warning in check_map(grid):
        typer.echo(f"warning: {warning}")
    too_big = budget_problem(grid)
    if too_big is not None:
        typer.echo(f"warning: {too_big}")


@app.command("render")
def render(
    source: Annotated[str, typer.Argument(help=MAP_HELP)],
    out: Annotated[Path, typer.Option("--out", "-o", help="The PNG file to write.")],
    via: Annotated[
        str | None, typer.Option(help="Overlay this via point's controller field and paths.")
    ] = None,
    dpi: Annotated[int, typer.Option(min=20, max=600, help="Resolution of the PNG.")] = 100,
) -> None:
    """Draw a map (walls, safety margin, zones, via points, start and goal) to a PNG."""
    from varauto.rendering.png import render_png
    from varauto.rendering.scene import map_scene

    grid = _load(source)
    problem = output_problem(out)
    if problem is not None:
        raise _fail([f"{out}: --out: {problem}"])
    extra: dict[str, Any] = {}
    if via is not None:
        extra = _controller_overlay(grid, via)
    scene = map_scene(grid, **extra)
    render_png(scene, out, dpi=dpi)
    typer.echo(f"wrote {out}")


def _controller_overlay(grid: GridMap, via: str) -> dict[str, Any]:
    """The field of ``via``'s harmonic controller and the paths into it from the others."""
    if via not in grid.via_points:
        names = ", ".join(grid.via_points)
        raise _fail([f"{grid.source}: --via: no via point named {via!r} (via points: {names})"])
    from varauto.control.harmonic import controller_fields
    from varauto.control.paths import descend

    field = controller_fields(grid)[via]
    goal = grid.via_points[via].cell
    paths = []
    for name in grid.via_points:
        if name != via:
            path = descend(grid, field, grid.via_xy(name), goal)
            if path.reached:
                paths.append({"points": path.points, "style": "field"})
    return {
        "field": field,
        "paths": paths,
        "highlight": [via],
        "title": f"{grid.name}: controller to {via}",
    }
