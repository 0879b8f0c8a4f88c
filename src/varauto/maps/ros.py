"""ROS map_server images: pixels to occupancy, exactly as map_server reads them.

map_server (``image_loader.cpp``) averages the channels of each pixel (in ``trinary`` mode
the alpha channel is averaged in too; in ``scale`` mode it is left out), turns the mean
into an occupancy probability ``p = (255 - mean) / 255`` (``mean / 255`` with
``negate: 1``), and classifies ``p > occupied_thresh`` as occupied, ``p < free_thresh`` as
free and anything else as unknown (or, in scale mode, as a graded cost). varauto plans
only through cells known to be free, so **everything that is not free is occupied**.

The image's first row is the top of the map. map_server flips it so that its cell (0, 0)
is the lower-left corner; :class:`~varauto.maps.grid.GridMap` counts rows from the top, so
the pixel array is used as it is and ``origin`` names the lower-left corner.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196
FREE_PIXEL = 254
"""The grey value map_saver writes for free cells."""
OCCUPIED_PIXEL = 0

_AS_IS = {"L": False, "LA": True, "RGB": False, "RGBA": True}
"""8-bit modes read directly, and whether their last channel is alpha."""


class ImageReadError(ValueError):
    """The image could not be read as an 8-bit map; the message says why."""


def read_pixels(path: Path) -> tuple[np.ndarray, bool]:
    """The image as a ``(rows, cols, channels)`` uint8 array, and whether it has alpha."""
    try:
        with Image.open(path) as img:
            img.load()
            img = _to_8bit(img)
    except Image.DecompressionBombError as exc:
        raise ImageReadError(f"image {path.name!r} is too large to be a map: {exc}") from None
    except ValueError as exc:  # a plain (P2) PGM with a token that is not a number
        raise ImageReadError(f"cannot read image {path.name!r}: a pixel value is not a "
                             f"number ({exc})") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ImageReadError(f"cannot read image {path.name!r}: {exc}") from None
    pixels = np.asarray(img, dtype=np.uint8)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels, _AS_IS[img.mode]


def _to_8bit(img: Image.Image) -> Image.Image:
    if img.mode in _AS_IS:
        return img
    if img.mode == "1":
        return img.convert("L")
    if img.mode in ("P", "PA"):
        return img.convert("RGBA" if "transparency" in img.info or img.mode == "PA" else "RGB")
    raise ImageReadError(
        f"image mode {img.mode} is not supported (16-bit or float?); save it as 8-bit grey"
    )


def occupancy(
    pixels: np.ndarray,
    has_alpha: bool,
    *,
    negate: bool = False,
    free_thresh: float = DEFAULT_FREE_THRESH,
    mode: str = "trinary",
) -> np.ndarray:
    """Occupied cells (bool, row 0 = the image's top row) by map_server's rule.

    Occupied (``p > occupied_thresh``) and unknown cells are both "not free", so only
    ``free_thresh`` decides: a cell is free exactly when ``p < free_thresh``.
    """
    channels = pixels.shape[2]
    averaged = channels - 1 if (mode == "scale" and has_alpha) else channels
    # Same operations, in the same order, as image_loader.cpp, so thresholds match bit for bit.
    color_avg = pixels[:, :, :averaged].astype(np.int64).sum(axis=2) / float(averaged)
    if negate:
        color_avg = 255 - color_avg
    p = (255 - color_avg) / 255.0
    return ~(p < free_thresh)


def pgm_bytes(occupied: np.ndarray) -> bytes:
    """A binary (P5) PGM of the grid: occupied black, free 254 (as map_saver writes)."""
    rows, cols = occupied.shape
    body = np.where(occupied, OCCUPIED_PIXEL, FREE_PIXEL).astype(np.uint8)
    return f"P5\n# varauto map\n{cols} {rows}\n255\n".encode("ascii") + body.tobytes()
