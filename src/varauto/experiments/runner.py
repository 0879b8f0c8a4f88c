"""Run the paper's experiments and write ``report.md``, the figures and ``results.json``.

``reproduce("all", out)`` is what ``varauto reproduce`` calls. Input is checked before any
work starts; the figures are written as each experiment finishes, then ``report.md``, and
``results.json`` last, atomically: a reader finds the previous results or the new ones,
never half of them.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from varauto.experiments import (
    command_cost,
    joystick_teaching,
    loop_filtering,
    loop_freedom,
    multi_level,
    robustness,
    speedup,
    task_modification,
)
from varauto.experiments.backends import BackendSettings, open_backend
from varauto.experiments.common import (
    BASE_SETTINGS,
    Context,
    ExperimentResult,
    build_graphs,
    rounded,
)
from varauto.experiments.report import write_report
from varauto.maps import load_map
from varauto.outputs import write_output

EXPERIMENTS: dict[str, Callable[[Context], ExperimentResult]] = {
    task_modification.NAME: task_modification.run,
    loop_filtering.NAME: loop_filtering.run,
    multi_level.NAME: multi_level.run,
    speedup.NAME: speedup.run,
    robustness.NAME: robustness.run,
    loop_freedom.NAME: loop_freedom.run,
    task_modification.SENSITIVITY: task_modification.run_sensitivity,
    joystick_teaching.NAME: joystick_teaching.run,
    command_cost.NAME: command_cost.run,
}
"""The experiments by CLI name, in the order ``all`` runs them."""
MAPS: dict[str, Callable[[Context], dict[str, Any]]] = {
    speedup.NAME: lambda ctx: speedup.map_sources(ctx.quick, ctx.maps, ctx.held_out),
    loop_freedom.NAME: lambda ctx: loop_freedom.study_sources(ctx.quick, ctx.maps),
    task_modification.SENSITIVITY: lambda ctx: loop_freedom.study_sources(ctx.quick, ctx.maps),
    command_cost.NAME: lambda ctx: {**command_cost.map_sources(ctx.quick),
                                    **command_cost.price_sources(ctx.quick),
                                    **({} if ctx.quick else {n: n for n in command_cost.BUILTIN})},
}
"""The wheeled maps whose task graphs an experiment uses (by ``quick``, the user's
``--map`` files and ``--held-out``): they are built first, in parallel on the backend
(:func:`~varauto.experiments.common.build_graphs`)."""
RESULTS_VERSION = 1

ProgressFactory = Callable[[str], Callable[[int, int], None]]
"""Given an experiment's name, the callback that receives its ``(done, total)``."""


def selected(which: str) -> list[str]:
    """The experiment names ``which`` stands for (``all`` or one name)."""
    if which == "all":
        return list(EXPERIMENTS)
    if which not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {which!r} (choose all, {', '.join(EXPERIMENTS)})")
    return [which]


def check_inputs(which: str, seeds: int, maps: tuple[str, ...]) -> list[str]:
    """The experiments ``which`` stands for, once the seeds and every map file are checked.

    Raises:
        ValueError: an unknown experiment, ``seeds < 1``, or a map file that is missing or
            bad (a ``MapError``, naming the file, the field and the reason).
    """
    names = selected(which)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ValueError(f"--seeds {seeds!r}: must be an integer >= 1")
    for path in maps:
        load_map(path)
    return names


def prepare_output(out: Path) -> Path:
    """Create ``out`` if needed and prove it writable; ``ValueError`` naming it otherwise."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise ValueError(f"{out}: cannot write there ({err.strerror or err})") from None
    return out


def reproduce(which: str, out: Path, *, seeds: int = 20, quick: bool = False,
              progress: ProgressFactory | None = None,
              log: Callable[[str], None] | None = None,
              backend: BackendSettings | None = None,
              maps: tuple[str, ...] = (), held_out: bool = False) -> dict[str, Any]:
    """Run ``which`` (``all`` or one experiment) into ``out``; returns what results.json holds.

    ``backend`` says where the runs of each seed execute (default: in this process); the
    results are byte-identical on every backend and with any number of workers. ``maps``
    are the user's map files, studied beside the project's maps; ``held_out`` adds the ten
    held-out maps to the speed-up (:class:`Context`).

    Raises:
        ValueError: for an unknown experiment, ``seeds < 1`` or a folder that cannot be
            written; nothing is run then.
    """
    names = check_inputs(which, seeds, maps)
    out = prepare_output(out)
    results, sections, times = {}, [], {}
    with open_backend(backend) as runner:
        base = Context(out=out, seeds=seeds, quick=quick, backend=runner, maps=tuple(maps),
                       held_out=held_out)
        t0 = time.perf_counter()
        built = build_graphs(runner, [src for name in names if name in MAPS
                                      for src in MAPS[name](base).values()])
        if log is not None and built:
            log(f"maps: {built} built in {time.perf_counter() - t0:.1f} s")
        for name in names:
            t0 = time.perf_counter()
            ctx = replace(base, progress=progress(name) if progress else None)
            result = EXPERIMENTS[name](ctx)
            times[name] = time.perf_counter() - t0
            if log is not None:
                log(f"{name}: done in {times[name]:.1f} s")
            results[name.replace("-", "_")] = rounded(result.results)
            sections.append(result)
    data = {"version": RESULTS_VERSION, "experiments": names, "seeds": seeds, "quick": quick,
            "maps": list(maps), "held_out": held_out,
            "settings": rounded(BASE_SETTINGS.to_dict()), **results}
    write_report(out / "report.md", sections, data, times)
    text = json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n"
    write_output(out / "results.json", text.encode("utf-8"))
    return data
