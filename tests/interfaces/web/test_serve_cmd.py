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


@pytest.mark.parametrize("port", ["0", "70000", "-1"])
def test_a_port_out_of_range_exits_2_naming_it(port: str) -> None:
    result = CliRunner().invoke(app, ["serve", "--port", port])
    assert result.exit_code == 2 and "--port" in result.output and "Traceback" not in result.output


def test_an_unusable_database_exits_2_before_serving(tmp_path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for db in (tmp_path, blocker / "sessions.sqlite"):
        result = CliRunner().invoke(app, ["serve", "--db", str(db)])
        assert result.exit_code == 2 and "--db" in result.output and str(db) in result.output
