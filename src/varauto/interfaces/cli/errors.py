"""One error style for every command, and the entry point that applies it.

A single line ``error: WHERE: FIELD: reason`` on stderr (WHERE a file or an option, FIELD
left out when there is none) and exit code 2, never a traceback; :func:`run_app` gives
click's own usage errors (an unknown option, a bad choice, a missing value) the same shape.
This module imports typer only, so ``varauto --help`` stays quick (docs/benchmarks.md).
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Sequence
from typing import Any

import typer

BAD_INPUT = 2
"""Exit code for bad input (a file, a field, an option); 1 means "could not do it"."""
INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT, as shells report it)."""

click = sys.modules[typer.BadParameter.__module__]
"""Click's exceptions as this typer raises them (newer typer vendors its own click)."""


def error_line(where: str, reason: str, field: str | None = None) -> str:
    """The one error style: ``error: WHERE: FIELD: reason`` (``FIELD`` only when given)."""
    return f"error: {where}: {field}: {reason}" if field else f"error: {where}: {reason}"


def bad_input(where: str, reason: str, field: str | None = None) -> typer.Exit:
    """Print :func:`error_line` on stderr and return the exit (code 2) to ``raise``."""
    typer.echo(error_line(where, reason, field), err=True)
    return typer.Exit(BAD_INPUT)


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
        reason = str(exc.message).rstrip(".") + _close_command(exc)
    reason = " ".join(str(reason).split()).rstrip(".").removeprefix("Value error, ")
    command = exc.ctx.command_path if exc.ctx is not None else "varauto"
    hint = f" (see {command} --help)"
    reason = reason or "bad usage"
    return error_line(where, reason + hint) if where else f"error: {reason}{hint}"


def _close_command(exc: Any) -> str:
    """`` (did you mean 'train'?)`` for an unknown command close to a real one, else ``''``."""
    ctx = exc.ctx
    given = str(exc.message).removeprefix("No such command ").strip("'\". ")
    if ctx is None or not str(exc.message).startswith("No such command") \
            or "Did you mean" in str(exc.message):
        return ""
    list_commands = getattr(ctx.command, "list_commands", None)
    names = list_commands(ctx) if list_commands is not None else []
    close = difflib.get_close_matches(given, names, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _param_name(param: Any, hint: Any) -> str | None:
    if param is None:
        return hint if isinstance(hint, str) else ("/".join(hint) if hint else None)
    if not param.opts or param.param_type_name == "argument":
        return param.metavar or (param.name or "argument").upper()
    longs = [opt for opt in param.opts if opt.startswith("--")]
    return (longs or param.opts)[0]


def _readable_types() -> None:
    """``--help`` names each value's kind in words, not as Python types: no type after a flag
    (``--quick``), TEXT, INTEGER, NUMBER or PATH instead of ``<str>``, ``<int range>``,
    ``<float>``, ``<path>`` and ``<list[str]>``, choices as ``wheeled|legged``, and an
    argument only by its name (``MAP``)."""
    for cls in (getattr(typer.core, "TyperOption", None),
                getattr(typer.core, "TyperArgument", None)):
        shown = getattr(cls, "display_type_rich", None)
        if cls is None or shown is None or getattr(shown, "_varauto", False):
            continue

        def display_type_rich(self: Any, ctx: Any, _shown: Any = shown) -> str | None:
            if getattr(self, "is_flag", False) and self.metavar is None:
                return None
            if self.metavar is not None:  # an argument shows it as its name already
                return None if self.param_type_name == "argument" else self.metavar
            label = _shown(self, ctx)
            return None if label is None else _word(str(label).removeprefix("<").removesuffix(">"))

        display_type_rich._varauto = True  # type: ignore[attr-defined]
        cls.display_type_rich = display_type_rich


_WORDS = {"str": "TEXT", "int": "INTEGER", "int range": "INTEGER", "float": "NUMBER",
          "float range": "NUMBER", "path": "PATH", "file": "FILE", "directory": "FOLDER",
          "bool": "BOOLEAN"}
"""Typer's type labels as ``--help`` shows them."""


def _word(label: str) -> str:
    """``str`` -> ``TEXT``, ``list[str]`` -> ``TEXT`` (the help says it repeats), a choice
    ``wheeled|legged`` as it is."""
    inner = label.removeprefix("list[").removesuffix("]") if label.startswith("list[") else label
    return _WORDS.get(inner, inner)


def run_app(app: typer.Typer, args: Sequence[str] | None = None) -> None:
    """Run the CLI with one error style: usage errors are one ``error:`` line, exit code 2."""
    _readable_types()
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
