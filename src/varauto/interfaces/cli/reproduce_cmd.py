"""``varauto reproduce``: the paper's experiments, with baselines, figures and a report."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Any

import typer

from varauto.experiments.doc_figures import DOCS, write_docs
from varauto.experiments.runner import EXPERIMENTS, check_inputs, prepare_output
from varauto.experiments.runner import reproduce as run_all
from varauto.interfaces.cli.common import fail_on_bad_input, fail_on_write_error
from varauto.interfaces.cli.compile_cmd import MODULES, say_if_cold
from varauto.interfaces.cli.sweep_cmd import ADDRESS, BACKEND, WORKERS, BackendKind, backend_options

CHOICES = ", ".join(["all", *EXPERIMENTS])
# mypy reads the members of a functional enum only from a literal: these are computed.
Experiment = StrEnum("Experiment", {name: name for name in ["all", *EXPERIMENTS]})  # type: ignore[misc]
"""The choices of EXPERIMENT, so that --help lists them."""


@contextmanager
def _progress() -> Iterator[Callable[[str], Callable[[int, int], None]] | None]:
    """One rich progress bar per experiment on a terminal (stderr); nothing otherwise."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    columns = ("[progress.description]{task.description}", BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True)) as bars:

        def factory(name: str) -> Callable[[int, int], None]:
            task = bars.add_task(name, total=None)
            return lambda done, total: bars.update(task, completed=done, total=total)

        yield factory


def _summary(data: dict[str, Any]) -> list[str]:
    """The headline numbers, one line per experiment that ran."""
    lines = []
    if "task_modification" in data:
        t = data["task_modification"]
        lines.append(f"task-modification: passes {t['subgoal']}: {t['passes_subgoal']}, "
                     f"route after: {' -> '.join(t['route_after'])}")
    if "loop_filtering" in data:
        t = data["loop_filtering"]
        lines.append(f"loop-filtering: loop-free after: {t['loop_free_after']} "
                     f"(unbounded: {t['loop_free_after_unbounded']})")
    if "multi_level" in data:
        lines.append("multi-level: duration " + ", ".join(
            f"{name} {m['before_s']:.1f} -> {m['after_s']:.1f} s"
            for name, m in data["multi_level"]["maps"].items()))
    if "joystick_teaching" in data:
        t = data["joystick_teaching"]
        lines.append(f"joystick-teaching: tuned autonomous ({t['baseline']}) / joystick = "
                     f"{t['ratio_autonomous_over_joystick']:.2f}x (95% CI {t['ratio_ci95'][0]:.2f}"
                     f"-{t['ratio_ci95'][1]:.2f}), collisions {t['collisions']}")
    if "command_cost" in data:
        t = data["command_cost"]
        lines.append(f"command-cost: kept iff detour factor < max_detour in {t['as_predicted']} "
                     f"of {t['trials_with_a_prediction']} trials")
    if "speedup" in data:
        lines += _speedup_summary(data["speedup"])
    if "robustness" in data:
        t = data["robustness"]
        lines.append(f"robustness: adversary never loops: {t['adversary_never_loops']} "
                     "(default settings; the first version's linear f: "
                     f"{t['adversary_linear_f']['never_loops']})")
    return lines


def _report_only(out: Path, docs: tuple[Path, ...]) -> None:
    """``--report-only``: the docs' marked figures from ``out/results.json``; runs nothing."""
    with fail_on_bad_input():
        source = out / "results.json"
        try:
            results = json.loads(source.read_text(encoding="utf-8"))
        except OSError as err:
            raise ValueError(f"{source}: cannot read ({err.strerror or err})") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"{source}: not JSON ({err.msg}, line {err.lineno})") from None
        for doc in docs:
            if not doc.is_file():
                raise ValueError(f"{doc}: no such file")
    with fail_on_write_error(), fail_on_bad_input():
        changed = write_docs(docs, results)
    for doc in docs:
        typer.echo(f"{doc}: {'rewritten' if doc in changed else 'already up to date'} "
                   f"from {source}")


def _speedup_summary(t: dict[str, Any]) -> list[str]:
    """Per map: our default method against the best peer under the oracle; then the flags."""
    lines = []
    for name, m in t["maps"].items():
        h = m["headline"]
        lines.append(f"speedup {name}: full {h['full_mean']:.1f} "
                     f"[{h['full_ci95'][0]:.1f}, {h['full_ci95'][1]:.1f}] episodes, best peer "
                     f"{h['best_peer_label']} {h['best_peer_mean']:.1f} "
                     f"[{h['best_peer_ci95'][0]:.1f}, {h['best_peer_ci95'][1]:.1f}]")
    f = t["flags"]
    lines.append(f"speedup: within the best peer's CI everywhere: {f['full_within_best_peer']}; "
                 "no greedy loop under loop/adversary users: "
                 f"{f['full_loop_free_under_loop_and_adversary']}; goal reached: "
                 f"{f['full_reaches_goal_under_loop_and_adversary']}")
    return lines


def reproduce(
    experiment: Experiment = typer.Argument(
        "all", metavar="EXPERIMENT", help="Which experiment, or all.", show_choices=True
    ),
    out: Path = typer.Option(..., "--out", help="Folder for report.md, results.json, PNGs."),
    seeds: int = typer.Option(20, "--seeds", help="Seeds of speedup and robustness (>= 1)."),
    quick: bool = typer.Option(
        False, "--quick", help="Small episode budgets, same code paths: a quick look, not the "
        "paper-scale numbers (19 s on the idle 2-core machine of docs/benchmarks.md)."),
    maps: list[str] = typer.Option(
        [], "--map", metavar="FILE", help="Your own map file, studied beside the project's "
        "maps by task-modification-sensitivity, loop-freedom and speedup (repeatable)."),
    report_only: bool = typer.Option(
        False, "--report-only", help="Run nothing: rewrite the measured figures of the docs "
        "(--doc files) from DIR/results.json (docs/results is the committed run)."),
    docs: list[Path] = typer.Option(
        list(DOCS), "--doc", metavar="FILE", help="A doc whose marked figures --report-only "
        "rewrites (repeatable)."),
    held_out: bool = typer.Option(
        False, "--held-out", help="Also run speedup on the ten held-out maps nobody tuned for "
        "(docs/experiments.md, \"Held-out maps\")."),
    backend: BackendKind = BACKEND,
    workers: int = WORKERS,
    address: str = ADDRESS,
) -> None:
    """Reproduce the paper's experiments, measured against baselines, with figures and a report."""
    if report_only:
        _report_only(out, tuple(docs))
        return
    with fail_on_bad_input():
        name = str(experiment)
        check_inputs(name, seeds, tuple(maps))  # a bad --map file: exit 2 before any work
        prepare_output(out)
        settings = backend_options(backend, workers, address)
    if quick:
        typer.echo("--quick: small episode budgets; the numbers are not a full run's", err=True)
    say_if_cold(MODULES)
    t0 = time.perf_counter()
    with _progress() as factory, fail_on_write_error():
        data = run_all(name, out, seeds=seeds, quick=quick, progress=factory,
                       log=None if factory else lambda line: typer.echo(line, err=True),
                       backend=settings, maps=tuple(maps), held_out=held_out)
    for line in _summary(data):
        typer.echo(line)
    typer.echo(f"wrote {out / 'report.md'} and {out / 'results.json'} "
               f"in {time.perf_counter() - t0:.1f} s")
