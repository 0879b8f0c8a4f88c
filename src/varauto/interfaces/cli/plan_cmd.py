"""``varauto plan``: the motion of one controller between two via points, or of the
supervisor's whole route of controllers (``--route``).

The footprint is the map's ``robot.radius`` (``--radius`` overrides it; the robot kind's
radius only when the map gives none). Exit codes: 0 when the robot reaches ``--to``; 1
when no controller to ``--to`` is applicable from ``--from`` (the reason on stderr, and for
a pair beyond ``--max-path`` the supervisor's route there); 2 for bad input (unknown map,
via point or option), one line per problem and never a traceback.
"""

from __future__ import annotations

from pathlib import Path as FilePath
from typing import Annotated, Any

import numpy as np
import typer

from varauto.control.domains import (
    DomainSettings,
    applicable,
    controller_paths,
    passes_through,
)
from varauto.control.follow import Trajectory, follow_path
from varauto.control.harmonic import controller_fields
from varauto.control.paths import Path, descend
from varauto.control.patterns import Pattern, pattern_path, straight_path
from varauto.control.robots import Robot, fit_robot, robot_named
from varauto.interfaces.cli.common import (
    BAD_INPUT,
    RobotKind,
    fail_on_bad_input,
    fail_on_write_error,
    output_problem,
    write_json,
)
from varauto.maps import GridMap, load_map
from varauto.maps.budget import check_budget
from varauto.maps.reach import cell_reason, unreachable_reason
from varauto.maps.topology import voronoi_of
from varauto.supervisor.deds import Supervisor

NOT_APPLICABLE = 1
"""Exit code when the controller cannot run (the input itself is fine)."""


def _bad(message: str) -> typer.Exit:
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(BAD_INPUT)


def _not_applicable(src: str, dst: str, reason: str) -> typer.Exit:
    typer.echo(f"no controller to {dst} is applicable from {src}: {reason}", err=True)
    return typer.Exit(NOT_APPLICABLE)


def _check_out(option: str, out: FilePath) -> None:
    """An output file this process can write (see ``common.output_problem``)."""
    problem = output_problem(out)
    if problem is not None:
        raise _bad(f"{out}: {option}: {problem}")


def _check_vias(grid: GridMap, src: str, dst: str) -> None:
    names = ", ".join(grid.via_points)
    for option, name in (("--from", src), ("--to", dst)):
        if name not in grid.via_points:
            raise _bad(
                f"{grid.source}: {option}: no via point named {name!r} (via points: {names})"
            )
    if src == dst:
        raise _bad(f"--from and --to are the same via point {src!r}")


def _why_not(
    grid: GridMap, body: Robot, fields: dict, src: str, dst: str, settings: DomainSettings
) -> str:
    """Why the harmonic controller to ``dst`` is not applicable from ``src``."""
    for name in (src, dst):
        reason = cell_reason(grid, grid.via_points[name].cell, name)
        if reason is not None:
            return reason
    full = descend(grid, fields[dst], grid.via_xy(src), grid.via_points[dst].cell)
    if not full.reached:
        cut = unreachable_reason(grid, grid.via_points[src].cell, grid.via_points[dst].cell)
        return f"{dst} cannot be reached: {cut or 'no safe path'}"
    if (src, dst) not in voronoi_of(grid).neighbours():
        return (f"{src} and {dst} are not neighbours: other via points' regions of the free "
                f"space lie between them{_route_hint(grid, body, settings, src, dst)}")
    through = passes_through(full, grid, src, dst)
    if through is not None:
        return (f"its path passes through {through}"
                f"{_route_hint(grid, body, settings, src, dst)}")
    if settings.max_path_m is not None and full.length_m > settings.max_path_m:
        way = _route_hint(grid, body, settings, src, dst)
        return f"path {full.length_m:.1f} m > max {settings.max_path_m:.1f} m{way}"
    return "no line of sight"


def _route_hint(grid: GridMap, body: Robot, settings: DomainSettings, src: str, dst: str) -> str:
    verdict = Supervisor(grid, body, settings).check_subgoal(src, dst)
    if verdict.accepted:
        return f"; the supervisor's route: {' -> '.join(verdict.route)} (run it with --route)"
    return f"; {verdict.detail}"


def query_path(
    grid: GridMap, fields: dict, src: str, dst: str, settings: DomainSettings
) -> Path | None:
    """The controller path ``src -> dst`` of ``controller_paths``, computing only what it needs.

    Rule 1 (docs/control.md, "Domains") is one descent; only when it fails are all pairs
    computed, since rule 2 (the connecting tree) depends on the whole graph.
    """
    cell = grid.via_points[dst].cell
    free = not grid.blocked[grid.via_points[src].cell] and not grid.blocked[cell]
    if free and (src, dst) in voronoi_of(grid).neighbours():
        path = descend(grid, fields[dst], grid.via_xy(src), cell, max_length_m=settings.max_path_m)
        if applicable(path, grid, src, dst, settings):
            return path
    return controller_paths(grid, fields, settings).get((src, dst))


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
        float | None,
        typer.Option("--max-path", min=0.01, help="Longest applicable controller path, m "
                     "(default: no limit; neighbours in the free space decide)."),
    ] = None,
    radius: Annotated[
        float | None,
        typer.Option(help="Footprint radius, m (default: the map's robot.radius).", min=0.0),
    ] = None,
    route: Annotated[
        bool, typer.Option("--route", help="Run the supervisor's whole route of controllers.")
    ] = False,
    big: Annotated[
        bool, typer.Option("--allow-big-map", "--big", help="Solve even a map beyond the memory "
                     "budget (--big: the old name).")
    ] = False,
) -> None:
    """Plan and simulate the controller from one via point to another.

    With --route: the supervisor's whole route of controllers, reported as one plan.
    """
    with fail_on_bad_input():
        grid, body = fit_robot(load_map(map_source, big=big), robot_named(robot.value), radius)
        _check_vias(grid, src, dst)
        check_budget(grid, go_ahead=big)
    for option, out in (("--json", json_out), ("--png", png)):
        if out is not None:
            _check_out(option, out)
    settings = DomainSettings(max_path_m=max_path)
    if route:
        path, traj, legs, field = _route(grid, body, settings, src, dst, pattern)
    else:
        path, traj, field = _one_controller(grid, body, settings, src, dst, pattern)
        legs = [(src, dst)]
    meta = {"from": src, "to": dst, "robot": robot.value, "pattern": pattern.value}
    result = result_json(grid, path, traj, **meta)
    result["route"] = [legs[0][0], *(b for _, b in legs)]
    if json_out is not None:
        write_json(json_out, result)
    if png is not None:
        _draw(grid, field, path, traj, src, dst, png)
    via = f" via {' -> '.join(result['route'])}" if len(legs) > 1 else ""
    typer.echo(
        f"{src} -> {dst} ({robot.value}, {pattern.value}{via}): {path.length_m:.2f} m in "
        f"{traj.duration_s:.1f} s, clearance {result['min_clearance_m']:.2f} m"
        + ("" if result["reached"] else ", NOT reached")
    )
    if not result["reached"]:
        raise typer.Exit(NOT_APPLICABLE)


def _one_controller(
    grid: GridMap, body: Robot, settings: DomainSettings, src: str, dst: str, pattern: Pattern
) -> tuple[Path, Trajectory, np.ndarray]:
    """The path of the controller to ``dst`` from ``src`` and the robot following it."""
    fields = controller_fields(grid)
    harmonic = query_path(grid, fields, src, dst, settings)
    if harmonic is None:
        raise _not_applicable(src, dst, _why_not(grid, body, fields, src, dst, settings))
    path = harmonic if pattern is Pattern.HARMONIC else None
    path = path or pattern_path(grid, fields, pattern, src, dst)
    if path is None:
        raise _not_applicable(src, dst, _pattern_failure(grid, pattern, src, dst))
    return path, follow_path(body, grid, path), fields[dst]


def _route(
    grid: GridMap, body: Robot, settings: DomainSettings, src: str, dst: str, pattern: Pattern
) -> tuple[Path, Trajectory, list[tuple[str, str]], np.ndarray]:
    """The supervisor's shortest route of controllers, run leg by leg as one motion.

    Each leg uses ``pattern`` where the supervisor has it (the walking robot's patterns),
    else the harmonic controller; the legs' paths and trajectories are joined.
    """
    sup = Supervisor(grid, body, settings)
    verdict = sup.check_subgoal(src, dst)
    if not verdict.accepted:
        cut = unreachable_reason(sup.grid, grid.via_points[src].cell, grid.via_points[dst].cell)
        typer.echo(f"no route from {src} to {dst}: {cut or verdict.detail}", err=True)
        raise typer.Exit(NOT_APPLICABLE)
    legs = list(zip(verdict.route[:-1], verdict.route[1:], strict=True))
    motions = [sup.motion(a, b, pattern) for a, b in legs]
    points = np.vstack([motions[0].path.points[:1], *(m.path.points[1:] for m in motions)])
    path = Path.from_points(grid, points, reached=all(m.path.reached for m in motions))
    poses = np.vstack([m.trajectory.poses for m in motions])
    traj = Trajectory(
        poses=poses,
        duration_s=sum(m.tau for m in motions),
        min_clearance_m=min(m.trajectory.min_clearance_m for m in motions),
        reached=all(m.trajectory.reached for m in motions),
        collided=any(m.trajectory.collided for m in motions),
    )
    return path, traj, legs, sup.fields[dst]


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
    with fail_on_write_error():
        render_png(scene, out)
