"""``varauto plan``: the motion of one controller between two via points.

Exit codes: 0 when the robot reaches ``--to``; 1 when no controller to ``--to`` is
applicable from ``--from`` (the reason on stderr); 2 for bad input (unknown map, via point
or option), one line per problem and never a traceback.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path as FilePath
from typing import Annotated, Any

import typer

from varauto.control.domains import DomainSettings, controller_paths
from varauto.control.follow import Trajectory, follow_path
from varauto.control.harmonic import controller_fields
from varauto.control.paths import Path, descend
from varauto.control.patterns import Pattern, pattern_path, straight_path
from varauto.control.robots import for_robot, robot_named
from varauto.interfaces.cli.common import BAD_INPUT, fail_on_bad_input, write_json
from varauto.maps import GridMap, load_map

NOT_APPLICABLE = 1
"""Exit code when the controller cannot run (the input itself is fine)."""


class RobotKind(StrEnum):
    """The robots of the paper: the wheeled Pioneer 2 and the walking Astro."""

    WHEELED = "wheeled"
    LEGGED = "legged"


def _bad(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(BAD_INPUT)


def _not_applicable(src: str, dst: str, reason: str) -> typer.Exit:
    typer.echo(f"no controller to {dst} is applicable from {src}: {reason}", err=True)
    return typer.Exit(NOT_APPLICABLE)


def _check_out(option: str, out: FilePath) -> None:
    """An output file whose folder exists and which is not a folder itself."""
    if not out.parent.is_dir():
        raise _bad(f"{out}: folder {out.parent} does not exist")
    if out.is_dir():
        raise _bad(f"{out}: {option}: is a folder; give a file name in it")


def _check_vias(grid: GridMap, src: str, dst: str) -> None:
    names = ", ".join(grid.via_points)
    for option, name in (("--from", src), ("--to", dst)):
        if name not in grid.via_points:
            raise _bad(
                f"{grid.source}: {option}: no via point named {name!r} (via points: {names})"
            )
    if src == dst:
        raise _bad(f"--from and --to are the same via point {src!r}")


def _why_not(grid: GridMap, fields: dict, src: str, dst: str, settings: DomainSettings) -> str:
    """Why the harmonic controller to ``dst`` is not applicable from ``src``."""
    for name in (src, dst):
        if grid.blocked[grid.via_points[name].cell]:
            return (
                f"{name} is too close to an obstacle or in an active zone for a robot of "
                f"radius {grid.robot_radius} m"
            )
    full = descend(grid, fields[dst], grid.via_xy(src), grid.via_points[dst].cell)
    if not full.reached:
        return f"{dst} cannot be reached (no safe path for a robot of radius {grid.robot_radius} m)"
    if full.length_m > settings.max_path_m:
        return f"path {full.length_m:.1f} m > max {settings.max_path_m:.1f} m"
    return "no line of sight"


def _pattern_failure(grid: GridMap, pattern: Pattern, src: str, dst: str) -> str:
    if pattern is Pattern.STRAIGHT:
        return "straight line blocked"
    if straight_path(grid, grid.via_xy(src), grid.via_xy(dst)) is not None:
        return "straight line free (two-segment is the way round a corner; use straight)"
    return "no collision-free two-segment path around a corner"


def result_json(grid: GridMap, path: Path, traj: Trajectory, **meta: Any) -> dict[str, Any]:
    """What ``--json`` writes: ``meta`` (from, to, robot, pattern), the outcome, the path."""
    return {
        "map": grid.source,
        **meta,
        "reached": bool(path.reached and traj.reached),
        "length_m": round(path.length_m, 6),
        "duration_s": round(traj.duration_s, 6),
        "min_clearance_m": round(min(path.min_clearance_m, traj.min_clearance_m), 6),
        "path": [[round(float(x), 6), round(float(y), 6)] for x, y in path.points],
    }


def plan(
    map_source: Annotated[str, typer.Argument(metavar="MAP", help="A map file or built-in name.")],
    src: Annotated[str, typer.Option("--from", help="Via point the robot starts at.")],
    dst: Annotated[str, typer.Option("--to", help="Via point of the controller to run.")],
    robot: Annotated[RobotKind, typer.Option(help="Which robot moves.")] = RobotKind.WHEELED,
    pattern: Annotated[Pattern, typer.Option(help="Movement pattern.")] = Pattern.HARMONIC,
    json_out: Annotated[
        FilePath | None, typer.Option("--json", help="Write the result here.")
    ] = None,
    png: Annotated[FilePath | None, typer.Option(help="Draw the field and path here.")] = None,
    max_path: Annotated[
        float, typer.Option("--max-path", min=0.01, help="Longest applicable controller path, m.")
    ] = DomainSettings().max_path_m,
) -> None:
    """Plan and simulate the controller from one via point to another."""
    with fail_on_bad_input():
        body = robot_named(robot.value)
        grid = for_robot(load_map(map_source), body)
        _check_vias(grid, src, dst)
    for option, out in (("--json", json_out), ("--png", png)):
        if out is not None:
            _check_out(option, out)
    settings = DomainSettings(max_path_m=max_path)
    fields = controller_fields(grid)
    paths = controller_paths(grid, fields, settings)
    if (src, dst) not in paths:
        raise _not_applicable(src, dst, _why_not(grid, fields, src, dst, settings))
    path = paths[(src, dst)] if pattern is Pattern.HARMONIC else None
    path = path or pattern_path(grid, fields, pattern, src, dst)
    if path is None:
        raise _not_applicable(src, dst, _pattern_failure(grid, pattern, src, dst))
    traj = follow_path(body, grid, path)
    meta = {"from": src, "to": dst, "robot": robot.value, "pattern": pattern.value}
    result = result_json(grid, path, traj, **meta)
    if json_out is not None:
        write_json(json_out, result)
    if png is not None:
        _draw(grid, fields[dst], path, traj, src, dst, png)
    typer.echo(
        f"{src} -> {dst} ({robot.value}, {pattern.value}): {path.length_m:.2f} m in "
        f"{traj.duration_s:.1f} s, clearance {result['min_clearance_m']:.2f} m"
        + ("" if result["reached"] else ", NOT reached")
    )
    if not result["reached"]:
        raise typer.Exit(NOT_APPLICABLE)


def _draw(grid, field, path: Path, traj: Trajectory, src: str, dst: str, out: FilePath) -> None:
    from varauto.rendering.png import render_png
    from varauto.rendering.scene import map_scene

    scene = map_scene(
        grid,
        field=field,
        paths=[
            {"points": path.points, "style": "planned"},
            {"points": traj.poses[:, :2], "style": "executed"},
        ],
        highlight=[src, dst],
        title=f"{grid.name}: {src} -> {dst}",
    )
    render_png(scene, out)
