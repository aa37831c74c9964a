"""Distance maps and passes from a real Blender (Cycles through the ``bpy`` module).

Skipped where no Python with ``bpy`` is at hand: set ``SHOWRENDER_BPY_PYTHON`` to one
(``python -m venv b && b/bin/pip install bpy``: about 400 MB, so CI does not install
it), or run the suite in such a Python. What it checks, against the synthetic tests of
test_venue_import_maps.py, which only follow Cycles' formulas as read in its sources:

- scripts/blender_distance_maps.py renders a ball over a floor from a light; the
  import's conversion of that render equals our layout's analytic map of the scene;
- the docs' calibration: a 50 % grey plane 1 m under a 1000 W point light reads
  0.5 / pi x 1000 / (4 pi) = 12.7 straight below, so ``watts: P`` is ``P / (4 pi)`` cd;
- the multi-layer EXR Blender writes (one part per pass in Blender 5) imports with the
  docs' import.yaml layer names.
"""

from __future__ import annotations

import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from showrender.formats.exr_layers import read_channels
from showrender.kernel.shadow import texel_directions
from showrender.pipeline.venue_import import blender_to_distance_map, import_venue
from tests.pipeline.test_venue_import_maps import BALL_C, BALL_R, LIGHT, scene_distance

ROOT = Path(__file__).resolve().parents[2]


def _bpy_python() -> str | None:
    given = os.environ.get("SHOWRENDER_BPY_PYTHON")
    if given:
        return given
    return sys.executable if importlib.util.find_spec("bpy") is not None else None


BPY = _bpy_python()
pytestmark = pytest.mark.skipif(BPY is None, reason="no Python with Blender's bpy module (set SHOWRENDER_BPY_PYTHON)")

SCENES = r'''
import math, sys
import bpy
sys.path.insert(0, sys.argv[1])
from blender_distance_maps import render_maps
from pathlib import Path
out = Path(sys.argv[2])

def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    world = bpy.data.worlds.new("black"); scene.world = world; world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    return scene

def grey(value):
    m = bpy.data.materials.new("grey"); m.use_nodes = True
    nodes = m.node_tree.nodes; nodes.clear()
    bsdf = nodes.new("ShaderNodeBsdfDiffuse"); bsdf.inputs["Color"].default_value = (value, value, value, 1)
    m.node_tree.links.new(bsdf.outputs[0], nodes.new("ShaderNodeOutputMaterial").inputs[0])
    return m

# 1. the ball over a floor of test_venue_import_maps, its distance map from LIGHT
reset()
bpy.ops.mesh.primitive_plane_add(size=10.0, location=(0, 0, 0))
bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=128, radius=%(r)r, location=%(c)r)
render_maps({"L1": %(light)r}, out, 128)

# 2. the calibration: a 50 %% grey plane 1 m under a 1000 W point light in light group L1,
#    seen from above by the docs' recipe (Standard view, exposure 0, transparent film, no bounces)
scene = reset()
bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0, 0, 0)); bpy.context.object.data.materials.append(grey(0.5))
light = bpy.data.lights.new("L1", "POINT"); light.energy = 1000.0; light.shadow_soft_size = 0.0
if hasattr(light, "use_soft_falloff"):
    light.use_soft_falloff = False
lamp = bpy.data.objects.new("L1", light); scene.collection.objects.link(lamp); lamp.location = (0, 0, 1)
layer = scene.view_layers[0]; layer.lightgroups.add(name="L1"); lamp.lightgroup = "L1"; layer.use_pass_position = True
camera = bpy.data.cameras.new("cam"); camera.lens_unit = "FOV"; camera.sensor_fit = "HORIZONTAL"
camera.angle = math.radians(60)
cam = bpy.data.objects.new("cam", camera); scene.collection.objects.link(cam); cam.location = (0, 0, 3)
scene.camera = cam
scene.render.engine = "CYCLES"; scene.cycles.device = "CPU"; scene.cycles.samples = 4; scene.cycles.use_denoising = False
scene.cycles.max_bounces = 0; scene.cycles.pixel_filter_type = "BOX"; scene.cycles.filter_width = 0.01
scene.render.film_transparent = True
scene.view_settings.view_transform = "Standard"; scene.view_settings.look = "None"; scene.view_settings.exposure = 0
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 64, 48, 100
image = scene.render.image_settings
if hasattr(image, "media_type"):
    image.media_type = "MULTI_LAYER_IMAGE"
image.file_format = "OPEN_EXR_MULTILAYER"; image.color_depth = "32"; image.exr_codec = "ZIP"
scene.render.filepath = str(out / "render.exr")
bpy.ops.render.render(write_still=True)
'''


@pytest.fixture(scope="module")
def blender(tmp_path_factory):
    out = tmp_path_factory.mktemp("blender")
    script = out / "scenes.py"
    script.write_text(SCENES % {"r": float(BALL_R), "c": tuple(float(v) for v in BALL_C), "light": tuple(float(v) for v in LIGHT)})
    done = subprocess.run([BPY, str(script), str(ROOT / "scripts"), str(out)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "shadow: {file: L1_depth.exr, layer: ViewLayer.Depth, channel: Z, from: blender}" in done.stdout
    return out


def test_a_real_cycles_map_converts_to_the_scenes_analytic_map(blender):
    z = read_channels(blender / "L1_depth.exr", ["ViewLayer.Depth.Z"])[..., 0]
    assert z.shape == (128, 256) and z.max() == pytest.approx(1e10)     # Cycles' "nothing hit"
    ours = blender_to_distance_map(z, (90, 0, -90))
    truth = scene_distance(texel_directions(128, 256).numpy())
    assert np.array_equal(np.isfinite(ours), np.isfinite(truth))        # the same texels see nothing
    hit = np.isfinite(truth)
    err = np.abs(ours[hit] - truth[hit]) / truth[hit]
    assert np.median(err) < 1e-4 and err.max() < 2e-3                  # measured 7.6e-6 and 6.3e-4 (the facets)
    raw = np.where(z >= 1e9, np.inf, z)                                 # the image as Blender wrote it
    both = hit & np.isfinite(raw)
    assert (np.abs(raw[both] - truth[both]) / truth[both] > 1e-3).sum() > 500   # mirrored: the ball on the wrong side


def test_a_1000_watt_blender_light_is_1000_over_4_pi_candela(blender, tmp_path):
    combined = read_channels(blender / "render.exr", ["ViewLayer.Combined_L1.R"])[..., 0]
    below = combined[23:25, 31:33].mean()                               # the pixels straight below the light
    assert below == pytest.approx(0.5 / math.pi * 1000 / (4 * math.pi), rel=0.01)
    (blender / "import.yaml").write_text(
        "showrender-import: 1\nname: calibration\n"
        "camera: {position: [0, 0, 3], look_at: [0, 0, 0], up: [0, 1, 0], fov_deg: 60, fov_axis: x}\n"
        "position: {file: render.exr, layer: ViewLayer.Position, hit: {layer: ViewLayer.Combined, channel: A}}\n"
        "lights:\n  - {id: L1, position: [0, 0, 1], watts: 1000, file: render.exr, layer: ViewLayer.Combined_L1,\n"
        "     shadow: {file: L1_depth.exr, layer: ViewLayer.Depth, channel: Z, from: blender}}\n")   # the ball scene's map: only the file is on trial
    report = import_venue(blender / "import.yaml", tmp_path / "venue")
    assert report is not None and (tmp_path / "venue" / "shadows" / "L1.exr").is_file()
    import json

    light = json.loads((tmp_path / "venue" / "venue.json").read_text())["lights"][0]
    assert light["pass_intensity"] == pytest.approx(1000 / (4 * math.pi)) and light["shadow"] == "shadows/L1.exr"
