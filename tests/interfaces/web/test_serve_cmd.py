"""``varauto serve``: bad input is one line and exit code 2, before any server starts."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.interfaces.cli.serve_cmd import default_db


@pytest.mark.parametrize(
    "args, message",
    [(["serve", "atlantis"], "atlantis"), (["serve", "--robot", "flying"], "flying"),
     (["serve", "--speed", "0"], "--speed")],
)
def test_bad_input_exits_2_naming_it(args: list[str], message: str) -> None:
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2 and message in result.output


def test_the_default_database_is_in_the_users_data_folder(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_db() == tmp_path / "varauto" / "sessions.sqlite"
