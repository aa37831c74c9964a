"""``showrender venue from-mvr``: an MVR rig to a bake file, meshes, GDTFs and a starter show.

Without Mitsuba: what is written (and that it validates), the focus-point
marks, layers, the patch, hung and standing fixtures driven through DMX,
bad input. With Mitsuba (``mitsuba`` marker): a two-fixture rig with a truss
imported, baked at 160x90 and rendered through its patch, the beams found
where the geometry puts them; the public sample imported, baked, rendered.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pymvr
import pytest
import yaml
from click.testing import CliRunner

from mvr_files import (
    BMFL, BMFL_LENS_M, BMFL_MODE, PAR, box_3ds, box_glb, fixture, gdtf_bytes, geometries, matrix, rot_x, rot_z,
    uid, write_mvr,
)
from showrender.cli.main import cli
from showrender.dmx.model import BeamTarget, FixtureModel
from showrender.errors import ShowrenderError
from showrender.formats.bake_yaml import read_bake_yaml
from showrender.formats.show_patch import read_show_patch
from showrender.pipeline.mvr_import import import_mvr, mvr_info
from showrender.profiles import load_profile

HUNG_AT_MM = (-2000, 0, 2850)
ABOVE_AT_MM = (2000, 0, 6000)
TRUSS_MM = (6000, 300, 300)


def _layer(name, n, **kw):
    return pymvr.Layer(name=name, uuid=uid(n), child_list=pymvr.ChildList(**kw))


@pytest.fixture
def rig(tmp_path, shared) -> Path:
    """Three layers: a truss in a nested group, two BMFLs (hung under, hung above), a set with symbols."""
    truss = pymvr.Truss(name="Truss 1", uuid=uid(10),
                        geometries=geometries(("truss.3ds", pymvr.Matrix(0))))
    grid = pymvr.GroupObject(name="Grid", uuid=uid(11), matrix=matrix(offset_mm=(0, 0, 3000)),
                             child_list=pymvr.ChildList(trusses=[truss]))
    speaker = pymvr.Symdef(name="Speaker", uuid=uid(30), child_list=pymvr.SymdefChildList(
        geometry3d=[pymvr.Geometry3D(file_name="speaker.glb", matrix=pymvr.Matrix(0))]))
    riser = pymvr.SceneObject(name="Riser", uuid=uid(20), matrix=matrix(offset_mm=(0, 3000, 250)),
                              geometries=pymvr.Geometries(
                                  geometry3d=[pymvr.Geometry3D(file_name="riser.glb", matrix=pymvr.Matrix(0))],
                                  symbol=[pymvr.Symbol(uuid=uid(21), symdef=uid(30),
                                                       matrix=matrix(offset_mm=(-3000, 0, 500)))]))
    focus = pymvr.FocusPoint(name="DSC", uuid=uid(40), matrix=matrix(offset_mm=(0, -1000, 1500)))
    lights = [
        fixture(1, "Hung", "BMFL.gdtf", BMFL_MODE, offset_mm=HUNG_AT_MM, address=1, fixture_id="101"),
        fixture(2, "Above", "BMFL.gdtf", BMFL_MODE, offset_mm=ABOVE_AT_MM, address=513, fixture_id="102",
                focus=uid(40)),
    ]
    files = {"BMFL.gdtf": gdtf_bytes(BMFL), "truss.3ds": box_3ds(TRUSS_MM, (180, 180, 190)),
             "riser.glb": box_glb((2, 1, 0.5)), "speaker.glb": box_glb((0.6, 0.6, 1.0), (0.05, 0.05, 0.05))}
    return write_mvr(tmp_path / "rig.mvr", [
        _layer("Rigging", 100, group_objects=[grid]),
        _layer("Lights", 101, fixtures=lights, focus_points=[focus]),
        _layer("Set", 102, scene_objects=[riser]),
    ], files, symdefs=[speaker])


def test_import_writes_a_bake_file_and_show_that_validate(rig, tmp_path):
    out = tmp_path / "venue"
    report = import_mvr(rig, out, resolution=(160, 90))
    spec = read_bake_yaml(out / "bake.yaml")
    assert spec.out == out.resolve() and (spec.width, spec.height) == (160, 90)
    lights = {light.id: light.position for light in spec.lights}
    assert set(lights) == {"101-Hung", "102-Above"}
    # the venue light is the BMFL's lens at home, 0.813 m below the fixture's origin
    assert lights["101-Hung"] == pytest.approx((-2.0, 0.0, 2.85 + BMFL_LENS_M))
    assert lights["102-Above"] == pytest.approx((2.0, 0.0, 6.0 + BMFL_LENS_M))
    assert [m["name"] for m in spec.marks] == ["DSC"]
    assert spec.marks[0]["position"] == [0.0, -1.0, 0.0] and spec.marks[0]["height"] == 1.5
    patch, venue, _ = read_show_patch(out / "show.yaml")
    assert venue == out.resolve()
    assert [(p.id, p.universe, p.address, p.mode) for p in patch] == [
        ("101-Hung", 1, 1, BMFL_MODE), ("102-Above", 2, 1, BMFL_MODE)]
    assert (out / patch[0].profile).is_file() and patch[0].light == "101-Hung"
    show = yaml.safe_load((out / "show.yaml").read_text())
    assert [c["label"] for c in show["cues"]] == ["Home, black", "Full, open white"]
    assert show["cues"][1]["levels"]["102-Above"] == {"intensity": 1, "aim": "DSC"}   # its MVR Focus
    assert show["cues"][1]["levels"]["101-Hung"] == {"intensity": 1, "pan_deg": 0, "tilt_deg": 0}
    # meshes: truss (3DS, mm) + riser and the speaker symbol (GLB, m) + the floor, in world metres
    names = sorted(p.name for p in (out / "scene").iterdir())
    assert "floor.ply" in names and len(names) == 4  # truss grey-blue, riser green, speaker black, floor
    assert report.plan.objects_used == 2
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".venue")]


def test_info_lists_each_layer_and_what_is_left_out(rig):
    data = mvr_info(rig)
    by = {layer["name"]: layer for layer in data["layers"]}
    assert [f["name"] for f in by["Lights"]["fixtures"]] == ["Hung", "Above"]
    assert by["Lights"]["fixtures"][1]["patch"] == "2.1"
    assert by["Rigging"]["trusses"][0]["origin"] == [0.0, 0.0, 3.0]
    assert by["Set"]["scene_objects"][0]["models"] == ["riser.glb", "speaker.glb"]
    assert by["Lights"]["focus_points"] == [{"name": "DSC", "position": [0.0, -1.0, 1.5]}]
    assert data["counts"]["fixtures"] == 2 and data["counts"]["trusses"] == 1
    # the speaker symbol (0.6 m wide at x = -3), the focus point, the riser on the floor; the upper lens
    assert data["bbox_m"] == {"min": [-3.3, -1.0, 0.0], "max": [3.0, 3.5, round(6.0 + BMFL_LENS_M, 3)]}


def test_info_cli_text_and_json(rig):
    r = CliRunner().invoke(cli, ["venue", "from-mvr", str(rig), "--info"])
    assert r.exit_code == 0, r.output
    assert "layer 'Rigging':" in r.output and "truss 'Truss 1' at [0.0, 0.0, 3.0]" in r.output
    assert "fixture 'Above' FixtureID 102: BMFL.gdtf, mode 'Mode 2 - Reduced 8 bit', patch 2.1" in r.output
    r = CliRunner().invoke(cli, ["venue", "from-mvr", str(rig), "--info", "--json", "--layers", "Lights"])
    data = json.loads(r.output)
    assert [layer["imported"] for layer in data["layers"]] == [False, True, False]
    assert "layer 'Set' (not in --layers)" in data["left_out"]


def test_layers_choose_what_is_imported(rig, tmp_path):
    report = import_mvr(rig, tmp_path / "v", layers=["lights", "Rigging"])
    assert report.plan.layers == ["Lights", "Rigging"] and report.plan.objects_used == 1
    with pytest.raises(ShowrenderError, match=r"--layers: no layer 'Stage' \(layers: 'Rigging', 'Lights', 'Set'\)"):
        import_mvr(rig, tmp_path / "w", layers=["Stage"])
    assert not (tmp_path / "w").exists()


def _mount_of(out: Path, fid: str):
    patch, _, _ = read_show_patch(out / "show.yaml")
    entry = next(p for p in patch if p.id == fid)
    spec = read_bake_yaml(out / "bake.yaml")
    light = next(light for light in spec.lights if light.id == fid)
    return FixtureModel(load_profile(out / entry.profile), entry.mode, mounting=entry.mounting,
                        position=light.position), light.position


def test_hung_and_standing_fixtures_pan_and_tilt_the_right_way(tmp_path, shared):
    turned = rot_z(90)                   # hung, turned to face +X... its local +Y now points to -X
    standing = rot_x(180)                # base on the floor, beam up at home
    lights = [fixture(1, "Hung", "BMFL.gdtf", BMFL_MODE, rotation=turned, offset_mm=(0, 0, 5000), address=1),
              fixture(2, "Floor", "BMFL.gdtf", BMFL_MODE, rotation=standing, offset_mm=(3000, 0, 0), address=41)]
    path = write_mvr(tmp_path / "m.mvr", [_layer("L", 100, fixtures=lights)], {"BMFL.gdtf": gdtf_bytes(BMFL)})
    out = tmp_path / "v"
    import_mvr(path, out)
    for fid, r, lens_sign in (("Hung", turned, -1), ("Floor", standing, +1)):
        model, position = _mount_of(out, fid)
        # the lens is below a hung fixture's origin and above a standing one's
        assert position[2] - (5.0 if fid == "Hung" else 0.0) == pytest.approx(lens_sign * -BMFL_LENS_M)
        for pan, tilt in ((0, 0), (0, 40), (60, 30), (-90, -45)):
            dmx, warnings = model.encode(BeamTarget(intensity=1, pan_deg=pan, tilt_deg=tilt))
            assert not [w for w in warnings if "outside" in w]
            got = np.array(model.evaluate(dmx).direction)
            p, t = math.radians(pan), math.radians(tilt)
            # the GDTF frame's beam at (pan, tilt), taken to the world by the MVR matrix itself
            local = np.array([-math.sin(p) * math.sin(t), math.cos(p) * math.sin(t), -math.cos(t)])
            np.testing.assert_allclose(got, r @ local, atol=2e-2, err_msg=f"{fid} pan {pan} tilt {tilt}")
        home = np.array(model.evaluate(model.encode(BeamTarget(intensity=1, pan_deg=0, tilt_deg=0))[0]).direction)
        np.testing.assert_allclose(home, [0, 0, lens_sign], atol=1e-3)
        # aiming at a floor point solves pan/tilt through the same mounting
        target = np.array([1.0, 2.0, 0.0]) if fid == "Hung" else np.array([3.0, 2.0, 4.0])
        dmx, _ = model.encode(BeamTarget(intensity=1, aim=tuple(target)))
        want = (target - np.array(position)) / np.linalg.norm(target - np.array(position))
        np.testing.assert_allclose(model.evaluate(dmx).direction, want, atol=2e-2)


def test_unpatched_fixtures_are_patched_after_the_others_with_a_warning(tmp_path, shared):
    lights = [fixture(1, "A", "par.gdtf", "Default", address=None),
              fixture(2, "B", "par.gdtf", "Default", address=1030),
              fixture(3, "C", "par.gdtf", "Default", address=None, breaks={2: 40})]
    path = write_mvr(tmp_path / "p.mvr", [_layer("L", 100, fixtures=lights)], {"par.gdtf": gdtf_bytes(PAR)})
    report = import_mvr(path, tmp_path / "v")
    patch, _, _ = read_show_patch(tmp_path / "v" / "show.yaml")
    got = {p.id: (p.universe, p.address) for p in patch}
    assert got == {"A": (3, 11), "B": (3, 6), "C": (3, 16)}   # the par's Default mode is 5 channels
    text = "\n".join(report.warnings)
    assert "2 fixture(s) have no DMX address in the MVR" in text and "from 3.11 on" in text
    assert "C: the MVR gives break 2 an address (1.40) but mode 'Default' has no channels on DMX break 3" in text


def test_a_bad_model_is_skipped_with_a_warning_naming_it(tmp_path, shared):
    trusses = [pymvr.Truss(name="Good", uuid=uid(10), geometries=geometries(("good.3ds", pymvr.Matrix(0)))),
               pymvr.Truss(name="Bad", uuid=uid(11), geometries=geometries(("bad.3ds", pymvr.Matrix(0))))]
    path = write_mvr(tmp_path / "b.mvr", [_layer("L", 100, trusses=trusses,
                                                  fixtures=[fixture(1, "A", "par.gdtf", "Default", address=1)])],
                     {"par.gdtf": gdtf_bytes(PAR), "good.3ds": box_3ds((1000, 1000, 1000)), "bad.3ds": b"\x4d\x4d" * 9})
    r = CliRunner().invoke(cli, ["venue", "from-mvr", str(path), "--out", str(tmp_path / "v")])
    assert r.exit_code == 0, r.output
    assert "warning: model skipped: truss 'Bad': " in r.output and "bad.3ds: unreadable model" in r.output
    assert (tmp_path / "v" / "scene").is_dir()


@pytest.mark.parametrize("case, message", [
    ("missing gdtf", r"GDTFSpec: 'BMFL.gdtf' is not in the archive"),
    ("bad mode", r"GDTFMode: 'Mode 7' is not a mode of BMFL.gdtf \(modes: 'Mode 1 - Standard 16 bit', "
                 r"'Mode 2 - Reduced 8 bit'\)"),
    ("exists", r"already exists; choose another --out, or --force"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, shared, case, message):
    files = {} if case == "missing gdtf" else {"BMFL.gdtf": gdtf_bytes(BMFL)}
    mode = "Mode 7" if case == "bad mode" else BMFL_MODE
    path = write_mvr(tmp_path / "x.mvr", [_layer("L", 100, fixtures=[fixture(1, "A", "BMFL.gdtf", mode)])], files)
    out = tmp_path / "out"
    if case == "exists":
        out.mkdir()
        (out / "keep.txt").write_text("mine")
    r = CliRunner().invoke(cli, ["venue", "from-mvr", str(path), "--out", str(out)])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.output
    import re

    assert re.search(message, lines[0]), lines[0]
    if case == "exists":
        assert (out / "keep.txt").read_text() == "mine"
    else:
        assert not out.exists()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".out")] == []


def test_force_replaces_only_once_the_new_folder_is_complete(rig, tmp_path):
    out = tmp_path / "v"
    import_mvr(rig, out)
    (out / "old.txt").write_text("x")
    with pytest.raises(ShowrenderError):
        import_mvr(rig, out, force=True, layers=["nope"])
    assert (out / "old.txt").exists()        # a failed import leaves the old folder alone
    import_mvr(rig, out, force=True)
    assert not (out / "old.txt").exists() and (out / "bake.yaml").is_file()


# -- with Mitsuba ------------------------------------------------------------------------


def _pixel(camera: dict, width: int, height: int, point) -> tuple[int, int]:
    import torch

    from showrender.kernel.camera import project_points

    t = lambda v: torch.tensor(v, dtype=torch.float64)  # noqa: E731
    col, row, depth = project_points(t(point), t(camera["position"]), t(camera["look_at"]), t(camera["up"]),
                                     camera["fov_deg"], width, height, camera.get("fov_axis", "x"))
    assert depth > 0
    return int(col), int(row)


def _render_cue(out: Path, cue: str) -> np.ndarray:
    from showrender.formats.exr import read_exr

    r = CliRunner().invoke(cli, ["bake", str(out / "bake.yaml"), "-q"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["venue", "check", str(out)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["render", str(out / "show.yaml"), "--cues", cue, "--out", str(out / "render")])
    assert r.exit_code == 0, r.output
    (exr,) = sorted((out / "render" / "holds").glob(f"cue_{cue}_*.exr"))
    image, _ = read_exr(exr)
    return image[:, :, :3].mean(axis=2)


@pytest.mark.mitsuba
def test_two_fixtures_and_a_truss_bake_and_render_where_the_geometry_says(tmp_path, shared):
    pytest.importorskip("mitsuba")
    truss = pymvr.Truss(name="Truss", uuid=uid(10), matrix=matrix(offset_mm=(0, 0, 3000)),
                        geometries=geometries(("truss.3ds", pymvr.Matrix(0))))
    lights = [fixture(1, "Hung", "BMFL.gdtf", BMFL_MODE, offset_mm=HUNG_AT_MM, address=1),
              fixture(2, "Above", "BMFL.gdtf", BMFL_MODE, offset_mm=ABOVE_AT_MM, address=41)]
    path = write_mvr(tmp_path / "e2e.mvr", [_layer("Rig", 100, fixtures=lights, trusses=[truss])],
                     {"BMFL.gdtf": gdtf_bytes(BMFL), "truss.3ds": box_3ds(TRUSS_MM)})
    out = tmp_path / "venue"
    r = CliRunner().invoke(cli, ["venue", "from-mvr", str(path), "--out", str(out), "--resolution", "160x90",
                                 "--camera", "0,-9,4", "--look-at", "0,0,0.5"])
    assert r.exit_code == 0, r.output
    lum = _render_cue(out, "2")   # full, open white, pan/tilt at home: both beams straight down
    camera = read_bake_yaml(out / "bake.yaml").camera
    at = lambda p: lum[_pixel(camera, 160, 90, p)[::-1]]  # noqa: E731
    dark = at((0.0, 2.5, 0.0))     # floor outside both beams
    hung = at((-2.0, 0.0, 0.0))    # below the hung fixture's lens
    assert hung > 20 * max(dark, 1e-6) and hung > 0.05 * lum.max()
    # the fixture above the truss: its beam axis lands in the truss's shadow, the beam around it is lit
    centre = at((2.0, 0.0, 0.0))
    beside = min(at((2.0, -0.9, 0.0)), at((2.0, 0.9, 0.0)))
    assert beside > 20 * max(dark, 1e-6)
    assert centre < 0.1 * beside, (centre, beside)
    # the truss is where the MVR put it: the position pass sees its front face at 3 m
    from showrender.formats.exr import read_exr

    positions, _ = read_exr(out / "position.exr")
    col, row = _pixel(camera, 160, 90, (1.0, -0.15, 3.0))
    np.testing.assert_allclose(positions[row, col, 1:3], [-0.15, 3.0], atol=0.08)


@pytest.mark.mitsuba
def test_public_sample_imports_bakes_and_renders(tmp_path, shared):
    pytest.importorskip("mitsuba")
    out = tmp_path / "basic"
    r = CliRunner().invoke(cli, ["venue", "from-mvr", str(shared / "mvr/basic_fixture.mvr"), "--out", str(out),
                                 "--resolution", "160x90"])
    assert r.exit_code == 0, r.output
    assert "1 fixture(s) have no DMX address in the MVR" in r.output
    lum = _render_cue(out, "2")
    camera = read_bake_yaml(out / "bake.yaml").camera
    col, row = _pixel(camera, 160, 90, (5.0, 5.0, 0.0))   # the par hangs at (5, 5, 5), beam down
    assert lum[row, col] > 0.05 * lum.max() > 0


def test_each_dmx_break_with_an_address_is_patched(tmp_path, shared):
    import zipfile

    from mvr_files import rewrite_member

    # the par with its white emitter moved to a second DMX break (slot 2 there), made here from the real file
    src = shared / PAR
    with zipfile.ZipFile(src) as z:
        xml = z.read("description.xml").decode("utf-8")
    xml = xml.replace('DMXBreak="1" Geometry="Beam" Highlight="None" InitialFunction="Beam_ColorAdd_W'
                      '.ColorAdd_W.ColorAdd_W" Offset="5"',
                      'DMXBreak="2" Geometry="Beam" Highlight="None" InitialFunction="Beam_ColorAdd_W'
                      '.ColorAdd_W.ColorAdd_W" Offset="2"')
    assert 'DMXBreak="2"' in xml
    two = rewrite_member(src, tmp_path / "two.gdtf", "description.xml", xml.encode("utf-8"))
    lights = [fixture(1, "A", "two.gdtf", "Default", address=1, breaks={1: 1025})]
    path = write_mvr(tmp_path / "b.mvr", [_layer("L", 100, fixtures=lights)], {"two.gdtf": two.read_bytes()})
    import_mvr(path, tmp_path / "v")
    patch, _, _ = read_show_patch(tmp_path / "v" / "show.yaml")
    assert [(p.id, p.profile, p.universe, p.address, p.light) for p in patch] == [
        ("A", "gdtf/two.gdtf", 1, 1, "A"), ("A.break2", "generic/raw-2", 3, 1, None)]
    r = CliRunner().invoke(cli, ["patch", "check", str(tmp_path / "v" / "show.yaml")])
    assert "overlap" not in r.output, r.output
