"""The changelog names the package's version as its newest release."""

from __future__ import annotations

import re
from pathlib import Path

import varauto

CHANGELOG = Path(__file__).resolve().parents[1] / "CHANGELOG.md"


def test_the_newest_changelog_entry_is_the_packages_version() -> None:
    versions = re.findall(r"^## (\d+\.\d+\.\d+)\b", CHANGELOG.read_text(encoding="utf-8"), re.M)
    assert versions and versions[0] == varauto.__version__
