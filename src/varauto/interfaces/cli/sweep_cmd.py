"""``varauto sweep``: a grid of training runs (maps x users x settings x seeds) on a backend."""

from __future__ import annotations

import time
from enum import StrEnum
from pathlib import Path

import typer

from varauto.interfaces.cli.common import fail_on_bad_input, fail_on_write_error, progress_bar


class BackendKind(StrEnum):
    """Where the runs execute (docs/sweeps.md)."""

    local = "local"
    ray = "ray"
    serial = "serial"


def backend_options(backend: BackendKind, workers: int | None, address: str | None):  # noqa: ANN201
    """The checked ``BackendSettings`` of the CLI options (``ValueError`` naming the option)."""
    from varauto.experiments.backends import BackendSettings

    return BackendSettings(kind=backend.value, workers=workers, address=address)


BACKEND = typer.Option(BackendKind.local, "--backend",
                       help="local: a process pool on every core; ray: a Ray cluster; serial.")
WORKERS = typer.Option(None, "--workers", min=1, help="Worker processes (default: every core).")
ADDRESS = typer.Option(None, "--address",
                       help="An existing Ray cluster (default: start a local one, then stop it).")


def sweep(
    sweep_file: Path = typer.Argument(..., metavar="SWEEP.yaml", help="The grid to run."),
    out: Path = typer.Option(..., "--out", help="Folder for results.csv, summary.csv, plots."),
    backend: BackendKind = BACKEND,
    workers: int = WORKERS,
    address: str = ADDRESS,
) -> None:
    """Run one training run per cell of a sweep file; resumes where a stopped sweep left off."""
    from varauto.experiments.backends import open_backend
    from varauto.experiments.runner import prepare_output
    from varauto.experiments.sweep import columns, done_cells, load_sweep, run_sweep

    with fail_on_bad_input():
        settings = backend_options(backend, workers, address)
        prepare_output(out)
        plan = load_sweep(sweep_file, progress=lambda line: typer.echo(line, err=True))
        already = len(done_cells(out / "results.csv", columns(plan.grid_names)))
    t0 = time.perf_counter()
    with fail_on_bad_input(), fail_on_write_error(), open_backend(settings) as runner, \
            progress_bar("sweep", len(plan.cells) - already) as advance:
        counts = run_sweep(plan, out, runner, progress=lambda done, total: advance())
    typer.echo(f"{counts['ran']} runs done, {counts['skipped']} already there "
               f"({counts['cells']} cells) in {time.perf_counter() - t0:.1f} s; "
               f"wrote {out / 'results.csv'} and {out / 'summary.csv'}")
