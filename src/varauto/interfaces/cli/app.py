"""The ``varauto`` command line (Typer). Each command group lives in its own module."""

from __future__ import annotations

import typer

import varauto

app = typer.Typer(
    name="varauto",
    help="Variable autonomy: a robot that learns a task and that anyone can steer safely.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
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


# Command groups register themselves here, one import per module (see docs/architecture.md).
from varauto.interfaces.cli import bench_cmd, learn_cmd, maps_cmd, plan_cmd  # noqa: E402

app.add_typer(maps_cmd.app, name="maps")
app.add_typer(bench_cmd.app, name="bench")
app.command("plan")(plan_cmd.plan)
app.command("train")(learn_cmd.train)
app.command("run")(learn_cmd.run)

from varauto.interfaces.cli import serve_cmd  # noqa: E402

app.command("serve")(serve_cmd.serve)

from varauto.interfaces.cli import reproduce_cmd  # noqa: E402

app.command("reproduce")(reproduce_cmd.reproduce)

from varauto.interfaces.cli import export_cmd  # noqa: E402

app.add_typer(export_cmd.app, name="export")


def main() -> None:
    from varauto.interfaces.cli.common import run_app  # one error style (docs: README)

    run_app(app)
