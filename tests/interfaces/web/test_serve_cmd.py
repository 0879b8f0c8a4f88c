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


LONG = "a-token-of-32-characters-exactly"


@pytest.fixture
def started(monkeypatch, tmp_path):
    """Runs ``varauto serve loop --host 0.0.0.0 ...``, stopped where it would serve."""
    import socket

    import uvicorn

    from varauto.interfaces.cli import serve_cmd

    class NoServer:
        def __init__(self, config) -> None:
            pass

        def run(self, sockets) -> None:
            pass

    monkeypatch.setattr(uvicorn, "Server", NoServer)
    monkeypatch.setattr(serve_cmd, "listen_socket", lambda host, port: socket.socket())
    monkeypatch.delenv("VARAUTO_TOKEN", raising=False)

    def start(*args: str, env: dict[str, str] | None = None):
        command = ["serve", "loop", "--host", "0.0.0.0", "--db", str(tmp_path / "s.sqlite")]
        return CliRunner().invoke(app, [*command, *args], env=env)

    return start


def test_a_short_token_is_served_with_one_warning_line(started) -> None:
    result = started("--token", "abc123")
    assert result.exit_code == 0, result.output
    assert "?token=abc123" in result.stdout
    (line,) = result.stderr.splitlines()
    assert line.startswith("warning: --token: 6 characters") and "16" in line


def test_a_long_token_gets_no_warning(started) -> None:
    result = started("--token", LONG)
    assert result.exit_code == 0 and f"?token={LONG}" in result.stdout
    assert "warning" not in result.stderr


def test_the_token_is_read_from_varauto_token(started) -> None:
    result = started(env={"VARAUTO_TOKEN": LONG})
    assert result.exit_code == 0 and f"?token={LONG}" in result.stdout


def test_the_token_is_read_from_the_first_line_of_a_token_file(started, tmp_path) -> None:
    path = tmp_path / "token"
    path.write_text(f"  {LONG} \nnot this line\n")
    result = started("--token-file", str(path), env={"VARAUTO_TOKEN": "from-the-environment"})
    assert result.exit_code == 0, result.output
    assert f"?token={LONG}" in result.stdout and "warning" not in result.stderr
    path.write_text("short\n")
    short = started("--token-file", str(path))
    assert short.exit_code == 0 and short.stderr.startswith(f"warning: {path}: 5 characters")


@pytest.mark.parametrize("content", ["", "\n", "   \nsecond line\n", None, b"\xff\xfe\n"],
                         ids=["empty", "blank", "blank-first-line", "missing", "not-utf8"])
def test_an_empty_or_unreadable_token_file_exits_2_in_one_line(started, tmp_path, content):
    path = tmp_path / "token"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    result = started("--token-file", str(path))
    assert result.exit_code == 2 and "http://" not in result.stdout
    (line,) = result.stderr.splitlines()
    assert line.startswith(f"error: {path}: --token-file: ")


def test_a_token_file_that_is_a_folder_exits_2(started, tmp_path) -> None:
    result = started("--token-file", str(tmp_path))
    assert result.exit_code == 2 and f"error: {tmp_path}: --token-file: " in result.stderr


def test_token_and_token_file_together_exit_2(started, tmp_path) -> None:
    path = tmp_path / "token"
    path.write_text(LONG)
    result = started("--token", LONG, "--token-file", str(path))
    assert result.exit_code == 2 and "--token-file" in result.stderr
    assert len(result.stderr.splitlines()) == 1


def test_an_empty_token_exits_2(started) -> None:
    result = started("--token", "")
    assert result.exit_code == 2 and result.stderr.startswith("error: --token: ")


def test_a_token_with_url_characters_is_printed_escaped(started) -> None:
    result = started("--token", "a&b#c d/e%f+ghijklmnop")
    assert result.exit_code == 0, result.output
    assert "?token=a%26b%23c%20d%2Fe%25f%2Bghijklmnop" in result.stdout
