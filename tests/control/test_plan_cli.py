"""``varauto plan``: exit codes 0/1/2 and the JSON a user scripts against."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app

runner = CliRunner()
NEAR = ["office", "--from", "room-nw", "--to", "hall-w"]  # one controller apart
FAR = ["office", "--from", "room-nw", "--to", "room-se"]  # across the map


@pytest.mark.parametrize(
    ("robot", "pattern"),
    [
        ("wheeled", "harmonic"),
        ("legged", "harmonic"),
        ("legged", "straight"),
    ],
)
def test_plan_writes_the_path_when_the_controller_applies(tmp_path, robot, pattern):
    out = tmp_path / "plan.json"
    args = ["plan", *NEAR, "--robot", robot, "--pattern", pattern, "--json", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = json.loads(out.read_text())
    assert data["reached"] is True
    assert {"length_m", "duration_s", "min_clearance_m", "path"} <= set(data)
    assert data["path"][0] == pytest.approx([2.125, 10.125])
    assert data["min_clearance_m"] >= (0.25 if robot == "wheeled" else 0.2)
    speed = 0.5 if robot == "wheeled" else 0.3  # the default robots' top speeds
    assert data["duration_s"] >= 0.99 * data["length_m"] / speed


def test_plan_exits_1_with_the_reason_when_no_controller_applies():
    result = runner.invoke(app, ["plan", *FAR])
    assert result.exit_code == 1
    assert "no controller to room-se is applicable from room-nw: room-nw and room-se are " \
        "not neighbours" in result.output
    assert "the supervisor's route: room-nw -> hall-w" in result.output


def test_plan_exits_1_when_the_straight_line_is_blocked():
    args = ["plan", "office", "--from", "hall-mid", "--to", "room-sw", "--robot", "legged"]
    assert runner.invoke(app, args).exit_code == 0
    assert runner.invoke(app, [*args, "--pattern", "two-segment"]).exit_code == 0
    blocked = runner.invoke(app, [*args, "--pattern", "straight"])
    assert blocked.exit_code == 1
    assert "applicable from hall-mid: straight line blocked" in blocked.output


def test_plan_exits_1_for_a_two_segment_path_where_the_line_is_free():
    result = runner.invoke(app, ["plan", *NEAR, "--robot", "legged", "--pattern", "two-segment"])
    assert result.exit_code == 1
    assert "straight line free" in result.output


def test_max_path_cannot_widen_the_domain_past_the_neighbours():
    wide = runner.invoke(app, ["plan", *FAR, "--max-path", "30"])
    assert wide.exit_code == 1 and "not neighbours" in wide.output


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["plan", "no-such-map", "--from", "a", "--to", "b"], "no-such-map"),
        (["plan", "office", "--from", "room-nw", "--to", "nowhere"], "'nowhere'"),
        (["plan", "office", "--from", "room-nw", "--to", "room-nw"], "same via point"),
        (["plan", *NEAR, "--robot", "cart"], "--robot"),
        (["plan", *NEAR, "--pattern", "zigzag"], "--pattern"),
        (["plan", *NEAR, "--json", "/no/such/dir/out.json"], "/no/such/dir"),
    ],
)
def test_bad_input_exits_2_naming_the_problem(args, message):
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    assert message in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("option", ["--json", "--png"])
def test_an_output_that_is_a_folder_exits_2_naming_it(tmp_path, option):
    result = runner.invoke(app, ["plan", *NEAR, option, str(tmp_path)])
    assert result.exit_code == 2
    assert f"{tmp_path}: {option}: is a folder" in result.output
    assert "Traceback" not in result.output


def test_the_maps_radius_is_the_footprint_and_a_too_tight_via_point_is_named(tmp_path):
    # The map gives robot.radius 0.05 m: the wheeled robot (0.25 m by default) takes it.
    rows = ["#" * 10] + ["#" + "." * 8 + "#"] * 6 + ["#" * 10]
    text = "resolution: 0.1\ngrid: |\n" + "".join(f"  {r}\n" for r in rows)
    text += "via_points:\n  a: {cell: [3, 3]}\n  b: {cell: [4, 6]}\nrobot: {radius: 0.05}\n"
    path = tmp_path / "tight.yaml"
    path.write_text(text)
    assert runner.invoke(app, ["plan", str(path), "--from", "a", "--to", "b"]).exit_code == 0
    wide = runner.invoke(app, ["plan", str(path), "--from", "a", "--to", "b", "--radius", "0.25"])
    assert wide.exit_code == 1
    assert "a is inside the safety margin: its cell keeps 0.20 m from the walls, a robot of " \
        "radius 0.25 m needs 0.25 m" in wide.output


def test_the_query_path_is_the_pair_of_controller_paths_for_every_pair(monkeypatch):
    from varauto.control.domains import DomainSettings, controller_paths
    from varauto.control.harmonic import controller_fields
    from varauto.control.robots import for_robot, robot_named
    from varauto.interfaces.cli import plan_cmd
    from varauto.maps import load_map

    grid = for_robot(load_map("office"), robot_named("wheeled"))
    fields, settings = controller_fields(grid), DomainSettings()
    every = controller_paths(grid, fields, settings)
    monkeypatch.setattr(plan_cmd, "controller_paths", lambda *args: every)  # the slow fallback
    for u in grid.via_points:
        for v in grid.via_points:
            if u == v:
                continue
            path = plan_cmd.query_path(grid, fields, u, v, settings)
            assert (path is None) == ((u, v) not in every)
            if path is not None:
                np.testing.assert_array_equal(path.points, every[(u, v)].points)
