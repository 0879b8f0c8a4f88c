"""``varauto train`` and ``varauto run`` as a researcher uses them."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.smdp.world import make_world
from varauto.supervisor.plans import shortest_route

runner = CliRunner()


@pytest.fixture(autouse=True)
def _private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))


def train(tmp_path: Path, *args: str) -> tuple[int, dict, str]:
    out = tmp_path / "train.json"
    result = runner.invoke(app, ["train", *args, "--json", str(out)])
    data = json.loads(out.read_text()) if out.exists() else {}
    return result.exit_code, data, result.output


def test_autonomous_training_learns_the_optimal_route(tmp_path: Path) -> None:
    code, data, _ = train(tmp_path, "office", "--episodes", "300", "--seed", "3")
    graph = make_world("office").graph
    optimal = [graph.names[i] for i in shortest_route(graph, graph.start, graph.goal)]
    assert code == 0
    assert data["route"] == optimal and data["reached_goal"] and data["loop_free"]
    assert data["episodes"] == 300 and data["overrides"] == 0
    assert set(data["policy"]) <= set(graph.names) and data["policy"]["room-nw"] == optimal[1]
    assert data["q"]["room-nw"][optimal[1]] > 0
    assert all(v == 0 for acts in data["user_reward"].values() for v in acts.values())


def test_bounds_keep_a_commanded_loop_out_of_the_policy(tmp_path: Path) -> None:
    spec = ["--user", "loop:hall-w,door-w:300", "--episodes", "400"]
    _, bounded, _ = train(tmp_path, "loop", *spec)
    _, unbounded, _ = train(tmp_path, "loop", *spec, "--no-bounds")
    assert bounded["loop_free"] and bounded["reached_goal"]
    assert not unbounded["loop_free"]
    assert bounded["user_reward"]["hall-w"]["door-w"] > 0


def test_saved_agent_runs_in_continuous_simulation(tmp_path: Path) -> None:
    agent = tmp_path / "agent.json"
    code, data, _ = train(tmp_path, "office", "--episodes", "300", "--save", str(agent))
    assert code == 0 and agent.exists()
    out, png = tmp_path / "run.json", tmp_path / "run.png"
    result = runner.invoke(
        app, ["run", "office", "--agent", str(agent), "--json", str(out), "--png", str(png)]
    )
    run = json.loads(out.read_text())
    assert result.exit_code == 0
    assert run["route"] == data["route"] and run["reached_goal"]
    assert run["forbidden_entries"] == 0
    assert run["min_clearance_m"] >= make_world("office").grid.robot_radius
    assert len(run["trajectory"]) > 10 and png.stat().st_size > 0


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["train", "office", "--user", "bogus:1"], "bogus"),
        (["train", "office", "--user", "oracle:2"], "oracle:2"),
        (["train", "office", "--goal", "via-999"], "via-999"),
        (["train", "no-such-map"], "no-such-map"),
        (["train", "office", "--mode", "loud"], "mode"),
    ],
)
def test_bad_input_exits_2_naming_the_fault(args: list[str], needle: str) -> None:
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert needle in result.output
    assert "Traceback" not in result.output


def test_corrupt_agent_file_is_refused_and_left_alone(tmp_path: Path) -> None:
    agent = tmp_path / "agent.json"
    agent.write_text('{"format": "varauto-agent", "version": 1')
    result = runner.invoke(app, ["run", "office", "--agent", str(agent)])
    assert result.exit_code == 2 and str(agent) in result.output
    assert agent.read_text() == '{"format": "varauto-agent", "version": 1'


def test_agent_trained_on_another_map_is_refused(tmp_path: Path) -> None:
    agent = tmp_path / "agent.json"
    train(tmp_path, "loop", "--episodes", "5", "--save", str(agent))
    result = runner.invoke(app, ["run", "office", "--agent", str(agent)])
    assert result.exit_code == 2 and "names" in result.output


@pytest.mark.parametrize("option", ["--save", "--json"])
def test_train_output_in_a_missing_folder_exits_2_before_learning(tmp_path: Path,
                                                                  option: str) -> None:
    missing = tmp_path / "no-such-folder"
    result = runner.invoke(app, ["train", "office", "--episodes", "100000",
                                 option, str(missing / "out.json")])
    assert result.exit_code == 2 and str(missing) in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("option", ["--png", "--json"])
def test_run_output_in_a_missing_folder_exits_2(tmp_path: Path, option: str) -> None:
    agent = tmp_path / "agent.json"
    train(tmp_path, "office", "--episodes", "5", "--save", str(agent))
    missing = tmp_path / "no-such-folder"
    result = runner.invoke(app, ["run", "office", "--agent", str(agent),
                                 option, str(missing / "out")])
    assert result.exit_code == 2 and str(missing) in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_a_negative_seed_exits_2_naming_the_option() -> None:
    result = runner.invoke(app, ["train", "office", "--episodes", "1", "--seed", "-1"])
    assert result.exit_code == 2 and "--seed" in result.output


def test_training_from_the_goal_exits_2() -> None:
    result = runner.invoke(app, ["train", "office", "--start", "room-se"])
    assert result.exit_code == 2 and "start room-se is the goal" in result.output


def test_resumed_training_equals_training_at_once(tmp_path: Path) -> None:
    agent = tmp_path / "agent.json"
    train(tmp_path, "office", "--episodes", "40", "--seed", "5", "--save", str(agent))
    code, resumed, _ = train(tmp_path, "office", "--episodes", "60", "--resume", str(agent))
    _, at_once, _ = train(tmp_path, "office", "--episodes", "100", "--seed", "5")
    assert code == 0 and resumed["episodes"] == 100
    assert resumed["q"] == at_once["q"] and resumed["policy"] == at_once["policy"]


def test_resume_refuses_settings_that_the_agent_file_fixes(tmp_path: Path) -> None:
    agent = tmp_path / "agent.json"
    train(tmp_path, "office", "--episodes", "5", "--save", str(agent))
    result = runner.invoke(app, ["train", "office", "--resume", str(agent), "--no-bounds"])
    assert result.exit_code == 2 and "--resume" in result.output


def test_history_has_one_entry_per_episode_and_no_greedy_loop_with_the_bounds(
        tmp_path: Path) -> None:
    spec = ["--user", "loop:hall-w,door-w:150@0", "--episodes", "80"]
    code, bounded, output = train(tmp_path, "loop", *spec)
    history = bounded["history"]
    assert code == 0 and [h["episode"] for h in history] == list(range(80))
    assert set(history[0]) == {"episode", "route", "greedy_route", "greedy_loop_free",
                               "reached_goal", "commands"}
    assert all(h["greedy_loop_free"] and h["greedy_route"][-1] == "east" for h in history)
    assert sum(h["commands"] for h in history) == bounded["commands"] > 0
    assert "episodes with a greedy loop: 0" in output
    _, unbounded, output = train(tmp_path, "loop", *spec, "--no-bounds")
    loops = sum(not h["greedy_loop_free"] for h in unbounded["history"])
    assert loops > 0 and f"episodes with a greedy loop: {loops}" in output


def ward_yaml(path: Path) -> Path:
    """A held-out ward: a corridor, three deep rooms; each desk is reached only from its bed."""
    w, h = 61, 47
    rows = [["." for _ in range(w)] for _ in range(h)]
    for c in range(w):
        rows[0][c] = rows[h - 1][c] = rows[11][c] = "#"
    for r in range(h):
        rows[r][0] = rows[r][w - 1] = "#"
        if r >= 11:
            rows[r][20] = rows[r][40] = "#"
    for c0 in (7, 27, 47):
        rows[11][c0: c0 + 6] = ["."] * 6
    via = {"west": (5, 3), "hall-a": (5, 10), "hall-b": (5, 30), "hall-c": (5, 50),
           "east": (5, 57)}
    for k, c in (("a", 10), ("b", 30), ("c", 50)):
        via.update({f"door-{k}": (13, c), f"bed-{k}": (27, c), f"desk-{k}": (41, c)})
    lines = ["name: ward", "resolution: 0.2", "robot:", "  radius: 0.25", "grid: |"]
    lines += ["  " + "".join(r) for r in rows] + ["via_points:"]
    lines += [f"  {k}: {{cell: [{r}, {c}]}}" for k, (r, c) in via.items()]
    path.write_text("\n".join([*lines, "start: west", "goal: east"]) + "\n")
    return path


def test_a_dead_end_subgoal_is_said_and_not_kept(tmp_path: Path) -> None:
    ward = str(ward_yaml(tmp_path / "ward.yaml"))
    code, data, output = train(tmp_path, ward, "--episodes", "40", "--user", "subgoal:desk-b@20")
    note = ("a route through desk-b must come back through bed-b; the learned task cannot "
            "keep it without a loop")
    assert code == 0 and note in output
    assert data["warnings"] == [f"--user subgoal:desk-b@20: {note}"]
    assert "desk-b" in data["history"][20]["route"] and "desk-b" not in data["route"]
    assert all(h["greedy_loop_free"] for h in data["history"])


@pytest.mark.parametrize("command", [["train", "office", "--episodes", "1"],
                                     ["run", "office", "--agent", "missing.json"]])
@pytest.mark.parametrize("option", ["--start", "--goal"])
def test_an_unknown_start_or_goal_is_one_line_naming_map_field_and_choices(command, option):
    result = runner.invoke(app, [*command, option, "attic"])
    assert result.exit_code == 2, result.output
    field = option.removeprefix("--")
    expected = f"error: builtin:office: {field}: no via point named 'attic' (via points: room-nw,"
    assert expected in result.output
    assert "Traceback" not in result.output


def ring_yaml(path: Path) -> Path:
    """A held-out ring: two corridors round a block, the northern one shorter (issue 13)."""
    w, h = 60, 34
    rows = [["#" if r in (0, h - 1) or c in (0, w - 1) else "." for c in range(w)]
            for r in range(h)]
    for r in range(9, 26):  # the block, nearer the north wall
        for c in range(10, 50):
            rows[r][c] = "#"
    via = {"west": (12, 4), "nw": (4, 12), "n": (4, 30), "ne": (4, 47), "east": (12, 55),
           "w-low": (24, 4), "sw": (29, 12), "s": (29, 30), "se": (29, 47), "e-low": (24, 55)}
    lines = ["name: held-out-ring", "resolution: 0.2", "robot:", "  radius: 0.2", "grid: |"]
    lines += ["  " + "".join(r) for r in rows] + ["via_points:"]
    lines += [f"  {k}: {{cell: [{r}, {c}]}}" for k, (r, c) in via.items()]
    path.write_text("\n".join([*lines, "start: west", "goal: east"]) + "\n")
    return path


def test_on_a_held_out_ring_a_subgoal_sticks_and_a_commanded_loop_leaves_no_loop(
        tmp_path: Path) -> None:
    ring = str(ring_yaml(tmp_path / "ring.yaml"))
    code, alone, _ = train(tmp_path, ring, "--episodes", "60")
    assert code == 0 and "s" not in alone["route"], alone["route"]
    code, data, _ = train(tmp_path, ring, "--episodes", "100", "--user", "subgoal:s@40")
    assert code == 0 and "s" in data["history"][40]["route"]
    assert all("s" in h["greedy_route"] for h in data["history"][41:]), "the subgoal was lost"
    assert "s" in data["route"] and not data["warnings"]
    code, data, _ = train(tmp_path, ring, "--episodes", "100", "--user", "loop:n,nw:60@10")
    assert code == 0 and sum(h["commands"] for h in data["history"]) >= 60
    assert all(h["greedy_loop_free"] and h["greedy_route"][-1] == "east"
               for h in data["history"])


def test_train_says_what_a_subgoal_costs_and_whether_max_detour_keeps_it(
        tmp_path: Path) -> None:
    """The verdict of ``--user subgoal:V@E`` (docs/learning.md, "What a command may cost"):
    the route through s on the ring's longer side takes 1.34x the fastest; at the default
    max_detour 2 it is kept, at 1.2 it is followed once and dropped."""
    ring = str(ring_yaml(tmp_path / "ring.yaml"))
    code, data, output = train(tmp_path, ring, "--episodes", "100", "--user", "subgoal:s@40")
    cost = data["subgoal_costs"][0]
    assert code == 0 and cost["spec"] == "subgoal:s@40" and cost["at"] == "west"
    assert cost["route"][0] == "west" and cost["route"][-1] == "s"
    assert abs(cost["route_s"] - cost["fastest_s"] - cost["extra_s"]) < 1e-3
    assert 1.3 < cost["factor"] < 1.4 and cost["kept"] is True
    assert cost["budget_s"] == cost["fastest_s"]  # (2 - 1) T_task: the command is at the start
    said = (f"note: --user subgoal:s@40: go via s from west: this route takes "
            f"{cost['extra_s']:.1f} s longer, {cost['factor']:.2f}x the fastest from here; "
            f"within max_detour 2x (a command may add up to {cost['budget_s']:.1f} s to this "
            "task): it will be kept")
    assert said in " ".join(output.split())
    assert all("s" in h["greedy_route"] for h in data["history"][41:])
    code, data, output = train(tmp_path, ring, "--episodes", "100", "--user", "subgoal:s@40",
                               "--max-detour", "1.2")
    assert code == 0 and data["subgoal_costs"][0]["kept"] is False
    assert ("more than max_detour 1.2x allows" in " ".join(output.split())
            and "return to the fastest route as it learns" in " ".join(output.split()))
    assert "s" in data["history"][40]["route"] and "s" not in data["route"]
    agent = tmp_path / "agent.json"
    assert train(tmp_path, ring, "--episodes", "1", "--save", str(agent))[0] == 0
    resumed = runner.invoke(app, ["train", ring, "--resume", str(agent), "--max-detour", "3"])
    assert resumed.exit_code == 2 and "--max-detour" in resumed.output
    assert runner.invoke(app, ["train", ring, "--max-detour", "0.5"]).exit_code == 2
