"""ROS map_server images, read with map_server's exact rule (MAP_FORMAT.md; ros.py)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from varauto.maps import MapError, load_map


def ros_map(tmp_path, pixels, *, mode_name=None, name="lab.png", **keys):
    """Write ``pixels`` (uint8, rows x cols [x channels]) as an image plus its YAML."""
    Image.fromarray(np.asarray(pixels, dtype=np.uint8), mode=mode_name).save(tmp_path / name)
    rows, cols = np.asarray(pixels).shape[:2]
    lines = [f"image: {name}", "resolution: 1.0", "robot: {radius: 0.0}"]
    lines += [f"{k}: {v}" for k, v in keys.items()]
    lines += ["via_points:", "  a: {cell: [2, 2]}", f"  b: {{cell: [{rows - 3}, {cols - 3}]}}"]
    path = tmp_path / "lab.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def occupancy_of(tmp_path, pixels, **kw):
    return load_map(ros_map(tmp_path, pixels, **kw)).occupied


def padded(row):
    """A free 9 x (n + 8) image with the n values under test in row 4 from column 4.

    The via points (2, 2) and (6, n + 5) stay free whatever the values are.
    """
    img = np.full((9, len(row) + 8), 254, dtype=np.uint8)
    img[4, 4:-4] = row
    return img


def middle(occ, n):
    return occ[4, 4 : 4 + n].tolist()


def test_trinary_thresholds_and_unknown_is_occupied(tmp_path):
    # p = (255 - v) / 255: 205 -> 0.19608 (not below free_thresh 0.196: unknown -> occupied),
    # 206 -> 0.19216 (free); 150 -> 0.41 (unknown -> occupied); 0 -> 1.0 (occupied).
    values = [0, 150, 205, 206, 254, 255]
    occ = occupancy_of(tmp_path, padded(values))
    assert middle(occ, 6) == [True, True, True, False, False, False]


def test_custom_free_thresh(tmp_path):
    # free_thresh 0.5: 128 -> p 0.498 is free, 127 -> 0.502 is not.
    occ = occupancy_of(tmp_path, padded([127, 128]), free_thresh=0.5, occupied_thresh=0.9)
    assert middle(occ, 2) == [True, False]


def test_negate_swaps_black_and_white(tmp_path):
    img = 254 - padded([0, 254])  # negated: the frame is black (free), then 254 and 0
    occ = occupancy_of(tmp_path, img, negate=1)
    assert middle(occ, 2) == [True, False]
    assert not occ[0, 0]


def test_rgb_pixels_use_the_mean_of_the_channels(tmp_path):
    img = np.stack([padded([255, 255])] * 3, axis=2)
    img[4, 4] = (255, 255, 0)  # mean 170 -> p 0.33: unknown -> occupied
    img[4, 5] = (255, 255, 200)  # mean 236.7 -> p 0.07: free
    occ = occupancy_of(tmp_path, img)
    assert middle(occ, 2) == [True, False]


# These tests replace one that encoded ROS 1's rule (alpha averaged in as a fourth channel in
# trinary mode, left out in scale mode): varauto now reads alpha as ROS 2's map_io does
# (nav2 since Jazzy), where a pixel that is not fully opaque is unknown. Under the old rule
# a half-transparent white pixel was free in trinary mode and a fully transparent one in
# scale mode: the unsafe direction (docs/maps.md, "ROS 1 and ROS 2").
def rgba(values, alphas):
    """A free opaque RGBA frame with grey ``values`` at the given ``alphas`` in row 4."""
    grey = padded(values)
    alpha = np.full(grey.shape, 255, dtype=np.uint8)
    alpha[4, 4 : 4 + len(alphas)] = alphas
    return np.stack([grey] * 3 + [alpha], axis=2)


@pytest.mark.parametrize("mode", ["trinary", "scale"])
def test_a_pixel_not_fully_opaque_is_unknown_hence_occupied(tmp_path, mode):
    img = rgba([255, 255, 255, 255, 0], [0, 128, 254, 255, 0])
    occ = occupancy_of(tmp_path, img, mode_name="RGBA", mode=mode)
    # ROS 1 trinary: means 191.25, 223.25 and 254.75: unknown, free, free; scale: all free.
    assert middle(occ, 5) == [True, True, True, False, True]
    assert not occ[0, 0]  # opaque white stays free


def test_alpha_is_not_averaged_into_an_opaque_pixel(tmp_path):
    # Grey 200 at alpha 255: p = 0.216, unknown. ROS 1's trinary mean (3 * 200 + 255) / 4 =
    # 213.75 gave p = 0.162: free. nav2 since Jazzy averages only the colour.
    occ = occupancy_of(tmp_path, rgba([200, 210], [255, 255]), mode_name="RGBA")
    assert middle(occ, 2) == [True, False]  # 210: p = 0.176, free


def test_grey_with_alpha_and_palette_transparency(tmp_path):
    grey = padded([255, 255])
    alpha = np.full(grey.shape, 255, dtype=np.uint8)
    alpha[4, 4] = 0
    occ = occupancy_of(tmp_path, np.stack([grey, alpha], axis=2), mode_name="LA")
    assert middle(occ, 2) == [True, False]
    pal = Image.fromarray(np.where(padded([1, 0]) == 1, 1, 0).astype(np.uint8), mode="P")
    pal.putpalette([255, 255, 255, 255, 255, 255])
    pal.info["transparency"] = 1  # palette entry 1 (white) is transparent
    pal.save(tmp_path / "pal.png", transparency=1)
    yaml_path = ros_map(tmp_path, padded([0]), name="ignored.png")
    yaml_path.write_text(yaml_path.read_text().replace("ignored.png", "pal.png"))
    occ = load_map(yaml_path).occupied
    assert occ[4, 4] and not occ[4, 5] and not occ[0, 0]


def test_first_image_row_is_the_top_and_origin_is_the_lower_left(tmp_path):
    img = padded([254])
    img[0, 0] = 0  # top-left pixel occupied
    path = ros_map(tmp_path, img, origin="[10.0, 20.0, 0.0]")
    grid = load_map(path)
    assert grid.occupied[0, 0] and not grid.occupied[-1, 0]
    # 9 rows of 1 m from y = 20: the top-left cell's centre is at (10.5, 28.5).
    assert grid.cell_to_world(0, 0) == (10.5, 28.5)
    assert not grid.is_free_xy(10.5, 28.5)
    assert grid.world_to_cell(10.5, 20.5) == (8, 0)


@pytest.mark.parametrize("magic", ["P2", "P5"])
def test_plain_and_binary_pgm(tmp_path, magic):
    img = padded([0, 254])
    rows, cols = img.shape
    header = f"{magic}\n# test\n{cols} {rows}\n255\n".encode()
    body = (" ".join(map(str, img.ravel())) + "\n").encode() if magic == "P2" else img.tobytes()
    (tmp_path / "lab.pgm").write_bytes(header + body)
    yaml_path = ros_map(tmp_path, img, name="ignored.png")
    yaml_path.write_text(yaml_path.read_text().replace("ignored.png", "lab.pgm"))
    occ = load_map(yaml_path).occupied
    assert np.array_equal(occ, img == 0)


def test_sixteen_bit_images_are_refused_clearly(tmp_path):
    img = padded([0])
    rows, cols = img.shape
    body = (img.astype(">u2") * 257).tobytes()
    (tmp_path / "lab.pgm").write_bytes(f"P5\n{cols} {rows}\n65535\n".encode() + body)
    yaml_path = ros_map(tmp_path, img, name="ignored.png")
    yaml_path.write_text(yaml_path.read_text().replace("ignored.png", "lab.pgm"))
    with pytest.raises(MapError) as err:
        load_map(yaml_path)
    assert [(p.field, "8-bit" in p.reason) for p in err.value.problems] == [("image", True)]


def test_scale_mode_is_accepted_and_raw_refused(tmp_path):
    assert occupancy_of(tmp_path, padded([0]), mode="scale")[4, 4]
    with pytest.raises(MapError) as err:
        load_map(ros_map(tmp_path, padded([0]), mode="raw"))
    assert [p.field for p in err.value.problems] == ["mode"]
    assert "raw is refused" in str(err.value)
