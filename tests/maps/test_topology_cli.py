"""A ROS map as map_saver writes it (a header, no via points) works everywhere, as is."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image
from topology_testmaps import courtyard
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.maps import load_map, ros
from varauto.maps.topology import voronoi_of
from varauto.rendering.scene import map_scene
from varauto.smdp.world import make_world

runner = CliRunner()
HEADER = (
    "image: floor.pgm\nresolution: 0.05\norigin: [-3.0, -2.0, 0.0]\nnegate: 0\n"
    "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
)


@pytest.fixture(scope="module")
def saver_map(tmp_path_factory):
    """The courtyard floor at 0.05 m as map_saver leaves it: a PGM with unknown grey
    outside the building, and a header that names no via point, robot or task."""
    folder = tmp_path_factory.mktemp("slam")
    occ = np.pad(courtyard(0.05).occupied, 20, constant_values=True)
    pixels = np.where(occ, ros.OCCUPIED_PIXEL, ros.FREE_PIXEL).astype(np.uint8)
    pixels = np.vstack([np.full((60, pixels.shape[1]), 205, np.uint8), pixels])  # 3 m unknown
    Image.fromarray(pixels, mode="L").save(folder / "floor.pgm")
    (folder / "map.yaml").write_text(HEADER)
    return folder / "map.yaml"


def test_a_header_only_map_loads_with_derived_via_points_and_a_default_task(saver_map):
    grid = load_map(saver_map)
    assert len(grid.via_points) >= 5 and all(v.derived for v in grid.via_points.values())
    assert grid.task_derived and grid.start != grid.goal


def test_maps_check_says_what_was_derived_and_writes_the_graph(saver_map, tmp_path):
    out = tmp_path / "graph.json"
    result = runner.invoke(app, ["maps", "check", str(saver_map), "--json", str(out)])
    assert result.exit_code == 0, result.output
    assert "derived from the free space" in result.stdout
    assert "the map names no task: the two via points farthest apart" in result.stdout
    doc = json.loads(out.read_text())
    assert set(doc) >= {"via_points", "controllers", "robot", "warnings"}
    assert all(set(v) == {"xy", "derived"} and v["derived"] for v in doc["via_points"].values())
    assert doc["robot"]["radius"] == 0.25
    grid = doc["grid"]  # 0.05 m cells, merged 2 x 2 for the 0.25 m robot (model.md §5.3)
    assert grid["file_resolution"] == 0.05 and grid["merged"] == 2
    assert grid["resolution"] == pytest.approx(0.1)
    for c in doc["controllers"]:
        assert set(c) == {"from", "to", "length_m", "tau_s"} and c["length_m"] > 0
        assert c["tau_s"] > 0 and c["from"] in doc["via_points"] and c["to"] in doc["via_points"]


def test_maps_topology_writes_a_file_a_person_can_edit_and_load_back(saver_map, tmp_path):
    out = tmp_path / "named.yaml"
    result = runner.invoke(app, ["maps", "topology", str(saver_map), "--out", str(out)])
    assert result.exit_code == 0, result.output
    derived, edited = load_map(saver_map), load_map(out)
    assert {n: v.cell for n, v in edited.via_points.items()} == {
        n: v.cell for n, v in derived.via_points.items()
    }
    assert not any(v.derived for v in edited.via_points.values())  # now the file's own
    text = out.read_text().replace("room-1:", "hall:")
    for key in ("start", "goal"):
        text = text.replace(f"{key}: room-1", f"{key}: hall")
    out.write_text(text)
    assert "hall" in load_map(out).via_points


def test_render_draws_the_controller_graph_cropped_to_the_known_area(saver_map, tmp_path):
    out = tmp_path / "graph.png"
    result = runner.invoke(app, ["maps", "render", str(saver_map), "--graph", "--out", str(out)])
    assert result.exit_code == 0, result.output
    grid = load_map(saver_map)
    x0, x1, y0, y1 = map_scene(grid)["view"]
    top = grid.origin[1] + grid.size_m[1]
    assert top - y1 == pytest.approx(3.0 + 1.0 + 0.2 - 1.0)  # unknown, pad, wall; less 1 m
    assert (x0, y0) == pytest.approx((grid.origin[0] + 0.2, grid.origin[1] + 0.2))
    with Image.open(out) as img:
        assert img.size[0] > 0


def test_start_and_goal_may_be_given_in_metres(saver_map):
    world = make_world(load_map(saver_map), cache=False)
    name = world.graph.names[3]
    x, y = world.grid.via_xy(name)
    graph = world.task(f"{x + 0.1:g},{y - 0.1:g}", name)
    assert graph.names[graph.start] == graph.names[graph.goal] == name
    part = voronoi_of(world.grid)
    with pytest.raises(ValueError, match="is not free"):
        world.task("-2.9,-1.9")  # inside the outer wall
    assert part.labels.max() == len(world.graph.names)


def test_train_and_the_env_take_the_map_as_it_is(saver_map, tmp_path):
    result = runner.invoke(app, ["train", str(saver_map), "--episodes", "30", "--json",
                                 str(tmp_path / "t.json")])
    assert result.exit_code == 0, result.output
    env = gym.make("varauto/Navigation-v0", map=str(saver_map), progress=False)
    obs, info = env.reset(seed=0)
    assert info["via_point"] == load_map(saver_map).start
    env.close()
