"""The constraints file pins every dependency the package declares (make install uses it)."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _name(requirement: str) -> str:
    return re.split(r"[\[<>=!~; ]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def test_every_declared_dependency_is_pinned_to_one_version() -> None:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        declared += extra
    pins = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version and re.fullmatch(r"[0-9][0-9a-z.]*", version), line
            pins[_name(name)] = version
    pinned_here = {_name(r) for r in declared if "==" in r}  # e.g. the cholmod extra
    assert {_name(r) for r in declared} - set(pins) - pinned_here == set()
    assert {"starlette", "uvicorn", "fastapi", "h5py"} <= set(pins)  # transitive ones too


def test_make_install_installs_with_the_constraints() -> None:
    makefile = (ROOT / "Makefile").read_text()
    assert "pip install --quiet -c constraints.txt -e '.[dev,ray]'" in makefile
    assert re.search(r"^\$\(STAMP\): pyproject.toml constraints.txt", makefile, re.M)
