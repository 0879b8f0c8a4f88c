"""What every command shares: bad input as exit code 2, progress bars, atomic JSON output."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import typer

BAD_INPUT = 2
"""Exit code for bad input (a file, a field, an option); 1 means "could not do it"."""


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
    """Exit 2 now, before any work, if an output path cannot be a file: a folder, or in a
    missing one (``None`` entries, options not given, are skipped)."""
    for path in map(Path, filter(None, paths)):
        problem = None
        if path.is_dir():
            problem = "is a folder; name a file"
        elif not path.parent.is_dir():
            problem = f"folder {path.parent} does not exist"
        if problem is not None:
            typer.echo(f"error: {path}: {problem}", err=True)
            raise typer.Exit(BAD_INPUT)


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically: a reader sees the old file or the new one, never half of one."""
    check_output(path)
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
