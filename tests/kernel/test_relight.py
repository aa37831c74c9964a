"""Analytic cases of the relighting kernel, through the public render API."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

import showrender
from image_compare import assert_images_close
from synthetic import floor_hits, make_floor_venue

DOWN_CAMERA = {"position": [0.0, 0.0, 6.0], "look_at": [0.0, 0.0, 0.0], "up": [0, 1, 0],
               "fov_deg": 70.0, "fov_axis": "x", "width": 80, "height": 80}


@pytest.fixture(scope="module")
def floor(tmp_path_factory):
    root = make_floor_venue(tmp_path_factory.mktemp("v") / "floor")
    return showrender.load_venue(root)


@pytest.fixture(scope="module")
def down(tmp_path_factory):
    """Camera straight down at a floor, light straight above the origin: symmetric."""
    root = make_floor_venue(tmp_path_factory.mktemp("v") / "down", camera=DOWN_CAMERA,
                            lights=[("L1", (0.0, 0.0, 5.0))])
    return showrender.load_venue(root)


def _pass(venue, i=0):
    return venue.passes[i].float().numpy()


def _cos_off_axis(venue, light, aim):
    """(H, W) float64 cosine between the beam axis and fixture->floor point."""
    points, hit = floor_hits(venue.spec.camera.__dict__)
    axis = np.array(aim, float) - light
    axis /= np.linalg.norm(axis)
    rel = points - light
    return (rel @ axis) / np.linalg.norm(rel, axis=-1), hit


def test_wide_open_white_light_equals_its_pass(floor):
    img = showrender.render_look(floor, {"lights": {"L1": {"field_angle_deg": 360}}})
    np.testing.assert_array_equal(img, _pass(floor))


def test_intensity_zero_and_absent_lights_are_black(floor):
    off = showrender.render_look(floor, {"lights": {"L1": {"intensity": 0, "field_angle_deg": 360}}})
    assert not off.any()
    assert not showrender.render_look(floor, {"lights": {}}).any()


@settings(max_examples=15, deadline=None)
@given(a=st.floats(0, 5), b=st.floats(0, 5), color=st.tuples(*[st.floats(0, 2)] * 3))
def test_linear_in_intensity_and_colour(floor, a, b, color):
    def look(intensity, col):
        return {"lights": {"L1": {"intensity": intensity, "color": list(col), "aim": [0.5, 0, 0],
                                  "field_angle_deg": 40, "softness": 0.3},
                           "L2": {"intensity": 1.0, "aim": [0, 0, 0], "field_angle_deg": 20}}}

    ones = showrender.render_look(floor, look(1.0, (1, 1, 1)))
    only_l2 = showrender.render_look(floor, {"lights": {"L2": look(0, (0, 0, 0))["lights"]["L2"]}})
    mixed = showrender.render_look(floor, look(a + b, color))
    l1 = ones - only_l2
    expected = only_l2 + (a + b) * l1 * np.array(color, np.float32)
    np.testing.assert_allclose(mixed, expected, rtol=1e-4, atol=1e-5)


def test_hard_cone_lights_exactly_the_analytic_ellipse(floor):
    light = np.array(floor.spec.light("L1").position)
    aim, field = [1.0, 0.5, 0.0], 30.0
    img = showrender.render_look(floor, {"lights": {"L1": {"aim": aim, "field_angle_deg": field}}})
    cos, hit = _cos_off_axis(floor, light, aim)
    cos_h = math.cos(math.radians(field / 2))
    inside = hit & (cos >= cos_h)
    clear = np.abs(cos - cos_h) > 1e-6  # float32 cannot decide pixels on the edge itself
    lit = img[..., 0] > 0
    assert inside.sum() > 100, "the cone should cover a good part of the image"
    np.testing.assert_array_equal(lit[clear], inside[clear])
    np.testing.assert_array_equal(img[inside & clear], _pass(floor)[inside & clear])


def test_softness_follows_the_linear_in_angle_profile(floor):
    light = np.array(floor.spec.light("L1").position)
    aim, field, soft = [0.0, 0.0, 0.0], 50.0, 0.6
    img = showrender.render_look(floor, {"lights": {"L1": {"aim": aim, "field_angle_deg": field, "softness": soft}}})
    cos, hit = _cos_off_axis(floor, light, aim)
    theta = np.arccos(np.clip(cos, -1, 1))
    h = math.radians(field / 2)
    expected = np.clip((h - theta) / (soft * h), 0, 1)
    p = _pass(floor)[..., 0]
    ok = hit & (p > 1e-3)
    ratio = img[..., 0][ok] / p[ok]
    np.testing.assert_allclose(ratio, expected[ok], atol=2e-4)
    assert ((expected[ok] > 0.05) & (expected[ok] < 0.95)).sum() > 200, "the test must sample the ramp"


def _disc(size, radius_uv):
    c = (np.arange(size) + 0.5) / size - 0.5
    r = np.hypot(c[None, :], c[:, None])
    return np.repeat((r <= radius_uv)[..., None], 3, axis=2).astype(np.float32)


def test_gobo_square_spans_tan_half_angle(down, tmp_path):
    """A disc of half the inscribed radius lights the cone of tan(h') = tan(h) / 2."""
    field = 60.0
    img = showrender.render_looks(
        down,
        [{"lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": field, "gobo": str(path)}}}
         for path in _write_gobos(tmp_path, {"inscribed": _disc(512, 0.5), "half": _disc(512, 0.25)})],
    )
    light = np.array([0.0, 0.0, 5.0])
    cos, hit = _cos_off_axis(down, light, [0, 0, 0])
    tan = np.sqrt(np.clip(1 / cos**2 - 1, 0, None))
    tan_h = math.tan(math.radians(field / 2))
    for image, scale in ((img[0], 1.0), (img[1], 0.5)):
        edge = tan_h * scale
        lit = image[..., 0] > 0.5 * _pass(down)[..., 0]
        clear = np.abs(tan - edge) > 0.02 * tan_h  # bilinear texels blur the rim
        np.testing.assert_array_equal(lit[clear & hit], (tan <= edge)[clear & hit])


def _write_gobos(tmp_path, images):
    from showrender.formats.exr import write_exr

    paths = []
    for name, im in images.items():
        paths.append(write_exr(tmp_path / f"{name}.exr", im, half=False))
    return paths


def test_gobo_rotation_of_180_degrees_mirrors_about_the_beam_centre(down, tmp_path):
    rng = np.random.default_rng(3)
    pattern = np.repeat(rng.random((64, 64, 1)), 3, axis=2).astype(np.float32)
    pattern[:20, :10] = 1.0  # unmistakably asymmetric
    (path,) = _write_gobos(tmp_path, {"rand": pattern})
    base = {"aim": [0, 0, 0], "field_angle_deg": 70, "gobo": str(path)}
    a, b = showrender.render_looks(down, [{"lights": {"L1": base}},
                                          {"lights": {"L1": {**base, "gobo_rotation_deg": 180}}}])
    np.testing.assert_allclose(b, a[::-1, ::-1], rtol=2e-3, atol=1e-6)
    assert np.abs(a - a[::-1, ::-1]).max() > 0.1 * a.max(), "the pattern itself must not be symmetric"


def test_gobo_is_upright_seen_from_behind_the_fixture(down, tmp_path):
    """A beam pointing down with up = +Y: the image's top row lands towards +Y, its left towards -X."""
    im = np.zeros((64, 64, 3), np.float32)
    im[:32, :32] = 1.0  # top-left quadrant
    (path,) = _write_gobos(tmp_path, {"tl": im})
    img = showrender.render_look(down, {"lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": 60,
                                                          "gobo": str(path), "up": [0, 1, 0]}}})
    points, _ = floor_hits(DOWN_CAMERA)
    lit = img[..., 0] > 0
    # Seen from above (behind a downward beam) with up = +Y, right = forward x up = +X.
    assert (points[lit][:, 0] < 0).all() and (points[lit][:, 1] > 0).all()
    assert lit.sum() > 50


def test_fog_with_albedo_zero_only_attenuates(floor):
    light = {"aim": [0, 0, 0], "field_angle_deg": 40, "softness": 0.2}
    clear = showrender.render_look(floor, {"lights": {"L1": light}})
    foggy = showrender.render_look(floor, {"fog": {"density": 0.2, "albedo": 0.0},
                                           "lights": {"L1": light}})
    points, hit = floor_hits(floor.spec.camera.__dict__)
    d_light = np.linalg.norm(points - np.array(floor.spec.light("L1").position), axis=-1)
    d_cam = np.linalg.norm(points - np.array(floor.spec.camera.position), axis=-1)
    expected = clear * np.exp(-0.2 * (d_light + d_cam))[..., None]
    np.testing.assert_allclose(foggy, expected, rtol=1e-4, atol=1e-7)


def _fog_reference(camera_pos, point, light, axis, half, soft, intensity, sigma_t, sigma_s, g, samples=200_000):
    """Dense midpoint-rule integral of single scattering along one camera ray (float64)."""
    seg = point - camera_pos
    length = np.linalg.norm(seg)
    d = seg / length
    t = (np.arange(samples) + 0.5) / samples * length
    x = camera_pos + t[:, None] * d
    w = x - light
    r = np.linalg.norm(w, axis=-1)
    theta = np.arccos(np.clip(w @ axis / r, -1, 1))
    mask = np.clip((half - theta) / (soft * half), 0, 1) * (theta <= half)
    cos_phase = (w @ -d) / r
    phase = (1 - g * g) / (4 * math.pi * (1 + g * g - 2 * g * cos_phase) ** 1.5)
    f = sigma_s * phase * intensity * mask / r**2 * np.exp(-sigma_t * (r + t))
    return f.sum() * length / samples


def test_fog_single_scattering_matches_a_1d_reference(floor):
    sigma_t, albedo, g = 0.15, 0.8, 0.4
    field, soft = 36.0, 0.5
    light = np.array(floor.spec.light("L1").position)
    aim = np.array([0.3, 0.2, 0.0])
    look = {"fog": {"density": sigma_t, "albedo": albedo, "anisotropy": g},
            "lights": {"L1": {"aim": aim.tolist(), "field_angle_deg": field, "softness": soft}}}
    clear_look = {"lights": look["lights"]}
    fog_only = (showrender.render_look(floor, look, fog_steps=64)
                - showrender.render_look(floor, {"fog": {"density": sigma_t, "albedo": 0.0}, **clear_look}))
    points, hit = floor_hits(floor.spec.camera.__dict__)
    axis = (aim - light) / np.linalg.norm(aim - light)
    cam = np.array(floor.spec.camera.position)
    intensity = floor.spec.light("L1").pass_intensity
    rng = np.random.default_rng(0)
    candidates = np.argwhere(hit & (fog_only[..., 0] > 0.05 * fog_only[..., 0].max()))
    assert len(candidates) > 50
    for i, j in candidates[rng.choice(len(candidates), 12, replace=False)]:
        ref = _fog_reference(cam, points[i, j], light, axis, math.radians(field / 2), soft, intensity,
                             sigma_t, sigma_t * albedo, g)
        assert fog_only[i, j, 0] == pytest.approx(ref, rel=0.01), (i, j)


def test_fog_is_deterministic_for_a_seed(floor):
    look = {"fog": {"density": 0.1}, "lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": 30}}}
    a = showrender.render_look(floor, look, seed=7)
    b = showrender.render_look(floor, look, seed=7)
    c = showrender.render_look(floor, look, seed=8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0


def test_a_batch_equals_looks_rendered_one_by_one(floor):
    looks = [
        {"fog": {"density": 0.05, "anisotropy": 0.3}, "lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": 30}}},
        {"lights": {"L2": {"aim": [1, 1, 0], "field_angle_deg": 20, "color": [1, 0, 0]}}},
        {"fog": {"density": 0.1}, "lights": {"L1": {"direction": [0, 0, -1]}, "L2": {"aim": [0, 1, 0]}}},
    ]
    batch = showrender.render_looks(floor, looks)
    for look, img in zip(looks, batch):
        assert_images_close(img, showrender.render_look(floor, look))


@pytest.mark.gpu
def test_cuda_matches_cpu(floor):
    if not torch.cuda.is_available():
        pytest.skip("no CUDA device")
    look = {"fog": {"density": 0.1}, "lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": 30, "softness": 0.2}}}
    np.testing.assert_allclose(showrender.render_look(floor, look, device="cuda"),
                               showrender.render_look(floor, look), rtol=1e-3, atol=1e-6)


@pytest.mark.slow
def test_compiled_fog_march_matches_eager(floor, tmp_path):
    pytest.importorskip("torch._inductor")
    ring = _disc(64, 0.4) - _disc(64, 0.2)
    (path,) = _write_gobos(tmp_path, {"ring": ring})
    looks = [{"fog": {"density": 0.08, "anisotropy": 0.2},
              "lights": {"L1": {"aim": [0, 0, 0], "field_angle_deg": 30, "softness": 0.3},
                         "L2": {"aim": [0.5, 0, 0], "field_angle_deg": 25, "gobo": str(path)}}}]
    eager = showrender.render_looks(floor, looks)
    compiled = showrender.render_looks(floor, looks, compile=True)
    np.testing.assert_allclose(compiled, eager, rtol=1e-3, atol=1e-6)


def test_fog_ray_grazing_the_fixture_stays_finite():
    """A camera ray ending 8 cm from the source, 20 m from the camera (seen in the
    demo venue): float32 cancellation in |w|^2 once made the phase NaN."""
    from showrender.kernel.fog import march_fog

    f = lambda *v: torch.tensor(v, dtype=torch.float32)  # noqa: E731
    jitter = f(0.42777174711227417, 0.7749618887901306, 0.7387695908546448, 0.9556673765182495,
               0.5617442727088928, 0.3013564348220825, 0.5957695841789246, 0.932026743888855)
    out = march_fog(
        f(19.675674438476562), f(19.69040870666504), jitter,
        f(3.0, 19.45220375061035, 0.18512558937072754),
        f(-0.15238474309444427, -0.988277018070221, -0.009355785325169563),
        f(-19.68305206298828), f(0.5235987901687622), f(3.183098793029785), f(0.8660253882408142),
        f(0.5773502588272095), torch.tensor(0), None, f(0.012), f(0.35),
    )
    assert torch.isfinite(out).all() and float(out.min()) >= 0
