"""Figures of the experiments: map panels from scenes, value traces, learning curves.

No pyplot: every figure is a :class:`matplotlib.figure.Figure` on its own Agg canvas, saved
atomically. Map panels are drawn from the same JSON-able scenes as everything else
(:func:`varauto.rendering.scene.map_scene`, :func:`varauto.rendering.png.draw_scene`).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from varauto.learning.qlearning import UpdateRecord
from varauto.outputs import write_output
from varauto.rendering.png import draw_scene

DPI = 100
BLACK, GREY = "#111111", "#8c8c8c"
"""The paper's line colours: the previously best action black, the new best grey."""


def figure(width_in: float, height_in: float) -> Figure:
    """A new figure on its own Agg canvas."""
    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG, atomically (a reader never sees half a file)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI)
    write_output(path, buffer.getvalue())
    return path


def map_panels(scenes: Sequence[dict[str, Any]], path: Path, width_in: float = 6.0) -> Path:
    """Scenes side by side in one figure (e.g. the policy before and after a command)."""
    fig = figure(width_in * len(scenes), width_in)
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.92, wspace=0.18)
    for i, scene in enumerate(scenes):
        draw_scene(fig.add_subplot(1, len(scenes), i + 1), scene)
    return save(fig, path)


def action_trace(updates: Sequence[UpdateRecord], s: int, a: int) -> dict[str, np.ndarray]:
    """Q(s,a), r_u and the bounds of one action at each of its updates (indices into updates)."""
    idx = [i for i, u in enumerate(updates) if u.state == s and u.action == a]
    pick = [updates[i] for i in idx]
    return {
        "index": np.asarray(idx, dtype=float),
        "q": np.asarray([u.q_after for u in pick], dtype=float),
        "r_u": np.asarray([u.r_user for u in pick], dtype=float),
        "raw": np.asarray([u.r_user_raw for u in pick], dtype=float),
        "upper": np.asarray([u.upper for u in pick], dtype=float),
        "lower": np.asarray([u.lower for u in pick], dtype=float),
    }


def _steps(ax: Any, trace: dict[str, np.ndarray], key: str, end: int, **style: Any) -> None:
    """A value that holds between updates, drawn as a step function up to update ``end``."""
    if len(trace["index"]) == 0:
        return
    x = np.append(trace["index"], end)
    y = np.append(trace[key], trace[key][-1])
    ax.step(x, y, where="post", **style)


def value_traces(
    axes: Sequence[Any],
    updates: Sequence[UpdateRecord],
    actions: Sequence[tuple[int, int, str, str]],
    marks: Sequence[tuple[float, str]] = (),
    bound_of: int | None = None,
) -> None:
    """Q (top axes) and r_u (bottom axes) of some actions over the update index (Figs. 4, 7).

    Args:
        axes: ``(q_axes, r_u_axes)``.
        updates: Every update of the run, in order.
        actions: ``(s, a, label, colour)`` per action to draw.
        marks: ``(update index, label)`` of events to mark with a vertical line.
        bound_of: Index into ``actions`` whose upper bound (minus nothing) is drawn dashed.
    """
    q_ax, r_ax = axes
    end = len(updates)
    for k, (s, a, label, colour) in enumerate(actions):
        trace = action_trace(updates, s, a)
        _steps(q_ax, trace, "q", end, color=colour, lw=1.8, label=label)
        _steps(r_ax, trace, "r_u", end, color=colour, lw=1.8, label=f"r_u {label}")
        if k == bound_of and len(trace["index"]):
            finite = np.isfinite(trace["upper"])
            r_ax.plot(trace["index"][finite], trace["upper"][finite], ls="--", color="#d62728",
                      lw=1.0, marker=".", ms=3, label="upper bound (1 - γ^τ) Q(s,a) - r_T")
    for ax in (q_ax, r_ax):
        for i, (x, text) in enumerate(marks):
            ax.axvline(x, color="#1f77b4", lw=0.8, ls=":")
            ax.annotate(text, (x, 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -10 - 10 * (i % 2)), textcoords="offset points", fontsize=7,
                        color="#1f77b4")
        ax.set_xlim(0, end)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    q_ax.set_ylabel("Q(s, a)")
    r_ax.set_ylabel("user reward r_u")
    r_ax.set_xlabel("update index")


def learning_curves(ax: Any, curves: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
                    ylabel: str) -> None:
    """Mean curves with shaded 95% bands, one per method (``{label: (mean, lo, hi)}``)."""
    for label, (mean, lo, hi) in curves.items():
        x = np.arange(1, len(mean) + 1)
        (line,) = ax.plot(x, mean, lw=1.5, label=label)
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.08, lw=0)
    ax.set_xlabel("episode")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
