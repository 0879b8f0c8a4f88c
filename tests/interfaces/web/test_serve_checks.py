"""``varauto serve`` checks the address before printing a URL: busy port, bad host, --db folder."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.interfaces.cli.serve_cmd import listen_socket


def _busy_port() -> tuple[socket.socket, int]:
    holder = socket.socket()
    holder.bind(("127.0.0.1", 0))
    holder.listen()
    return holder, holder.getsockname()[1]


@pytest.mark.slow
def test_a_busy_port_exits_2_with_one_line_naming_it_and_no_url(tmp_path) -> None:
    holder, port = _busy_port()
    try:
        done = subprocess.run(
            [sys.executable, "-m", "varauto", "serve", "loop", "--port", str(port),
             "--db", str(tmp_path / "s.sqlite")],
            capture_output=True, text=True, timeout=120,
        )
    finally:
        holder.close()
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and done.stdout == "" and len(lines) == 1
    assert lines[0] == (
        f"error: 127.0.0.1:{port}: --port: port {port} is in use by another program; "
        f"choose a free one with --port (e.g. --port {port + 1})"
    )


@pytest.mark.parametrize("host", ["999.1.1.1", "not a host", ""])
def test_an_invalid_host_exits_2_naming_it(host: str, tmp_path) -> None:
    result = CliRunner().invoke(app, ["serve", "loop", "--host", host,
                                      "--db", str(tmp_path / "s.sqlite")])
    assert result.exit_code == 2 and "--host" in result.output and "http://" not in result.output


def test_an_address_of_another_machine_is_refused() -> None:
    with pytest.raises(Exception) as caught:  # typer.Exit(2) after the error line
        listen_socket("192.0.2.1", 8000)  # TEST-NET-1: never an address of this machine
    assert getattr(caught.value, "exit_code", None) == 2


def test_a_db_in_a_missing_folder_exits_2_and_creates_nothing(tmp_path) -> None:
    db = tmp_path / "no" / "such" / "sessions.sqlite"
    result = CliRunner().invoke(app, ["serve", "loop", "--db", str(db)])
    assert result.exit_code == 2
    assert f"{db}: --db: folder {db.parent} does not exist" in result.output
    assert not (tmp_path / "no").exists()


def test_the_default_database_folder_is_created(monkeypatch, tmp_path) -> None:
    from varauto.interfaces.cli import serve_cmd

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    path = serve_cmd._default_folder()
    assert path == tmp_path / "data" / "varauto" / "sessions.sqlite" and path.parent.is_dir()


@pytest.mark.slow
def test_serve_listens_on_the_socket_it_checked(tmp_path) -> None:
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    server = subprocess.Popen(
        [sys.executable, "-m", "varauto", "serve", "loop", "--port", str(port),
         "--db", str(tmp_path / "s.sqlite")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert server.stdout.readline().strip().endswith(f"http://127.0.0.1:{port}/")
        deadline = time.monotonic() + 60
        while True:
            try:
                with socket.create_connection(("127.0.0.1", port), timeout=60) as conn:
                    conn.sendall(b"GET /api/health HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n")
                    assert conn.recv(12).startswith(b"HTTP/1.")
                break
            except ConnectionRefusedError:
                assert time.monotonic() < deadline, "the server never answered"
                time.sleep(0.2)
    finally:
        server.terminate()
        server.wait(timeout=30)
        server.stdout.close()
        server.stderr.close()


def test_the_field_cache_lives_in_the_users_cache_folder(monkeypatch, tmp_path) -> None:
    from varauto.control import cache

    monkeypatch.delenv("VARAUTO_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / "varauto"
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "mine"))
    assert cache.cache_dir() == tmp_path / "mine"
