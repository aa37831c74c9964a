"""Fog shadows inside beams against Mitsuba 3 (issue 14).

A closed room with a plate hung inside a fogged spot beam, rendered here by
Mitsuba (``volpath``, max_depth 2, homogeneous ``hg`` medium, ``spot``
emitter, open and with a texture) and by showrender from a venue baked from
the same scene, with 8 fog steps. With the light's distance map (made by
the bake itself, ``bake_venue(..., shadow_height=...)``) the shaft under the plate is dark in
both; without it showrender lights the fog straight through the plate.
Criterion (issue 14): tone-mapped PSNR of x / (1 + x) at least 45 dB and the
energy within 3 %, and the same scene without maps must miss that bar.
Small images, so the Mitsuba renders take seconds.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mitsuba")

import showrender  # noqa: E402
from image_compare import compare_images  # noqa: E402
from showrender.bake import mitsuba_bake as mb  # noqa: E402
from showrender.bake.images import write_exr  # noqa: E402

pytestmark = pytest.mark.mitsuba

# The light itself is out of view: Mitsuba's noise would be mostly its glow (1 / r^2 near the source).
CAMERA = {"position": [-1.2, -1.85, 1.2], "look_at": [0.2, 0.6, 0.9], "up": [0.0, 0.0, 1.0],
          "fov_deg": 60.0, "fov_axis": "x", "width": 64, "height": 48}
LIGHT = [0.1, 0.4, 2.85]         # under the ceiling (z = 3)
AIM = [0.1, 0.5, 0.0]
FIELD_DEG, SOFTNESS = 50.0, 0.3
PASS_INTENSITY = 10.0            # cd, the baked point-light pass
SPOT = 40.0                      # W/sr on the axis: look intensity 4
FOG = {"density": 0.3, "albedo": 0.9, "anisotropy": 0.4}
MAP_ROWS = 256                   # the distance map: 512 x 256, 0.7 degree texels
SPP = 1024                       # Mitsuba samples per pixel (two halves, multi-jittered)


def room() -> dict:
    """Room x, y in [-2, 2], z in [0, 3]; a plate 0.9 m under the light, inside its beam."""
    mi = mb.mitsuba()
    T = mi.ScalarTransform4f

    def diffuse(v):
        return {"type": "diffuse", "reflectance": {"type": "rgb", "value": [v, v, v]}}

    def wall(transform, v):
        return {"type": "rectangle", "to_world": transform, "bsdf": diffuse(v)}

    return {
        # a dark floor: its hard shadow edges differ at the pixel scale (Mitsuba spreads samples
        # over the pixel, the position pass is the pixel's centre) and are not what is tested
        "floor": wall(T().translate([0, 0, 0]).scale([2, 2, 1]), 0.2),
        "ceiling": wall(T().translate([0, 0, 3]).rotate([1, 0, 0], 180).scale([2, 2, 1]), 0.5),
        "back": wall(T().translate([0, 2, 1.5]).rotate([1, 0, 0], 90).scale([2, 1.5, 1]), 0.6),
        "front": wall(T().translate([0, -2, 1.5]).rotate([1, 0, 0], -90).scale([2, 1.5, 1]), 0.5),
        "left": wall(T().translate([-2, 0, 1.5]).rotate([0, 1, 0], 90).scale([1.5, 2, 1]), 0.5),
        "right": wall(T().translate([2, 0, 1.5]).rotate([0, 1, 0], -90).scale([1.5, 2, 1]), 0.5),
        # the occluder: a 50 x 30 cm plate, 6 cm thick, turned 20 degrees about Z
        "plate": {"type": "cube", "to_world": T().translate([0.15, 0.45, 1.95]).rotate([0, 0, 1], 20)
                  .scale([0.25, 0.15, 0.03]), "bsdf": diffuse(0.4)},
    }


def gobo_image(n: int = 64) -> np.ndarray:
    """An asymmetric gobo (a bar and a dot), (n, n, 3) in [0, 1], row 0 the top."""
    t = (np.arange(n) + 0.5) / n * 2 - 1
    x, y = t[None, :], -t[:, None]
    bar = (np.abs(y - 0.2) < 0.18) & (x > -0.7) & (x < 0.5)
    dot = np.hypot(x + 0.3, y + 0.45) < 0.25
    return np.repeat((0.15 + 0.85 * (bar | dot))[..., None], 3, axis=2).astype(np.float32)


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """The venue (baked by Mitsuba, with and without the distance map), the gobo file and the scene."""
    root = tmp_path_factory.mktemp("fogshadow")
    scene = room()
    gobo = write_exr(root / "gobo.exr", gobo_image(), "RGB", half=False)
    plain = root / "plain"
    mb.bake_venue(plain, "fog-shadow", scene, CAMERA, [mb.Fixture("L1", tuple(LIGHT), PASS_INTENSITY)],
                  gobos={"g": gobo}, half=False, log=None)
    mapped = root / "mapped"
    mb.bake_venue(mapped, "fog-shadow", scene, CAMERA, [mb.Fixture("L1", tuple(LIGHT), PASS_INTENSITY)],
                  gobos={"g": gobo}, half=False, log=None, shadow_height=MAP_ROWS)  # the bake's own map
    return {"plain": showrender.load_venue(plain), "mapped": showrender.load_venue(mapped),
            "gobo": gobo, "scene": scene}


def _mitsuba_fog(baked, textured: bool) -> tuple[np.ndarray, float]:
    """Mitsuba's volpath render (mean of two halves) and its noise PSNR (x / (1 + x), dB)."""
    scene = baked["scene"]
    fog_scene = {"fog": mb.fog_medium(**FOG), **mb.with_medium(scene, "fog")}
    ref = {"type": "ref", "id": "fog"}
    spot = mb.spot_emitter(LIGHT, AIM, [0, 0, 1], SPOT, FIELD_DEG, SOFTNESS,
                           gobo=baked["gobo"] if textured else None, medium=ref)
    volpath = {"type": "volpath", "max_depth": 2, "hide_emitters": True}
    sensor = mb.sensor_dict(CAMERA, SPP // 2, medium=ref)
    # multi-jittered samples: 5 dB less noise than independent ones at equal count (measured)
    sensor["sampler"] = {"type": "multijitter", "sample_count": SPP // 2}
    mi = mb.mitsuba()
    loaded = mi.load_dict({"type": "scene", **fog_scene, "sensor": sensor, "integrator": volpath, "spot": spot},
                          optimize=False)
    halves = [np.array(mi.render(loaded, seed=seed), dtype=np.float32) for seed in (1, 2)]
    a, b = (h / (1 + h) for h in halves)
    noise = 10 * math.log10(4.0 / float(np.mean((a - b) ** 2)))
    return 0.5 * (halves[0] + halves[1]), noise


def _look(textured: bool) -> dict:
    light = {"intensity": SPOT / PASS_INTENSITY, "aim": AIM, "up": [0, 0, 1],
             "field_angle_deg": FIELD_DEG, "softness": SOFTNESS}
    if textured:  # Mitsuba's spot texture is rotated 180 degrees against ours (FORMATS.md)
        light.update(gobo="g", gobo_rotation_deg=180)
    return {"fog": dict(FOG), "lights": {"L1": light}}


@pytest.mark.parametrize("textured", [False, True], ids=["open", "texture"])
def test_shadowed_fog_agrees_with_mitsuba_and_unshadowed_does_not(baked, textured):
    reference, noise = _mitsuba_fog(baked, textured)
    assert noise > 48, f"Mitsuba's render is too noisy to judge by ({noise:.1f} dB)"
    look = _look(textured)
    with_maps = compare_images(showrender.render_look(baked["mapped"], look, fog_steps=8), reference)
    without = compare_images(showrender.render_look(baked["plain"], look, fog_steps=8), reference)
    report = f"with maps: {with_maps}; without: {without}; Mitsuba noise {noise:.1f} dB"
    print(report)
    assert with_maps.psnr_db >= 45.0 and abs(with_maps.energy - 1) <= 0.03, report
    # The bar is sharp enough to see the missing shaft.
    assert without.psnr_db < 45.0 or abs(without.energy - 1) > 0.03, report
