"""What every command shares: output paths are checked before any work is done."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from varauto.interfaces.cli.app import app


def test_a_folder_or_a_missing_folder_as_json_output_exits_2_before_work(tmp_path: Path) -> None:
    runner = CliRunner()
    for out, why in ((tmp_path, "is a folder"), (tmp_path / "no" / "b.json", "does not exist")):
        result = runner.invoke(app, ["bench", "learn", "--quick", "--json", str(out)])
        assert result.exit_code == 2 and why in result.output
        assert "Learning" not in result.output  # refused before the benchmark ran
