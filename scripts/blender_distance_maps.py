"""Render one distance map per fixture position in Blender Cycles, for ``showrender venue import``.

Runs inside Blender (or a Python with the ``bpy`` module from PyPI), on the scene the
venue's passes were rendered from. For each ``ID=X,Y,Z`` (the light's lens position in
metres, as in import.yaml) it renders the Z pass of an equirectangular panoramic camera
at that point with the settings docs/baking.md ("Distance maps from Blender") gives:
rotation (90, 0, -90) degrees XYZ (looking along +X, +Z up), the full latitude and
longitude range, clip 0.05 m to 1000 m, one sample at the pixel centre (box filter
0.01 px), float EXR with ZIP. It writes ``OUT/<ID>_depth.exr`` and prints the
``shadow:`` entry to put on that light in import.yaml (``from: blender``: the import
turns Cycles' layout and its 1e10 for "nothing hit" into FORMATS.md's map).

    blender stage.blend --background --python scripts/blender_distance_maps.py -- \\
        --out maps --height 1024 L1=-4.5,-0.5,6.38 L2=-1.5,-0.5,6.38

The scene's own camera, resolution, samples and output settings are put back after
(nothing is saved to the .blend). Tested with bpy 5.0.1 (tests/pipeline/test_blender_maps.py).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

ROTATION_DEG = (90.0, 0.0, -90.0)  # showrender.formats.import_yaml.BLENDER_ROTATION_DEG


def parse_args(argv: list[str]) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="blender_distance_maps.py", description=__doc__.splitlines()[0])
    ap.add_argument("lights", nargs="+", metavar="ID=X,Y,Z", help="a fixture's id and lens position in metres")
    ap.add_argument("--out", type=Path, required=True, help="folder for <ID>_depth.exr")
    ap.add_argument("--height", type=int, default=1024, help="map height in texels; the width is twice it")
    args = ap.parse_args(argv)
    if not 8 <= args.height <= 4096:
        ap.error(f"--height: expected 8..4096 (the bake's limits), found {args.height}")
    positions = {}
    for item in args.lights:
        name, _, xyz = item.partition("=")
        try:
            pos = tuple(float(v) for v in xyz.split(","))
        except ValueError:
            pos = ()
        if not name or len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            ap.error(f"{item!r}: expected ID=X,Y,Z in metres, e.g. L1=-4.5,-0.5,6.38")
        if name in positions:
            ap.error(f"{name}: given twice")
        positions[name] = pos
    args.positions = positions
    return args


def render_maps(positions: dict[str, tuple[float, float, float]], out: Path, height: int) -> list[Path]:
    import bpy

    scene = bpy.context.scene
    render, cycles, image = scene.render, scene.cycles, scene.render.image_settings
    layer = bpy.context.view_layer
    kept = dict(camera=scene.camera, engine=render.engine, x=render.resolution_x, y=render.resolution_y,
                pct=render.resolution_percentage, path=render.filepath, samples=cycles.samples,
                filter_type=cycles.pixel_filter_type, filter_width=cycles.filter_width,
                denoise=cycles.use_denoising, z=layer.use_pass_z, media=getattr(image, "media_type", None),
                fmt=image.file_format, depth=image.color_depth, codec=image.exr_codec)
    out.mkdir(parents=True, exist_ok=True)
    data = bpy.data.cameras.new("showrender-distance-map")
    data.type = "PANO"
    data.panorama_type = "EQUIRECTANGULAR"  # default range: latitude -90..90, longitude -180..180
    data.clip_start, data.clip_end = 0.05, 1000.0
    cam = bpy.data.objects.new("showrender-distance-map", data)
    scene.collection.objects.link(cam)
    cam.rotation_mode = "XYZ"
    cam.rotation_euler = tuple(math.radians(a) for a in ROTATION_DEG)
    written = []
    try:
        scene.camera = cam
        render.engine = "CYCLES"
        render.resolution_x, render.resolution_y, render.resolution_percentage = 2 * height, height, 100
        cycles.samples, cycles.use_denoising = 1, False
        cycles.pixel_filter_type, cycles.filter_width = "BOX", 0.01  # the one sample at the pixel centre
        layer.use_pass_z = True
        if kept["media"] is not None:  # Blender 5: the multi-layer choice moved to media_type
            image.media_type = "MULTI_LAYER_IMAGE"
        image.file_format, image.color_depth, image.exr_codec = "OPEN_EXR_MULTILAYER", "32", "ZIP"
        for name, pos in positions.items():
            cam.location = pos
            path = out / f"{name}_depth.exr"
            render.filepath = str(path)
            bpy.ops.render.render(write_still=True)
            written.append(path)
            print(f"  - {{id: {name}, ...,  shadow: {{file: {path.name}, layer: {layer.name}.Depth, channel: Z, "
                  "from: blender}}")
    finally:
        scene.camera = kept["camera"]
        render.engine, render.resolution_x, render.resolution_y = kept["engine"], kept["x"], kept["y"]
        render.resolution_percentage, render.filepath = kept["pct"], kept["path"]
        cycles.samples, cycles.use_denoising = kept["samples"], kept["denoise"]
        cycles.pixel_filter_type, cycles.filter_width = kept["filter_type"], kept["filter_width"]
        layer.use_pass_z = kept["z"]
        if kept["media"] is not None:
            image.media_type = kept["media"]
        image.file_format, image.color_depth, image.exr_codec = kept["fmt"], kept["depth"], kept["codec"]
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(data)
    return written


def main(argv: list[str]) -> None:
    args = parse_args(argv[argv.index("--") + 1:] if "--" in argv else argv[1:])
    render_maps(args.positions, args.out, args.height)


if __name__ == "__main__":
    main(sys.argv)
