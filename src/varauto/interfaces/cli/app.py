"""The ``varauto`` command line (Typer). Each command group lives in its own module.

The modules are imported only when their command runs: ``varauto --help`` lists the
commands from :data:`COMMANDS` (name, module, attribute, one-line help) without importing
matplotlib, scipy or gymnasium (docs/benchmarks.md, "Start-up").
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

import click
import typer
from typer.core import TyperGroup

import varauto

COMMANDS: dict[str, tuple[str, str, str]] = {
    "maps": ("maps_cmd", "app", "List, check and render maps."),
    "bench": ("bench_cmd", "app", "Run the benchmarks and print their figures."),
    "plan": ("plan_cmd", "plan", "Plan and simulate the controller from one via point to another."),
    "train": (
        "learn_cmd",
        "train",
        "Learn the map's navigation task by SMDP Q-learning, with optional simulated users.",
    ),
    "run": (
        "learn_cmd",
        "run",
        "Execute a learned agent's greedy policy on the map in continuous simulation.",
    ),
    "serve": (
        "serve_cmd",
        "serve",
        "Start the web app: watch the robot learn on MAP and command it from the browser.",
    ),
    "reproduce": (
        "reproduce_cmd",
        "reproduce",
        "Reproduce the paper's experiments, measured against baselines, with figures and a report.",
    ),
    "sweep": (
        "sweep_cmd",
        "sweep",
        "Run one training run per cell of a sweep file; resumes where a stopped sweep left off.",
    ),
    "export": ("export_cmd", "app", "Export runs in other tools' formats."),
    "compile": (
        "compile_cmd",
        "compile_",
        "Compile the numba kernels now, once, so that no later run waits for it.",
    ),
}
"""``name -> (module in varauto.interfaces.cli, attribute, one-line help)``: a Typer app
(a command group) or a command function. The help line is what ``--help`` lists; a test
checks it against the command's own."""


def load_command(name: str) -> click.Command:
    """The real click command ``name``: imports its module, registers it as the root would."""
    module, attribute, _ = COMMANDS[name]
    target = getattr(importlib.import_module(f"varauto.interfaces.cli.{module}"), attribute)
    holder = typer.Typer(add_completion=False)
    holder.callback()(lambda: None)  # keeps ``holder`` a group with ``name`` inside
    if isinstance(target, typer.Typer):
        holder.add_typer(target, name=name)
    else:
        holder.command(name)(target)
    group: Any = typer.main.get_command(holder)  # a group: it has a callback
    command: click.Command = group.commands[name]
    _reflow_help(command)
    return command


def _reflow_help(command: click.Command) -> None:
    """Each paragraph of ``command``'s help (and its subcommands') on one line, so that
    ``--help`` wraps it at the terminal's width, not where the docstring's lines end."""
    if command.help:
        paragraphs = re.split(r"\n\s*\n", inspect.cleandoc(command.help))
        command.help = "\n\n".join(" ".join(p.split()) for p in paragraphs)
    for sub in getattr(command, "commands", {}).values():
        _reflow_help(sub)


class _Listed(click.Command):
    """A command as ``--help`` lists it: name and help line, nothing imported."""


class LazyGroup(TyperGroup):
    """The root group: lists :data:`COMMANDS` cheaply, imports one only to run it.

    ``ctx`` and the commands are typed ``Any``: typer types them with the copy of click it
    vendors (``typer._click``, private), not with the ``click`` package imported here.
    """

    def list_commands(self, ctx: Any) -> list[str]:
        return [*super().list_commands(ctx), *COMMANDS]

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        if cmd_name in COMMANDS:
            return _Listed(cmd_name, help=COMMANDS[cmd_name][2])
        return super().get_command(ctx, cmd_name)

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:
        name, command, rest = super().resolve_command(ctx, args)
        if isinstance(command, _Listed):
            command = load_command(command.name)
        return name, command, rest


app = typer.Typer(
    name="varauto",
    help="Variable autonomy: a robot that learns a task and that anyone can steer safely.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=LazyGroup,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"varauto {varauto.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version."
    ),
) -> None:
    """Variable autonomy by reinforcement learning with user commands."""


def main() -> None:
    from varauto.interfaces.cli.errors import run_app  # one error style (docs: README)

    run_app(app)
