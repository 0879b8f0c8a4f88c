"""Simulated users parsed from --user specs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from varauto.commands.types import ActionCommand, SubgoalCommand
from varauto.commands.users import Decision, parse_user, parse_users
from varauto.learning.qlearning import QLearner
from varauto.learning.synthetic import grid_graph
from varauto.supervisor.plans import cost_to_go, optimal_actions

GRID = grid_graph(3, 4, seed=1)  # via-000 .. via-011, start via-000, goal via-011


def at(learner: QLearner, state: int, episode: int = 0, decision: int = 0) -> Decision:
    return Decision(learner, state, episode, decision)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("teacher:1", "unknown kind 'teacher'"),
        ("oracle", "expected oracle:P"),
        ("oracle:1.5", "must be in \\[0, 1\\]"),
        ("random:often", "probability P 'often' is not a number"),
        ("random:0.5:-3", "budget K '-3' must be >= 0"),
        ("loop:via-000:5", "expected loop:A,B:K"),
        ("loop:via-000,via-099:5", "unknown via point 'via-099'"),
        ("loop:via-000,via-005:5", "go to via-005 is not admissible from via-000"),
        ("subgoal:via-003", "expected subgoal:V@E"),
        ("subgoal:via-003@x", "episode E 'x' is not a number"),
        ("avoid:nowhere", "unknown via point 'nowhere'"),
        ("script:", "expected script:FILE"),
    ],
)
def test_bad_specs_name_the_spec_and_the_problem(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=rf"--user '{spec}': .*{message}"):
        parse_user(spec, GRID)


def test_a_loop_spec_with_an_empty_episode_is_refused() -> None:
    with pytest.raises(ValueError, match=r"--user 'loop:via-000,via-001:5@': episode E ''"):
        parse_user("loop:via-000,via-001:5@", GRID)


def test_avoiding_the_goal_is_refused() -> None:
    with pytest.raises(ValueError, match=r"--user 'avoid:via-011': 'via-011' is the goal"):
        parse_user("avoid:via-011", GRID)


def test_oracle_commands_optimal_actions_with_its_probability() -> None:
    learner = QLearner(GRID)
    always = parse_user("oracle:1", GRID, seed=3)
    best = optimal_actions(GRID, GRID.goal)
    for s in range(GRID.n_states - 1):
        cmd = always.command(at(learner, s))
        assert isinstance(cmd, ActionCommand) and GRID.index(cmd.target) in best[s]
    never = parse_user("oracle:0", GRID)
    assert all(never.command(at(learner, s)) is None for s in range(GRID.n_states - 1))
    half = parse_user("oracle:0.5", GRID, seed=4)
    given = sum(half.command(at(learner, 0)) is not None for _ in range(400))
    assert 150 < given < 250


def test_budget_stops_a_user_after_k_commands() -> None:
    learner = QLearner(GRID)
    user = parse_user("random:1:3", GRID, seed=0)
    cmds = [user.command(at(learner, 5)) for _ in range(10)]
    assert sum(c is not None for c in cmds) == 3
    assert all(GRID.admissible[5, GRID.index(c.target)] for c in cmds if c is not None)


def test_adversary_commands_the_action_away_from_the_goal() -> None:
    learner = QLearner(GRID)
    user = parse_user("adversary:1", GRID)
    togo = cost_to_go(GRID, GRID.goal)
    cmd = user.command(at(learner, 5))
    acts = GRID.actions(5)
    worst = acts[(GRID.tau[5, acts] + togo[acts]).argmax()]
    assert cmd == ActionCommand(GRID.names[worst])


def test_loop_user_loops_from_its_episode_and_sends_the_robot_to_a() -> None:
    learner = QLearner(GRID)
    user = parse_user("loop:via-005,via-006:3@2", GRID)
    assert user.command(at(learner, 5, episode=1)) is None  # not yet
    assert user.command(at(learner, 5, episode=2)) == ActionCommand("via-006")
    assert user.command(at(learner, 6, episode=2)) == ActionCommand("via-005")
    assert user.command(at(learner, 0, episode=2)) == SubgoalCommand("via-005")
    assert user.command(at(learner, 5, episode=2)) == ActionCommand("via-006")
    assert user.command(at(learner, 6, episode=2)) is None  # K = 3 loop commands given


def test_loop_user_without_episode_waits_until_the_task_is_learned() -> None:
    learner = QLearner(GRID)
    user = parse_user("loop:via-005,via-006:1", GRID)
    learner.q[:] = 0.0
    assert user.command(at(learner, 5)) is None
    best = optimal_actions(GRID, GRID.goal)
    for s, acts in best.items():
        learner.q[s, min(acts)] = 1.0
    assert user.command(at(learner, 5)) == ActionCommand("via-006")


def test_subgoal_user_commands_once_at_the_start_of_its_episode() -> None:
    learner = QLearner(GRID)
    user = parse_user("subgoal:via-003@4", GRID)
    assert user.command(at(learner, 0, episode=4, decision=1)) is None
    assert user.command(at(learner, 0, episode=4)) == SubgoalCommand("via-003")
    assert user.command(at(learner, 0, episode=4)) is None


def test_avoid_user_commands_the_best_other_action_when_v_is_admissible() -> None:
    learner = QLearner(GRID)
    user = parse_user("avoid:via-005", GRID)
    assert user.command(at(learner, 0)) is None  # via-005 is not a neighbour of via-000
    for s in (1, 4, 6, 9):  # the neighbours of via-005
        cmd = user.command(at(learner, s))
        assert cmd is not None and cmd.target != "via-005"
        assert GRID.admissible[s, GRID.index(cmd.target)]


def test_users_from_one_seed_are_reproducible_and_independent() -> None:
    learner = QLearner(GRID)
    a1, b1 = parse_users(["random:1", "random:1"], GRID, seed=5)
    a2, _ = parse_users(["random:1", "random:1"], GRID, seed=5)
    seq = lambda u: [u.command(at(learner, 5)).target for _ in range(30)]  # noqa: E731
    first, again, other = seq(a1), seq(a2), seq(b1)
    assert first == again and first != other


def write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "cmds.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_script_commands_fire_once_when_their_time_comes(tmp_path: Path) -> None:
    path = write(tmp_path, [
        json.dumps({"episode": 1, "at": "via-001", "action": "via-002"}),
        "",
        json.dumps({"episode": 1, "subgoal": "via-007", "decision": 2}),
    ])
    learner = QLearner(GRID)
    user = parse_user(f"script:{path}", GRID)
    assert user.command(at(learner, 0, episode=1)) is None
    assert user.command(at(learner, 1, episode=1)) == ActionCommand("via-002")
    assert user.command(at(learner, 1, episode=1)) is None
    assert user.command(at(learner, 2, episode=1, decision=2)) == SubgoalCommand("via-007")


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("{not json", "not a JSON object"),
        ('{"episode": 1}', "field 'line'.*exactly one of 'action' and 'subgoal'"),
        ('{"episode": "1", "action": "via-001"}', "field 'episode'"),
        ('{"episode": -1, "action": "via-001"}', "field 'episode'"),
        ('{"episode": 1, "action": "via-001", "when": 3}', "field 'when'"),
        ('{"episode": 1, "action": "via-001", "subgoal": "via-002"}', "exactly one"),
        ('{"episode": 1, "at": "via-100", "action": "via-001"}', "field 'at': unknown via point"),
    ],
)
def test_bad_script_lines_name_file_line_and_field(tmp_path: Path, line: str, message: str):
    ok = json.dumps({"episode": 0, "action": "via-001"})
    path = write(tmp_path, [ok, line])
    with pytest.raises(ValueError, match=rf"cmds.jsonl:2: .*{message}"):
        parse_user(f"script:{path}", GRID)


def test_a_missing_script_names_the_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="nope.jsonl: cannot read"):
        parse_user(f"script:{tmp_path / 'nope.jsonl'}", GRID)
