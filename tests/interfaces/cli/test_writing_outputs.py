"""Every command that writes a file reports a write that fails as one line naming the file
and the OS's reason, exit code 2, never a traceback, and leaves nothing half-written."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app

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
    result = runner.invoke(app, args)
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
