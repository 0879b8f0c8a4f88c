"""Tasks that cannot be done are refused, naming what cuts the goal off and where; the map's
radius is the footprint of every command; maps too big to solve are refused up front."""

from __future__ import annotations

import json

import pytest
from maps_testfiles import ward
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.maps import load_map
from varauto.maps.budget import MapTooBig, check_budget, solve_bytes
from varauto.maps.reach import task_reason, widest_radius
from varauto.smdp.env import NavigationEnv
from varauto.smdp.world import make_world

runner = CliRunner()


@pytest.fixture
def ward_file(tmp_path):
    def write(**kw):
        path = tmp_path / "ward.yaml"
        path.write_text(ward(**kw))
        return path

    return write


def test_rooms_with_60_and_80_cm_doors_plan_and_train_for_a_20_cm_robot(ward_file, tmp_path):
    path, out = ward_file(), tmp_path / "plan.json"
    result = runner.invoke(app, ["plan", str(path), "--from", "bed-1", "--to", "bed-3",
                                 "--route", "--json", str(out)])
    assert result.exit_code == 0, result.output
    plan = json.loads(out.read_text())
    assert plan["reached"] and plan["route"][0] == "bed-1" and plan["route"][-1] == "bed-3"
    assert plan["min_clearance_m"] >= 0.2 - 1e-9
    train = runner.invoke(app, ["train", str(path), "--episodes", "30",
                                "--save", str(tmp_path / "a.npz")])
    assert train.exit_code == 0, train.output
    run = runner.invoke(app, ["run", str(path), "--agent", str(tmp_path / "a.npz"),
                              "--json", str(tmp_path / "run.json")])
    assert run.exit_code == 0, run.output
    executed = json.loads((tmp_path / "run.json").read_text())
    assert executed["min_clearance_m"] >= 0.2 - 1e-4  # rounded to 0.1 mm in the JSON


def test_train_and_run_refuse_a_goal_the_safety_margin_cuts_off(ward_file, tmp_path):
    path = ward_file(doors_m=(0.8, 0.4))  # 0.4 m < 2 x 0.2 m + one cell
    result = runner.invoke(app, ["train", str(path), "--episodes", "5"])
    assert result.exit_code == 1
    assert "the goal bed-3 cannot be reached from the start bed-1" in result.output
    assert "the safety margin cuts it off" in result.output
    assert "x 6.10 m" in result.output  # the narrowest passage: the door in the wall at col 30
    assert "loop-free" not in result.output
    run = runner.invoke(app, ["run", str(path), "--agent", str(tmp_path / "none.npz")])
    assert run.exit_code == 1 and "safety margin" in run.output
    # A 0.3 m robot needs 2 x 2 + 1 cells (1.0 m): the 0.8 m door is closed to it, and
    # --radius overrides the map's footprint.
    wide = ward_file(radius=0.3)
    refused = runner.invoke(app, ["train", str(wide), "--episodes", "5"])
    assert refused.exit_code == 1 and "needs a passage 5 cells (1.00 m) across" in refused.output
    smaller = runner.invoke(app, ["train", str(wide), "--episodes", "5", "--radius", "0.2"])
    assert smaller.exit_code == 0, smaller.output


def test_a_zone_or_walls_that_cut_the_goal_off_are_named(ward_file):
    zoned = load_map(ward_file(zone=[[0, 28], [24, 32]]))
    assert "the active forbidden zone 'wet-floor' cuts it off" in task_reason(
        zoned, "bed-1", "bed-3")
    walled = load_map(ward_file(doors_m=(0.8, 0.0)))
    assert "walls cut it off" in task_reason(walled, "bed-1", "bed-3")
    open_ward = load_map(ward_file())
    assert task_reason(open_ward, "bed-1", "bed-3") is None
    cells = open_ward.via_points["bed-1"].cell, open_ward.via_points["bed-3"].cell
    assert widest_radius(open_ward, *cells) == pytest.approx(0.2)  # the 0.6 m door


def test_the_maps_radius_is_the_footprint_of_every_command(ward_file, tmp_path):
    path = ward_file(radius=0.1)
    for robot in ("wheeled", "legged"):
        assert make_world(str(path), robot).grid.radius == 0.1
        assert NavigationEnv(map=str(path), robot=robot).world.grid.radius == 0.1
    out = tmp_path / "plan.json"
    args = ["plan", str(path), "--from", "bed-1", "--to", "bed-2", "--route", "--json", str(out)]
    assert runner.invoke(app, args).exit_code == 0
    check = runner.invoke(app, ["maps", "check", str(path)])
    assert "robot radius 0.1 m" in check.output


def test_maps_check_says_which_clearance_a_refused_via_point_needs(ward_file):
    path = ward_file()
    path.write_text(path.read_text().replace("bed-1: {cell: [5, 5]}", "bed-1: {cell: [1, 5]}"))
    result = runner.invoke(app, ["maps", "check", str(path)])
    assert result.exit_code == 2
    assert "must keep 0.20 m from the nearest occupied cell, the cell keeps only 0.00 m" in (
        result.output
    )


def test_plan_beyond_max_path_gives_the_supervisors_route(ward_file):
    path = ward_file()
    result = runner.invoke(app, ["plan", str(path), "--from", "bed-1", "--to", "bed-3"])
    assert result.exit_code == 1
    assert "the supervisor's route: bed-1 -> " in result.output
    assert "(run it with --route)" in result.output


def test_a_map_too_big_to_solve_is_refused_before_any_work(ward_file, monkeypatch):
    grid = load_map(ward_file())
    assert solve_bytes(2000, 2000, 20) == pytest.approx(6.4e9, rel=0.02)
    monkeypatch.setenv("VARAUTO_MEMORY_BUDGET_GB", "0.0001")
    with pytest.raises(MapTooBig, match=r"need about 0\.000813 GB .* budget of 0\.0001 GB"):
        check_budget(grid)
    check_budget(grid, go_ahead=True)
    result = runner.invoke(app, ["plan", str(ward_file()), "--from", "bed-1", "--to", "bed-2"])
    assert result.exit_code == 2 and "--allow-big-map" in result.output
    check = runner.invoke(app, ["maps", "check", str(ward_file())])
    assert check.exit_code == 0 and "too big to solve here" in check.output
    monkeypatch.setenv("VARAUTO_MEMORY_BUDGET_GB", "lots")
    assert runner.invoke(app, ["train", str(ward_file())]).exit_code == 2


def test_serve_refuses_a_maps_task_that_cannot_be_done(ward_file, tmp_path):
    path = ward_file(doors_m=(0.8, 0.4))
    result = runner.invoke(app, ["serve", str(path), "--db", str(tmp_path / "s.sqlite")])
    assert result.exit_code == 1
    assert "the goal bed-3 cannot be reached from the start bed-1" in result.output
