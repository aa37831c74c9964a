"""Distance maps by ray casting in Mitsuba (FORMATS.md ``lights[].shadow``): tiny scenes, seconds."""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from showrender.bake import mitsuba_bake as mb  # noqa: E402
from showrender.formats.exr import read_exr  # noqa: E402
from showrender.kernel.shadow import texel_directions  # noqa: E402

mi = mb.mitsuba()

pytestmark = pytest.mark.mitsuba

GREY = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}
LIGHT = np.array([0.7, -1.1, 0.4])  # off-centre, so every direction has its own distance


def load(shapes: dict):
    return mi.load_dict({"type": "scene", **shapes}, optimize=False)


def room(half: float = 3.0) -> dict:
    """A closed cube room [-half, half]^3 seen from inside."""
    return {"room": {"type": "cube", "to_world": mi.ScalarTransform4f().scale(half), "flip_normals": True,
                     "bsdf": GREY}}


def ray_box_exit(origin: np.ndarray, d: np.ndarray, half: float) -> np.ndarray:
    """Distance (...) from a point inside the box [-half, half]^3 to its wall along unit d (..., 3)."""
    with np.errstate(divide="ignore"):
        t = np.where(d > 0, (half - origin) / d, np.where(d < 0, (-half - origin) / d, np.inf))
    return t.min(axis=-1)


def ray_sphere(origin: np.ndarray, d: np.ndarray, centre, radius: float) -> np.ndarray:
    """Nearest positive hit distance along unit d (..., 3), inf on a miss."""
    oc = origin - np.asarray(centre, float)
    b = (d * oc).sum(-1)
    disc = b * b - (oc @ oc - radius * radius)
    with np.errstate(invalid="ignore"):
        t = -b - np.sqrt(disc)
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def test_room_and_ball_are_the_analytic_distances_in_the_formats_layout():
    # A ball at +X+Y of the light: a wrong longitude origin, direction or row
    # order would put it in the wrong texels and fail by metres.
    centre, radius = (2.0, 0.6, 0.9), 0.5
    scene = load({**room(), "ball": {"type": "sphere", "center": list(centre), "radius": radius, "bsdf": GREY}})
    dist = mb.render_distance_map(scene, LIGHT, height=24, supersample=1)
    assert dist.shape == (24, 48) and dist.dtype == np.float32
    d = texel_directions(24, 48).numpy()
    want = np.minimum(ray_box_exit(LIGHT, d, 3.0), ray_sphere(LIGHT, d, centre, radius))
    assert np.abs(dist - want).max() < 2e-4 * want.max()
    ball = np.isfinite(ray_sphere(LIGHT, d, centre, radius))
    assert 5 < ball.sum() < 60  # the ball covers a few texels right of the map's centre (+X), upper half
    cols = np.nonzero(ball)[1]
    assert (cols >= 24).all() and (np.nonzero(ball)[0] < 12).all()


def test_nothing_hit_is_inf():
    scene = load({"ball": {"type": "sphere", "center": [0.0, 0.0, -4.0], "radius": 1.0, "bsdf": GREY}})
    dist = mb.render_distance_map(scene, [0, 0, 0], height=16, supersample=1)
    d = texel_directions(16, 32).numpy()
    want = ray_sphere(np.zeros(3), d, (0, 0, -4), 1.0)
    hit = np.isfinite(want)
    assert 0 < hit.sum() < 100
    assert np.isposinf(dist[~hit]).all()
    np.testing.assert_allclose(dist[hit], want[hit], rtol=1e-5)


def test_the_fixture_body_around_the_lens_is_ignored():
    # A 3 cm ball around the lens (the fixture's own body) would otherwise shadow every direction.
    scene = load({**room(), "body": {"type": "sphere", "center": list(LIGHT + [0, 0, 0.01]), "radius": 0.03,
                                     "bsdf": GREY}})
    d = texel_directions(8, 16).numpy()
    dist = mb.render_distance_map(scene, LIGHT, height=8, supersample=1)
    np.testing.assert_allclose(dist, ray_box_exit(LIGHT, d, 3.0), rtol=1e-4)
    seen = mb.render_distance_map(scene, LIGHT, height=8, supersample=1, near_m=0.0)
    assert seen.max() < 0.05


def test_a_stick_thinner_than_a_texel_shadows_with_supersampling():
    # A vertical 5 cm stick at 1.5 m (1.9 degrees wide) between two texel-centre
    # columns (5.6 degrees apart): centre rays miss it, the minimum over 4 x 4
    # rays per texel keeps it.
    h = 32
    step = 2 * math.pi / (2 * h)          # one texel of longitude
    phi = 4 * step - math.pi + 0.0        # a texel boundary (centres sit at half steps)
    at = [1.5 * math.cos(phi), 1.5 * math.sin(phi), 0.0]
    stick = {"type": "cylinder", "radius": 0.025, "p0": [at[0], at[1], -1.0], "p1": [at[0], at[1], 1.0],
             "bsdf": GREY}
    scene = load({"stick": stick})
    plain = mb.render_distance_map(scene, [0, 0, 0], height=h, supersample=1)
    fine = mb.render_distance_map(scene, [0, 0, 0], height=h, supersample=4, adaptive=False)
    assert np.isinf(plain).all()
    rows = slice(h // 2 - 4, h // 2 + 4)  # near the equator the stick is within 1.5 m of the light
    assert np.isfinite(fine[rows, 3]).all() and np.isfinite(fine[rows, 4]).all()
    # the nearest of its rays: at least the stick's front (1.475 m), at most the centre ray's distance to it
    lat = np.arcsin(texel_directions(h, 2 * h).numpy()[rows, 3, 2])
    assert (fine[rows, 3:5] > 1.47).all() and (fine[rows, 3:5] < (1.5 / np.cos(lat))[:, None]).all()


def test_adaptive_supersampling_refines_the_edges_only():
    scene = load({"ball": {"type": "sphere", "center": [1.5, 0.0, 0.0], "radius": 0.6, "bsdf": GREY}})
    centre = mb.render_distance_map(scene, [0, 0, 0], height=32, supersample=1)
    full = mb.render_distance_map(scene, [0, 0, 0], height=32, supersample=3, adaptive=False)
    adaptive = mb.render_distance_map(scene, [0, 0, 0], height=32, supersample=3)
    edges = mb.depth_edges(centre)
    assert 10 < edges.sum() < 0.1 * edges.size  # a ring around the ball's silhouette
    np.testing.assert_array_equal(adaptive[~edges], centre[~edges])
    np.testing.assert_array_equal(adaptive[edges], np.minimum(centre, full)[edges])
    assert (adaptive[edges] < centre[edges]).any()  # the silhouette grew into texels the centre ray missed


def test_depth_edges_wrap_in_longitude():
    dist = np.full((4, 8), 5.0, np.float32)
    dist[:, 0] = np.inf
    edges = mb.depth_edges(dist)
    assert edges[:, [0, 1, 7]].all() and not edges[:, 2:7].any()


@pytest.mark.parametrize("half", [True, False])
def test_written_map_is_one_z_channel_and_keeps_inf(tmp_path, half):
    dist = np.array([[1.0, 2.5, np.inf, 17.3]] * 2, np.float32)
    path = mb.write_distance_map(tmp_path / "L1.exr", dist, half=half)
    pixels, names = read_exr(path)
    assert names == ["Z"] and pixels.shape == (2, 4, 1)
    assert np.isposinf(pixels[0, 2, 0])
    np.testing.assert_allclose(pixels[:, :, 0], dist, rtol=5e-4 if half else 0)


def test_a_map_must_be_twice_as_wide_as_high(tmp_path):
    with pytest.raises(ValueError):
        mb.write_distance_map(tmp_path / "x.exr", np.ones((4, 4), np.float32))


def test_vectorised_variant_gives_the_scalar_answer(tmp_path):
    # One batched ray cast in llvm_ad_rgb (in a subprocess: a broken JIT backend aborts the interpreter).
    code = textwrap.dedent(f"""
        import numpy as np, mitsuba as mi
        mi.set_variant("llvm_ad_rgb")
        from showrender.bake import mitsuba_bake as mb
        scene = mi.load_dict({{"type": "scene", "ball": {{"type": "sphere", "center": [1.5, 0, 0.2], "radius": 0.6}},
                               "floor": {{"type": "rectangle", "to_world":
                                         mi.ScalarTransform4f().translate([0, 0, -1]).scale(4)}}}})
        np.save({str(tmp_path / "v.npy")!r}, mb.render_distance_map(scene, [0, 0, 0], height=16))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    if done.returncode != 0:
        pytest.skip(f"llvm_ad_rgb does not run here: {(done.stderr.strip().splitlines() or ['?'])[-1][:120]}")
    scene = load({"ball": {"type": "sphere", "center": [1.5, 0, 0.2], "radius": 0.6},
                  "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -1]).scale(4)}})
    np.testing.assert_allclose(np.load(tmp_path / "v.npy"), mb.render_distance_map(scene, [0, 0, 0], height=16),
                               rtol=1e-4)


def test_bad_arguments_are_one_line():
    scene = load(room())
    with pytest.raises(mb.ShowrenderError, match="height"):
        mb.render_distance_map(scene, [0, 0, 0], height=0)
    with pytest.raises(mb.ShowrenderError, match="supersample"):
        mb.render_distance_map(scene, [0, 0, 0], height=4, supersample=0)


def test_bake_venue_writes_and_records_the_maps(tmp_path):
    from showrender.formats.venue_json import read_venue_json

    scene = {**room(), "ball": {"type": "sphere", "center": [0.5, 1.0, -1.0], "radius": 0.5, "bsdf": GREY}}
    camera = {"position": [0, -2.5, 0.5], "look_at": [0, 1, -1], "up": [0, 0, 1], "fov_deg": 60,
              "width": 16, "height": 12}
    mb.bake_venue(tmp_path, "room", scene, camera, [{"id": "L1", "position": [0.5, 1.0, 1.5]}], log=None,
                  shadow_height=16)
    spec = read_venue_json(tmp_path)
    assert spec.lights[0].shadow_path == (tmp_path / "shadows" / "L1.exr").resolve()
    pixels, names = read_exr(tmp_path / "shadows" / "L1.exr")
    assert names == ["Z"] and pixels.shape == (16, 32, 1)
    # straight down from the light: the ball's top at z = -0.5, 2 m below
    assert abs(float(pixels[-1, :, 0].min()) - 2.0) < 0.02
