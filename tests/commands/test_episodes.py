"""Episodes with simulated users: checks, overrides, subgoal routes, modes (docs/model.md §3)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from varauto.commands.episodes import check_command, run_episode, train
from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.commands.users import parse_user, parse_users
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.learning.synthetic import grid_graph, random_graph
from varauto.supervisor.graph import SMDPGraph
from varauto.supervisor.plans import shortest_route

GRID = grid_graph(3, 4, seed=1)  # via-000 .. via-011, start via-000, goal via-011


def test_check_command_reason_codes() -> None:
    island = SMDPGraph.from_edges(["a", "b", "c"], {(0, 1): 1.0, (1, 0): 1.0}, 0, 1)
    assert check_command(GRID, 0, ActionCommand("via-001")).route == (1,)
    assert check_command(GRID, 0, ActionCommand("via-005")).reason == "not-applicable"
    assert check_command(GRID, 0, ActionCommand("via-999")).reason == "unknown-via-point"
    assert check_command(GRID, 0, SubgoalCommand("kitchen")).reason == "unknown-via-point"
    assert check_command(GRID, 0, SubgoalCommand("via-000")).reason == "already-there"
    assert check_command(island, 0, SubgoalCommand("c")).reason == "unreachable"
    route = shortest_route(GRID, 0, 6)
    assert check_command(GRID, 0, SubgoalCommand("via-006")).route == tuple(route[1:])


def script(tmp_path: Path, *lines: dict) -> str:
    path = tmp_path / "s.jsonl"
    path.write_text("".join(json.dumps(x) + "\n" for x in lines), encoding="utf-8")
    return f"script:{path}"


def test_an_inadmissible_command_is_overridden_and_logged(tmp_path: Path) -> None:
    learner = QLearner(GRID)
    user = parse_user(script(tmp_path, {"episode": 0, "action": "via-010"}), GRID)
    log = run_episode(learner, [user])
    first = log.commands[0]
    assert (first.state, first.commanded, first.reason) == ("via-000", "go to via-010",
                                                            "not-applicable")
    assert first.executed == f"go to {GRID.names[log.states[1]]}" != "go to via-010"
    assert log.overrides == 1 and learner.n_commands == 0


def test_a_subgoal_is_followed_step_by_step_each_step_a_command() -> None:
    learner = QLearner(GRID, LearnSettings(mode="full"))
    log = run_episode(learner, [parse_user("subgoal:via-008@0", GRID)])
    route = shortest_route(GRID, GRID.start, 8)
    assert log.states[: len(route)] == route
    assert [c.executed for c in log.commands] == [f"go to {GRID.names[v]}" for v in route[1:]]
    assert log.commands[0].commanded == "go via via-008"
    assert all(c.source.startswith("subgoal:via-008@0") for c in log.commands)
    for u, v in zip(route, route[1:], strict=False):
        assert learner.counts[u, v] == 1
    assert log.reached_goal and log.states[-1] == GRID.goal


def test_an_unreachable_subgoal_is_rejected_with_its_reason(tmp_path: Path) -> None:
    graph = SMDPGraph.from_edges(["a", "b", "c"], {(0, 1): 1.0, (2, 1): 1.0}, 0, 1)
    learner = QLearner(graph)
    user = parse_user(script(tmp_path, {"episode": 0, "subgoal": "c"}), graph)
    log = run_episode(learner, [user])
    assert [(c.commanded, c.reason) for c in log.commands] == [("go via c", "unreachable")]
    assert log.states == [0, 1]


@pytest.mark.parametrize("mode", ["guidance", "training", "full"])
def test_the_mode_decides_how_commanded_steps_are_learned(mode: str) -> None:
    learner = QLearner(GRID, LearnSettings(mode=mode))
    log = run_episode(learner, [parse_user("oracle:1", GRID)])
    commanded = len(log.commands)
    assert commanded == log.decisions > 0
    assert len(log.updates) == (0 if mode == "guidance" else commanded)
    assert learner.n_commands == (commanded if mode == "full" else 0)


def test_an_episode_ends_after_max_decisions() -> None:
    learner = QLearner(GRID, LearnSettings(max_decisions=2))
    log = run_episode(learner)
    assert log.decisions == 2 and not log.reached_goal and learner.episodes == 1
    assert log.duration == pytest.approx(sum(GRID.tau[u, v] for u, v in
                                             zip(log.states, log.states[1:], strict=False)))


def test_train_reports_progress_and_checks_its_starts() -> None:
    seen = []
    train(QLearner(GRID), 3, progress=lambda done, total: seen.append((done, total)))
    assert seen == [(1, 3), (2, 3), (3, 3)]
    with pytest.raises(ValueError, match="starts"):
        train(QLearner(GRID), 1, starts="anywhere")


def snapshot(learner: QLearner) -> tuple:
    return (learner.q.tobytes(), learner.bias.tobytes(), learner.counts.tobytes(),
            learner.episodes, str(learner.rng.bit_generator.state), learner.command_log)


def test_a_then_b_episodes_equal_a_plus_b() -> None:
    graph = random_graph(9, 11)
    specs = ["random:0.3", "avoid:via-004"]
    split, whole = QLearner(graph, seed=3), QLearner(graph, seed=3)
    users_split, users_whole = parse_users(specs, graph, 8), parse_users(specs, graph, 8)
    train(split, 7, users_split, starts="random")
    train(split, 13, users_split, starts="random")
    train(whole, 20, users_whole, starts="random")
    assert snapshot(split) == snapshot(whole)
    assert split.n_commands > 0


def test_a_random_users_effect_fades_with_the_normalised_f() -> None:
    graph = random_graph(8, 21, extra_edges=0.5)
    learner = QLearner(graph, LearnSettings(user_reward="normalised"), seed=1)
    user = parse_user("random:1", graph, seed=2)

    def spread() -> float:
        return max(abs(learner.user_reward(s, a)) for s in range(graph.n_states)
                   for a in graph.actions(s) if learner.counts[s].sum())

    train(learner, 5, [user], starts="random")
    early = spread()
    train(learner, 400, [user], starts="random")
    late = spread()
    assert late < early / 3
    train(learner, 300, starts="random")  # commands stop: the task decides again
    route = learner.greedy_route(graph.start)
    assert route == shortest_route(graph, graph.start, graph.goal)
    assert np.all(learner.bias.sum(axis=1) == 0)
