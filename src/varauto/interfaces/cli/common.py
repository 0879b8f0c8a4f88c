"""What every command shares: bad input as exit code 2, progress bars, atomic JSON output.

The one error style (``error: WHERE: FIELD: reason``, exit code 2) lives in
:mod:`varauto.interfaces.cli.errors`, which the entry point imports without the heavy modules.
Every output file is written by :func:`varauto.outputs.write_output`; a write that fails is
reported by :func:`fail_on_write_error`, one line naming the file and the OS's reason.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Any

import typer

from varauto.interfaces.cli.errors import (  # noqa: F401  (re-exported for the commands)
    BAD_INPUT,
    INTERRUPTED,
    bad_input,
    error_line,
)
from varauto.outputs import OutputError, output_problem, write_output


class RobotKind(StrEnum):
    """The robots of the paper: the wheeled Pioneer 2 and the walking Astro."""

    WHEELED = "wheeled"
    LEGGED = "legged"


class CommandMode(StrEnum):
    """How user commands are used (docs/model.md §3): as guidance, as training, or both."""

    GUIDANCE = "guidance"
    TRAINING = "training"
    FULL = "full"


@contextmanager
def fail_on_bad_input() -> Iterator[None]:
    """Turn bad-input errors into one line each on stderr and exit code 2, never a traceback.

    Map errors carry one problem per line already (``FILE: FIELD: reason``).
    """
    try:
        yield
    except (ValueError, KeyError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        for line in str(message).splitlines() or ["bad input"]:
            typer.echo(f"error: {line}", err=True)
        raise typer.Exit(BAD_INPUT) from None


@contextmanager
def fail_on_write_error() -> Iterator[None]:
    """Turn an output that cannot be written (a full disk, a device that refuses it) into one
    line ``error: FILE: cannot write: REASON`` on stderr and exit code 2, never a traceback.
    """
    try:
        yield
    except OutputError as err:
        typer.echo(error_line(str(err.path), f"cannot write: {err.reason}"), err=True)
        raise typer.Exit(BAD_INPUT) from None


@contextmanager
def progress_bar(label: str, total: int) -> Iterator[Callable[[], None]]:
    """A progress bar on a terminal (stderr), silent otherwise; yields ``advance()``."""
    if not sys.stderr.isatty() or total <= 0:
        yield lambda: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    columns = (
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, transient=True) as progress:
        task = progress.add_task(label, total=total)
        yield lambda: progress.advance(task)


def check_output(*paths: Path | None) -> None:
    """Exit 2 now, before any work, if an output path cannot be written (see
    :func:`output_problem`; ``None`` entries, options not given, are skipped)."""
    for path in map(Path, filter(None, paths)):
        problem = output_problem(path)
        if problem is not None:
            typer.echo(f"error: {path}: {problem}", err=True)
            raise typer.Exit(BAD_INPUT)


def write_json(path: Path, data: Any) -> None:
    """Write strictly valid JSON (no NaN or Infinity) atomically: a reader sees the old file
    or the new one, never half of one; the file gets the user's umask. A write that fails
    exits 2 (:func:`fail_on_write_error`)."""
    check_output(path)
    try:
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    except ValueError:
        typer.echo(f"error: {path}: a result is not finite (NaN or infinity); nothing was "
                   "written", err=True)
        raise typer.Exit(BAD_INPUT) from None
    with fail_on_write_error():
        write_output(path, text.encode("utf-8"))
