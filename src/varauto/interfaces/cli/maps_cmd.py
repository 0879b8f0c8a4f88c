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

from varauto.control.patterns import Pattern
from varauto.interfaces.cli.common import (
    BAD_INPUT,
    RobotKind,
    fail_on_bad_input,
    fail_on_write_error,
    output_problem,
    write_json,
)
from varauto.maps import GridMap, MapError, builtin_names, check_map, load_map, summarize
from varauto.maps.budget import budget_problem
from varauto.maps.builtin import describe
from varauto.maps.coarsen import factor_of
from varauto.maps.topology import rederived, with_topology
from varauto.smdp.world import World, make_world

app = typer.Typer(help="List, check and render maps.", no_args_is_help=True)

MAP_HELP = "A map file, or the name of a built-in map."
ROBOT = typer.Option(help="The robot whose controllers --json / --graph build.")
BIG = typer.Option("--allow-big-map", help="With --json / --graph: solve even a map beyond the "
                   "memory budget.")


def _fail(lines: list[str]) -> typer.Exit:
    """Print each line as ``error: LINE`` on stderr (``LINE`` is ``FILE: FIELD: reason``);
    the exit (code 2) to raise."""
    for line in lines:
        typer.echo(f"error: {line}", err=True)
    return typer.Exit(BAD_INPUT)


def _load(source: str, big: bool = False) -> GridMap:
    try:
        return load_map(source, big=big)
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
    json_out: Annotated[
        Path | None,
        typer.Option("--json", help="Also build the controllers and write the graph here: "
                     "via points, controllers, robot, warnings."),
    ] = None,
    robot: Annotated[RobotKind, ROBOT] = RobotKind.WHEELED,
    big: Annotated[bool, BIG] = False,
) -> None:
    """Check a map file: print its summary and warnings, or every problem (exit code 2).

    A via point too close to a wall is refused with the clearance its cell keeps and the
    clearance the robot needs; a map too big to solve here is a warning with the estimate.
    A map that gives no via points gets them from its free space (rooms, doors, junctions,
    ends), and one that names no task gets the two via points farthest apart.
    """
    grid = _load(source, big)
    if radius is not None:
        grid = rederived(replace(grid, robot_radius=radius))
        try:
            check_map(grid)
        except MapError as exc:
            raise _fail([f"{p} (--radius {radius:g})" for p in exc.problems]) from None
    if json_out is not None and (problem := output_problem(json_out)) is not None:
        raise _fail([f"{json_out}: --json: {problem}"])
    typer.echo(summarize(grid))
    warnings = check_map(grid)
    too_big = budget_problem(grid)
    warnings += [too_big] if too_big is not None else []
    for warning in warnings:
        typer.echo(f"warning: {warning}")
    if json_out is not None:
        with fail_on_bad_input():
            world = make_world(grid, robot.value, radius=radius, big=big)
        write_json(json_out, graph_json(world, robot.value, warnings))
        typer.echo(f"wrote {json_out}")


def graph_json(world: World, robot: str, warnings: list[str]) -> dict[str, Any]:
    """What ``maps check --json`` writes: the via points, the controllers, the robot."""
    grid = world.grid
    return {
        "map": grid.source,
        "via_points": {
            name: {"xy": [round(c, 6) for c in grid.via_xy(name)], "derived": via.derived}
            for name, via in grid.via_points.items()
        },
        "start": grid.start,
        "goal": grid.goal,
        "task_derived": grid.task_derived,
        "controllers": [
            {"from": u, "to": v, "length_m": round(float(m.path.length_m), 6),
             "tau_s": round(float(m.tau), 6)}
            for (u, v), by_pattern in world.supervisor.motions.items()
            for m in [by_pattern[Pattern.HARMONIC]]
        ],
        "robot": {"kind": robot, "radius": float(world.robot.radius)},
        "grid": {"resolution": grid.resolution, "shape": list(grid.shape),
                 "file_resolution": (grid if grid.fine is None else grid.fine).resolution,
                 "merged": factor_of(grid)},
        "warnings": warnings,
    }


@app.command("topology")
def topology(
    source: Annotated[str, typer.Argument(help=MAP_HELP)],
    out: Annotated[Path, typer.Option("--out", "-o", help="The map file (YAML) to write.")],
    radius: Annotated[
        float | None,
        typer.Option(min=0.0, help="Derive for this footprint radius, m (default: the map's)."),
    ] = None,
) -> None:
    """Write the map with its via points derived from the free space, for a person to rename,
    move or delete them (given via points are kept as they are)."""
    from varauto.maps.topology import derive_via_points
    from varauto.maps.writer import write_ros

    grid = _load(source)
    if radius is not None:
        grid = replace(grid, robot_radius=radius)
    problem = output_problem(out, into=False)  # a YAML file with its image beside it
    if problem is not None:
        raise _fail([f"{out}: --out: {problem}"])
    given = {n: v for n, v in grid.via_points.items() if not v.derived}
    derived = {n: v for n, v in derive_via_points(grid).items() if n not in given}
    written = replace(grid, via_points={**given, **derived}, robot_radius=grid.radius)
    if written.start not in written.via_points or written.goal not in written.via_points:
        written = replace(written, start=None, goal=None)
    with fail_on_bad_input(), fail_on_write_error():
        write_ros(with_topology(written), out)
    typer.echo(f"wrote {out} ({len(given)} given and {len(derived)} derived via points)")


@app.command("render")
def render(
    source: Annotated[str, typer.Argument(help=MAP_HELP)],
    out: Annotated[Path, typer.Option("--out", "-o", help="The PNG file to write.")],
    via: Annotated[
        str | None, typer.Option(help="Overlay this via point's controller field and paths.")
    ] = None,
    dpi: Annotated[int, typer.Option(min=20, max=600, help="Resolution of the PNG.")] = 100,
    graph: Annotated[
        bool, typer.Option("--graph", help="Draw every controller's path (the controller graph).")
    ] = False,
    robot: Annotated[RobotKind, ROBOT] = RobotKind.WHEELED,
    big: Annotated[bool, BIG] = False,
) -> None:
    """Draw a map (walls, safety margin, zones, via points, start and goal) to a PNG; a SLAM
    map is cropped to its known area."""
    from varauto.rendering.png import render_png
    from varauto.rendering.scene import map_scene

    grid = _load(source, big)
    problem = output_problem(out)
    if problem is not None:
        raise _fail([f"{out}: --out: {problem}"])
    extra: dict[str, Any] = {}
    if via is not None:
        extra = _controller_overlay(grid, via)
    if graph:
        with fail_on_bad_input():
            world = make_world(grid, robot.value, big=big)
        grid = world.grid
        extra.setdefault("paths", [])
        extra["paths"] += [
            {"points": by_pattern[Pattern.HARMONIC].path.points, "style": "controller"}
            for (u, v), by_pattern in world.supervisor.motions.items()
            if u < v or (v, u) not in world.supervisor.motions
        ]
        extra.setdefault("title", f"{grid.name}: {len(extra['paths'])} controller pairs")
    scene = map_scene(grid, **extra)
    with fail_on_write_error():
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
