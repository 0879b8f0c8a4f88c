"""The learning benchmark's report has its fields (figures are measured, never asserted)."""

from __future__ import annotations

import json

from varauto.benchmarks.learn import run
from varauto.learning.synthetic import grid_graph


def test_quick_report_has_every_section() -> None:
    lines: list[str] = []
    report = run(quick=True, graphs={"grid": grid_graph(2, 3)}, progress=lines.append)
    json.dumps(report)  # JSON-able, as `varauto bench learn --json` writes it
    assert {"cpu", "cores"} <= report["machine"].keys()
    grid = report["graphs"]["grid"]
    assert grid["states"] == 6 and grid["actions"] == 14
    assert grid["learner"]["update_per_s"] > 0 and grid["batch"]["update_per_s"] > 0
    assert len(grid["learn"]["episodes"]) == 1 and grid["learn"]["failed"] in (0, 1)
    assert {"unbounded", "bounds, no margin", "bounds, margin"} <= set(report["loops"])
    assert any(line.startswith("grid:") for line in lines)
