"""Bake files: every malformed field is refused in one line naming the file, the line and the field.

No Mitsuba needed: the file is checked before any rendering.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from showrender.cli.main import cli
from showrender.errors import FormatError
from showrender.formats.bake_yaml import read_bake_yaml

GOOD = """showrender-bake: 1
name: t
scene:
  xml: stage.xml
  meshes:
    - {file: figure.obj, material: red}
materials:
  red: {type: plastic, color: [0.6, 0.1, 0.1], roughness: 0.2}
camera: {position: [0, -8, 2], look_at: [0, 0, 1], fov_deg: 50}
resolution: [64, 36]
lights:
  - {id: L1, position: [0, 0, 5]}
marks:
  - {name: C, position: [0, 0, 0]}
gobos:
  rings: rings.png
"""


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "stage.xml").write_text('<scene version="3.0.0"/>')
    (tmp_path / "figure.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "rings.png").write_bytes(b"\x89PNG")
    return tmp_path


def test_good_file_reads(folder):
    (folder / "bake.yaml").write_text(GOOD)
    spec = read_bake_yaml(folder / "bake.yaml")
    assert spec.xml == (folder / "stage.xml").resolve()
    assert spec.meshes[0].material == "red" and spec.materials["red"].roughness == 0.2
    assert (spec.width, spec.height, spec.spp, spec.indirect) == (64, 36, None, False)
    assert spec.lights[0].pass_intensity == 1000.0 and spec.out == folder.resolve()
    assert spec.gobos == {"rings": (folder / "rings.png").resolve()}


BAD = [
    (("figure.obj, material", "figuer.obj, material"), "line 6: scene.meshes[0].file: no such mesh file: figuer.obj"),
    (("material: red}", "material: blue}"), "line 6: scene.meshes[0].material: unknown material 'blue' (materials: red)"),
    (("{file: figure.obj, material: red}", "{file: figure.obj}"), "line 6: scene.meshes[0].material: missing"),
    (("{file: figure.obj,", "{file: stage.xml,"), "line 6: scene.meshes[0].file: expected a .obj / .ply / .gltf / .glb file"),
    (("type: plastic", "type: velvet"), "line 8: materials.red.type: unknown material type 'velvet'"),
    (("roughness: 0.2", "roughness: 2"), "line 8: materials.red.roughness: expected <= 1"),
    (("color: [0.6, 0.1, 0.1]", "color: [6, 1, 1]"), "line 8: materials.red.color: expected linear RGB reflectances in [0, 1]"),
    (("xml: stage.xml", "xml: stages.xml"), "line 4: scene.xml: no such Mitsuba XML scene: stages.xml"),
    (("fov_deg: 50", "fov_deg: 0"), "line 9: camera.fov_deg: expected > 0"),
    (("look_at: [0, 0, 1]", "look_at: [0, -8, 2]"), "line 9: camera.look_at: look_at equals position"),
    (("resolution: [64, 36]", "resolution: [64]"), "line 10: resolution: expected [width, height]"),
    (("resolution: [64, 36]", "resolution: [64, 36.5]"), "line 10: resolution[1]: expected a whole number"),
    (("- {id: L1, position: [0, 0, 5]}", "- {id: L1, position: [0, 0]}"), "line 12: lights[0].position: expected [x, y, z]"),
    (("- {id: L1, position: [0, 0, 5]}", "- {id: L1, position: [0, 0, 5]}\n  - {id: L1, position: [1, 0, 5]}"),
     "line 13: lights[1].id: duplicate light id 'L1'"),
    (("- {id: L1,", "- {id: L/1,"), "line 12: lights[0].id: not usable as a file name"),
    (("position: [0, 0, 5]}", "position: [0, 0, 5], pass_intensity: -3}"), "line 12: lights[0].pass_intensity: expected > 0"),
    (("position: [0, 0, 5]}", "position: [0, 0, 5], colour: red}"), "line 12: lights[0].colour: unknown field"),
    (("rings: rings.png", "rings: ring.png"), "line 16: gobos.rings: no such gobo image: ring.png"),
    (("showrender-bake: 1", "showrender-bake: 2"), "line 1: showrender-bake: unknown bake file version 2"),
    (("showrender-bake: 1", "showrender-bake: 1\nspp: 0"), "line 2: spp: expected a whole number in 1..1048576, found 0"),
    (("showrender-bake: 1", "showrender-bake: 1\nindirect: yes please"), "line 2: indirect: expected true or false"),
    (("lights:\n", "lightz:\n"), "line 11: lightz: unknown field"),
    (("scene:\n  xml: stage.xml\n  meshes:\n    - {file: figure.obj, material: red}\n", "scene: {}\n"),
     "line 3: scene: expected 'xml' (a Mitsuba scene) and/or 'meshes'"),
    (("marks:\n  - {name: C", "marks:\n  - {nam: C"), "line 14: marks[0].nam: unknown field"),
    (("  - {id: L1", "  -{id: L1"), "invalid YAML"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {resolution: [2048, 2048]}"),
     "line 11: shadow_maps.resolution: a lat-long map is twice as wide as high: expected [4096, 2048] or "
     "[2048, 1024], found [2048, 2048]"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps:\n  resolution: 2048"),
     "line 12: shadow_maps.resolution: expected [width, height] with width = 2 x height (default [2048, 1024])"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {resolution: [8, 4]}"),
     "line 11: shadow_maps.resolution[0]: expected a whole number in 16..8192, found 8"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {resolution: [16384, 8192]}"),
     "line 11: shadow_maps.resolution[0]: expected a whole number in 16..8192, found 16384"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {resolution: [2048, 1024.5]}"),
     "line 11: shadow_maps.resolution[1]: expected a whole number"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {supersample: 0}"),
     "line 11: shadow_maps.supersample: expected a whole number in 1..8, found 0"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {near_m: -0.1}"),
     "line 11: shadow_maps.near_m: expected >= 0"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: {size: 512}"),
     "line 11: shadow_maps.size: unknown field"),
    (("resolution: [64, 36]", "resolution: [64, 36]\nshadow_maps: 512"), "line 11: shadow_maps: expected"),
]


@pytest.mark.parametrize("edit, expected", BAD, ids=[e for _, e in BAD])
def test_bad_bake_files(folder, edit, expected):
    assert edit[0] in GOOD, edit[0]
    (folder / "bake.yaml").write_text(GOOD.replace(*edit))
    with pytest.raises(FormatError) as err:
        read_bake_yaml(folder / "bake.yaml")
    assert expected in str(err.value)
    assert str(err.value).startswith(str(folder / "bake.yaml"))
    assert "\n" not in str(err.value)


def test_shadow_maps_default_to_2048x1024_and_can_be_turned_off(folder):
    (folder / "bake.yaml").write_text(GOOD)
    maps = read_bake_yaml(folder / "bake.yaml").shadow_maps
    assert (maps.width, maps.height, maps.supersample, maps.near_m) == (2048, 1024, 2, 0.05)
    (folder / "bake.yaml").write_text(GOOD + "shadow_maps: false\n")
    assert read_bake_yaml(folder / "bake.yaml").shadow_maps is None
    (folder / "bake.yaml").write_text(GOOD + "shadow_maps: {resolution: [512, 256], supersample: 1, near_m: 0}\n")
    maps = read_bake_yaml(folder / "bake.yaml").shadow_maps
    assert (maps.width, maps.height, maps.supersample, maps.near_m) == (512, 256, 1, 0.0)


def test_cli_refuses_a_bad_bake_file_in_one_line(folder):
    (folder / "bake.yaml").write_text(GOOD.replace("material: red}", "material: blue}"))
    result = CliRunner().invoke(cli, ["bake", str(folder / "bake.yaml")])
    assert result.exit_code == 2
    assert result.output.count("\n") == 1 and result.output.startswith("error: ")
    assert "unknown material 'blue'" in result.output


def test_cli_needs_width_with_height(folder):
    (folder / "bake.yaml").write_text(GOOD)
    result = CliRunner().invoke(cli, ["bake", str(folder / "bake.yaml"), "--width", "20"])
    assert result.exit_code == 2 and "--width and --height go together" in result.output


def test_missing_bake_file(tmp_path):
    result = CliRunner().invoke(cli, ["bake", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2 and "no such bake file" in result.output


def test_a_key_given_twice_is_named_with_its_line(tmp_path):
    from showrender.errors import FormatError
    from showrender.formats.yaml_fields import load_yaml

    path = tmp_path / "twice.yaml"
    path.write_text("showrender-bake: 1\ncamera:\n  fov_deg: 40\n  fov_deg: 50\n")
    with pytest.raises(FormatError, match=r"line 4: camera\.fov_deg: key given twice"):
        load_yaml(path, "bake file")
