"""A sweep's summary: per group of runs (map x user x settings), each metric with its 95% CI.

Counts (episodes to optimal, greedy-loop episodes, commands) get the mean and its Student-t
interval; 0/1 outcomes (optimal, reached the goal, passes the subgoal) the fraction and its
Wilson interval. ``summary.csv`` holds the numbers, ``<metric>.png`` one panel per map.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from varauto.experiments import plots
from varauto.experiments.common import t_interval, wilson
from varauto.experiments.sweep import METRICS, PROPORTIONS
from varauto.outputs import write_output

SUMMARY_COLUMNS = ("metric", "runs", "n", "mean", "ci_low", "ci_high")
"""summary.csv's columns after the group's own (map, user, settings): ``n`` counts the runs
the metric applies to (episodes to optimal: those that got there)."""


def summarise(rows: list[dict[str, str]], grid_names: Sequence[str]) -> list[dict[str, Any]]:
    """One summary line per group and metric, in the order the groups first appear."""
    keys = ["map", "user", *grid_names]
    groups: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)
    lines = []
    for group, members in groups.items():
        for metric in METRICS:
            values = [float(r[metric]) for r in members if r[metric] != ""]
            line: dict[str, Any] = dict(zip(keys, group, strict=True))
            line.update(metric=metric, runs=len(members), n=len(values))
            line.update(zip(("mean", "ci_low", "ci_high"), _interval(metric, values), strict=True))
            lines.append(line)
    return lines


def _interval(metric: str, values: list[float]) -> tuple[float | str, ...]:
    if not values:
        return "", "", ""
    if metric in PROPORTIONS:
        k = np.array([sum(values)])
        lo, hi = wilson(k, len(values))
        return round(sum(values) / len(values), 4), round(float(lo[0]), 4), round(float(hi[0]), 4)
    return tuple(round(v, 4) for v in t_interval(values))


def write_summary(results: Path, out: Path, grid_names: Sequence[str]) -> list[Path]:
    """Write ``summary.csv`` and one plot per metric from ``results``; returns the files."""
    with results.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    lines = summarise(rows, grid_names)
    header = ["map", "user", *grid_names, *SUMMARY_COLUMNS]
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, header)
    writer.writeheader()
    writer.writerows(lines)
    write_output(out / "summary.csv", text.getvalue().encode("utf-8"))
    written = [out / "summary.csv"]
    for metric in METRICS:
        mine = [line for line in lines if line["metric"] == metric and line["n"]]
        if mine:
            written.append(_plot(mine, metric, grid_names, out / f"{metric}.png"))
    return written


def _plot(lines: list[dict[str, Any]], metric: str, grid_names: Sequence[str],
          path: Path) -> Path:
    """One panel per map: the metric per settings combination, one series per user."""
    maps = list(dict.fromkeys(line["map"] for line in lines))
    fig = plots.figure(4.2 * len(maps), 3.4)
    for k, name in enumerate(maps):
        ax = fig.add_subplot(1, len(maps), k + 1)
        mine = [line for line in lines if line["map"] == name]
        labels = list(dict.fromkeys(_combo(line, grid_names) for line in mine))
        users = list(dict.fromkeys(line["user"] for line in mine))
        for j, user in enumerate(users):
            pts = [line for line in mine if line["user"] == user]
            x = np.array([labels.index(_combo(p, grid_names)) for p in pts]) + 0.08 * j
            y = np.array([p["mean"] for p in pts], dtype=float)
            err = np.array([[p["mean"] - p["ci_low"] for p in pts],
                            [p["ci_high"] - p["mean"] for p in pts]], dtype=float)
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=user)
        ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right", fontsize=7)
        ax.set_ylim(bottom=0)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel(metric.replace("_", " ") + (" (fraction)" if metric in PROPORTIONS else ""))
        ax.legend(fontsize=6)
    fig.suptitle(f"{metric.replace('_', ' ')}: mean and 95% interval over seeds", fontsize=9)
    fig.tight_layout()
    return plots.save(fig, path)


def _combo(line: dict[str, Any], grid_names: Sequence[str]) -> str:
    return ", ".join(f"{n}={line[n]}" for n in grid_names) or "defaults"
