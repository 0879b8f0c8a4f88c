"""``report.md``: for a reader with the paper at hand, each figure beside what this run shows.

The sections' bodies come from :mod:`varauto.experiments.report_text`; this module adds the
header (what was run, on which machine, with which settings, how long it took) and embeds
the figures as relative PNG links.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from varauto.experiments.common import ExperimentResult
from varauto.outputs import write_output

SETTING_NOTES = {
    "alpha": "learning rate",
    "gamma": "discount per second of run time",
    "discount": "SMDP discounting gamma ** tau",
    "r_goal": "task reward on reaching the goal",
    "q_init": "initial Q as a fraction of r_goal (0: from zero; 1: optimistic)",
    "epsilon": "epsilon-greedy, first episode",
    "epsilon_decay": "per episode",
    "epsilon_min": "floor of epsilon",
    "kappa": "scale of f",
    "user_reward": "f: share = kappa r_goal b / N(s), linear = kappa b, normalised "
                   "(docs/model.md §4.1)",
    "bounds": "r_u clipped to the loop bounds (docs/model.md §4)",
    "margin": "relative margin inside each bound; the order invariant keeps 1 - margin",
    "mode": "how commands are used",
    "max_detour": "a commanded route is kept while it takes at most this many times the task's "
                  "fastest time; null: the paper's bounds, no budget (docs/model.md §4.4)",
}


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> str:
    """One line naming the machine the run took place on."""
    return f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}"


def _settings_table(settings: dict[str, Any]) -> list[str]:
    rows = ["| setting | value | meaning |", "|---|---|---|"]
    for key, value in settings.items():
        if key in SETTING_NOTES:
            rows.append(f"| `{key}` | `{value}` | {SETTING_NOTES[key]} |")
    return rows


def write_report(path: Path, sections: Sequence[ExperimentResult], data: dict[str, Any],
                 times: dict[str, float]) -> Path:
    """Write ``report.md`` atomically: header, settings, then one section per experiment."""
    which = data["experiments"]
    command = "varauto reproduce " + ("all" if len(which) > 1 else which[0]) + \
        f" --seeds {data['seeds']}" + (" --quick" if data["quick"] else "") + \
        "".join(f" --map {m}" for m in data.get("maps", ()))
    total = sum(times.values())
    lines = [
        "# Reproduction of the paper's experiments",
        "",
        "Paper: *Integrating User Commands and Autonomous Task Performance in a Reinforcement "
        "Learning Framework* (MavHome project). Model: `docs/model.md`; how to run and what each "
        "experiment does: `docs/experiments.md`.",
        "",
        f"* command: `{command}`",
        f"* machine: {machine()}",
        "* wall time: " + ", ".join(f"{name} {t:.1f} s" for name, t in times.items())
        + f"; total {total:.1f} s",
        "* numbers: `results.json` in this folder (the same run; byte-identical for the "
        "same command)",
        "",
        "## Settings shared by every experiment",
        "",
        *_settings_table(data["settings"]),
        "",
        "Where an experiment changes one of them, its section says so and why.",
        "",
        "## Contents",
        "",
        *[f"{i}. [{s.title}](#{_anchor(s.title)})" for i, s in enumerate(sections, start=1)],
        "",
    ]
    for section in sections:
        lines += [f"## {section.title}", "", section.markdown.strip(), ""]
        for file, caption in section.figures:
            lines += [f"![{caption}]({file})", "", f"*{caption}.*", ""]
    write_output(Path(path), ("\n".join(lines).rstrip() + "\n").encode("utf-8"))
    return Path(path)


def _anchor(title: str) -> str:
    """GitHub's heading anchor: lower case, punctuation dropped, spaces to hyphens."""
    keep = "".join(c for c in title.lower() if c.isalnum() or c in " -")
    return keep.replace(" ", "-")
