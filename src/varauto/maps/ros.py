"""ROS map_server images: pixels to occupancy, as ROS 2's map_server (nav2 map_io) reads them.

Each pixel's colour channels are averaged (the alpha channel is not a colour), the mean
turned into an occupancy probability ``p = (255 - mean) / 255`` (``mean / 255`` with
``negate: 1``), and ``p < free_thresh`` is free, ``p > occupied_thresh`` occupied and
anything else unknown (or, in scale mode, a graded cost). **A pixel that is not fully
opaque (alpha below 255) is unknown**, in both modes, as nav2's map_io has read it since
Jazzy; ROS 1's map_server averaged alpha in as a fourth channel in trinary mode, so a
half-transparent white pixel was free there (docs/maps.md, "ROS 1 and ROS 2").

varauto plans only through cells known to be free, so **everything that is not free is
occupied** (:func:`occupancy`). A keepout mask is read the other way round, as nav2's
keepout filter reads it: only its occupied pixels keep the robot out, unknown ones carry no
information (:func:`keepout`).

The image's first row is the top of the map. map_server flips it so that its cell (0, 0)
is the lower-left corner; :class:`~varauto.maps.grid.GridMap` counts rows from the top, so
the pixel array is used as it is and ``origin`` names the lower-left corner.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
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


def image_size(path: Path) -> tuple[int, int]:
    """The image's ``(rows, cols)`` from its header alone: nothing is decoded, so the memory
    budget (:func:`varauto.maps.budget.image_problem`) can refuse it first. PIL's
    decompression-bomb warning is not shown: the budget decides."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        with _reading(path):
            with Image.open(path) as img:
                cols, rows = img.size
    return rows, cols


def read_pixels(path: Path) -> tuple[np.ndarray, bool]:
    """The image as a ``(rows, cols, channels)`` uint8 array, and whether it has alpha."""
    with _reading(path):
        with Image.open(path) as opened:
            opened.load()
            img = _to_8bit(opened)
    pixels = np.asarray(img, dtype=np.uint8)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels, _AS_IS[img.mode]


@contextmanager
def _reading(path: Path) -> Iterator[None]:
    """PIL's errors while reading ``path`` as one :class:`ImageReadError` naming it."""
    try:
        yield
    except ImageReadError:
        raise
    except Image.DecompressionBombError as exc:
        raise ImageReadError(f"image {path.name!r} is too large to be a map: {exc}") from None
    except ValueError as exc:  # a plain (P2) PGM with a token that is not a number
        raise ImageReadError(f"cannot read image {path.name!r}: a pixel value is not a "
                             f"number ({exc})") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ImageReadError(f"cannot read image {path.name!r}: {exc}") from None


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
    """Cells that are not free (bool, row 0 = the image's top row): occupied or unknown.

    Free means opaque and ``p < free_thresh`` (a pixel exactly at the threshold stays
    unknown, as in ROS 1 and nav2 up to Humble; nav2 since Jazzy counts it free). ``mode``
    changes nothing here: scale mode's graded cells are not free either.
    """
    del mode  # both modes give the same free cells
    p, opaque = _probability(pixels, has_alpha, negate)
    return ~(opaque & (p < free_thresh))


def keepout(
    pixels: np.ndarray,
    has_alpha: bool,
    *,
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
) -> np.ndarray:
    """The occupied pixels of a keepout mask: opaque and ``p >= occupied_thresh``.

    nav2's keepout filter keeps the robot out of the mask's occupied cells only; unknown
    cells (not opaque, or between the thresholds) carry no information and graded cells of
    scale mode are a cost, not a keepout. A pixel exactly at the threshold counts as
    occupied (nav2 since Jazzy; ROS 1 compares strictly), the side that keeps the robot out.
    """
    p, opaque = _probability(pixels, has_alpha, negate)
    return opaque & (p >= occupied_thresh)


def _probability(
    pixels: np.ndarray, has_alpha: bool, negate: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's occupancy probability ``p`` and whether it is fully opaque."""
    colour = pixels[:, :, :-1] if has_alpha else pixels
    # Same operations, in the same order, as image_loader.cpp, so thresholds match bit for bit.
    color_avg = colour.astype(np.int64).sum(axis=2) / float(colour.shape[2])
    if negate:
        color_avg = 255 - color_avg
    opaque = pixels[:, :, -1] == 255 if has_alpha else np.ones(pixels.shape[:2], dtype=bool)
    return (255 - color_avg) / 255.0, opaque


def pgm_bytes(occupied: np.ndarray) -> bytes:
    """A binary (P5) PGM of the grid: occupied black, free 254 (as map_saver writes)."""
    rows, cols = occupied.shape
    body = np.where(occupied, OCCUPIED_PIXEL, FREE_PIXEL).astype(np.uint8)
    return f"P5\n# varauto map\n{cols} {rows}\n255\n".encode("ascii") + body.tobytes()
