"""Fixtures of the control tests (map builders live in ``control_testmaps``)."""

from __future__ import annotations

import pytest
from control_testmaps import OFFICE, ascii_map

from varauto.maps.grid import GridMap


@pytest.fixture
def office() -> GridMap:
    return ascii_map(OFFICE)


@pytest.fixture(autouse=True)
def _private_cache(tmp_path, monkeypatch):
    """Every test gets its own field cache directory."""
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
