"""A module's numba cache is dropped when a file it depends on changes (learning/jit_cache.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from varauto.learning.jit_cache import drop_if_stale


@pytest.fixture(autouse=True)
def _default_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)


def test_the_cache_stays_until_a_dependency_changes(tmp_path: Path) -> None:
    module, dep = tmp_path / "runs.py", tmp_path / "kernels.py"
    module.write_text("x = 1\n")
    dep.write_text("y = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    files = [cache / "runs.user_episodes-63.py311.nbi", cache / "runs.user_episodes-63.py311.1.nbc"]
    other = cache / "kernels.learn-264.py311.nbi"  # another module's cache is not touched
    for f in (*files, other):
        f.write_bytes(b"cached")
    assert drop_if_stale(str(module), [str(dep)])  # no stamp yet: dropped, stamped
    assert not any(f.exists() for f in files) and other.exists()
    for f in files:
        f.write_bytes(b"cached")  # numba writes it again
    assert not drop_if_stale(str(module), [str(dep)])
    assert all(f.exists() for f in files)
    dep.write_text("y = 2  # changed\n")
    st = dep.stat()
    os.utime(dep, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert drop_if_stale(str(module), [str(dep)])
    assert not any(f.exists() for f in files) and other.exists()


def test_a_cache_elsewhere_is_left_to_numba(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    module = tmp_path / "runs.py"
    module.write_text("x = 1\n")
    assert not drop_if_stale(str(module), [str(module)])
    assert not (tmp_path / "__pycache__").exists()
