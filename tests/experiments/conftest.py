"""Fixtures of the experiment tests: one quick reproduction, shared by every test of it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app

QUICK_SEEDS = 10
"""Seeds of the shared quick run (the speed-up and robustness experiments average over them)."""


@pytest.fixture(scope="session")
def field_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A private controller-field cache for the experiment tests."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(autouse=True)
def _private_cache(field_cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(field_cache))


def run_cli(*args: str) -> Any:
    """``varauto ARGS`` in-process; the result has ``exit_code`` and ``output``."""
    return CliRunner().invoke(app, list(args))


@pytest.fixture
def cli() -> Any:
    """The in-process ``varauto`` runner, for tests that run their own commands."""
    return run_cli


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory: pytest.TempPathFactory, field_cache: Path) -> dict[str, Any]:
    """``varauto reproduce all --quick`` into a fresh folder: its folder, output and results."""
    out = tmp_path_factory.mktemp("reproduce") / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VARAUTO_CACHE_DIR", str(field_cache))
        result = run_cli("reproduce", "all", "--out", str(out), "--quick",
                         "--seeds", str(QUICK_SEEDS))
    assert result.exit_code == 0, result.output
    text = (out / "results.json").read_text(encoding="utf-8")

    def no_constants(name: str) -> None:
        raise ValueError(f"results.json holds {name}, which is not JSON")

    return {"out": out, "output": result.output,
            "results": json.loads(text, parse_constant=no_constants)}
