"""``varauto bench web`` runs end to end and reports every figure (values are not asserted)."""

from __future__ import annotations

from varauto.benchmarks.web import WebBench, run


def test_the_web_benchmark_reports_fps_and_latency_per_client_count() -> None:
    bench = WebBench(clients=(1, 2), seconds=0.5, trials=2, map="mavhome-lab", frame_rounds=1,
                     train_episodes=300)
    report = run(bench)
    assert report["machine"]["cores"] >= 1 and report["targets"] == {"fps": 30.0, "p95_ms": 100.0}
    assert [r["clients"] for r in report["results"]] == [1, 2]
    for r in report["results"]:
        assert r["fps_min"] > 0 and r["fps_mean"] >= r["fps_min"]
        for kind in ("joystick_latency", "subgoal_latency"):
            assert r[kind]["n"] == 2 and r[kind]["p95_ms"] >= r[kind]["p50_ms"] > 0
    cost = report["frame_cost"]
    assert cost["events_logged"] >= 40 and cost["once_us"] > 0 and cost["every_frame_us"] > 0
    assert cost["once_bytes"] < cost["every_frame_bytes"]  # 30 events no longer in each frame
    assert cost["live"]["frames"] > 0 and cost["live"]["once_us"] > 0
    assert cost["all_parts_bytes"] > cost["once_bytes"]  # a still frame carries no slow part
    job = report["train_job"]
    assert job["episodes"] == 300 and job["seconds"] > 0 and job["frames"] >= 0
    assert job["targets"] == {"episodes": 100_000, "seconds": 3.0, "gap_ms": 100.0}
