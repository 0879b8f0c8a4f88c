"""Draw a scene (:mod:`varauto.rendering.scene`) to a PNG with matplotlib.

No pyplot and no global state: each call builds its own :class:`~matplotlib.figure.Figure`
on the Agg canvas. The picture follows the paper's maps: walls black, the robot's safety
margin grey, via points labelled, the goal a cross, the policy as arrows between via points.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import matplotlib.patheffects as pe
import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from varauto.outputs import write_output
from varauto.rendering.scene import decode_mask

WIDTH_IN = 7.0
"""Figure width in inches; the height follows the map's aspect ratio."""
_FREE, _MARGIN, _WALL = (1.0, 1.0, 1.0), (0.84, 0.84, 0.84), (0.12, 0.12, 0.12)
_PATH_STYLES: dict[str, dict[str, Any]] = {
    "path": {"color": "#1f77b4", "lw": 1.6},
    "planned": {"color": "#1f77b4", "lw": 1.4, "ls": "--"},
    "executed": {"color": "#d62728", "lw": 1.8},
    "user": {"color": "#9467bd", "lw": 1.8},
    "field": {"color": "#084594", "lw": 1.0, "alpha": 0.8},
    "controller": {"color": "#2a9d8f", "lw": 0.9, "alpha": 0.85},
}
_HALO = [pe.withStroke(linewidth=2.5, foreground="white")]


_AXES = {"left": 0.1, "right": 0.97, "bottom": 0.08, "top": 0.93}
"""Where the map sits in the figure (fractions of its width and height)."""


def figure_size(scene: Mapping[str, Any], width_in: float = WIDTH_IN) -> tuple[float, float]:
    """Figure size in inches, fitted to the map's known area; the PNG is ``round(size *
    dpi)`` pixels."""
    x0, x1, y0, y1 = _view(scene)
    aspect = float(np.clip((y1 - y0) / (x1 - x0), 0.4, 2.5))
    axes_w = width_in * (_AXES["right"] - _AXES["left"])
    return (width_in, round(axes_w * aspect / (_AXES["top"] - _AXES["bottom"]), 2))


def _figure(scene: Mapping[str, Any], dpi: int) -> Figure:
    """A figure on its own Agg canvas with ``scene`` drawn on it."""
    fig = Figure(figsize=figure_size(scene), dpi=dpi)
    FigureCanvasAgg(fig)
    fig.subplots_adjust(**_AXES)
    draw_scene(fig.add_subplot(), scene)
    return fig


def render_rgb(scene: Mapping[str, Any], *, dpi: int = 100) -> np.ndarray:
    """Draw ``scene`` into an ``(H, W, 3)`` ``uint8`` RGB image (Gymnasium's ``rgb_array``)."""
    fig = _figure(scene, dpi)
    canvas = cast(FigureCanvasAgg, fig.canvas)  # _figure put it on one
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def render_png(scene: Mapping[str, Any], out: str | Path, *, dpi: int = 100) -> Path:
    """Draw ``scene`` into the PNG file ``out`` (replaced atomically) and return its path."""
    fig = _figure(scene, dpi)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    out = Path(out)
    write_output(out, buffer.getvalue())
    return out


def draw_scene(ax: Any, scene: Mapping[str, Any]) -> None:
    """Draw ``scene`` on a matplotlib ``Axes`` (to combine several scenes in one figure)."""
    extent = _extent(scene)
    _draw_grid(ax, scene, extent)
    if scene.get("field"):
        _draw_field(ax, scene, extent)
    for zone in scene["zones"]:
        _draw_zone(ax, zone)
    for path in scene["paths"]:
        xy = np.asarray(path["points"], dtype=float).reshape(-1, 2)
        ax.plot(xy[:, 0], xy[:, 1], **_PATH_STYLES.get(path["style"], _PATH_STYLES["path"]))
    if scene.get("trail"):
        xy = np.asarray(scene["trail"], dtype=float).reshape(-1, 2)
        ax.plot(xy[:, 0], xy[:, 1], color="#ff7f0e", lw=1.2, ls=":")
    for arrow in scene["arrows"]:
        _draw_arrow(ax, arrow)
    view = _view(scene)
    ax.set_xlim(view[0], view[1])
    ax.set_ylim(view[2], view[3])
    ax.set_aspect("equal")
    _draw_vias(ax, scene)
    if scene.get("robot"):
        _draw_robot(ax, scene["robot"])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(scene.get("title") or scene["name"])


def _view(scene: Mapping[str, Any]) -> tuple[float, float, float, float]:
    """What to show: the known area of the map (scene ``view``), else all of it."""
    view = scene.get("view")
    return tuple(float(v) for v in view) if view else _extent(scene)  # type: ignore[return-value]


def _extent(scene: Mapping[str, Any]) -> tuple[float, float, float, float]:
    (x0, y0), size = scene["origin"], scene["size"]
    return (x0, x0 + size["width"], y0, y0 + size["height"])


def _draw_grid(ax: Any, scene: Mapping[str, Any], extent: tuple[float, ...]) -> None:
    rows, cols = scene["size"]["rows"], scene["size"]["cols"]
    rgb = np.empty((rows, cols, 3))
    rgb[:] = _FREE
    rgb[decode_mask(scene["margin"], rows, cols)] = _MARGIN
    rgb[decode_mask(scene["occupancy"], rows, cols)] = _WALL
    ax.imshow(rgb, extent=extent, origin="upper", interpolation="antialiased", zorder=0)


def _draw_field(ax: Any, scene: Mapping[str, Any], extent: tuple[float, ...]) -> None:
    """The field on a log scale: the potential of a harmonic controller spans many decades."""
    rows, cols = scene["size"]["rows"], scene["size"]["cols"]
    values = np.asarray(scene["field"]["values"], dtype=float).reshape(rows, cols)
    show = values > 0
    if not show.any():
        return
    logs = np.log10(np.where(show, values, 1.0))
    lo, hi = float(np.percentile(logs[show], 1.0)), float(logs[show].max())
    norm = np.clip((logs - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    rgba = colormaps["viridis"](norm)
    rgba[..., 3] = np.where(show, 0.55, 0.0)
    ax.imshow(rgba, extent=extent, origin="upper", interpolation="antialiased", zorder=1)


def _draw_zone(ax: Any, zone: Mapping[str, Any]) -> None:
    """Fill the zone's rectangles (hatched) and stroke its outline; the label goes in the
    middle of its largest rectangle (a rectangle zone's own middle)."""
    active = zone["active"]
    color = "#c0392b" if active else "#7f8c8d"
    rects = zone.get("rects") or [zone["rect"]]
    for x0, y0, x1, y1 in rects:
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                facecolor=(0.75, 0.2, 0.15, 0.12) if active else "none",
                edgecolor=color,  # the hatch's colour; the edge itself is the outline below
                hatch="///" if active else "..",
                lw=0,
                zorder=2,
            )
        )
    x0, y0, x1, y1 = zone["rect"]
    outline = zone.get("outline") or [[x0, y0, x1, y0], [x1, y0, x1, y1], [x1, y1, x0, y1],
                                      [x0, y1, x0, y0]]  # fmt: skip
    segments = [[(xa, ya), (xb, yb)] for xa, ya, xb, yb in outline]
    ax.add_collection(LineCollection(segments, colors=color, linestyles="-" if active else "--",
                                     linewidths=1.2, zorder=2))  # fmt: skip
    x0, y0, x1, y1 = max(rects, key=lambda r: (r[2] - r[0]) * (r[3] - r[1]))
    label = zone["name"] if active else f"{zone['name']} (off)"
    ax.text(
        (x0 + x1) / 2, (y0 + y1) / 2, label, color=color, ha="center", va="center",
        fontsize=8, zorder=6, path_effects=_HALO,
    )  # fmt: skip


def _draw_arrow(ax: Any, arrow: Mapping[str, Any]) -> None:
    ax.annotate(
        "",
        xy=tuple(arrow["to_xy"]),
        xytext=tuple(arrow["from_xy"]),
        arrowprops={
            "arrowstyle": "-|>",
            "color": "#1a3c8f",
            "lw": 1.6,
            "shrinkA": 6,
            "shrinkB": 7,
            "mutation_scale": 13,
        },
        zorder=4,
    )


def _draw_vias(ax: Any, scene: Mapping[str, Any]) -> None:
    vias = scene["via_points"]
    if not vias:
        return
    xy = np.array([[v["x"], v["y"]] for v in vias])
    ax.scatter(xy[:, 0], xy[:, 1], s=22, c="#1f77b4", edgecolors="white", zorder=5)
    for v in vias:
        if v["highlight"]:
            ax.scatter([v["x"]], [v["y"]], s=160, facecolors="none", edgecolors="#ff7f0e",
                       linewidths=2.0, zorder=5)  # fmt: skip
        if v["start"]:
            ax.scatter([v["x"]], [v["y"]], s=90, marker="o", c="#2ca02c", edgecolors="white",
                       zorder=6)  # fmt: skip
        if v["goal"]:
            ax.scatter([v["x"]], [v["y"]], s=150, marker="x", c="#d62728", linewidths=3.0,
                       zorder=6)  # fmt: skip
    _place_labels(ax, vias, fontsize=8 if len(vias) <= 16 else 6)


_LABEL_OFFSETS = [(5, 4), (5, -11), (-5, 4), (-5, -11), (0, 9), (0, -15), (9, -3), (-9, -3)]
"""Points from a via point where its label may go, tried in turn (right and up first)."""


def _place_labels(ax: Any, vias: list[Mapping[str, Any]], fontsize: int) -> None:
    """Label each via point at the first offset where the label overlaps no label placed
    before it nor another via point's marker; a label with no such place is left out (the
    start and the goal first, so they always keep theirs)."""
    renderer = ax.figure.canvas.get_renderer()
    marks = ax.transData.transform(np.array([[v["x"], v["y"]] for v in vias]))
    taken: list[Any] = []
    order = sorted(range(len(vias)), key=lambda k: not (vias[k]["start"] or vias[k]["goal"]))
    for k in order:
        v = vias[k]
        for dx, dy in _LABEL_OFFSETS:
            ha = "left" if dx > 0 else "right" if dx < 0 else "center"
            text = ax.annotate(
                v["name"], (v["x"], v["y"]), xytext=(dx, dy), textcoords="offset points",
                fontsize=fontsize, zorder=7, path_effects=_HALO, ha=ha,
            )  # fmt: skip
            box = text.get_window_extent(renderer).expanded(1.05, 1.1)
            hits_mark = any(
                box.contains(*marks[m]) for m in range(len(vias)) if m != k
            )
            if not hits_mark and not any(box.overlaps(b) for b in taken):
                taken.append(box)
                break
            text.remove()


def _draw_robot(ax: Any, robot: Mapping[str, Any]) -> None:
    x, y, theta, r = robot["x"], robot["y"], robot["theta"], robot["radius"]
    radius = max(r, 0.05)
    ax.add_patch(Circle((x, y), radius, facecolor="#ff7f0e", edgecolor="black", lw=1, zorder=8))
    ax.plot([x, x + radius * np.cos(theta)], [y, y + radius * np.sin(theta)], color="black",
            lw=1.5, zorder=9)  # fmt: skip
