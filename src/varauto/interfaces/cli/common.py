"""What every command shares: bad input as exit code 2, progress bars, atomic JSON output.

One error style for every command: a single line ``error: WHERE: FIELD: reason`` on stderr
(WHERE a file or an option, FIELD left out when there is none) and exit code 2, never a
traceback; :func:`run_app` gives click's own usage errors the same shape.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Any

import typer

click = sys.modules[typer.BadParameter.__module__]
"""Click's exceptions as this typer raises them (newer typer vendors its own click)."""

BAD_INPUT = 2
"""Exit code for bad input (a file, a field, an option); 1 means "could not do it"."""
INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT, as shells report it)."""


class RobotKind(StrEnum):
    """The robots of the paper: the wheeled Pioneer 2 and the walking Astro."""

    WHEELED = "wheeled"
    LEGGED = "legged"


class CommandMode(StrEnum):
    """How user commands are used (docs/model.md §3): as guidance, as training, or both."""

    GUIDANCE = "guidance"
    TRAINING = "training"
    FULL = "full"


def error_line(where: str, reason: str, field: str | None = None) -> str:
    """The one error style: ``error: WHERE: FIELD: reason`` (``FIELD`` only when given)."""
    return f"error: {where}: {field}: {reason}" if field else f"error: {where}: {reason}"


def bad_input(where: str, reason: str, field: str | None = None) -> typer.Exit:
    """Print :func:`error_line` on stderr and return the exit (code 2) to ``raise``."""
    typer.echo(error_line(where, reason, field), err=True)
    return typer.Exit(BAD_INPUT)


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


def output_problem(path: Path) -> str | None:
    """Why ``path`` cannot be written as an output file, or ``None``: a folder, a missing
    folder, or a folder this process cannot create a file in (read-only, ``/proc``, ...)."""
    path = Path(path)
    if path.is_dir():
        return "is a folder; name a file"
    if not path.parent.is_dir():
        return f"folder {path.parent} does not exist"
    try:
        fd, probe = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".probe")
    except OSError as err:
        return f"cannot write in folder {path.parent} ({err.strerror or err})"
    os.close(fd)
    os.unlink(probe)
    return None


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
    or the new one, never half of one; the file gets the user's umask."""
    check_output(path)
    try:
        text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    except ValueError:
        typer.echo(f"error: {path}: a result is not finite (NaN or infinity); nothing was "
                   "written", err=True)
        raise typer.Exit(BAD_INPUT) from None
    from varauto.maps.writer import atomic_write_bytes  # not at import: keeps --help fast

    atomic_write_bytes(Path(path), text.encode("utf-8"))


def usage_error_line(exc: Any) -> str:
    """Click's usage error (an unknown option, a bad choice, a missing value) as one line."""
    where: str | None = None
    if isinstance(exc, click.NoSuchOption):
        where, reason = exc.option_name, "no such option"
        if exc.possibilities:
            reason += f" (did you mean {', '.join(sorted(exc.possibilities))}?)"
    elif isinstance(exc, click.BadParameter):
        where = _param_name(exc.param, exc.param_hint)
        missing = isinstance(exc, click.MissingParameter)
        reason = "missing: it is required" if missing else exc.message
    else:
        reason = exc.message
    reason = " ".join(str(reason).split()).rstrip(".").removeprefix("Value error, ")
    command = exc.ctx.command_path if exc.ctx is not None else "varauto"
    hint = f" (see {command} --help)"
    reason = reason or "bad usage"
    return error_line(where, reason + hint) if where else f"error: {reason}{hint}"


def _param_name(param: Any, hint: Any) -> str | None:
    if param is None:
        return hint if isinstance(hint, str) else ("/".join(hint) if hint else None)
    if not param.opts or param.param_type_name == "argument":
        return param.metavar or (param.name or "argument").upper()
    longs = [opt for opt in param.opts if opt.startswith("--")]
    return (longs or param.opts)[0]


def _hide_flag_types() -> None:
    """Show no ``<bool>`` type after a flag (``--quick``, ``--help``) in ``--help``."""
    option = getattr(typer.core, "TyperOption", None)
    shown = getattr(option, "display_type_rich", None)
    if shown is None or getattr(shown, "_varauto", False):
        return

    def display_type_rich(self: Any, ctx: Any) -> str | None:
        return None if self.is_flag and self.metavar is None else shown(self, ctx)

    display_type_rich._varauto = True  # type: ignore[attr-defined]
    option.display_type_rich = display_type_rich


def run_app(app: typer.Typer, args: Sequence[str] | None = None) -> None:
    """Run the CLI with one error style: usage errors are one ``error:`` line, exit code 2."""
    _hide_flag_types()
    try:
        code = app(args=list(args) if args is not None else None, prog_name="varauto",
                   standalone_mode=False)  # fmt: skip
    except click.NoArgsIsHelpError as exc:
        exc.show()
        raise SystemExit(BAD_INPUT) from None
    except click.UsageError as exc:
        typer.echo(usage_error_line(exc), err=True)
        raise SystemExit(BAD_INPUT) from None
    except click.ClickException as exc:
        typer.echo(f"error: {exc.format_message()}", err=True)
        raise SystemExit(exc.exit_code) from None
    except typer.Abort:
        typer.echo("interrupted", err=True)
        raise SystemExit(INTERRUPTED) from None
    raise SystemExit(code if isinstance(code, int) else 0)
