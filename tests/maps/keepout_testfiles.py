"""A real-looking keepout setup for the tests: a nav2-style lab map (PGM + YAML at 5 cm)
and a keepout mask drawn as nav2 users draw one, a black polygon on a white PNG."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

RES = 0.05
ROWS, COLS = 160, 200  # 8 m x 10 m
POLYGON = [(60, 30), (130, 45), (120, 110), (70, 95)]  # image (x, y) pixels: a skewed quad


def lab_map(tmp_path, *, mask="keepout.yaml", radius=0.2, origin=(-2.0, -1.0, 0.0), vias=None):
    """A walled 10 m x 8 m room at 5 cm per cell, stored as nav2 stores maps (PGM + YAML),
    with one forbidden zone given as a keepout mask."""
    pixels = np.full((ROWS, COLS), 254, dtype=np.uint8)
    pixels[[0, -1], :] = pixels[:, [0, -1]] = 0
    Image.fromarray(pixels, mode="L").save(tmp_path / "lab.pgm")
    vias = vias or {"dock": [140, 20], "desk": [20, 180]}
    text = (f"image: lab.pgm\nresolution: {RES}\norigin: {list(origin)}\nnegate: 0\n"
            f"occupied_thresh: 0.65\nfree_thresh: 0.196\nrobot: {{radius: {radius}}}\n"
            "via_points:\n" + "".join(f"  {n}: {{cell: {c}}}\n" for n, c in vias.items())
            + "start: dock\ngoal: desk\n"
            + f"forbidden:\n  - name: lab-bench\n    mask: {mask}\n")  # fmt: skip
    path = tmp_path / "lab.yaml"
    path.write_text(text)
    return path


def keepout_png(path, size=(COLS, ROWS), polygon=POLYGON, *, mode="RGB", background=None):
    """A keepout mask as nav2 users draw one: an image the size of the map, white (free)
    with the keepout area a filled black polygon."""
    fill = (0, 0, 0, 255) if mode == "RGBA" else (0, 0, 0)
    img = Image.new(mode, size, background or (255, 255, 255, 255)[: len(mode)])
    ImageDraw.Draw(img).polygon(polygon, fill=fill[: len(mode)])
    img.save(path)
    rgba = np.asarray(img.convert("RGBA"))
    return (rgba[:, :, 0] == 0) & (rgba[:, :, 3] == 255)


def header(tmp_path, image="keepout.png", res=RES, origin=(-2.0, -1.0, 0.0), name="keepout.yaml",
           **keys):  # fmt: skip
    lines = [f"image: {image}", f"resolution: {res}", f"origin: {list(origin)}"]
    lines += [f"{k}: {v}" for k, v in keys.items()] or ["negate: 0", "occupied_thresh: 0.65",
                                                        "free_thresh: 0.196", "mode: trinary"]
    (tmp_path / name).write_text("\n".join(lines) + "\n")
