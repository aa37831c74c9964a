"""The committed Mitsuba references agree with FORMATS.md's surface model.

Checks ``tests/reference/mitsuba/`` (made by ``scripts/make_reference.py``)
without Mitsuba: the surface cases are recomputed in numpy from the baked
venue (position pass, point-light pass) and each case's look JSON, using
FORMATS.md's beam, softness and gobo conventions. This pins the measured
Mitsuba conventions (spot intensity = point intensity on the axis, linear
falloff in angle, texture rotated 180 degrees) to the committed data.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from image_compare import compare_images
from showrender.bake.images import read_exr

REF = Path(__file__).resolve().parents[1] / "reference" / "mitsuba"


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _bilinear(image: np.ndarray, col: np.ndarray, row: np.ndarray) -> np.ndarray:
    """Sample (h, w, C) at continuous pixel coordinates (centres at i + 0.5), clamped."""
    h, w = image.shape[:2]
    x = np.clip(col - 0.5, 0, w - 1)
    y = np.clip(row - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def formats_surface(venue_dir: Path, look: dict) -> np.ndarray:
    """FORMATS.md surface term for every light of a look: (H, W, 3) linear RGB."""
    venue = json.loads((venue_dir / "venue.json").read_text())
    points = read_exr(venue_dir / venue["position_pass"])
    total = 0.0
    for light_id, state in look["lights"].items():
        entry = next(e for e in venue["lights"] if e["id"] == light_id)
        pos = np.asarray(entry["position"], float)
        forward = _unit(np.subtract(state["aim"], pos))
        right = _unit(np.cross(forward, state.get("up", [0, 0, 1])))
        true_up = np.cross(right, forward)
        d = _unit(points - pos)
        h = math.radians(state["field_angle_deg"] / 2)
        angle = np.arccos(np.clip(d @ forward, -1, 1))
        inner = (1 - state.get("softness", 0.0)) * h
        mask = np.where(angle <= inner, 1.0, np.clip((h - angle) / max(h - inner, 1e-12), 0, 1))
        mask = mask[..., None] * np.ones(3)
        if state.get("gobo"):
            gobo = read_exr(venue_dir / venue["gobos"][state["gobo"]])
            # Gobo square spans tan(h) at unit distance; upright seen from behind the fixture.
            a = (d @ right) / (d @ forward) / math.tan(h)
            b = (d @ true_up) / (d @ forward) / math.tan(h)
            t = math.radians(state.get("gobo_rotation_deg", 0.0))
            # The image is rotated counter-clockwise by t: sample it at R(-t) (a, b).
            a, b = math.cos(t) * a + math.sin(t) * b, -math.sin(t) * a + math.cos(t) * b
            hh, ww = gobo.shape[:2]
            mask = mask * _bilinear(gobo, (a + 1) / 2 * ww, (1 - b) / 2 * hh)
        total = total + read_exr(venue_dir / entry["pass"]) * mask * state["intensity"] * np.asarray(state["color"])
    return total


def _case(name: str) -> dict:
    cases = json.loads((REF / "cases.json").read_text())
    return next(c for c in cases["cases"] if c["name"] == name)


def test_cases_manifest_lists_existing_files():
    cases = json.loads((REF / "cases.json").read_text())
    assert cases["mitsuba_version"] and {c["name"] for c in cases["cases"]} == {
        "surface_hard", "surface_soft", "gobo", "fog"}
    for case in cases["cases"]:
        assert (REF / case["reference"]).is_file() and (REF / case["look"]).is_file()
        assert case["spp"] >= 1
    assert _case("fog")["noise_psnr_tonemapped_db"] > 45


@pytest.mark.parametrize("name", ["surface_hard", "surface_soft", "gobo"])
def test_surface_case_matches_formats_model(name):
    case = _case(name)
    look = json.loads((REF / case["look"]).read_text())
    ref = read_exr(REF / case["reference"])
    ours = formats_surface(REF / case["venue"], look)
    c = compare_images(ours, ref, space="peak", threshold=0.02)
    # Beam and gobo edges may flip a pixel (position pass vs Mitsuba's own hit point).
    assert c.passes(max_fraction=0.002, hard_limit=0.01), f"{name}: {c}"


def test_gobo_rotation_zero_does_not_match():
    # The 180 degrees is needed: without it the asymmetric gobo lands elsewhere.
    case = _case("gobo")
    look = json.loads((REF / case["look"]).read_text())
    for light in look["lights"].values():
        light["gobo_rotation_deg"] = 0
    c = compare_images(formats_surface(REF / case["venue"], look), read_exr(REF / case["reference"]), space="peak")
    assert c.fraction_over > 0.05, str(c)


def formats_fog(venue_dir: Path, look: dict, steps: int = 256) -> np.ndarray:
    """FORMATS.md fog for one look (no volumetric shadows), midpoint ray march: (H, W, 3)."""
    venue = json.loads((venue_dir / "venue.json").read_text())
    fog = look["fog"]
    sigma_t, sigma_s, g = fog["density"], fog["density"] * fog["albedo"], fog["anisotropy"]
    cam = np.asarray(venue["camera"]["position"], float)
    points = read_exr(venue_dir / venue["position_pass"]).astype(np.float64)
    d_cam = np.linalg.norm(points - cam, axis=-1)
    view = (points - cam) / d_cam[..., None]
    total = 0.0
    for light_id, state in look["lights"].items():
        entry = next(e for e in venue["lights"] if e["id"] == light_id)
        pos = np.asarray(entry["position"], float)
        forward = _unit(np.subtract(state["aim"], pos))
        h = math.radians(state["field_angle_deg"] / 2)
        inner = (1 - state.get("softness", 0.0)) * h
        colour = state["intensity"] * np.asarray(state["color"]) * entry["pass_intensity"]

        def mask(x):
            dirs = _unit(x - pos)
            angle = np.arccos(np.clip(dirs @ forward, -1, 1))
            return np.where(angle <= inner, 1.0, np.clip((h - angle) / max(h - inner, 1e-12), 0, 1))

        d_light = np.linalg.norm(points - pos, axis=-1)
        surface = formats_surface(venue_dir, {"lights": {light_id: state}})
        surface = surface * np.exp(-sigma_t * (d_light + d_cam))[..., None]
        scatter = np.zeros(d_cam.shape)
        dt = d_cam / steps
        for i in range(steps):
            t = (i + 0.5) * dt
            x = cam + view * t[..., None]
            to_x = x - pos
            r = np.linalg.norm(to_x, axis=-1)
            cos = ((to_x / r[..., None]) * -view).sum(-1)  # light travel direction . travel to camera
            phase = (1 - g * g) / (4 * math.pi * (1 + g * g - 2 * g * cos) ** 1.5)
            scatter += sigma_s * phase * mask(x) / r**2 * np.exp(-sigma_t * (r + t)) * dt
        total = total + surface + scatter[..., None] * colour
    return total


def test_fog_case_converges_to_formats_model():
    # Mitsuba's fog render spreads its samples over each pixel (silhouettes and shadow
    # edges are antialiased) while the position pass is a pixel-centre sample; so
    # besides the overall PSNR, compare against the range of our 3x3 neighbourhood.
    # Volumetric shadows (absent from this model) turn out to be below the noise here.
    case = _case("fog")
    look = json.loads((REF / case["look"]).read_text())
    ref = read_exr(REF / case["reference"])
    ours = formats_fog(REF / case["venue"], look, steps=128)
    psnr = compare_images(ours, ref).psnr_db
    a, b = ours / (1 + ours), ref / (1 + ref)
    h, w = a.shape[:2]
    pad = np.pad(a, ((1, 1), (1, 1), (0, 0)), mode="edge")
    near = np.stack([pad[i:i + h, j:j + w] for i in range(3) for j in range(3)])
    outside = np.maximum(np.maximum(near.min(0) - b, b - near.max(0)), 0).max(-1)
    frac = float((outside > 0.01).mean())
    assert psnr > 45 and frac < 0.005, (
        f"PSNR {psnr:.1f} dB; {frac:.2%} pixels off, worst {outside.max():.3f} "
        f"at {np.unravel_index(outside.argmax(), outside.shape)}")
