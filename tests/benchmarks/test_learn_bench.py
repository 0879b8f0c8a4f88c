"""``varauto bench learn --quick``: every built-in map's task is learned, the report is complete."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.interfaces.cli.bench_cmd import learn_rows


def test_quick_learning_benchmark_learns_every_builtin_task(tmp_path, monkeypatch):
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "bench.json"
    result = CliRunner().invoke(app, ["bench", "learn", "--quick", "--json", str(out)])
    assert result.exit_code == 0, result.output
    report = json.loads(out.read_text())
    assert report["quick"] is True and {"cpu", "cores"} <= set(report["machine"])
    assert set(report["graphs"]) == {"office", "loop", "mavhome-lab"}
    for g in report["graphs"].values():
        assert g["learner"]["update_per_s"] > 0 and g["batch"]["update_per_s"] > 0
        assert g["learn"]["failed"] == 0 and g["learn"]["median_episodes"] >= 1
    assert report["loops"]["unbounded"]["cases_with_a_loop"] > 0
    ref = report["reference"]
    assert ref["graph"] == "office"
    for key in ("standard_python_updates_per_s", "standard_numba_updates_per_s",
                "standard_numpy_updates_per_s", "qlearner_updates_per_s",
                "qlearner_record_updates_per_s", "bounded_python_updates_per_s",
                "batch_updates_per_s", "train_decisions_per_s"):
        assert ref[key] > 0
    assert len(ref["load_average"]) == 2
    assert set(report["targets_met"]) == set(report["targets"])
    rows = {label: verdict for label, _, verdict in learn_rows(report)}
    assert rows["office: whole decisions in train, same run"].split()[-1] in ("met", "missed")
    verdict = rows["office: QLearner.update(record=False), bounds on, same run"]
    assert verdict.split()[-1] in ("met", "missed")
    assert "reference" in result.output and ("met" in result.output or "missed" in result.output)
