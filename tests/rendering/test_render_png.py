"""The PNG renderer: right size, walls dark, free space light, large maps too."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from varauto.maps import GridMap, Zone, load_map
from varauto.rendering import map_scene
from varauto.rendering.png import draw_scene, figure_size, render_png


def pixels_at(scene, points, dpi=60):
    """Render ``scene`` and read the RGB colour at world ``points`` (with ``draw_scene``)."""
    fig = Figure(figsize=figure_size(scene), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_scene(ax, scene)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    image = np.asarray(Image.open(buffer).convert("RGB"))
    out = []
    for x, y in points:
        px, py = ax.transData.transform((x, y))
        out.append(image[image.shape[0] - 1 - round(py), round(px)])
    return np.array(out)


def test_png_has_the_documented_size(tmp_path):
    scene = map_scene(load_map("loop"))
    out = render_png(scene, tmp_path / "loop.png", dpi=40)
    w, h = figure_size(scene)
    assert Image.open(out).size == (round(w * 40), round(h * 40))
    assert list(tmp_path.iterdir()) == [out]  # no temporary file left behind


def test_walls_are_dark_and_free_space_light():
    grid = load_map("loop")
    wall = grid.cell_to_world(12, 24)  # inside the pillar
    free = grid.cell_to_world(30, 40)  # open hall, far from via points and labels
    dark, light = pixels_at(map_scene(grid, title=""), [wall, free])
    assert dark.max() < 60 and light.min() > 240


def test_field_overlay_colours_free_space_only():
    grid = load_map("loop")
    field = np.where(grid.blocked, 0.0, 0.5)
    wall, free = grid.cell_to_world(12, 24), grid.cell_to_world(30, 40)
    dark, tinted = pixels_at(map_scene(grid, field=field, title=""), [wall, free])
    assert dark.max() < 60 and tinted.min() < 230


def test_large_map_renders(tmp_path):
    scene = map_scene(load_map("building"), arrows=[("west-end", "hall-w")], robot=(0, 0, 1))
    out = render_png(scene, tmp_path / "building.png", dpi=50)
    w, h = figure_size(scene)
    assert Image.open(out).size == (round(w * 50), round(h * 50))


def test_a_mask_zone_is_filled_where_its_cells_are_not_over_its_bounding_box():
    occupied = np.zeros((50, 50), dtype=bool)
    occupied[[0, -1], :] = occupied[:, [0, -1]] = True
    cells = np.ones((10, 16), dtype=bool)
    cells[:5, 8:] = False  # an L: the top-right quarter of its box is not in the zone
    zone = Zone("keepout", (26, 30, 35, 45), True, cells)
    grid = GridMap("room", occupied, 0.25, zones=(zone,))
    inside, corner = grid.cell_to_world(34, 31), grid.cell_to_world(27, 43)
    tinted, white = pixels_at(map_scene(grid, title=""), [inside, corner])
    assert tinted.min() < 240 and white.min() > 250
