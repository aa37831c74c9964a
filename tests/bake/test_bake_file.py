"""``showrender bake``: tiny bake files rendered with Mitsuba, checked against exact answers.

Analytic first (plane and sphere positions to 1 mm, Lambert to 2 %), then
the whole loop against Mitsuba's own spot light, then resume, --only,
errors and warnings through the CLI. Every scene is a few dozen pixels.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from click.testing import CliRunner  # noqa: E402

from image_compare import compare_images  # noqa: E402

from showrender.bake import mitsuba_bake as mb  # noqa: E402
from showrender.bake.bake_file import KEY_ATTR, run_bake  # noqa: E402
from showrender.cli.main import cli  # noqa: E402
from showrender.errors import ShowrenderError  # noqa: E402
from showrender.formats.bake_yaml import read_bake_yaml  # noqa: E402
from showrender.formats.exr import read_exr, read_exr_header  # noqa: E402

pytestmark = pytest.mark.mitsuba

ALBEDO = 0.6
SPHERE_C, SPHERE_R = np.array([0.4, 0.5, 0.7]), 0.7
XML = f"""<scene version="3.0.0">
  <shape type="rectangle"><transform name="to_world"><scale value="4"/></transform>
    <bsdf type="diffuse"><rgb name="reflectance" value="{ALBEDO}"/></bsdf></shape>
  <shape type="sphere"><point name="center" value="{','.join(map(str, SPHERE_C))}"/>
    <float name="radius" value="{SPHERE_R}"/>
    <bsdf type="roughplastic"><rgb name="diffuse_reflectance" value="0.5,0.2,0.1"/></bsdf></shape>
</scene>
"""
CAMERA = {"position": [0.3, -5.0, 2.6], "look_at": [0.2, 0.3, 0.5], "up": [0, 0, 1], "fov_deg": 55, "fov_axis": "x"}


def bake_yaml(tmp: Path, extra: str = "", lights: str | None = None, xml: str = XML, res=(40, 28),
              shadows: str = "shadow_maps: {resolution: [32, 16]}\n") -> Path:
    (tmp / "scene.xml").write_text(xml)
    lights = lights or """  - {id: L1, position: [1.2, -1.0, 3.0], pass_intensity: 80}
  - {id: L2, position: [-1.5, 0.8, 2.2], pass_intensity: 40}
"""
    text = f"""showrender-bake: 1
name: tiny
out: venue
scene:
  xml: scene.xml
camera: {json.dumps(CAMERA)}
resolution: [{res[0]}, {res[1]}]
lights:
{lights}marks:
  - {{name: C, position: [-1.2, -1.0, 0.0], radius: 0.3, height: 1.0}}
{extra}{shadows}"""
    path = tmp / "bake.yaml"
    path.write_text(text)
    return path


def pinhole(camera: dict, width: int, height: int) -> np.ndarray:
    pos = np.asarray(camera["position"], float)
    fwd = np.asarray(camera["look_at"], float) - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, camera["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    t = math.tan(math.radians(camera["fov_deg"]) / 2)
    sx = ((np.arange(width) + 0.5) / width * 2 - 1) * t
    sy = (1 - (np.arange(height) + 0.5) / height * 2) * t * height / width
    d = fwd + sx[None, :, None] * right + sy[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


@pytest.fixture
def baked(tmp_path):
    spec = read_bake_yaml(bake_yaml(tmp_path))
    report = run_bake(spec, half=False)
    return tmp_path / "venue", report


def test_position_pass_is_the_analytic_plane_and_sphere(baked):
    venue, _ = baked
    pp, _ = read_exr(venue / "position.exr")
    h, w = pp.shape[:2]
    origin = np.asarray(CAMERA["position"], float)
    d = pinhole(CAMERA, w, h)
    # Ray / sphere, then ray / plane z = 0 inside the 8 x 8 m rectangle.
    oc = origin - SPHERE_C
    b = (d * oc).sum(-1)
    disc = b**2 - (oc @ oc - SPHERE_R**2)
    t_sphere = np.where(disc > 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
    t_plane = np.where(d[..., 2] < 0, -origin[2] / np.where(d[..., 2] < 0, d[..., 2], -1), np.inf)
    p_plane = origin + t_plane[..., None] * d
    t_plane = np.where((np.abs(p_plane[..., 0]) <= 4) & (np.abs(p_plane[..., 1]) <= 4), t_plane, np.inf)
    t = np.minimum(t_sphere, t_plane)
    hit = np.isfinite(t)
    expected = origin + np.where(hit, t, 0)[..., None] * d
    on_sphere = hit & (t_sphere < t_plane)
    assert on_sphere.sum() > 50 and (hit & ~on_sphere).sum() > 200
    # Pixels whose centre ray grazes an edge can flip between surfaces; the analytic mask must still agree.
    assert np.array_equal(pp[..., 3] == 1, hit)
    err = np.linalg.norm(pp[..., :3] - expected, axis=-1)[hit]
    print(f"worst position error {err.max() * 1000:.4f} mm")
    assert err.max() < 1e-3, f"worst position error {err.max() * 1000:.3f} mm"
    # Sanity: the sphere pixels lie on the sphere.
    radius = np.linalg.norm(pp[on_sphere][:, :3] - SPHERE_C, axis=-1)
    assert np.abs(radius - SPHERE_R).max() < 1e-3


def test_light_pass_is_lambert(baked):
    venue, _ = baked
    pp, _ = read_exr(venue / "position.exr")
    rad, _ = read_exr(venue / "lights" / "L1.exr")
    light, intensity = np.array([1.2, -1.0, 3.0]), 80.0
    floor = (pp[..., 3] == 1) & (np.abs(pp[..., 2]) < 1e-4)
    # Only floor pixels the sphere does not shadow: the shadow ray must miss the sphere.
    p = pp[..., :3]
    to_light = light - p
    dist = np.linalg.norm(to_light, axis=-1)
    u = to_light / dist[..., None]
    oc = p - SPHERE_C
    b = (u * oc).sum(-1)
    lit = floor & ((b**2 - ((oc**2).sum(-1) - SPHERE_R**2) < 0) | (b > 0))
    expected = ALBEDO / math.pi * intensity * u[..., 2] / dist**2
    rel = np.abs(rad[..., 1] - expected)[lit] / expected[lit]
    assert lit.sum() > 300
    print(f"worst Lambert error {100 * rel.max():.4f} %")
    assert rel.max() < 0.02, f"worst Lambert error {100 * rel.max():.2f} %"
    shadowed = floor & ~lit
    assert shadowed.sum() > 10 and np.all(rad[shadowed] < 1e-6)


def test_relight_matches_mitsuba_spot(baked):
    """The whole loop: bake, relight with the kernel, compare with Mitsuba's own spot render."""
    import showrender
    from showrender.formats.look_json import read_look_json

    venue, _ = baked
    aim, up, field, softness, scale = [0.3, 0.4, 0.4], [0.0, 0.0, 1.0], 40.0, 0.3, 2.5
    look_path = venue / "spot.json"
    look_path.write_text(json.dumps({"lights": {"L1": {"intensity": scale, "color": [1.0, 0.8, 0.6], "aim": aim,
                                                        "field_angle_deg": field, "softness": softness}}}))
    ours = np.asarray(showrender.render_look(showrender.load_venue(venue), read_look_json(look_path)))
    scene = {"type": "scene"}
    import mitsuba as mi
    loaded = mi.load_string(XML)
    for i, shape in enumerate(loaded.shapes()):
        scene[f"s{i}"] = shape
    spot = mb.spot_emitter([1.2, -1.0, 3.0], aim, up, 80.0 * scale, field, softness)
    spot["intensity"]["value"] = [80.0 * scale * c for c in (1.0, 0.8, 0.6)]
    cam = {**CAMERA, "width": 40, "height": 28}
    ref = mb.render({k: v for k, v in scene.items() if k != "type"}, cam,
                    {"type": "path", "max_depth": 2, "hide_emitters": True}, {"spot": spot})
    c = compare_images(ours, ref)
    print(c)
    assert ref.max() > 0.1 and c.psnr_db >= 40.0, str(c)


def test_bake_writes_a_loadable_venue(baked):
    import showrender

    venue, report = baked
    doc = json.loads((venue / "venue.json").read_text())
    assert doc["camera"]["width"] == 40 and doc["camera"]["height"] == 28
    assert [light["id"] for light in doc["lights"]] == ["L1", "L2"]
    assert doc["marks"][0]["name"] == "C"
    loaded = showrender.load_venue(venue)
    assert loaded.passes.shape == (2, 28, 40, 3)
    assert [(p.kind, p.status) for p in report.passes] == [("position", "baked")] + [("light", "baked")] * 2 \
        + [("shadow", "baked")] * 2
    assert [light["shadow"] for light in doc["lights"]] == ["shadows/L1.exr", "shadows/L2.exr"]
    assert loaded.spec.lights[0].shadow_path == (venue / "shadows" / "L1.exr").resolve()
    assert len(read_exr_header(venue / "lights" / "L1.exr")[KEY_ATTR]) == 64


class Interrupt:
    """Progress that presses Ctrl-C part-way through the ``n``-th pass."""

    def __init__(self, n: int):
        self.n, self.seen = n, 0

    def begin(self, label, steps):
        self.seen += 1

    def step(self):
        if self.seen == self.n:
            raise KeyboardInterrupt

    def end(self, message): pass
    def warn(self, message): pass
    def info(self, message): pass


def test_interrupted_bake_resumes_without_redoing_passes(tmp_path):
    lights = "".join(f"  - {{id: L{i}, position: [{i - 2.5}, -1.0, 3.0], pass_intensity: 50}}\n" for i in range(1, 5))
    spec = read_bake_yaml(bake_yaml(tmp_path, lights=lights))
    venue = tmp_path / "venue"
    with pytest.raises(KeyboardInterrupt):
        run_bake(spec, progress=Interrupt(4))  # position, L1, L2 done; stopped inside L3
    done = {p.relative_to(venue).as_posix(): p.stat().st_mtime_ns for p in venue.rglob("*.exr")}
    assert sorted(done) == ["lights/L1.exr", "lights/L2.exr", "position.exr"]
    assert not (venue / "venue.json").exists()
    assert not [p for p in venue.rglob("*.tmp")]
    report = run_bake(read_bake_yaml(tmp_path / "bake.yaml"))
    assert {p.name: p.status for p in report.passes if p.kind != "shadow"} == {
        "position": "up to date", "L1": "up to date", "L2": "up to date", "L3": "baked", "L4": "baked"}
    assert [p.status for p in report.passes if p.kind == "shadow"] == ["baked"] * 4
    assert {p.relative_to(venue).as_posix(): p.stat().st_mtime_ns for p in venue.rglob("*.exr")
            if p.relative_to(venue).as_posix() in done} == done
    assert (venue / "venue.json").is_file()

    # A changed setting re-bakes exactly the passes it affects.
    text = (tmp_path / "bake.yaml").read_text().replace("[-0.5, -1.0, 3.0], pass_intensity: 50", "[-0.5, -1.0, 3.0], pass_intensity: 70")
    (tmp_path / "bake.yaml").write_text(text)
    report = run_bake(read_bake_yaml(tmp_path / "bake.yaml"))
    assert [p.name for p in report.baked] == ["L2"]
    report = run_bake(read_bake_yaml(tmp_path / "bake.yaml"), width=20, height=14)
    assert len(report.baked) == 5  # a new resolution changes every pass, and no distance map
    assert all(p.kind != "shadow" for p in report.baked)


def test_only_rebakes_the_named_lights(tmp_path):
    path = bake_yaml(tmp_path)
    run_bake(read_bake_yaml(path))
    report = run_bake(read_bake_yaml(path), only=["L2"])
    assert [(p.kind, p.name, p.status) for p in report.passes] == [
        ("position", "position", "up to date"), ("light", "L1", "not asked"), ("light", "L2", "baked"),
        ("shadow", "L1", "not asked"), ("shadow", "L2", "baked")]
    with pytest.raises(ShowrenderError, match=r"--only: no light 'L9'.*lights: L1, L2"):
        run_bake(read_bake_yaml(path), only=["L9"])


def test_cli_bake_prints_progress_and_warns_for_a_light_inside_geometry(tmp_path):
    lights = """  - {id: L1, position: [1.2, -1.0, 3.0]}
  - {id: BOX, position: [0.4, 0.5, 0.7]}
"""
    path = bake_yaml(tmp_path, lights=lights)
    result = CliRunner().invoke(cli, ["bake", str(path)])
    assert result.exit_code == 0, result.output
    assert "position.exr: " in result.output and "lights/L1.exr: peak" in result.output
    assert "baked 3 pass(es) and 2 distance map(s), 0 up to date" in result.output
    assert "shadows/L1.exr: 32x16" in result.output
    warning = [line for line in result.output.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1 and "line 10: lights[1].position: BOX at [0.4, 0.5, 0.7] is inside geometry" in warning[0]
    assert read_exr(tmp_path / "venue" / "lights" / "BOX.exr")[0].max() == 0
    again = CliRunner().invoke(cli, ["bake", str(path)])
    assert "baked 0 pass(es) and 0 distance map(s), 5 up to date" in again.output


def test_cli_bake_a_black_pass_warns(tmp_path):
    # A light under the floor: rays escape downwards, so it is not enclosed, but lights nothing seen.
    path = bake_yaml(tmp_path, lights="  - {id: UNDER, position: [0.0, 0.0, -1.0]}\n")
    result = CliRunner().invoke(cli, ["bake", str(path), "-q"])
    assert result.exit_code == 0, result.output
    assert "line 9: lights[0].position: UNDER: the pass is black" in result.output


def test_camera_that_sees_nothing(tmp_path):
    extra = ""
    path = bake_yaml(tmp_path, extra)
    text = path.read_text().replace('"look_at": [0.2, 0.3, 0.5]', '"look_at": [0.3, -9.0, 2.6]')
    path.write_text(text)
    result = CliRunner().invoke(cli, ["bake", str(path)])
    assert result.exit_code == 2
    assert "bake.yaml: line 6: camera: the camera sees nothing" in result.output


def test_gltf_and_obj_meshes(tmp_path):
    """A glTF quad (Y up, so it becomes the Z-up floor) and an OBJ box on it, with bake-file materials."""
    import base64

    pos = np.array([[-2, 0, 2], [2, 0, 2], [2, 0, -2], [-2, 0, -2]], np.float32)  # y = 0 plane in glTF = z = 0 here
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = pos.tobytes() + idx.tobytes()
    gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
            "nodes": [{"mesh": 0, "translation": [0, 0, 0]}],
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
            "buffers": [{"byteLength": len(blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
            "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 12}],
            "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-2, 0, -2], "max": [2, 0, 2]},
                          {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"}]}
    (tmp_path / "floor.gltf").write_text(json.dumps(gltf))
    (tmp_path / "box.obj").write_text("v -0.3 -0.3 0\nv 0.3 -0.3 0\nv 0.3 0.3 0\nv -0.3 0.3 0\n"
                                      "v -0.3 -0.3 0.6\nv 0.3 -0.3 0.6\nv 0.3 0.3 0.6\nv -0.3 0.3 0.6\n"
                                      "f 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n")
    (tmp_path / "bake.yaml").write_text(f"""showrender-bake: 1
out: v
scene:
  meshes:
    - {{file: floor.gltf, material: grey}}
    - {{file: box.obj, material: gold, translate: [0.5, 0, 0]}}
materials:
  grey: {{type: diffuse, color: [{ALBEDO}, {ALBEDO}, {ALBEDO}]}}
  gold: {{type: metal, preset: Au, roughness: 0.2}}
camera: {json.dumps({**CAMERA, "width": 48, "height": 32})}
lights:
  - {{id: L1, position: [0.0, 0.0, 2.0], pass_intensity: 10}}
""")
    run_bake(read_bake_yaml(tmp_path / "bake.yaml"), half=False)
    pp, _ = read_exr(tmp_path / "v" / "position.exr")
    floor = (pp[..., 3] == 1) & (np.abs(pp[..., 2]) < 1e-5)
    top = (pp[..., 3] == 1) & (np.abs(pp[..., 2] - 0.6) < 1e-5)
    assert floor.sum() > 200 and top.sum() > 3
    assert np.abs(pp[floor][:, :2]).max() <= 2 + 1e-4
    rad, _ = read_exr(tmp_path / "v" / "lights" / "L1.exr")
    p = pp[..., :3]
    d = np.linalg.norm([0, 0, 2] - p, axis=-1)
    expected = ALBEDO / math.pi * 10 * (2 - p[..., 2]) / d**3
    open_floor = floor & (np.abs(p[..., 0] - 0.5) > 0.6) & (np.abs(p[..., 1]) > 0.6)
    assert np.abs(rad[..., 0][open_floor] / expected[open_floor] - 1).max() < 0.02


def test_variant_that_does_not_exist():
    with pytest.raises(ShowrenderError, match="has no variant 'nope_rgb'"):
        mb.use_variant("nope_rgb")
    assert mb.variant() == "scalar_rgb"


def test_probe_of_the_default_variant_passes():
    # The subprocess probe itself works (a crashing variant is machine-dependent: llvm_ad_rgb aborts here).
    assert mb.probe_variant("scalar_rgb") is None


def test_baked_maps_are_the_analytic_floor_and_sphere(tmp_path):
    from showrender.kernel.shadow import texel_directions

    run_bake(read_bake_yaml(bake_yaml(tmp_path, shadows="shadow_maps: {resolution: [128, 64]}\n")))
    pixels, names = read_exr(tmp_path / "venue" / "shadows" / "L1.exr")
    assert names == ["Z"] and pixels.shape == (64, 128, 1)
    got = pixels[:, :, 0]
    light = np.array([1.2, -1.0, 3.0])
    d = texel_directions(64, 128).numpy()
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 2] < 0, -light[2] / d[..., 2], np.inf)
    spot = light + t_floor[..., None] * np.nan_to_num(d)
    t_floor = np.where((np.abs(spot[..., :2]) <= 4).all(-1), t_floor, np.inf)
    oc = light - SPHERE_C
    b = (d * oc).sum(-1)
    disc = b * b - (oc @ oc - SPHERE_R ** 2)
    t_sphere = -b - np.sqrt(np.maximum(disc, 0))
    t_sphere = np.where((disc >= 0) & (t_sphere > 0), t_sphere, np.inf)  # the light is outside the sphere
    want = np.minimum(t_floor, t_sphere)
    interior = ~mb.depth_edges(want)  # texels at a silhouette keep the nearest of their 2 x 2 rays
    assert np.isfinite(want[interior]).sum() > 1000
    np.testing.assert_allclose(got[interior], want[interior], rtol=2e-3)  # half float
    # at edges: never farther than the centre ray (a grazing sphere hit may round either way)
    above = got[~interior] > want[~interior] * 1.002
    assert above.sum() <= 2, np.argwhere(~interior)[above]
    assert np.isposinf(got[:32]).all()  # nothing above the light


def test_no_shadows_makes_and_records_no_maps(tmp_path):
    path = bake_yaml(tmp_path)
    result = CliRunner().invoke(cli, ["bake", str(path), "--no-shadows", "-q"])
    assert result.exit_code == 0, result.output
    assert "baked 3 pass(es), 0 up to date" in result.output
    doc = json.loads((tmp_path / "venue" / "venue.json").read_text())
    assert all("shadow" not in light for light in doc["lights"])
    assert not (tmp_path / "venue" / "shadows").exists()
    # ... and the bake file can say so itself
    path.write_text(path.read_text().replace("shadow_maps: {resolution: [32, 16]}", "shadow_maps: false"))
    report = run_bake(read_bake_yaml(path))
    assert not report.shadows and not (tmp_path / "venue" / "shadows").exists()


def test_maps_resume_and_follow_their_own_settings(tmp_path):
    path = bake_yaml(tmp_path)
    run_bake(read_bake_yaml(path))
    maps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "venue" / "shadows").iterdir()}
    assert sorted(maps) == ["L1.exr", "L2.exr"]
    assert len(read_exr_header(tmp_path / "venue" / "shadows" / "L1.exr")[KEY_ATTR]) == 64
    # moving a light re-bakes its pass and its map
    path.write_text(path.read_text().replace("[-1.5, 0.8, 2.2]", "[-1.5, 0.8, 2.4]"))
    report = run_bake(read_bake_yaml(path))
    assert [(p.kind, p.name) for p in report.baked] == [("light", "L2"), ("shadow", "L2")]
    # a new map resolution re-bakes the maps only
    path.write_text(path.read_text().replace("[32, 16]", "[64, 32]"))
    report = run_bake(read_bake_yaml(path))
    assert [(p.kind, p.name) for p in report.baked] == [("shadow", "L1"), ("shadow", "L2")]
    assert read_exr(tmp_path / "venue" / "shadows" / "L1.exr")[0].shape == (32, 64, 1)
