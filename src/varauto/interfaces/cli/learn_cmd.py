"""``varauto train`` and ``varauto run``: learn a task over safe controllers, then execute it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import typer

from varauto.commands.episodes import train as train_episodes
from varauto.commands.users import parse_users
from varauto.interfaces.cli.common import (
    CommandMode,
    RobotKind,
    check_output,
    fail_on_bad_input,
    progress_bar,
    write_json,
)
from varauto.learning.agent_file import load_agent, save_agent
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.smdp.world import World, make_world


def _tables(world: World, learner: QLearner) -> dict[str, Any]:
    """Q, user reward and greedy policy by via-point name, as the train JSON reports them."""
    names, goal = world.graph.names, learner.graph.goal
    q: dict[str, dict[str, float]] = {}
    r_u: dict[str, dict[str, float]] = {}
    for s, name in enumerate(names):
        acts = learner.tables.actions[s]
        q[name] = {names[a]: round(float(learner.q[s, a]), 6) for a in acts}
        r_u[name] = {names[a]: round(learner.user_reward(s, int(a)), 6) for a in acts}
    policy = {names[s]: names[a] for s, a in learner.greedy_policy().items() if s != goal}
    return {"policy": policy, "q": q, "user_reward": r_u}


def train(
    map_source: str = typer.Argument(..., metavar="MAP", help="Built-in map name or map file."),
    robot: RobotKind = typer.Option(RobotKind.WHEELED, help="Which robot moves."),
    episodes: int = typer.Option(200, min=0, help="Episodes to learn."),
    seed: int = typer.Option(0, min=0, help="One seed for everything (>= 0)."),
    user: list[str] = typer.Option([], "--user", help="Simulated user SPEC (repeatable)."),
    no_bounds: bool = typer.Option(False, "--no-bounds", help="Ablation: unbounded user reward."),
    mode: CommandMode = typer.Option(
        None, help="How commands are used (default: full, as guidance and training)."
    ),
    start: str = typer.Option(None, help="Start via point (default: the map's)."),
    goal: str = typer.Option(None, help="Goal via point (default: the map's)."),
    save: Path = typer.Option(None, help="Write the agent file here."),
    resume: Path = typer.Option(
        None, help="Go on learning from this agent file (its settings and generator state)."
    ),
    json_out: Path = typer.Option(None, "--json", help="Write the result JSON here."),
) -> None:
    """Learn the map's navigation task by SMDP Q-learning, with optional simulated users.

    With --resume the agent goes on exactly where it was saved: learning a episodes, saving
    and resuming for b more equals learning a + b at once.
    """
    check_output(save, json_out)
    with fail_on_bad_input():
        world = make_world(map_source, robot)
        graph = world.task(start, goal)
        if graph.start == graph.goal:
            raise ValueError(f"start {graph.names[graph.start]} is the goal: nothing to learn")
        users = parse_users(tuple(user), graph, seed=seed)
        if resume is None:
            learner = QLearner(
                graph, LearnSettings(bounds=not no_bounds, mode=mode or "full"), seed=seed
            )
        elif no_bounds or mode is not None:
            raise ValueError(
                "--resume: the settings come from the agent file; drop --no-bounds and --mode"
            )
        else:
            learner = load_agent(resume, graph)
    with progress_bar("learning", episodes) as advance:
        log = train_episodes(learner, episodes, users, progress=lambda done, total: advance())
    route = learner.greedy_route(graph.start)
    result = {
        "route": [graph.names[s] for s in route],
        "reached_goal": route[-1] == graph.goal,
        "loop_free": learner.loop_free(),
        **_tables(world, learner),
        "episodes": learner.episodes,
        "overrides": log.overrides,
    }
    if save is not None:
        with fail_on_bad_input():
            save_agent(save, learner)
    if json_out is not None:
        write_json(json_out, result)
    typer.echo(
        f"route: {' -> '.join(result['route'])}  (reached goal: {result['reached_goal']}, "
        f"loop-free: {result['loop_free']}, overrides: {log.overrides})"
    )


def _execute(world: World, learner: QLearner) -> dict[str, Any]:
    """Run the greedy policy from the start in continuous simulation, checked by the supervisor."""
    graph, sup = learner.graph, world.supervisor
    route, poses = [graph.start], [np.array([[*world.grid.via_xy(graph.names[graph.start]), 0.0]])]
    while route[-1] != graph.goal and len(route) <= graph.n_states:
        s = route[-1]
        if not len(learner.tables.actions[s]):
            break
        a = learner.greedy(s)
        if not sup.check_action(graph.names[s], graph.names[a]).accepted:
            break
        poses.append(sup.motion(graph.names[s], graph.names[a]).trajectory.poses)
        route.append(a)
        if a in route[:-1]:
            break
    xy = np.concatenate(poses)[:, :2]
    cells = world.grid.world_to_cells(xy)
    zones = world.grid.zone_mask()
    entries = int(np.count_nonzero(zones[cells[:, 0], cells[:, 1]]))
    return {
        "route": [graph.names[s] for s in route],
        "reached_goal": route[-1] == graph.goal,
        "trajectory": xy.round(4).tolist(),
        "min_clearance_m": round(float(world.grid.clearance(xy).min()), 4),
        "forbidden_entries": entries,
    }


def run(
    map_source: str = typer.Argument(..., metavar="MAP", help="Built-in map name or map file."),
    agent: Path = typer.Option(..., help="Agent file written by 'varauto train --save'."),
    robot: RobotKind = typer.Option(RobotKind.WHEELED, help="The robot, as it was trained."),
    start: str = typer.Option(None, help="Start via point, as it was trained."),
    goal: str = typer.Option(None, help="Goal via point, as it was trained."),
    json_out: Path = typer.Option(None, "--json", help="Write the result JSON here."),
    png: Path = typer.Option(None, help="Draw the executed trajectory here."),
) -> None:
    """Execute a learned agent's greedy policy on the map in continuous simulation."""
    check_output(json_out, png)
    with fail_on_bad_input():
        world = make_world(map_source, robot)
        learner = load_agent(agent, world.task(start, goal))
    result = _execute(world, learner)
    if json_out is not None:
        write_json(json_out, result)
    if png is not None:
        from varauto.rendering.png import render_png
        from varauto.rendering.scene import map_scene

        render_png(map_scene(world.grid, paths=[{"points": result["trajectory"]}]), png)
    typer.echo(f"route: {' -> '.join(result['route'])}  (reached goal: {result['reached_goal']})")
    if not result["reached_goal"]:
        raise typer.Exit(1)
