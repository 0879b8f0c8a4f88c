"""Forbidden zones given as nav2 keepout masks (docs/maps.md, "Keepout masks"): a map_server
map whose occupied cells are the zone, resampled conservatively onto the map's grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from keepout_testfiles import COLS, POLYGON, RES, ROWS, header, keepout_png, lab_map
from PIL import Image, ImageDraw

from varauto.maps import MapError, load_map


def test_a_mask_drawn_on_the_maps_own_grid_is_exactly_its_black_polygon(tmp_path):
    drawn = keepout_png(tmp_path / "keepout.png")
    header(tmp_path)
    grid = load_map(lab_map(tmp_path))
    zone = grid.zones[0]
    assert zone.name == "lab-bench" and zone.active and zone.mask is not None
    assert np.array_equal(grid.zone_mask(), drawn)
    r0, c0, r1, c1 = zone.cells  # the bounding box of the polygon
    assert (r0, c0, r1, c1) == (30, 60, 110, 130)
    assert grid.zones_containing(70, 95) == ["lab-bench"]
    assert not grid.zones_containing(31, 125)  # inside the bounding box, outside the polygon


def test_the_mask_is_inflated_by_the_footprint_like_any_zone(tmp_path):
    drawn = keepout_png(tmp_path / "keepout.png")
    header(tmp_path)
    grid = load_map(lab_map(tmp_path))  # radius 0.2 m: 4 cells
    rows_cols = np.argwhere(drawn)
    for row, col in [(70, 95), (28, 60), (25, 60), (70, 50), (70, 55), (112, 120)]:
        gaps = np.maximum(np.abs(rows_cols - (row, col)) - 1, 0)
        near = np.hypot(*gaps.T).min() * RES + 1e-9 < 0.2
        assert grid.zone_blocked[row, col] == (near or drawn[row, col]), (row, col)
        assert grid.blocked[row, col] or not near
    # A via point 10 cm (2 cells) left of the polygon's edge is refused: the body would
    # overlap the zone; 4 cells (the radius) away it is accepted.
    edge = int(np.flatnonzero(drawn[70])[0])
    with pytest.raises(MapError, match="too close to an active forbidden zone"):
        load_map(lab_map(tmp_path, vias={"dock": [140, 20], "desk": [70, edge - 3]}))
    load_map(lab_map(tmp_path, vias={"dock": [140, 20], "desk": [70, edge - 5]}))


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(
    res=st.sampled_from([0.02, 0.03, 0.05, 0.08, 0.13]),
    shift=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
)
def test_a_mask_of_another_resolution_and_origin_keeps_out_every_point_it_marks(
    tmp_path, res, shift
):
    size = (int(round(COLS * RES / res)), int(round(ROWS * RES / res)))
    scale = RES / res
    polygon = [(x * scale, y * scale) for x, y in POLYGON]
    drawn = keepout_png(tmp_path / "keepout.png", size=size, polygon=polygon)
    origin = (-2.0 + shift[0], -1.0 + shift[1], 0.0)
    header(tmp_path, res=res, origin=origin)
    grid = load_map(lab_map(tmp_path))
    zone = grid.zone_mask()
    # Every point of every keepout pixel (sampled: its centre and near its corners) lies in
    # a zone cell; and every zone cell overlaps some keepout pixel (nothing more is kept out).
    mr, mc = np.nonzero(drawn)
    for fu, fv in [(0.5, 0.5), (0.001, 0.001), (0.999, 0.001), (0.001, 0.999), (0.999, 0.999)]:
        x = origin[0] + (mc + fu) * res
        y = origin[1] + (drawn.shape[0] - 1 - mr + fv) * res
        cells = grid.world_to_cells(np.stack([x, y], axis=1))
        assert zone[cells[:, 0], cells[:, 1]].all()
    px0, py0 = origin[0] + mc * res, origin[1] + (drawn.shape[0] - 1 - mr) * res
    for row, col in np.argwhere(zone):
        x0, y0 = grid.origin[0] + col * RES, grid.origin[1] + (ROWS - 1 - row) * RES
        du = np.minimum(x0 + RES, px0 + res) - np.maximum(x0, px0)
        dv = np.minimum(y0 + RES, py0 + res) - np.maximum(y0, py0)
        assert (np.minimum(du, dv) > -1e-9).any(), (row, col)


def test_a_transparent_background_is_no_keepout_and_negate_inverts(tmp_path):
    # nav2 reads a pixel that is not fully opaque as unknown, and its keepout filter ignores
    # unknown cells: only the opaque black polygon keeps the robot out.
    drawn = keepout_png(tmp_path / "keepout.png", mode="RGBA", background=(0, 0, 0, 0))
    header(tmp_path)
    assert np.array_equal(load_map(lab_map(tmp_path)).zone_mask(), drawn)
    img = Image.new("L", (COLS, ROWS), 0)  # negated: black free, the white polygon keepout
    ImageDraw.Draw(img).polygon(POLYGON, fill=255)
    img.save(tmp_path / "white.png")
    header(tmp_path, image="white.png", negate=1)
    assert np.array_equal(load_map(lab_map(tmp_path)).zone_mask(), drawn)


def test_a_mask_on_a_turned_map_shares_its_yaw(tmp_path):
    drawn = keepout_png(tmp_path / "keepout.png")
    header(tmp_path, origin=(-2.0, -1.0, 0.5))
    grid = load_map(lab_map(tmp_path, origin=(-2.0, -1.0, 0.5)))
    assert grid.yaw == 0.5 and np.array_equal(grid.zone_mask(), drawn)


def test_an_inactive_mask_zone_loads_and_blocks_nothing(tmp_path):
    keepout_png(tmp_path / "keepout.png")
    header(tmp_path)
    path = lab_map(tmp_path)
    path.write_text(path.read_text() + "    active: false\n")
    grid = load_map(path)
    assert not grid.zones[0].active and not grid.zone_blocked.any()
    assert grid.zone_mask(active_only=False).sum() == grid.zones[0].mask.sum()


# ------------------------------------------------------------------------ bad masks
def only_problem(path):
    with pytest.raises(MapError) as err:
        load_map(path)
    assert len(err.value.problems) == 1, [str(p) for p in err.value.problems]
    return err.value.problems[0]


BAD_MASKS = {
    "missing mask file": (lambda t: None, "no such mask file"),
    "bad YAML": (lambda t: (t / "keepout.yaml").write_text("image: [keepout.png\n"),
                 "not valid YAML"),
    "unknown key": (lambda t: header(t, resolutoin=0.05), "unknown key (did you mean 'resolution'"),
    "no image key": (lambda t: (t / "keepout.yaml").write_text("resolution: 0.05\n"),
                     "image: is required"),
    "missing image": (lambda t: header(t, image="gone.png"), "image file not found"),
    "not an image": (lambda t: (header(t), (t / "keepout.png").write_bytes(b"GIF89a nonsense")),
                     "cannot read image"),
    "thresholds": (lambda t: header(t, occupied_thresh=0.3, free_thresh=0.5),
                   "free_thresh: must be below occupied_thresh"),
    "turned": (lambda t: header(t, origin=(-2.0, -1.0, 0.3)), "yaw 0.3 rad"),
    "elsewhere": (lambda t: header(t, origin=(50.0, 0.0, 0.0)), "does not overlap the map"),
    "raw mode": (lambda t: header(t, mode="raw"), "raw is refused"),
}


@pytest.mark.parametrize("case", list(BAD_MASKS))
def test_a_bad_mask_file_is_one_problem_naming_the_zone_and_the_mask_file(tmp_path, case):
    keepout_png(tmp_path / "keepout.png")
    make, words = BAD_MASKS[case]
    make(tmp_path)
    problem = only_problem(lab_map(tmp_path))
    assert problem.field == "forbidden[0].mask"
    assert str(tmp_path / "keepout.yaml") in problem.reason and words in problem.reason
    assert str(problem).startswith(f"{tmp_path / 'lab.yaml'}: forbidden[0].mask: ")


def test_a_mask_that_keeps_nothing_out_is_refused(tmp_path):
    Image.new("L", (COLS, ROWS), 255).save(tmp_path / "keepout.png")
    header(tmp_path)
    assert "none of its 32000 pixels is a keepout pixel" in only_problem(lab_map(tmp_path)).reason
    keepout_png(tmp_path / "keepout.png", polygon=[(0, 0), (10, 0), (10, 10)])
    header(tmp_path, origin=(-2.0 - 10 * RES - 0.6, -1.0, 0.0))  # the corner: left of the map
    assert "keepout pixels all lie outside the map" in only_problem(lab_map(tmp_path)).reason


def test_a_zone_with_a_mask_and_a_rect_is_refused(tmp_path):
    keepout_png(tmp_path / "keepout.png")
    header(tmp_path)
    path = lab_map(tmp_path)
    path.write_text(path.read_text() + "    rect: {cell: [[1, 1], [2, 2]]}\n")
    problem = only_problem(path)
    assert problem.field == "forbidden[0]" and "(got rect and mask)" in problem.reason
