"""``varauto sweep``: a tidy table per cell, resumed without re-running, the same on any backend."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from typer.testing import CliRunner

from varauto.experiments.backends import LocalBackend, SerialBackend
from varauto.experiments.sweep import load_sweep, run_sweep
from varauto.interfaces.cli.app import app

SWEEP = """\
maps:
  - loop
  - {map: office, users: ["subgoal:cubicle@5", none]}
users: [none, "oracle:0.2"]
settings:
  kappa: [1.0, 20.0]
episodes: 25
seeds: 3
"""


@pytest.fixture()
def sweep_file(tmp_path: Path) -> Path:
    path = tmp_path / "study.yaml"
    path.write_text(SWEEP)
    return path


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_sweep_writes_one_row_per_cell_a_summary_and_plots(sweep_file: Path,
                                                             tmp_path: Path) -> None:
    sweep = load_sweep(sweep_file)
    assert len(sweep.cells) == 2 * 2 * 2 * 3  # maps x users x kappas x seeds
    counts = run_sweep(sweep, tmp_path / "out", SerialBackend())
    assert counts == {"cells": 24, "skipped": 0, "ran": 24}
    rows = _rows(tmp_path / "out" / "results.csv")
    assert [r["cell"] for r in rows] == [c.key for c in sweep.cells]
    subgoal = [r for r in rows if r["user"] == "subgoal:cubicle@5"]
    assert subgoal and all(r["passes_subgoal"] in ("0", "1") for r in subgoal)
    assert all(r["passes_subgoal"] == "" for r in rows if r["user"] == "none")
    assert all(int(r["commands"]) == 0 for r in rows if r["user"] == "none")
    assert any(int(r["commands"]) > 0 for r in rows if r["user"] == "oracle:0.2")
    summary = _rows(tmp_path / "out" / "summary.csv")
    line = next(s for s in summary if s["map"] == "loop" and s["user"] == "none"
                and s["kappa"] == "1.0" and s["metric"] == "final_reached_goal")
    assert int(line["runs"]) == 3 and float(line["ci_low"]) <= float(line["mean"]) <= \
        float(line["ci_high"])
    assert (tmp_path / "out" / "final_reached_goal.png").stat().st_size > 0


def test_a_stopped_sweep_resumes_and_ends_byte_identical(sweep_file: Path,
                                                         tmp_path: Path) -> None:
    sweep = load_sweep(sweep_file)
    run_sweep(sweep, tmp_path / "whole", SerialBackend())
    whole = (tmp_path / "whole" / "results.csv").read_bytes()
    part = tmp_path / "part"
    part.mkdir()
    lines = whole.decode().splitlines(keepends=True)
    (part / "results.csv").write_text("".join(lines[:10]) + lines[10][:17])  # killed mid-line
    counts = run_sweep(sweep, part, LocalBackend(2))
    assert counts == {"cells": 24, "skipped": 9, "ran": 15}
    assert (part / "results.csv").read_bytes() == whole
    assert run_sweep(sweep, part, SerialBackend())["ran"] == 0


@pytest.mark.parametrize("text, message", [
    ("maps: [loop]\nsettings: {kapa: [1]}\n", "settings: kapa: not a learning"),
    ("maps: [loop]\nusers: ['subgoal:attic@3']\n", "users: subgoal:attic@3 on loop"),
    ("maps: [loop]\nsettings: {alpha: [2.0]}\n", "LearnSettings.alpha = 2.0: must be in (0, 1]"),
    ("maps: []\n", "maps: must not be empty, got a list of 0"),
    ("maps: [loop]\nseeds: 0\n", "seeds: must be >= 1, got 0"),
])
def test_a_bad_sweep_file_exits_2_naming_file_and_field(tmp_path: Path, text: str,
                                                        message: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert f"error: {path}: " in result.output
    assert message in result.output
    assert not (tmp_path / "o" / "results.csv").exists()


def test_the_cli_runs_a_sweep_and_says_what_it_did(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("maps: [loop]\nepisodes: 5\nseeds: 2\n")
    out = tmp_path / "o"
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(out), "--backend", "serial"])
    assert result.exit_code == 0, result.output
    assert "2 runs done, 0 already there (2 cells)" in result.output
    again = CliRunner().invoke(app, ["sweep", str(path), "--out", str(out)])
    assert "0 runs done, 2 already there" in again.output


def test_the_documented_kappa_study_is_a_valid_sweep() -> None:
    path = Path(__file__).parents[2] / "docs" / "sweeps" / "kappa-study.yaml"
    sweep = load_sweep(path)
    assert len(sweep.cells) == 3 * 5 * 3 * 20
    assert {c.user for c in sweep.cells} == {"subgoal:cubicle@150", "subgoal:room-w@150",
                                            "subgoal:via-002@150"}
