"""Shared set-up of the web app's tests: a small map whose via point ``nook`` lies in the
forbidden zone ``hazard`` (off in the file), and server settings with the db in tmp_path."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ROOM = """\
name: room
resolution: 0.25
robot:
  radius: 0.2
grid: |
{grid}
via_points:
  a: {{cell: [8, 3]}}
  b: {{cell: [8, 11]}}
  c: {{cell: [12, 20]}}
  nook: {{cell: [3, 20]}}
start: a
goal: c
forbidden:
  - name: hazard
    rect: {{cell: [[1, 17], [5, 22]]}}
    active: false
"""


def room_yaml() -> str:
    rows = ["#" * 24] + ["#" + "." * 22 + "#" for _ in range(14)] + ["#" * 24]
    return ROOM.format(grid="\n".join("  " + r for r in rows))


@pytest.fixture(scope="session")
def room_map(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The map file ``room.yaml``: 4 m x 6 m, via points a, b, c (goal) and nook (in the zone)."""
    path = tmp_path_factory.mktemp("maps") / "room.yaml"
    path.write_text(room_yaml(), encoding="utf-8")
    return path


@pytest.fixture
def make_config(room_map: Path, tmp_path: Path) -> Callable[..., Any]:
    """``make_config(**overrides)``: a ServerConfig on the room map with its db in tmp_path
    (TestClient's requests carry ``Host: testserver``, so that name is allowed), built
    before it answers (a tab's first message is its hello)."""
    from varauto.interfaces.web.config import ServerConfig

    def make(**overrides: Any) -> ServerConfig:
        values: dict[str, Any] = {"map": str(room_map), "db": tmp_path / "sessions.sqlite",
                                  "speed": 16.0, "save_every_s": 0.5,
                                  "allowed_hosts": ("testserver",), "build_first": True}
        values.update(overrides)
        return ServerConfig(**values)

    return make


@pytest.fixture
def room_text() -> str:
    """The text of ``room.yaml``, to write variants of it."""
    return room_yaml()


L_ZONE = [(r, c) for r in range(1, 6) for c in range(17, 23) if not (r <= 3 and c <= 19)]
"""The cells of ``hazard`` as a keepout mask: its rectangle less the top-left 3 x 3 (an L)."""


@pytest.fixture
def mask_room_map(room_text: str, tmp_path: Path) -> Path:
    """``room.yaml`` with ``hazard`` given as a nav2 keepout mask: the L of :data:`L_ZONE`,
    drawn black on a white PNG at 0.125 m (2 x 2 pixels per cell of the map)."""
    import numpy as np
    from PIL import Image

    cells = np.zeros((16, 24), dtype=bool)
    for r, c in L_ZONE:
        cells[r, c] = True
    pixels = np.where(np.kron(cells, np.ones((2, 2), dtype=bool)), 0, 255).astype(np.uint8)
    Image.fromarray(pixels, mode="L").save(tmp_path / "hazard.png")
    (tmp_path / "hazard.yaml").write_text("image: hazard.png\nresolution: 0.125\n"
                                          "origin: [0.0, 0.0, 0.0]\n")  # fmt: skip
    path = tmp_path / "room-mask.yaml"
    path.write_text(room_text.replace("rect: {cell: [[1, 17], [5, 22]]}", "mask: hazard.yaml"))
    return path
