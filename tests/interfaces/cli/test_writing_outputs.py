"""Every command that writes a file reports a write that fails as one line naming the file
and the OS's reason, exit code 2, never a traceback, and leaves nothing half-written."""

from __future__ import annotations

import errno
import json
import os
import select
import socket
import stat
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner, Result

from varauto.interfaces.cli.app import app
from varauto.maps import load_map

runner = CliRunner()
FULL = os.strerror(errno.ENOSPC)
PLAN = ["plan", "loop", "--from", "west", "--to", "hall-w"]
RUN = ["run", "loop", "--agent"]
TRAIN = ["train", "loop", "--episodes", "1"]
NAMESPACES = ("varauto/namespace_metadata.json", "varauto/loop/namespace_metadata.json")
"""What Minari writes in its namespace folders before a dataset (not part of it)."""


def writers(d: Path, agent: Path) -> dict[str, tuple[list[str], Path, tuple[str, ...]]]:
    """Every command and option that writes, as ``(arguments, what the error names, files
    that may stay)``, writing into the folder ``d``; ``agent`` is an agent file, and the
    sweep file ``sweep.yaml`` beside it."""
    o, sweep = d / "o", agent.with_name("sweep.yaml")
    return {
        "train --json": ([*TRAIN, "--json", str(o)], o, ()),
        "train --save": ([*TRAIN, "--save", str(o)], o, ()),
        "run --json": ([*RUN, str(agent), "--json", str(o)], o, ()),
        "run --png": ([*RUN, str(agent), "--png", str(o)], o, ()),
        "plan --json": ([*PLAN, "--json", str(o)], o, ()),
        "plan --png": ([*PLAN, "--png", str(o)], o, ()),
        "maps render --out": (["maps", "render", "loop", "--out", str(o)], o, ()),
        "maps check --json": (["maps", "check", "loop", "--json", str(o)], o, ()),
        "maps topology --out": (["maps", "topology", "loop", "--out", f"{o}.yaml"],
                                d / "o.pgm", ()),  # the image is written first
        "export minari --out": (["export", "minari", str(agent), "--out", str(d), "--episodes",
                                 "2"], d / "varauto" / "loop" / "agent-explore-v0", NAMESPACES),
        "reproduce --out": (["reproduce", "task-modification", "--quick", "--seeds", "1",
                             "--backend", "serial", "--out", str(o)], o, ()),
        "sweep --out": (["sweep", str(sweep), "--backend", "serial", "--out", str(o)], o,
                        ("o/results.csv",)),  # the runs that finished: a sweep resumes
    }


WRITERS = list(writers(Path("d"), Path("agent.json")))


@pytest.fixture(scope="module")
def agent(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An agent file of the built-in ``loop`` map, for ``run`` and ``export``."""
    path = tmp_path_factory.mktemp("agent") / "agent.json"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VARAUTO_CACHE_DIR", str(path.parent / "cache"))
        result = runner.invoke(app, ["train", "loop", "--episodes", "3", "--save", str(path)])
    assert result.exit_code == 0, result.output
    path.with_name("sweep.yaml").write_text("maps: [loop]\nepisodes: 2\nseeds: 1\n")
    return path


@pytest.fixture(autouse=True)
def _cache(agent: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(agent.parent / "cache"))


def no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, FULL)


@pytest.fixture
def full_disk(monkeypatch: pytest.MonkeyPatch) -> None:
    """A disk that takes no more data: every file written to disk fails with ENOSPC when
    its data is flushed (``os.fsync``), and so does the HDF5 file of a Minari dataset."""
    monkeypatch.setattr(os, "fsync", no_space)
    h5py = pytest.importorskip("h5py")

    def h5_full(name, *args, **kwargs):  # what h5py raises: errno 28 and a long message
        raise OSError(errno.ENOSPC, f"Unable to synchronously create file (file write "
                      f"failed: filename = '{name}', errno = 28, error message = '{FULL}')")

    monkeypatch.setattr(h5py, "File", h5_full)


def one_error_line(args: list[str]) -> str:
    return error_line_of(runner.invoke(app, args), args)


def error_line_of(result: Result, args: list[str]) -> str:
    """The one ``error:`` line of a command that exited 2, with no traceback."""
    lines = [line for line in result.output.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error:")]
    assert result.exit_code == 2, (args, result.output, result.exception)
    assert "Traceback" not in result.output and len(errors) == 1, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), result.exception
    return errors[0]


@pytest.mark.parametrize("writer", WRITERS)
def test_a_full_disk_is_one_line_naming_the_file_and_the_reason(
        writer: str, agent: Path, tmp_path: Path, full_disk: None) -> None:
    if writer.startswith("export"):
        pytest.importorskip("minari")
    args, named, kept = writers(tmp_path, agent)[writer]
    line = one_error_line(args)
    assert line.startswith(f"error: {named}") and line.endswith(f": {FULL}"), line
    left = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()}
    assert left <= set(kept)  # no temporary file, no half-written file or dataset
    assert not named.is_file()


FILE_WRITERS = [w for w in WRITERS if w.split()[0] in ("train", "run", "plan", "maps")]
"""The writers of one file, the one named after their option."""
KINDS = ("fifo", "symlink", "null device", "full device", "socket")


def device(path: Path, name: str) -> Path:
    """A character device at ``path`` (root: a new node of ``/dev/<name>``, so a write that
    replaced it would harm no other program) or, for other users, ``/dev/<name>`` itself."""
    real = os.stat(f"/dev/{name}")
    if os.geteuid() != 0:
        return Path("/dev", name)
    os.mknod(path, 0o666 | stat.S_IFCHR, real.st_rdev)
    return path


@contextmanager
def fifo_reader(path: Path) -> Iterator[bytearray]:
    """A FIFO at ``path`` and a thread that reads everything written into it."""
    os.mkfifo(path)
    fd = os.open(path, os.O_RDWR | os.O_NONBLOCK)  # a reader from now on: no writer blocks
    got, stop = bytearray(), threading.Event()

    def drain() -> None:
        with suppress(BlockingIOError):
            while chunk := os.read(fd, 1 << 16):
                got.extend(chunk)

    def read() -> None:
        while not stop.is_set():
            if select.select([fd], [], [], 0.05)[0]:
                drain()
        drain()  # whatever the writer left in the pipe before it returned

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        yield got
    finally:
        stop.set()
        reader.join(60)
        drain()  # and once more here, should the thread have been slow to end
        os.close(fd)


def a_file_of_its_kind(data: bytes) -> bool:
    """A PNG, or a JSON or YAML document of the outputs (not empty, not cut)."""
    return data.startswith(b"\x89PNG\r\n\x1a\n") or bool(yaml.safe_load(data))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("writer", FILE_WRITERS)
def test_a_target_that_is_no_regular_file_is_written_into_never_replaced(
        writer: str, kind: str, agent: Path, tmp_path: Path) -> None:
    topology = writer == "maps topology --out"
    args, named, _ = writers(tmp_path, agent)[writer]
    target = Path(args[-1])
    if kind == "symlink":  # the file it points to is replaced, in that file's folder
        (tmp_path / "real").mkdir()
        pointed = tmp_path / "real" / target.name
        target.symlink_to(pointed)
        result = runner.invoke(app, args)
        assert result.exit_code == 0, result.output
        assert target.is_symlink() and target.resolve() == pointed
        assert a_file_of_its_kind(pointed.read_bytes())
        if topology:  # its image beside the file the link points to: that file loads
            assert set(load_map("loop").via_points) <= set(load_map(pointed).via_points)
        assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["real", target.name])
        return
    if kind == "socket":  # neither a file nor written into: refused before any work
        with socket.socket(socket.AF_UNIX) as server:
            server.bind(str(target))
            line = one_error_line(args)
        assert line.startswith(f"error: {target}: ") and line.endswith("is a socket; name a file")
        assert stat.S_ISSOCK(os.lstat(target).st_mode)
        return
    if kind == "fifo":
        with fifo_reader(target) as got:
            result = runner.invoke(app, args)
        assert stat.S_ISFIFO(os.lstat(target).st_mode)
    else:
        target = device(target, kind.split()[0])
        args[-1] = str(target)
        result = runner.invoke(app, args)
        assert stat.S_ISCHR(os.lstat(target).st_mode)
    if topology:  # a map is files side by side: only a file will do
        line = error_line_of(result, args)
        assert line.startswith(f"error: {target}: --out: is a ") and "name a file" in line
        assert not any(p.suffix == ".pgm" for p in tmp_path.iterdir())
    elif kind == "full device":
        line = error_line_of(result, args)
        assert line == f"error: {target}: cannot write: {FULL}"
    else:
        assert result.exit_code == 0, result.output
        assert kind != "fifo" or a_file_of_its_kind(bytes(got))
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_dev_fd_1_is_the_commands_own_output(tmp_path: Path) -> None:
    """``--json /dev/fd/1`` with standard output redirected to a file: the JSON goes into
    that file through the command's own descriptor, then the summary line, neither over
    the other (a new descriptor of the file would write from its start again)."""
    out = tmp_path / "stdout.txt"
    with out.open("wb") as stdout:
        done = subprocess.run([sys.executable, "-m", "varauto", *PLAN, "--json", "/dev/fd/1"],
                              stdout=stdout, stderr=subprocess.PIPE, text=True, timeout=300,
                              env={**os.environ, "VARAUTO_CACHE_DIR": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    text = out.read_text()
    doc, end = json.JSONDecoder().raw_decode(text)
    assert doc["route"] == ["west", "hall-w"] and text[end:].strip().startswith("west -> hall-w")


def ctrl_c(*args, **kwargs):
    raise KeyboardInterrupt


@pytest.fixture
def interrupted(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C at the moment a file is complete but not yet in place (its rename), and when
    Minari opens a dataset's HDF5 file."""
    monkeypatch.setattr(os, "replace", ctrl_c)
    h5py = pytest.importorskip("h5py")
    monkeypatch.setattr(h5py, "File", ctrl_c)


@pytest.mark.parametrize("writer", [*WRITERS, "plan, its field cache"])
def test_an_interrupted_write_leaves_no_temporary_file(
        writer: str, agent: Path, tmp_path: Path, interrupted: None,
        monkeypatch: pytest.MonkeyPatch) -> None:
    if writer.startswith("export"):
        pytest.importorskip("minari")
    if writer == "plan, its field cache":  # a cold cache: the fields are saved first
        monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
        args, kept = [*PLAN, "--json", str(tmp_path / "o")], ()
    else:
        args, _, kept = writers(tmp_path, agent)[writer]
    result = runner.invoke(app, args)
    assert result.exit_code != 0 and not isinstance(result.exception, OSError), result.output
    left = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()}
    assert left <= set(kept)
