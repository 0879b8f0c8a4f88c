"""Backends: the same results in the same order everywhere; a dead worker loses no run."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from varauto.experiments.backends import BackendSettings, LocalBackend, SerialBackend, open_backend


def _square(shared: int, item: int) -> int:
    return shared + item * item


def _die_once(shared: str, item: int) -> int:
    """Kills its own worker process the first time it sees item 3 (a marker file remembers)."""
    marker = Path(shared) / f"died-{item}"
    if item == 3 and not marker.exists():
        marker.touch()
        os._exit(1)
    (Path(shared) / f"ran-{item}-{os.getpid()}").touch()
    return item * 10


def test_serial_and_local_return_results_in_item_order_and_report_each_once() -> None:
    items = list(range(23))
    seen: list[int] = []
    local = LocalBackend(2).map(_square, 7, items, on_result=lambda i, r: seen.append(i))
    assert local == SerialBackend().map(_square, 7, items) == [7 + i * i for i in items]
    assert sorted(seen) == items


def test_a_worker_that_dies_has_its_runs_run_again_none_lost_none_twice(tmp_path: Path) -> None:
    results: dict[int, int] = {}

    def keep(i: int, r: int) -> None:
        assert i not in results, f"item {i} reported twice"
        results[i] = r

    out = LocalBackend(2, retries=2).map(_die_once, str(tmp_path), list(range(8)), on_result=keep)
    assert out == [i * 10 for i in range(8)]
    assert results == dict(enumerate(out))
    assert (tmp_path / "died-3").exists()


def test_a_run_that_always_kills_its_worker_is_reported_not_lost_silently(tmp_path: Path) -> None:
    with pytest.raises(RuntimeError, match="lost: their worker died 1 times"):
        LocalBackend(2, retries=0).map(_die_once, str(tmp_path), [3])


@pytest.mark.parametrize("kwargs, message", [
    ({"kind": "cloud"}, "--backend 'cloud': choose one of serial, local, ray"),
    ({"workers": 0}, "--workers 0: must be an integer >= 1"),
    ({"kind": "local", "address": "10.0.0.1:6379"}, "--address: only with --backend ray"),
])
def test_bad_backend_settings_name_the_option(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        BackendSettings(**kwargs)


def test_one_local_worker_runs_in_this_process() -> None:
    with open_backend(BackendSettings(kind="local", workers=1)) as backend:
        assert isinstance(backend, SerialBackend)


def test_the_backends_benchmark_reports_runs_per_s_and_equal_results(monkeypatch) -> None:
    from varauto.benchmarks import backends as bench

    monkeypatch.setattr(bench, "CASES", bench.CASES[:3])  # Ray's own test is test_ray_backend
    report = bench.run(runs=4, episodes=5)
    assert [r["backend"] for r in report["results"]] == ["serial", "local, 1 worker",
                                                         "local, 2 workers"]
    assert all(r["same_results"] and r["runs_per_s"] > 0 for r in report["results"])
    assert report["results"][0]["speedup_over_serial"] == 1.0
