"""``varauto export minari (AGENT|SESSION) --out DIR``: runs as Minari datasets.

AGENT is an agent file (``varauto train --save``); its map is ``--map`` or the built-in map
whose via points it knows. SESSION is a web session's id in the sessions file (``--db``,
default the one ``varauto serve`` uses), for example ``office-wheeled``. DIR is created if
missing and made absolute before minari sees it: minari writes a relative one doubled
(``datasets/ID/data/datasets/ID/data/main_data.hdf5``). The layout of the dataset is in
:mod:`varauto.interfaces.minari_export`.
"""

from __future__ import annotations

import os
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, cast

import typer

from varauto.interfaces.cli.common import (
    RobotKind,
    bad_input,
    error_line,
    fail_on_bad_input,
    fail_on_write_error,
)

if TYPE_CHECKING:
    from varauto.smdp.env import NavigationEnv

app = typer.Typer(help="Export runs in other tools' formats.", no_args_is_help=True)


class Policy(StrEnum):
    """Which policy of an agent file is rolled out."""

    EXPLORE = "explore"
    GREEDY = "greedy"


@app.command("minari")
def minari_cmd(
    source: Annotated[str, typer.Argument(
        metavar="AGENT|SESSION", help="An agent file, or a web session's id in --db.")],
    out: Annotated[Path, typer.Option(
        help="Folder of Minari datasets to write into (created if missing).")],
    name: Annotated[str | None, typer.Option(
        help="Dataset name (default: from the agent file or the session).")] = None,
    map_source: Annotated[str | None, typer.Option(
        "--map", help="The map (a built-in name or a file); found from the run if left out.")
    ] = None,
    robot: Annotated[RobotKind, typer.Option(
        help="AGENT: the robot it was trained with.")] = RobotKind.WHEELED,
    episodes: Annotated[int, typer.Option(
        min=1, max=1_000_000, help="AGENT: episodes to roll out.")] = 100,
    policy: Annotated[Policy, typer.Option(
        help="AGENT: its exploration policy or its greedy one.")] = Policy.EXPLORE,
    seed: Annotated[int, typer.Option(min=0, help="AGENT: seed of the first reset.")] = 0,
    db: Annotated[Path | None, typer.Option(
        help="SESSION: the sessions file (default: varauto serve's).")] = None,
) -> None:
    """Write a training run (AGENT) or a web session (SESSION) as a Minari dataset in OUT.

    Load it back with MINARI_DATASETS_PATH=OUT and minari.load_dataset(ID).
    """
    try:
        import minari  # noqa: F401
    except ImportError:  # could not do it (1), the input is fine
        typer.echo(error_line("minari", "not installed; pip install 'varauto[minari]'"), err=True)
        raise typer.Exit(1) from None
    problem = _folder_problem(out.expanduser().resolve())
    if problem is not None:
        raise bad_input(str(out), problem, "--out")
    out = out.expanduser().resolve()  # minari doubles a relative path (issue 21)
    with fail_on_bad_input(), fail_on_write_error():
        if Path(source).is_file():
            done = _export_agent(Path(source), out, name, map_source, str(robot), episodes,
                                 str(policy), seed)  # fmt: skip
        else:
            done = _export_session(source, out, name, map_source, db)
    typer.echo(f"wrote {done.dataset_id}: {done.episodes} episodes, {done.steps} steps "
               f"({done.users_steps} commanded by the user) in {done.path}")  # fmt: skip
    typer.echo(f"load: MINARI_DATASETS_PATH={out} python -c \"import minari; "
               f"print(minari.load_dataset('{done.dataset_id}'))\"")  # fmt: skip


def _folder_problem(out: Path) -> str | None:
    """Why the datasets folder ``out`` (absolute) can be neither used nor created, or ``None``."""
    existing = next(p for p in (out, *out.parents) if p.exists())
    if not existing.is_dir():
        return "is not a folder" if existing == out else f"{existing} is not a folder"
    if not os.access(existing, os.W_OK | os.X_OK):
        return f"cannot write in folder {existing}"
    return None


def _export_agent(path: Path, out: Path, name: str | None, map_source: str | None, robot: str,
                  episodes: int, policy: str, seed: int) -> Any:  # fmt: skip
    import gymnasium as gym

    from varauto.interfaces import minari_export as mx
    from varauto.learning.agent_file import load_agent

    source = map_source or _map_of_agent(path)
    doc = _read_json(path)
    names, settings = list(doc.get("names") or []), dict(doc.get("settings") or {})
    start, goal = (_name_at(path, names, doc, key) for key in ("start", "goal"))
    spec = mx.env_spec(source, robot, start, goal, r_goal=settings.get("r_goal", 100.0),
                       time_cost=settings.get("time_cost", 0.0))  # fmt: skip
    env = gym.make(spec)
    nav = cast("NavigationEnv", env.unwrapped)
    learner = load_agent(path, nav.graph)
    world = nav.world
    rolled = mx.rollout_episodes(env, learner, episodes, policy=policy, seed=seed)
    label = mx.dataset_name(name or f"{path.stem}-{policy}")
    dataset_id = f"{mx.NAMESPACE}/{mx.dataset_name(world.grid.name)}/{label}-v0"
    about = (f"{episodes} episodes of the agent file {path.name} ({policy} policy, trained "
             f"{learner.episodes} episodes) on {source} ({robot})")  # fmt: skip
    return mx.write_dataset(out, dataset_id, rolled, env, algorithm="varauto SMDP Q-learning",
                            description=about)  # fmt: skip


def _export_session(sid: str, out: Path, name: str | None, map_source: str | None,
                    db: Path | None) -> Any:  # fmt: skip
    from varauto.interfaces import minari_export as mx
    from varauto.interfaces.cli.serve_cmd import default_db, open_db
    from varauto.interfaces.web.hub import new_session
    from varauto.maps import builtin_names

    path = db or default_db()
    if not path.is_file():
        where = "no agent file of that name, and no sessions file" if db is None else "no file"
        raise ValueError(f"{path}: --db: {where} (give an agent file or --db)")
    store = open_db(path)  # damaged, not SQLite, another program's: exit 2, named
    try:
        doc = store.export(sid)
        known = [s["id"] for s in store.sessions()]
    finally:
        store.close()
    if doc is None:
        raise ValueError(f"{sid}: no agent file and no session of that id in {path} "
                         f"(sessions: {', '.join(known) or 'none'})")  # fmt: skip
    info = doc["session"]
    source = map_source or info["map"]
    if map_source is None and info["map"] not in builtin_names():
        raise ValueError(f"{sid}: --map: the session ran on the map file "
                         f"{info['map']!r}; name that file with --map")  # fmt: skip
    session = new_session(source, info["robot"], info.get("settings", {}))
    if doc.get("base") is not None:  # older records were compacted into this snapshot
        from varauto.commands.persistence import restore

        restore(session, doc["base"]["snapshot"])
    episodes = mx.journal_episodes(session, doc["records"])
    label = mx.dataset_name(name or f"session-{sid}")
    dataset_id = f"{mx.NAMESPACE}/{mx.dataset_name(session.world.grid.name)}/{label}-v0"
    graph, learned = session.learner.graph, session.learner.settings
    spec = mx.env_spec(source, info["robot"], graph.names[graph.start], graph.names[graph.goal],
                       r_goal=learned.r_goal, time_cost=learned.time_cost)  # fmt: skip
    kept = "" if doc.get("base") is None else f" after the first {doc['base']['records']}"
    about = (f"web session {sid} ({len(doc['records'])} journal records{kept}) on {source} "
             f"({info['robot']}): user commands and autonomous SMDP Q-learning")  # fmt: skip
    return mx.write_dataset(out, dataset_id, episodes, spec,
                            algorithm="varauto web session", description=about)  # fmt: skip


def _read_json(path: Path) -> dict[str, Any]:
    from varauto.learning.agent_file import read_document

    doc = read_document(path)  # AgentFileError (a ValueError) naming the file
    if not isinstance(doc, dict) or doc.get("format") != "varauto-agent":
        raise ValueError(f"{path}: format: not a varauto agent file")
    return doc


def _name_at(path: Path, names: list[str], doc: dict[str, Any], key: str) -> str:
    index = doc.get(key)
    if not isinstance(index, int) or not 0 <= index < len(names):
        raise ValueError(f"{path}: {key}: {index!r} is not a via point index of the agent")
    return names[index]


def _map_of_agent(path: Path) -> str:
    """The built-in map whose via points (in order) are the agent's."""
    from varauto.maps import builtin_names, load_map

    names = _read_json(path).get("names")
    for candidate in builtin_names():
        if list(load_map(candidate).via_points) == names:
            return candidate
    raise ValueError(f"{path}: --map: no built-in map has this agent's via points; "
                     "name the map it was trained on with --map")  # fmt: skip
