"""``varauto run`` on a map with a nav2 keepout mask: the robot goes round it, and
``forbidden_entries`` counts the trajectory points whose body would overlap it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from keepout_testfiles import header, keepout_png, lab_map
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.maps import load_map

runner = CliRunner()


@pytest.fixture(autouse=True)
def _private_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))


def train_and_run(tmp_path: Path, path: Path) -> dict:
    agent, out = tmp_path / "agent.json", tmp_path / "run.json"
    trained = runner.invoke(app, ["train", str(path), "--episodes", "20", "--save", str(agent)])
    assert trained.exit_code == 0, trained.output
    ran = runner.invoke(app, ["run", str(path), "--agent", str(agent), "--json", str(out)])
    assert ran.exit_code == 0, ran.output
    return json.loads(out.read_text())


def body_overlaps(grid, xy: np.ndarray) -> np.ndarray:
    """Brute force: the disc at each point is closer than the radius to a zone cell."""
    rows, res = grid.shape[0], grid.resolution
    cells = np.argwhere(grid.zone_mask())
    lo = np.stack([cells[:, 1] * res, (rows - 1 - cells[:, 0]) * res], axis=1)
    uv = grid.to_map_frame(xy)[:, None, :]
    gap = np.maximum(np.maximum(lo[None] - uv, uv - (lo[None] + res)), 0.0)
    return np.sqrt((gap**2).sum(axis=2)).min(axis=1) + 1e-9 < grid.radius


def test_run_goes_round_an_active_keepout_mask_and_counts_the_entries_of_a_way_through(tmp_path):
    keepout_png(tmp_path / "keepout.png")  # a polygon on the straight way from dock to desk
    header(tmp_path)
    on = lab_map(tmp_path)
    off = tmp_path / "lab-off.yaml"
    off.write_text(on.read_text() + "    active: false\n")
    through = train_and_run(tmp_path, off)
    around = train_and_run(tmp_path, on)
    assert through["reached_goal"] and around["reached_goal"]
    # Off: nothing to count; on: the robot keeps its body off the mask.
    assert through["forbidden_entries"] == 0 == around["forbidden_entries"]
    grid = load_map(on)
    # The mask switched off, the robot takes the straight way across it: with it on, the
    # counter of forbidden_entries (GridMap.zone_overlap) finds those points, exactly.
    xy = np.array(through["trajectory"])
    entries = grid.zone_overlap(xy)
    assert entries.sum() > 10 and np.array_equal(entries, body_overlaps(grid, xy))
    assert not body_overlaps(grid, np.array(around["trajectory"])).any()
