"""The command-cost study: detours of a chosen factor, bins, trials, and a quick run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from varauto.experiments import command_cost
from varauto.experiments.command_cost import Candidate, bin_of, candidates, trials_of_bins
from varauto.experiments.common import Context, optimal_duration, rounded, shared_graph
from varauto.experiments.generated_maps import long_ring_map
from varauto.experiments.runner import EXPERIMENTS, MAPS


@pytest.mark.parametrize(("rows", "cols", "steps"), [(2, 3, 1), (3, 4, 3), (3, 3, 2)])
def test_the_longer_way_round_a_long_ring_is_a_detour_of_about_the_ratio_of_the_ways(
        rows: int, cols: int, steps: int) -> None:
    grid = long_ring_map(rows, cols, steps)
    ring = 2 * (rows + cols) - 4
    assert len([v for v in grid.via_points if v.startswith("room-")]) == ring
    graph = shared_graph(grid)
    factors = [c.factor for c in candidates({grid.name: graph})]
    expected = (ring - steps) / steps
    assert factors and max(factors) == pytest.approx(expected, rel=0.12)
    assert optimal_duration(graph) > 0


def test_a_long_ring_needs_a_ring_and_a_goal_on_it() -> None:
    with pytest.raises(ValueError, match="2 x 2"):
        long_ring_map(1, 3, 1)
    with pytest.raises(ValueError, match="goal_steps"):
        long_ring_map(2, 3, 6)


def test_bins_are_half_open_and_the_last_one_closed() -> None:
    assert bin_of(1.1) == 0 and bin_of(1.2499) == 0 and bin_of(1.25) == 1
    assert bin_of(2.0) == 4 and bin_of(5.0) == len(command_cost.EDGES) - 2
    assert bin_of(1.05) is None and bin_of(5.01) is None


def test_the_trials_of_a_bin_spread_over_the_maps_and_cycle() -> None:
    cands = [Candidate("a", 1, "x", 13.0, 10.0), Candidate("a", 2, "y", 13.5, 10.0),
             Candidate("b", 3, "z", 14.0, 10.0), Candidate("c", 4, "w", 30.0, 10.0)]
    bins = trials_of_bins(cands, 5)
    assert [(c.map, c.via) for c in bins[1]] == [("a", 1), ("b", 3), ("a", 2), ("a", 1),
                                                 ("b", 3)]
    assert [c.via for c in bins[6]] == [4] * 5 and bins[0] == []


def test_a_quick_run_reports_every_setting_and_bin_with_its_prediction(tmp_path: Path) -> None:
    assert EXPERIMENTS[command_cost.NAME] is command_cost.run and command_cost.NAME in MAPS
    result = command_cost.run(Context(out=tmp_path, seeds=2, quick=True))
    res = rounded(result.results)
    json.dumps(res, allow_nan=False)  # results.json holds it
    assert set(res["curves"]) == set(command_cost.VARIANTS)
    for label, rows in res["curves"].items():
        assert len(rows) == len(command_cost.EDGES) - 1
        finite = math.isfinite(command_cost.VARIANTS[label])
        assert all((r["as_predicted"] is None) != finite for r in rows)
    assert res["trials_with_a_prediction"] > 0 and res["price"] == {}
    assert (tmp_path / "command_cost.png").stat().st_size > 0
    assert "kept iff factor < m" in result.markdown
