"""Drawing for the Gymnasium environment: the frame's scene and the ``human`` window.

``rgb_array`` needs no display (matplotlib's Agg canvas). ``human`` opens a pyplot window,
which needs an interactive matplotlib backend and, on Linux, a display; where there is none
:meth:`HumanWindow.open` says why in a :class:`NoWindowWarning`, and the environment runs
without drawing (as Gymnasium's checker and headless training need).
"""

from __future__ import annotations

import os
import sys
import warnings
from dataclasses import dataclass
from typing import Any

from varauto.maps.grid import GridMap
from varauto.rendering.scene import map_scene


def frame_scene(grid: GridMap, here: str, paths: list[Any]) -> dict[str, Any]:
    """The map with the robot at via point ``here`` and the ``paths`` it drove this episode."""
    x, y = grid.via_xy(here)
    driven = [{"points": p.points, "style": "executed"} for p in paths]
    return map_scene(grid, robot={"x": x, "y": y, "theta": 0.0}, paths=driven,
                     highlight=[here])  # fmt: skip


def _interactive_backends() -> set[str]:
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        return {b.lower() for b in backend_registry.list_builtin(BackendFilter.INTERACTIVE)}
    except ImportError:  # matplotlib < 3.9
        from matplotlib import rcsetup

        return {b.lower() for b in rcsetup.interactive_bk}  # type: ignore[attr-defined]


def window_problem() -> str | None:
    """Why no window can open here, or ``None`` when one can."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    import matplotlib.pyplot as plt

    backend = plt.get_backend()
    if backend.lower() not in _interactive_backends():
        return f"matplotlib's backend {backend!r} cannot open windows (install tkinter or PyQt)"
    return None


class NoWindowWarning(UserWarning):
    """``render_mode="human"`` where no window can open: nothing is drawn."""


@dataclass
class HumanWindow:
    """A pyplot figure that the environment redraws at every reset and step."""

    figure: Any

    @classmethod
    def open(cls) -> HumanWindow | None:
        """Open the window, or warn once saying why none can open here and return ``None``
        (the environment then runs without drawing, so checkers and headless runs work)."""
        problem = window_problem()
        if problem is not None:
            warnings.warn(
                f"varauto: render_mode='human' draws nothing here: {problem}; "
                "render_mode='rgb_array' gives the frames as images",
                NoWindowWarning,
                stacklevel=4,
            )
            return None
        import matplotlib.pyplot as plt

        plt.ion()
        return cls(plt.figure("varauto"))

    def draw(self, scene: dict[str, Any], fps: float) -> None:
        import matplotlib.pyplot as plt

        from varauto.rendering.png import draw_scene

        self.figure.clf()
        draw_scene(self.figure.add_subplot(), scene)
        plt.pause(1.0 / fps)

    def close(self) -> None:
        import matplotlib.pyplot as plt

        plt.close(self.figure)
