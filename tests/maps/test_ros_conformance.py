"""ROS map_server conformance: nav2's own test map, the origin's yaw, SLAM maps at 5 cm."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from varauto.control.geometry import ij_to_world, world_to_ij
from varauto.control.robots import WheeledRobot
from varauto.interfaces.cli.app import app
from varauto.maps import load_map, write_ros
from varauto.rendering.scene import map_scene
from varauto.supervisor.deds import Supervisor

# nav2_map_server/test/test_constants.cpp (g_valid_image_content): the occupancy that
# nav2's map_io test expects of testmap.{png,pgm,bmp}, row-major from the LOWER-left pixel,
# 100 occupied, 0 free. The test image itself is rebuilt from it (black 0, free 254).
NAV2_EXPECTED = [
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [100, 100, 100, 100, 0, 0, 100, 100, 100, 0],
    [100, 100, 100, 100, 0, 0, 100, 100, 100, 0],
    [100, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [100, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
    [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
    [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
    [100, 0, 0, 0, 0, 0, 100, 100, 0, 0],
    [100, 0, 0, 0, 0, 0, 0, 0, 0, 0],
]
NAV2_HEADER = (
    'resolution: 0.1\norigin: [2.0, 3.0, 1.0]\noccupied_thresh: 0.65\nfree_thresh: 0.196\n'
    'negate: 0\nmode: "trinary"\n'
)


def nav2_testmap(tmp_path, suffix: str):
    """nav2's 10 x 10 test map in ``suffix`` form with its published header."""
    expected = np.array(NAV2_EXPECTED) == 100  # lower-left first
    pixels = np.where(np.flipud(expected), 0, 254).astype(np.uint8)  # the image's top first
    Image.fromarray(pixels, mode="L").save(tmp_path / f"testmap.{suffix}")
    text = f'image: "testmap.{suffix}"\n' + NAV2_HEADER
    text += "robot: {radius: 0.0}\nvia_points:\n  a: {cell: [6, 3]}\n  b: {cell: [0, 8]}\n"
    path = tmp_path / f"testmap-{suffix}.yaml"
    path.write_text(text)
    return path, expected


@pytest.mark.parametrize("suffix", ["png", "pgm", "bmp"])
def test_nav2s_test_map_loads_with_nav2s_expected_occupancy(tmp_path, suffix):
    path, expected = nav2_testmap(tmp_path, suffix)
    grid = load_map(path)
    # varauto counts rows from the top: flipping gives nav2's lower-left-first order.
    assert np.flipud(grid.occupied).tolist() == expected.tolist()
    assert grid.origin == (2.0, 3.0) and grid.yaw == 1.0 and grid.resolution == 0.1


def test_one_cells_world_pose_by_hand(tmp_path):
    grid = load_map(nav2_testmap(tmp_path, "png")[0])
    # The lower-left pixel is cell (9, 0); its centre is (0.05, 0.05) m in the map frame,
    # turned by 1 rad about the origin (2, 3): x = 2 + 0.05 cos 1 - 0.05 sin 1, ...
    c, s = math.cos(1.0), math.sin(1.0)
    x, y = grid.cell_to_world(9, 0)
    assert (x, y) == pytest.approx((2 + 0.05 * c - 0.05 * s, 3 + 0.05 * s + 0.05 * c))
    # Cell (0, 9), the upper-right pixel: (0.95, 0.95) m in the map frame.
    x, y = grid.cell_to_world(0, 9)
    assert (x, y) == pytest.approx((2 + 0.95 * c - 0.95 * s, 3 + 0.95 * s + 0.95 * c))
    assert grid.world_to_cell(x, y) == (0, 9)
    # The corner of the map at the origin is the lower-left corner of cell (9, 0).
    assert world_to_ij(grid, 2.0, 3.0) == pytest.approx((9.5, -0.5))
    np.testing.assert_allclose(ij_to_world(grid, np.array([[9.5, -0.5]])), [[2.0, 3.0]])


def test_via_points_and_zones_given_in_metres_use_the_turned_frame(tmp_path):
    path, _ = nav2_testmap(tmp_path, "png")
    grid = load_map(path)
    x, y = grid.cell_to_world(6, 3)
    text = path.read_text().replace("a: {cell: [6, 3]}", f"a: {{xy: [{x}, {y}]}}")
    corners = [list(grid.cell_to_world(4, 3)), list(grid.cell_to_world(3, 4))]
    text += f"forbidden:\n  - name: rug\n    rect: {{xy: {corners}}}\n    active: false\n"
    path.write_text(text)
    back = load_map(path)
    assert back.via_points["a"].cell == (6, 3)
    assert back.zones[0].cells == (3, 3, 4, 4)


def test_a_turned_map_plans_the_turned_paths_and_round_trips(tmp_path):
    grid = load_map(nav2_testmap(tmp_path, "png")[0])
    flat = replace(grid, yaw=0.0, origin=(0.0, 0.0))
    turned, level = (Supervisor(g, WheeledRobot(), cache=False) for g in (grid, flat))
    assert set(turned.motions) == set(level.motions) and turned.motions
    c, s = math.cos(1.0), math.sin(1.0)
    for key, by_pattern in level.motions.items():
        p = by_pattern["harmonic"].path.points
        expected = np.stack([2 + c * p[:, 0] - s * p[:, 1], 3 + s * p[:, 0] + c * p[:, 1]], 1)
        np.testing.assert_allclose(turned.motions[key]["harmonic"].path.points, expected)
    assert load_map(write_ros(grid, tmp_path / "out" / "copy.yaml")).yaw == 1.0
    # Renders draw the map axis-aligned: the scene holds map-frame points at the origin.
    scene = map_scene(grid, paths=[turned.motions[next(iter(turned.motions))]["harmonic"].path])
    via = next(v for v in scene["via_points"] if v["name"] == "a")
    assert (via["x"], via["y"]) == pytest.approx((2.0 + 0.35, 3.0 + 0.35))
    assert scene["yaw"] == 1.0


def slam_map(tmp_path, *, seed: int = 3, px: tuple[int, int] = (240, 320)):
    """A map as map_saver writes a SLAM result: 5 cm pixels, an explored free region (254)
    bounded by walls (0) inside unknown space (205), round obstacles and speckle."""
    rng = np.random.default_rng(seed)
    rows, cols = px
    img = np.full(px, 205, dtype=np.uint8)
    rr, cc = np.mgrid[0:rows, 0:cols]
    room = (abs(rr - rows / 2) < rows / 2 - 12) & (abs(cc - cols / 2) < cols / 2 - 12)
    img[room] = 254
    edge = room & ~((abs(rr - rows / 2) < rows / 2 - 15) & (abs(cc - cols / 2) < cols / 2 - 15))
    img[edge] = 0
    for _ in range(6):  # round obstacles (table legs, bins, pillars): 0.2-0.5 m across
        r0, c0 = rng.integers(40, rows - 40), rng.integers(40, cols - 40)
        img[(rr - r0) ** 2 + (cc - c0) ** 2 < rng.integers(2, 5) ** 2] = 0
    img[rows // 2 - 2 : rows // 2 + 2, 60:70] = 205  # a patch of unknown on the floor
    Image.fromarray(img, mode="L").save(tmp_path / "slam.pgm")
    text = (
        "image: slam.pgm\nresolution: 0.05\norigin: [-8.0, -6.0, 0.3]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nrobot: {radius: 0.2}\n"
        f"via_points:\n  dock: {{cell: [30, 30]}}\n  desk: {{cell: [{rows - 30}, {cols - 30}]}}\n"
        f"  door: {{cell: [30, {cols - 30}]}}\nstart: dock\ngoal: desk\n"
    )
    path = tmp_path / "slam.yaml"
    path.write_text(text)
    return path


def test_a_slam_map_at_5_cm_with_unknown_cells_plans_keeping_the_radius(tmp_path):
    grid = load_map(slam_map(tmp_path))
    assert grid.occupied[120, 62]  # unknown (205) counts as occupied
    sup = Supervisor(grid, WheeledRobot(), cache=False)
    assert sup.grid.radius == 0.2
    verdict = sup.check_subgoal("dock", "desk")
    assert verdict.accepted, verdict.detail
    for a, b in zip(verdict.route[:-1], verdict.route[1:], strict=True):
        motion = sup.motion(a, b)
        assert motion.trajectory.reached
        assert motion.path.min_clearance_m >= 0.2 - 1e-9
        assert motion.trajectory.min_clearance_m >= 0.2 - 1e-9


def test_a_slam_map_at_5_cm_learns_its_task(tmp_path):
    path = slam_map(tmp_path, seed=5)
    out = tmp_path / "train.json"
    result = CliRunner().invoke(app, ["train", str(path), "--episodes", "40", "--json", str(out)])
    assert result.exit_code == 0, result.output
    learned = json.loads(out.read_text())
    assert learned["reached_goal"] and learned["loop_free"]
