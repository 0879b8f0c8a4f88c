"""``varauto compile``: compile the numba kernels into their on-disk cache ahead of use.

numba compiles a kernel at its first call and keeps the machine code on disk, so only the
first run pays: about 20-70 s on the 2-core machine of docs/benchmarks.md, in which a
``train`` or a ``reproduce`` would otherwise sit silent. ``make install`` runs this
command; :func:`say_if_cold` tells a user when a command is about to compile anyway.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path

import typer

MODULES = (
    "varauto.control.geometry",
    "varauto.control.paths",
    "varauto.learning.kernels",
    "varauto.experiments.compiled_policy",
    "varauto.experiments.compiled_runs",
)
"""The modules whose kernels numba caches on disk."""


def cold_modules(names: tuple[str, ...] = MODULES) -> list[str]:
    """The modules of ``names`` whose kernels are not in numba's cache yet."""
    import importlib.util

    from varauto.learning.jit_cache import is_cached

    out = []
    for name in names:
        spec = importlib.util.find_spec(name)
        if spec is not None and spec.origin is not None and not is_cached(spec.origin):
            out.append(name)
    return out


def say_if_cold(names: tuple[str, ...] = MODULES[:3]) -> None:
    """One line on stderr when the kernels of ``names`` (default: those of ``train``,
    ``run`` and ``serve``) will be compiled by this run."""
    if cold_modules(names):
        typer.echo("compiling varauto's kernels (first run only, up to a minute; "
                   "`varauto compile` does it ahead)", err=True)


def compile_kernels(say: Callable[[str], None]) -> None:
    """Run every kernel once on the office map, so that numba compiles and caches it: the
    controllers' descents and motions, the learner's episode loop and update, and the
    experiments' compiled runs (a one-seed quick reproduction, written to a temporary folder)."""
    from varauto.commands.episodes import train
    from varauto.experiments.runner import reproduce
    from varauto.learning.qlearning import QLearner
    from varauto.learning.settings import LearnSettings
    from varauto.smdp.world import make_world

    say("the controllers' descents and motions (office map)")
    world = make_world("office", cache=False)
    say("the learner's episode loop and its update")
    learner = QLearner(world.task(), LearnSettings(), 0)
    train(learner, 3)
    s = learner.graph.start
    a = int(learner.tables.actions[s][0])
    learner.update(s, a)  # kernels.update_one_record
    learner.update(s, a, record=False)  # kernels.update_one
    say("the experiments' compiled runs (a one-seed quick reproduction)")
    with tempfile.TemporaryDirectory(prefix="varauto-compile-") as tmp:
        reproduce("all", Path(tmp) / "out", seeds=1, quick=True)


def compile_(
    force: bool = typer.Option(False, "--force", help="Run even when every kernel is cached."),
) -> None:
    """Compile the numba kernels now, once, so that no later run waits for it."""
    cold = cold_modules()
    if not cold and not force:
        typer.echo("every kernel is compiled already (numba's cache)")
        return
    typer.echo(f"compiling {len(cold) or len(MODULES)} modules' kernels (once; "
               f"about a minute on 2 cores)")
    compile_kernels(lambda step: typer.echo(f"  {step}"))
    left = cold_modules()
    if left:
        typer.echo(f"error: still not cached: {', '.join(left)} (is numba's cache folder "
                   f"writable? set NUMBA_CACHE_DIR)", err=True)
        raise typer.Exit(1)
    typer.echo("done: every kernel is in numba's cache")
