"""Ray: ``reproduce`` on a local 2-worker cluster writes the same results.json as in-process."""

from __future__ import annotations

from pathlib import Path

import pytest

from varauto.experiments.backends import BackendSettings, open_backend
from varauto.experiments.runner import reproduce

ray = pytest.importorskip("ray", reason="the ray extra is installed by make install")
pytestmark = pytest.mark.slow


def _die_once(shared: str, item: int) -> int:
    import os

    marker = Path(shared) / f"died-{item}"
    if item == 1 and not marker.exists():
        marker.touch()
        os._exit(1)
    return item + 100


def test_reproduce_on_ray_is_byte_identical_and_survives_a_dead_worker(tmp_path: Path) -> None:
    reproduce("speedup", tmp_path / "here", seeds=6, quick=True)
    with open_backend(BackendSettings(kind="ray", workers=2)) as backend:
        ray_data = reproduce("speedup", tmp_path / "ray", seeds=6, quick=True,
                             backend=BackendSettings(kind="ray", workers=2))
        assert backend.map(_die_once, str(tmp_path), [0, 1, 2]) == [100, 101, 102]
    assert (tmp_path / "died-1").exists()
    assert ray_data["seeds"] == 6
    assert (tmp_path / "ray" / "results.json").read_bytes() == \
        (tmp_path / "here" / "results.json").read_bytes()
    assert not ray.is_initialized()
