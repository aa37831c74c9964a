"""Distance maps made elsewhere: ``venue import`` and the Blender Cycles conversion (no Blender, no Mitsuba).

The conversion is tested on a synthetic map: a known scene's distances in
our layout, the same scene as Cycles' equirectangular camera would render
its Z pass (written here from Cycles' own formulas, independently of the
converter), converted back and compared.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import OpenEXR
import pytest

from showrender.errors import FormatError
from showrender.formats.exr import read_exr
from showrender.kernel.shadow import texel_directions
from showrender.pipeline.venue_import import blender_rotation, blender_to_distance_map, import_venue
from synthetic import floor_hits, floor_radiance

LIGHT = np.array([0.6, -0.8, 2.5])
BALL_C, BALL_R = np.array([1.5, 0.5, 1.0]), 0.6


def scene_distance(d: np.ndarray) -> np.ndarray:
    """Distance from LIGHT along unit d (..., 3): a ball, and a floor z = 0 of 10 x 10 m; inf on a miss."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(d[..., 2] < 0, -LIGHT[2] / d[..., 2], np.inf)
        spot = LIGHT + np.nan_to_num(t_floor[..., None] * d, posinf=1e9, neginf=-1e9)
    t_floor = np.where((np.abs(spot[..., :2]) <= 5).all(-1), t_floor, np.inf)
    oc = LIGHT - BALL_C
    b = (d * oc).sum(-1)
    disc = b * b - (oc @ oc - BALL_R ** 2)
    t_ball = -b - np.sqrt(np.maximum(disc, 0))
    t_ball = np.where((disc >= 0) & (t_ball > 0), t_ball, np.inf)
    return np.minimum(t_floor, t_ball)


# Cycles' Blender sync (blender_camera_matrix): panorama frame -> camera object, rows.
CYCLES_PANORAMA_MATRIX = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


def cycles_equirect_z(height: int, rotation: np.ndarray) -> np.ndarray:
    """What Cycles writes as the Z pass of an equirectangular camera at LIGHT (default full range).

    Per pixel centre: u = (x + 0.5) / W, v from the bottom row up (the EXR's
    row 0 is the image's top); equirectangular_range_to_direction with the
    range (lon_min - lon_max, -lon_min, lat_min - lat_max, -lat_min + pi/2);
    Z = distance from the camera, 1e10 where the ray escaped.
    """
    w = 2 * height
    u = (np.arange(w) + 0.5) / w
    v = 1.0 - (np.arange(height) + 0.5) / height
    lon_min, lon_max, lat_min, lat_max = -math.pi, math.pi, -math.pi / 2, math.pi / 2
    phi = (lon_min - lon_max) * u[None, :] - lon_min
    theta = (lat_min - lat_max) * v[:, None] - lat_min + math.pi / 2
    pano = np.stack(np.broadcast_arrays(np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)), -1)
    world = pano @ CYCLES_PANORAMA_MATRIX.T @ rotation.T
    t = scene_distance(world)
    return np.where(np.isfinite(t), t, 1e10).astype(np.float32)


def our_map(height: int) -> np.ndarray:
    return scene_distance(texel_directions(height, 2 * height).numpy()).astype(np.float32)


def test_blender_rotation_is_xyz_euler():
    # (90, 0, -90): the camera's -Z (its view) along world +X, its +Y (up) along +Z, its +X (right) along -Y.
    r = blender_rotation((90, 0, -90))
    np.testing.assert_allclose(r @ [0, 0, -1], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(r @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(r @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    np.testing.assert_allclose(blender_rotation((0, 0, 90)) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # X is applied first: a quarter turn about X then about Z is not the other order
    np.testing.assert_allclose(blender_rotation((90, 0, 90)) @ [0, 1, 0], [0, 0, 1], atol=1e-12)


def test_the_recommended_blender_camera_converts_exactly():
    truth = our_map(32)
    blender = cycles_equirect_z(32, blender_rotation((90, 0, -90)))
    got = blender_to_distance_map(blender)
    assert np.isfinite(truth).sum() > 300 and np.isinf(truth).sum() > 300
    np.testing.assert_array_equal(np.isinf(got), np.isinf(truth))
    np.testing.assert_allclose(got[np.isfinite(truth)], truth[np.isfinite(truth)], rtol=1e-5)
    # ... which is Blender's image mirrored left to right; taken as it is, it is wrong
    np.testing.assert_array_equal(np.where(blender >= 1e10, np.inf, blender)[:, ::-1], got)
    as_is = np.where(blender >= 1e10, np.inf, blender)
    both = np.isfinite(as_is) & np.isfinite(truth)
    assert (np.isinf(as_is) != np.isinf(truth)).sum() > 20
    assert (np.abs(as_is[both] - truth[both]) > 0.2 * truth[both]).sum() > 50  # the ball on the wrong side


def test_any_other_blender_rotation_converts_to_the_nearest_pixel():
    rotation = (70.0, 15.0, 35.0)
    truth = our_map(64)
    got = blender_to_distance_map(cycles_equirect_z(64, blender_rotation(rotation)), rotation)
    both = np.isfinite(truth) & np.isfinite(got)
    assert both.sum() > 0.3 * truth.size
    rel = np.abs(got[both] - truth[both]) / truth[both]
    # Nearest-pixel resampling: within the slope over half a pixel (2.8 degrees) away from silhouettes
    assert np.median(rel) < 0.01 and np.quantile(rel, 0.95) < 0.06
    assert (np.isinf(got) != np.isinf(truth)).mean() < 0.03  # only at the ball's and the floor's edges
    wrong = blender_to_distance_map(cycles_equirect_z(64, blender_rotation(rotation)))  # rotation forgotten
    assert (np.isinf(wrong) != np.isinf(truth)).mean() > 0.1


# --------------------------------------------------------------------------- venue import

CAMERA = {"position": [0.0, -6.0, 4.0], "look_at": [0.0, 0.0, 0.0], "up": [0, 0, 1],
          "fov_deg": 60.0, "fov_axis": "x", "width": 24, "height": 16}


def write_exr_channels(path: Path, channels: dict[str, np.ndarray]) -> None:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(header, {k: np.ascontiguousarray(v, np.float32) for k, v in channels.items()}).write(str(path))


def mapping(tmp_path: Path, shadow: str) -> Path:
    points, hit = floor_hits(CAMERA)
    l1 = floor_radiance(points, hit, LIGHT, 100.0, 0.5)
    ch = {f"ViewLayer.Position.{c}": np.where(hit, points[..., i], 0) for i, c in enumerate("XYZ")}
    ch.update({f"ViewLayer.Combined_L1.{c}": l1[..., i] for i, c in enumerate("RGB")})
    ch["ViewLayer.Combined.A"] = hit
    write_exr_channels(tmp_path / "render.exr", ch)
    path = tmp_path / "import.yaml"
    path.write_text(f"""showrender-import: 1
camera: {{position: [0.0, -6.0, 4.0], look_at: [0.0, 0.0, 0.0], up: [0, 0, 1], fov_deg: 60}}
position:
  file: render.exr
  layer: ViewLayer.Position
  hit: {{layer: ViewLayer.Combined, channel: A}}
lights:
  - {{id: L1, position: {LIGHT.tolist()}, pass_intensity: 100, file: render.exr, layer: ViewLayer.Combined_L1,
     shadow: {shadow}}}
""")
    return path


def test_import_converts_a_blender_depth_render_and_records_it(tmp_path):
    import showrender

    write_exr_channels(tmp_path / "L1_depth.exr",
                       {"ViewLayer.Depth.Z": cycles_equirect_z(16, blender_rotation((90, 0, -90)))})
    report = import_venue(mapping(tmp_path, "{file: L1_depth.exr, layer: ViewLayer.Depth, from: blender}"),
                          half=False)
    venue = showrender.load_venue(tmp_path)
    assert venue.spec.lights[0].shadow_path == (tmp_path / "shadows" / "L1.exr").resolve()
    pixels, names = read_exr(tmp_path / "shadows" / "L1.exr")
    assert names == ["Z"] and pixels.shape == (16, 32, 1)
    truth = our_map(16)
    np.testing.assert_array_equal(np.isinf(pixels[..., 0]), np.isinf(truth))
    np.testing.assert_allclose(pixels[..., 0][np.isfinite(truth)], truth[np.isfinite(truth)], rtol=1e-5)
    assert report.warnings == []


def test_import_takes_a_map_in_our_layout_as_it_is(tmp_path):
    truth = our_map(8)
    write_exr_channels(tmp_path / "L1_map.exr", {"Z": np.where(np.isfinite(truth), truth, 1e30)})
    import_venue(mapping(tmp_path, "L1_map.exr"))  # half: inf stays inf
    pixels, _ = read_exr(tmp_path / "shadows" / "L1.exr")
    np.testing.assert_array_equal(np.isinf(pixels[..., 0]), np.isinf(truth))
    np.testing.assert_allclose(pixels[..., 0][np.isfinite(truth)], truth[np.isfinite(truth)], rtol=1e-3)


@pytest.mark.parametrize("image, shadow, expected", [
    (np.ones((8, 8)), "{file: m.exr}", "line 9: lights[0].shadow: m.exr is 8x8: a lat-long distance map is twice"),
    (np.full((8, 16), np.nan), "{file: m.exr}", "line 9: lights[0].shadow: m.exr: 128 texels are NaN (first at x=0, y=0)"),
    (-np.ones((8, 16)), "{file: m.exr}", "lights[0].shadow: m.exr: 128 texels are negative"),
    (np.ones((8, 16)), "{file: m.exr, from: maya}", "line 9: lights[0].shadow.from: expected one of showrender, blender"),
    (np.ones((8, 16)), "{file: m.exr, rotation_deg: [0, 0, 0]}", "lights[0].shadow.rotation_deg: only for a Blender"),
    (np.ones((8, 16)), "{file: n.exr}", "line 9: lights[0].shadow.file: no such EXR file: n.exr"),
    (np.ones((8, 16)), "{file: m.exr, channel: depth.V}", "lights[0].shadow: m.exr has no channels depth.V"),
])
def test_bad_maps_are_one_line(tmp_path, image, shadow, expected):
    write_exr_channels(tmp_path / "m.exr", {"Z": image})
    with pytest.raises(FormatError) as err:
        import_venue(mapping(tmp_path, shadow))
    assert expected in str(err.value) and "\n" not in str(err.value)
