"""Sweeps: one training run for every cell of maps x users x settings x seeds, as a tidy table.

A sweep file (YAML) names the grid; ``run_sweep`` trains one learner per cell on a backend
(:mod:`varauto.experiments.backends`), appends a row to ``results.csv`` as each run
finishes, and writes ``summary.csv`` and one plot per metric with 95% intervals. A sweep
that was stopped resumes: cells already in ``results.csv`` are not run again. docs/sweeps.md
describes the format with the kappa study as its example.
"""

from __future__ import annotations

import csv
import hashlib
import io
import itertools
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from varauto.commands.episodes import has_revisit, train
from varauto.commands.users import parse_users
from varauto.experiments.backends import Backend
from varauto.experiments.common import optimal_duration, route_duration
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps.errors import validation_reason
from varauto.maps.files import MIB, FileTooLarge, read_text
from varauto.outputs import write_output, writing
from varauto.supervisor.graph import SMDPGraph

NO_USER = "none"
"""The user spec of a cell with no user: the autonomous learner."""
METRICS = ("episodes_to_optimal", "final_optimal", "final_reached_goal", "passes_subgoal",
           "greedy_loop_episodes", "commands", "overrides", "final_duration_s")
"""The measured columns of results.csv, after the cell's own columns."""
MAX_BYTES = 1 * MIB
"""Largest sweep file (the kappa study of docs/sweeps.md has 400 bytes)."""
PROPORTIONS = ("final_optimal", "final_reached_goal", "passes_subgoal")
"""Metrics that are 0/1 per run: summarised as a fraction with a Wilson interval."""


# --------------------------------------------------------------------- the file
class MapEntry(BaseModel):
    """One map of the sweep, with its own users (else the sweep's) and task."""

    model_config = ConfigDict(extra="forbid")
    map: str
    users: list[str] | None = None
    start: str | None = None
    goal: str | None = None


class SweepFile(BaseModel):
    """What a sweep YAML file holds (docs/sweeps.md)."""

    model_config = ConfigDict(extra="forbid")
    maps: list[MapEntry | str] = Field(min_length=1)
    users: list[str] = Field(default_factory=lambda: [NO_USER], min_length=1)
    settings: dict[str, list[Any]] = Field(default_factory=dict)
    base: dict[str, Any] = Field(default_factory=dict)
    robot: str = "wheeled"
    episodes: int = Field(300, ge=1, le=1_000_000)
    seeds: int = Field(20, ge=1, le=100_000)
    seed: int = Field(0, ge=0, le=2**32 - 1)

    @field_validator("settings")
    @classmethod
    def _grid(cls, grid: dict[str, list[Any]]) -> dict[str, list[Any]]:
        known = {f.name for f in fields(LearnSettings)}
        for name, values in grid.items():
            if name not in known:
                raise ValueError(f"{name}: not a learning setting "
                                 f"(one of {', '.join(sorted(known))})")
            if not values:
                raise ValueError(f"{name}: give at least one value")
        return grid


@dataclass(frozen=True)
class Cell:
    """One training run: a map, a user, one combination of settings and one seed."""

    map: str
    user: str
    settings: tuple[tuple[str, Any], ...]
    seed_index: int
    seed: int
    episodes: int

    @property
    def key(self) -> str:
        """A stable name of the cell, the resume key in results.csv."""
        text = json.dumps([self.map, self.user, self.settings, self.seed_index, self.seed,
                           self.episodes], default=str)
        return hashlib.sha1(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    """A checked sweep: its cells, the settings names of the grid, and each map's graph."""

    cells: list[Cell]
    grid_names: list[str]
    graphs: dict[str, SMDPGraph]
    base: dict[str, Any]


def load_sweep(path: Path, progress: Callable[[str], None] | None = None) -> Sweep:
    """Read and check a sweep file and build every map's graph; ``ValueError`` naming the field.

    Every map is loaded, every user spec parsed on its map and every settings combination
    built before anything runs, so a bad cell is found at once, not hours later.
    """
    from varauto.smdp.world import make_world  # the maps load only when a sweep runs

    spec = _read(path)
    entries = [MapEntry(map=m) if isinstance(m, str) else m for m in spec.maps]
    graphs: dict[str, SMDPGraph] = {}
    cells: list[Cell] = []
    combos = _combinations(spec, path)
    seeds = seeds_of(spec.seed, spec.seeds)
    for entry in entries:
        label = _label(entry)
        if label in graphs:
            raise ValueError(f"{path}: maps: {label} is listed twice")
        if progress is not None:
            progress(f"building {entry.map}")
        source = _resolve(entry.map, path)
        try:
            graphs[label] = make_world(source, spec.robot).task(entry.start, entry.goal)
        except (ValueError, KeyError) as err:
            raise ValueError(f"{path}: maps: {entry.map}: {err}") from None
        for user in entry.users or spec.users:
            _check_user(user, graphs[label], path, label)
            for combo in combos:
                cells += [Cell(label, user, combo, k, seed, spec.episodes)
                          for k, seed in enumerate(seeds)]
    return Sweep(cells, list(spec.settings), graphs, dict(spec.base))


def seeds_of(root: int, n: int) -> list[int]:
    """The runs' seeds: ``SeedSequence(root).spawn(n)``, each child as one 32-bit integer.

    Seed k of a sweep is the same in every cell, so methods and settings are compared on
    the same random streams (common random numbers).
    """
    return [int(child.generate_state(1)[0]) for child in np.random.SeedSequence(root).spawn(n)]


def _read(path: Path) -> SweepFile:
    try:
        data = yaml.safe_load(read_text(path, MAX_BYTES, "a sweep file"))
    except OSError as err:
        raise ValueError(f"{path}: cannot read ({err.strerror or err})") from None
    except (FileTooLarge, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot read ({err})") from None
    except (yaml.YAMLError, RecursionError) as err:
        raise ValueError(f"{path}: not valid YAML ({str(err).splitlines()[0]})") from None
    except ValueError:  # Python's int-to-str limit: a number of thousands of digits
        raise ValueError(f"{path}: a number in it has more than 4300 digits") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: a sweep file is a mapping (maps:, users:, settings:, ...)")
    try:
        return SweepFile.model_validate(data)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "file"
        raise ValueError(f"{path}: {where}: {validation_reason(first)}") from None


def _combinations(spec: SweepFile, path: Path) -> list[tuple[tuple[str, Any], ...]]:
    """Every combination of the swept settings, each checked with ``base``; an error names
    the file and ``base`` (nothing swept) or the combination at fault."""
    names = list(spec.settings)
    combos = [tuple(zip(names, values, strict=True))
              for values in itertools.product(*(spec.settings[n] for n in names))]
    for combo in combos:
        try:
            LearnSettings.from_dict({**spec.base, **dict(combo)})
        except (TypeError, ValueError) as err:
            where = f"settings {dict(combo)}" if combo else "base"
            raise ValueError(f"{path}: {where}: {err}") from None
    return combos


def _label(entry: MapEntry) -> str:
    task = "" if entry.start is None and entry.goal is None else f"[{entry.start}->{entry.goal}]"
    return f"{Path(entry.map).stem if entry.map.endswith(('.yaml', '.yml')) else entry.map}{task}"


def _resolve(name: str, sweep_path: Path) -> str:
    if name.endswith((".yaml", ".yml")) and not Path(name).is_absolute():
        return str((Path(sweep_path).parent / name).resolve())
    return name


def _check_user(user: str, graph: SMDPGraph, path: Path, label: str) -> None:
    if user == NO_USER:
        return
    try:
        parse_users((user,), graph, seed=0)
    except ValueError as err:
        raise ValueError(f"{path}: users: {user} on {label}: {err}") from None


# ------------------------------------------------------------------------ a run
def run_cell(shared: tuple[dict[str, SMDPGraph], dict[str, Any]], cell: Cell) -> dict[str, Any]:
    """Train one learner for the cell and measure it after every episode (a pure function)."""
    graphs, base = shared
    graph = graphs[cell.map]
    learner = QLearner(graph, LearnSettings.from_dict({**base, **dict(cell.settings)}), cell.seed)
    users = [] if cell.user == NO_USER else parse_users((cell.user,), graph, seed=cell.seed)
    best = optimal_duration(graph)
    routes: list[list[int]] = []  # the greedy route from the start after each episode
    log = train(learner, cell.episodes, users,
                progress=lambda _done, _total: routes.append(learner.greedy_route(graph.start)))
    optimal = [k + 1 for k, r in enumerate(routes) if route_duration(graph, r) <= best + 1e-9]
    reached = next((k for k, r in enumerate(routes) if r[-1] == graph.goal), len(routes))
    route = routes[-1]  # a cell has at least one episode
    subgoal = cell.user.split(":", 1)[1].split("@")[0] if cell.user.startswith("subgoal:") \
        else None
    duration = route_duration(graph, route)
    return {
        "episodes_to_optimal": optimal[0] if optimal else None,
        "final_optimal": int(duration <= best + 1e-9),
        "final_reached_goal": int(route[-1] == graph.goal),
        "passes_subgoal": None if subgoal is None else int(graph.index(subgoal) in route),
        "greedy_loop_episodes": sum(has_revisit(r) for r in routes[reached:]),
        "commands": log.commands,
        "overrides": log.overrides,
        "final_duration_s": round(duration, 4) if np.isfinite(duration) else None,
        "final_route": ">".join(graph.names[s] for s in route),
    }


# ------------------------------------------------------------------- the table
def columns(grid_names: Sequence[str]) -> list[str]:
    """results.csv's header: the cell, its settings, the measured metrics and the route."""
    return ["cell", "map", "user", *grid_names, "seed_index", "seed", "episodes", *METRICS,
            "final_route"]


def done_cells(results: Path, header: list[str]) -> set[str]:
    """Keys of the cells already in ``results`` (a partly written last line is dropped)."""
    if not results.exists():
        return set()
    with results.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return set()
    if rows[0] != header:
        raise ValueError(f"{results}: holds another sweep (its columns differ); use a new --out")
    complete = [r for r in rows[1:] if len(r) == len(header)]
    if len(complete) != len(rows) - 1:  # rewrite without the torn line, so appends stay tidy
        _write_rows(results, header, complete)
    return {r[0] for r in complete}


def _write_rows(path: Path, header: list[str], rows: list[list[str]]) -> None:
    """Replace ``path`` by the table, atomically (:func:`~varauto.outputs.write_output`)."""
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(header)
    writer.writerows(rows)
    write_output(path, text.getvalue().encode("utf-8"))


def _sort_rows(path: Path, header: list[str], order: list[str]) -> None:
    """Rows in the sweep's cell order, so the table is the same whatever finished first."""
    rank = {key: i for i, key in enumerate(order)}
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))[1:]
    _write_rows(path, header, sorted(rows, key=lambda r: rank.get(r[0], len(rank))))


def row(cell: Cell, grid_names: Sequence[str], result: dict[str, Any]) -> list[Any]:
    """One results.csv line (empty fields for metrics that do not apply)."""
    settings = dict(cell.settings)
    values = [result[m] for m in METRICS]
    return [cell.key, cell.map, cell.user, *(settings[n] for n in grid_names), cell.seed_index,
            cell.seed, cell.episodes, *("" if v is None else v for v in values),
            result["final_route"]]


def run_sweep(sweep: Sweep, out: Path, backend: Backend,
              progress: Callable[[int, int], None] | None = None) -> dict[str, int]:
    """Run every cell not yet in ``out/results.csv``, then write the summary and the plots.

    Returns ``{"cells", "skipped", "ran"}``.

    Raises:
        OutputError: a file of ``out`` could not be written; the rows of the runs that
            finished stay in ``results.csv``, so the sweep resumes from there.
    """
    out.mkdir(parents=True, exist_ok=True)
    header = columns(sweep.grid_names)
    results = out / "results.csv"
    done = done_cells(results, header)
    todo = [c for c in sweep.cells if c.key not in done]
    new = not results.exists()
    finished = [len(done)]
    with writing(results):
        fh = results.open("a", newline="", encoding="utf-8")
    writer = csv.writer(fh)

    def save(i: int, result: dict[str, Any]) -> None:
        with writing(results):
            writer.writerow(row(todo[i], sweep.grid_names, result))
            fh.flush()  # a run that finished is kept, whatever happens next
        finished[0] += 1
        if progress is not None:
            progress(finished[0], len(sweep.cells))

    try:
        if new:
            with writing(results):
                writer.writerow(header)
        if todo:
            backend.map(run_cell, (sweep.graphs, sweep.base), todo, on_result=save)
    finally:
        with writing(results):
            fh.close()
    _sort_rows(results, header, [c.key for c in sweep.cells])
    from varauto.experiments.sweep_summary import write_summary

    write_summary(results, out, sweep.grid_names)
    return {"cells": len(sweep.cells), "skipped": len(sweep.cells) - len(todo), "ran": len(todo)}
