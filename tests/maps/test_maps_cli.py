"""``varauto maps``: list, check and render, with exit code 2 and no traceback on bad input."""

from __future__ import annotations

import pytest
from maps_testfiles import room_doc
from PIL import Image
from typer.testing import CliRunner

from varauto.interfaces.cli.app import app
from varauto.maps import builtin_names, load_map
from varauto.rendering.png import figure_size
from varauto.rendering.scene import map_scene

runner = CliRunner()


def test_list_shows_every_builtin_with_its_size():
    result = runner.invoke(app, ["maps", "list"])
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert [line.split()[0] for line in lines] == builtin_names()
    assert any(line.startswith("office") and "50 x 50 cells" in line for line in lines)


def test_check_a_good_file_prints_its_summary(map_file):
    path = map_file(room_doc())
    result = runner.invoke(app, ["maps", "check", str(path)])
    assert result.exit_code == 0
    assert result.stdout.startswith(f"room ({path}): 10 x 16 cells")


def test_check_prints_warnings(map_file):
    doc = room_doc()
    doc["via_points"]["c"] = {"cell": [6, 3]}
    doc["grid"] = "\n".join(r[:8] + "#" + r[9:] for r in doc["grid"].splitlines())
    result = runner.invoke(app, ["maps", "check", str(map_file(doc))])
    assert result.exit_code == 0
    assert "warning: " in result.stdout and "via_points.b" in result.stdout


def test_check_a_bad_file_lists_each_problem_and_exits_2(map_file):
    path = map_file(room_doc(colour="red", resolution=0, start="door"))
    result = runner.invoke(app, ["maps", "check", str(path)])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert len(lines) == 3 and all(line.startswith(f"error: {path}: ") for line in lines)
    assert "Traceback" not in result.output and result.stdout == ""


def test_check_a_missing_file_exits_2():
    result = runner.invoke(app, ["maps", "check", "no/such/map.yaml"])
    assert result.exit_code == 2
    assert result.stderr.startswith("error: no/such/map.yaml: (file): no such file")


def test_render_writes_a_png_of_the_documented_size(tmp_path):
    out = tmp_path / "office.png"
    result = runner.invoke(app, ["maps", "render", "office", "--out", str(out), "--dpi", "50"])
    assert result.exit_code == 0, result.output
    width, height = figure_size(map_scene(load_map("office")))
    assert Image.open(out).size == (round(width * 50), round(height * 50))


def test_render_an_unknown_via_point_exits_2_naming_it(tmp_path):
    out = tmp_path / "x.png"
    result = runner.invoke(app, ["maps", "render", "office", "--out", str(out), "--via", "sofa"])
    assert result.exit_code == 2
    assert "no via point named 'sofa'" in result.stderr
    assert not out.exists()


def test_render_a_bad_map_exits_2(map_file, tmp_path):
    path = map_file(room_doc(resolution=-1))
    result = runner.invoke(app, ["maps", "render", str(path), "--out", str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "resolution" in result.stderr


def test_render_with_a_controller_overlay(tmp_path, monkeypatch):
    pytest.importorskip("varauto.control.harmonic")
    monkeypatch.setenv("VARAUTO_CACHE_DIR", str(tmp_path / "cache"))
    out = tmp_path / "lab.png"
    result = runner.invoke(
        app, ["maps", "render", "mavhome-lab", "--out", str(out), "--via", "via-005"]
    )
    assert result.exit_code == 0, result.output
    assert Image.open(out).size[0] == 700


def test_render_to_a_folder_exits_2_before_any_work(tmp_path, monkeypatch):
    def no_solve(*args, **kwargs):
        raise AssertionError("the overlay was computed before --out was checked")

    monkeypatch.setattr("varauto.control.harmonic.controller_fields", no_solve)
    result = runner.invoke(
        app, ["maps", "render", "office", "--out", str(tmp_path), "--via", "cubicle"]
    )
    assert result.exit_code == 2
    assert f"{tmp_path}: --out: is a folder" in result.stderr


@pytest.mark.parametrize("args", [
    ["maps", "check", "no/such/map.yaml"],
    ["maps", "check", "BAD", "--radius", "0.2"],
    ["maps", "check", "office", "--radius", "0.9"],
    ["maps", "render", "BAD", "--out", "OUT"],
    ["maps", "render", "office", "--out", "OUT", "--via", "sofa"],
    ["maps", "render", "office", "--out", "DIR"],
])
def test_every_maps_error_is_the_error_style_of_every_command(args, map_file, tmp_path):
    bad = map_file(room_doc(colour="red", resolution=0, start="door"))
    subst = {"BAD": str(bad), "OUT": str(tmp_path / "x.png"), "DIR": str(tmp_path)}
    result = runner.invoke(app, [subst.get(a, a) for a in args])
    assert result.exit_code == 2 and result.stdout == ""
    lines = result.stderr.splitlines()
    assert lines and all(line.startswith("error: ") and line.count(": ") >= 2 for line in lines)
    assert "Traceback" not in result.output
