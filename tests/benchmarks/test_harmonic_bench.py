"""``varauto bench harmonic --quick``: the report has every figure (timings are not asserted)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from varauto.interfaces.cli.app import app


def test_quick_harmonic_benchmark_reports_every_section(tmp_path, monkeypatch):
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "bench.json"
    result = CliRunner().invoke(app, ["bench", "harmonic", "--quick", "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "Harmonic controllers" in result.output
    report = json.loads(out.read_text())
    assert report["quick"] is True
    assert {"cpu", "cores", "ram_gib"} <= set(report["machine"])
    for row in report["small"]:
        assert {"via_fields_s", "one_factorisation_s", "per_goal_s", "speedup"} <= set(row)
        assert row["max_rel_diff"] < 1e-10  # one factorisation gives the per-goal fields
    large = report["large"]
    assert {"factorise_s", "solve_s", "total_s", "per_extra_via_s"} <= set(large)
    for check in large["checks"]:
        assert check["discrete_reach_fraction"] == 1.0
        assert check["descent_reach_fraction"] == 1.0
        assert 0.0 <= check["paper_stuck_fraction"] <= 1.0
    assert {"total_s", "peak_rss_gib", "unknowns"} <= set(report["huge"])
    assert report["huge"]["discrete_reach_fraction"] == 1.0
    for row in report["cache"]:
        assert {"cold_s", "warm_s", "file_mib"} <= set(row)
    building = report["building"]
    assert {"backend", "seconds", "superlu_seconds"} <= set(building)
    assert building["backend"] == report["large"]["backend"]
    assert building["met"] == (building["superlu_seconds"] / building["seconds"] >= 1.8)
    rounds = {r["backend"]: r["total_s"] for r in large["rounds"]}  # one round when quick
    assert set(rounds) == {large["backend"], "superlu"}
    assert (building["seconds"], building["superlu_seconds"]) == (
        rounds[large["backend"]], rounds["superlu"])
    snake = report["serpentine"]
    assert snake["below_float64_fraction"] > 0.0  # the quick serpentine underflows float64
    assert snake["discrete_reach_fraction"] == 1.0 and snake["planned"]
    assert "met" in result.output or "missed" in result.output
