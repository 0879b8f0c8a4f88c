"""``varauto train`` and ``varauto run``: learn a task over safe controllers, then execute it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import typer

from varauto.commands.episodes import (
    episode_history,
    has_revisit,
    history_summary,
    subgoal_costs,
)
from varauto.commands.episodes import train as train_episodes
from varauto.commands.users import parse_users, subgoal_warnings
from varauto.interfaces.cli.common import (
    CommandMode,
    RobotKind,
    check_output,
    fail_on_bad_input,
    fail_on_write_error,
    progress_bar,
    write_json,
)
from varauto.interfaces.cli.compile_cmd import say_if_cold
from varauto.learning.agent_file import load_agent, save_agent
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.smdp.world import World, make_world

MAX_EPISODES = 1_000_000
"""Most episodes one ``varauto train`` learns (minutes on the built-in maps; resume for more)."""
CANNOT = 1
"""Exit code of a task that cannot be done (its goal is cut off from its start)."""
RADIUS = typer.Option(None, min=0.0, help="Footprint radius, m (default: the map's robot.radius).")
BIG = typer.Option(False, "--allow-big-map", help="Solve even a map beyond the memory budget.")


def _refuse_impossible(world: World, start: str | None, goal: str | None) -> None:
    """Exit 1 naming the goal and what cuts it off, before any learning (docs/maps.md)."""
    problem = world.task_problem(start, goal)
    if problem is not None:
        typer.echo(f"error: {problem}", err=True)
        raise typer.Exit(CANNOT)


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
    episodes: int = typer.Option(
        200, min=0, max=MAX_EPISODES, help=f"Episodes to learn (at most {MAX_EPISODES:,})."
    ),
    seed: int = typer.Option(0, min=0, max=2**63 - 1,
                             help="One seed for everything (0 to 2^63 - 1, as agent files hold)."),
    user: list[str] = typer.Option([], "--user", metavar="SPEC",
                                    help="Simulated user (repeatable; docs/learning.md)."),
    no_bounds: bool = typer.Option(False, "--no-bounds", help="Ablation: unbounded user reward."),
    max_detour: float = typer.Option(
        None, "--max-detour", min=1.0, metavar="M",
        help="A commanded route is kept while it takes at most M times the task's fastest "
             "time (default 2; inf: the paper's bounds, no budget; docs/learning.md)."),
    mode: CommandMode = typer.Option(
        None, help="How commands are used (default: full, as guidance and training)."
    ),
    start: str = typer.Option(None, metavar="NAME|X,Y", help="Start via point, or the one "
                              "nearest X,Y metres (default: the map's)."),
    goal: str = typer.Option(None, metavar="NAME|X,Y", help="Goal via point, or the one "
                             "nearest X,Y metres (default: the map's)."),
    save: Path = typer.Option(None, help="Write the agent file here."),
    resume: Path = typer.Option(
        None, help="Go on learning from this agent file (its settings and generator state)."
    ),
    json_out: Path = typer.Option(None, "--json", help="Write the result JSON here."),
    radius: float = RADIUS,
    big: bool = BIG,
) -> None:
    """Learn the map's navigation task by SMDP Q-learning, with optional simulated users.

    With --resume the agent goes on exactly where it was saved: learning a episodes, saving
    and resuming for b more equals learning a + b at once.
    """
    check_output(save, json_out)
    say_if_cold()
    with fail_on_bad_input():
        world = make_world(map_source, robot, radius=radius, big=big)
        graph = world.task(start, goal)
        if graph.start == graph.goal:
            raise ValueError(f"start {graph.names[graph.start]} is the goal: nothing to learn")
    _refuse_impossible(world, start, goal)
    with fail_on_bad_input():
        users = parse_users(tuple(user), graph, seed=seed)
        warnings = subgoal_warnings(graph, user)
        if resume is None:
            chosen = {} if max_detour is None else {"max_detour": max_detour}
            learner = QLearner(
                graph, LearnSettings(bounds=not no_bounds, mode=mode or "full", **chosen),
                seed=seed,
            )
        elif no_bounds or mode is not None or max_detour is not None:
            raise ValueError("--resume: the settings come from the agent file; drop "
                             "--no-bounds, --mode and --max-detour")
        else:
            learner = load_agent(resume, graph)
    costs = subgoal_costs(learner, user)
    greedy_routes: list[list[int]] = []

    def after_episode(done: int, total: int) -> None:
        greedy_routes.append(learner.greedy_route(graph.start))
        advance()

    with progress_bar("learning", episodes) as advance:
        log = train_episodes(learner, episodes, users, progress=after_episode)
    route = learner.greedy_route(graph.start)
    history = episode_history(log, greedy_routes, graph)
    summary = history_summary(history, graph.names[graph.goal])
    result = {
        "route": [graph.names[s] for s in route],
        "reached_goal": route[-1] == graph.goal,
        "loop_free": learner.loop_free(),
        **_tables(world, learner),
        "episodes": learner.episodes,
        "commands": log.commands,
        "overrides": log.overrides,
        "summary": summary,
        "warnings": warnings,
        "subgoal_costs": costs,
        "history": history,
    }
    if save is not None:
        with fail_on_bad_input(), fail_on_write_error():
            save_agent(save, learner)
    if json_out is not None:
        write_json(json_out, result)
    for cost in costs:
        typer.echo(f"note: --user {cost['spec']}: go via {cost['route'][-1]} from {cost['at']}: "
                   f"{cost['detail']}")
    for warning in warnings:
        typer.echo(f"note: {warning}")
    typer.echo(_summary_line(result, graph.names[graph.goal]))


def _summary_line(result: dict[str, Any], goal: str) -> str:
    """``route: ...`` and, from the history, what the commands did to the greedy policy."""
    route, s = result["route"], result["summary"]
    if len(route) == 1:
        state = "the greedy route does not leave the start"
    elif result["reached_goal"]:
        state = f"reaches {goal}, loop-free"
    else:
        state = f"does not reach {goal}" + (" (greedy loop)" if has_revisit(route) else "")
    first = s["final_route_first_at"]
    since = "" if first is None else f", first at episode {first}"
    return (f"route: {' -> '.join(route)}  ({state}{since}; commands: {result['commands']}, "
            f"overrides: {result['overrides']}, episodes with a greedy loop: "
            f"{s['episodes_with_a_greedy_loop']}, after the route first reached the goal: "
            f"{s['greedy_loops_after_first_reaching_goal']})")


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
    entries = int(np.count_nonzero(world.grid.zone_overlap(xy)))  # the body overlaps a zone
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
    start: str = typer.Option(None, metavar="NAME|X,Y", help="Start via point, as it was trained."),
    goal: str = typer.Option(None, metavar="NAME|X,Y", help="Goal via point, as it was trained."),
    json_out: Path = typer.Option(None, "--json", help="Write the result JSON here."),
    png: Path = typer.Option(None, help="Draw the executed trajectory here."),
    radius: float = RADIUS,
    big: bool = BIG,
) -> None:
    """Execute a learned agent's greedy policy on the map in continuous simulation."""
    check_output(json_out, png)
    say_if_cold()
    with fail_on_bad_input():
        world = make_world(map_source, robot, radius=radius, big=big)
        graph = world.task(start, goal)  # unknown --start / --goal: exit 2, named
    _refuse_impossible(world, start, goal)
    with fail_on_bad_input():
        learner = load_agent(agent, graph)
    result = _execute(world, learner)
    if json_out is not None:
        write_json(json_out, result)
    if png is not None:
        from varauto.rendering.png import render_png
        from varauto.rendering.scene import map_scene

        with fail_on_write_error():
            render_png(map_scene(world.grid, paths=[{"points": result["trajectory"]}]), png)
    typer.echo(f"route: {' -> '.join(result['route'])}  (reached goal: {result['reached_goal']})")
    if not result["reached_goal"]:
        raise typer.Exit(1)
