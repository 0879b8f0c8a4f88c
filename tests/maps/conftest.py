"""Fixtures for the map tests: write a map document into a temporary folder."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml


@pytest.fixture
def map_file(tmp_path: Path) -> Callable[..., Path]:
    """``map_file(doc_or_text, name="map.yaml") -> Path`` writes a map file and returns it."""

    def write(doc: dict[str, Any] | str, name: str = "map.yaml") -> Path:
        path = tmp_path / name
        text = doc if isinstance(doc, str) else yaml.safe_dump(doc, sort_keys=False)
        path.write_text(text, encoding="utf-8")
        return path

    return write
