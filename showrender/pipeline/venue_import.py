"""Build a venue v1 folder from EXRs rendered elsewhere (Blender Cycles, Arnold, ...).

Reads the mapping file (:mod:`showrender.formats.import_yaml`), takes the
position AOV, the hit mask and one point-light pass per fixture out of
single-layer, multi-layer or multi-part EXRs, checks they agree in size and
are finite, and writes ``position.exr`` (RGBA), ``lights/<id>.exr``,
the gobos and ``venue.json``. World Z up, metres; passes linear radiance.
A light may bring its distance map (FORMATS.md ``lights[].shadow``), in our
lat-long layout or as a Blender Cycles equirectangular Z render, which
:func:`blender_to_distance_map` turns into ours; it is written as
``shadows/<id>.exr``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import math

import numpy as np

from showrender.errors import FormatError, ShowrenderError
from showrender.formats.atomic import copy_file_atomic
from showrender.formats.distance_map import write_distance_map
from showrender.formats.exr import write_exr
from showrender.formats.exr_layers import exr_channels, layers, read_channels, resolve_channels
from showrender.formats.import_yaml import BLENDER_ROTATION_DEG, ChannelRef, ImportSpec, read_import_yaml
from showrender.formats.venue_json import write_venue_json

MAPPING_NAME = "import.yaml"
# Cycles' Z pass holds 0 where the ray escaped and its film converts that to 1e10
# (PassAccessor::get_pass_depth); anything this far counts as nothing hit.
BLENDER_NOTHING_HIT = 1e10


@dataclass
class ImportReport:
    venue_json: Path
    width: int
    height: int
    hit_pixels: int
    warnings: list[str] = field(default_factory=list)


def find_mapping(folder: Path, mapping: Path | None) -> Path:
    """The mapping file: ``mapping`` if given, else ``FOLDER/import.yaml``."""
    if mapping is not None:
        return mapping
    if folder.is_file():
        return folder
    candidate = folder / MAPPING_NAME
    if not candidate.is_file():
        raise FormatError(folder, None, f"no {MAPPING_NAME} in this folder: write one (docs/baking.md, "
                                        "'Passes from other renderers') or pass --mapping FILE")
    return candidate


def _channels(spec: ImportSpec, ref: ChannelRef) -> np.ndarray:
    available = exr_channels(ref.file)
    names = resolve_channels(available, ref.layer, list(ref.names))
    if names is None:
        wanted = ", ".join(f"{ref.layer}.{n}" if ref.layer else n for n in ref.names)
        raise spec.fail(ref.field, f"{ref.file.name} has no channels {wanted} "
                                   f"(its layers: {', '.join(layers(available))})")
    return read_channels(ref.file, names)


def import_venue(mapping_path: Path, out: Path | None = None, half: bool = True) -> ImportReport:
    """Write a venue folder (default: beside the mapping file) from the mapped EXRs."""
    spec = read_import_yaml(mapping_path)
    out = Path(out) if out is not None else spec.path.parent
    warnings: list[str] = []

    xyz = _channels(spec, spec.position)
    height, width = xyz.shape[:2]
    if spec.width is not None and (spec.width, spec.height) != (width, height):
        raise spec.fail("camera.width", f"camera says {spec.width}x{spec.height} but "
                                        f"{spec.position.file.name} is {width}x{height}")
    if spec.hit is not None:
        mask = _channels(spec, spec.hit)[:, :, 0]
        if mask.shape != (height, width):
            raise spec.fail("position.hit", f"{spec.hit.file.name} is {mask.shape[1]}x{mask.shape[0]}, "
                                            f"expected {width}x{height} like the position pass")
        hit = mask > spec.hit_threshold
    else:
        available = exr_channels(spec.position.file)
        alpha = resolve_channels(available, spec.position.layer, ["A"])
        if alpha is not None:
            hit = read_channels(spec.position.file, alpha)[:, :, 0] > 0.5
        else:
            # No mask: a ray that escaped has position (0, 0, 0) in Blender's Position pass.
            hit = np.any(xyz != 0, axis=2)
            warnings.append(f"{spec.path}: position.hit not given: pixels at exactly (0, 0, 0) are taken as escaped")
    bad = hit & ~np.isfinite(xyz).all(axis=2)
    if bad.any():
        y, x = np.argwhere(bad)[0]
        raise spec.fail("position", f"{spec.position.file.name}: {int(bad.sum())} hit pixels are NaN or infinite "
                                    f"(first at x={x}, y={y})")
    if not hit.any():
        raise spec.fail("position", f"{spec.position.file.name}: no pixel hits a surface (hit mask all 0)")
    rgba = np.zeros((height, width, 4), np.float32)
    rgba[:, :, :3] = np.where(hit[:, :, None], xyz, 0.0)
    rgba[:, :, 3] = hit
    provenance = {"software": f"showrender venue import ({spec.path.name})"}
    write_exr(out / "position.exr", rgba, header=provenance, half=half, channels="RGBA")

    entries = []
    for i, light in enumerate(spec.lights):
        rgb = _channels(spec, light.channels)
        if rgb.shape[:2] != (height, width):
            raise spec.fail(f"lights[{i}]", f"{light.channels.file.name} is {rgb.shape[1]}x{rgb.shape[0]}, "
                                            f"expected {width}x{height} like the position pass")
        if not np.isfinite(rgb).all():
            raise spec.fail(f"lights[{i}]", f"{light.channels.file.name}: {int((~np.isfinite(rgb)).sum())} "
                                            "values are NaN or infinite")
        negative = rgb < 0
        if negative.any():
            # Denoisers and some filters undershoot; radiance cannot be negative.
            warnings.append(f"{light.id}: {int(negative.any(axis=2).sum())} pixels had negative values "
                            f"(down to {float(rgb.min()):.3g}), set to 0")
            rgb = np.maximum(rgb, 0.0)
        if rgb.max() <= 0:
            warnings.append(f"{light.id}: the pass is all black")
        rel = f"lights/{light.id}.exr"
        write_exr(out / rel, rgb, header={**provenance, "showrender:pass_intensity": f"{light.pass_intensity:g}"},
                  half=half)
        entry = {"id": light.id, "position": list(light.position), "pass": rel,
                 "pass_intensity": light.pass_intensity}
        if light.shadow is not None:
            entry["shadow"] = _import_map(spec, i, light, out, half, provenance, warnings)
        if light.notes:
            entry["notes"] = light.notes
        entries.append(entry)

    gobos = {}
    for name, source in spec.gobos.items():
        rel = f"gobos/{name}{source.suffix.lower()}"
        dest = out / rel
        if source.resolve() != dest.resolve():
            copy_file_atomic(source, dest)
        gobos[name] = rel
    camera = {**spec.camera, "width": width, "height": height}
    try:
        path = write_venue_json(out, spec.name, camera, entries, spec.marks, gobos, spec.fog_far_m)
    except OSError as err:
        raise ShowrenderError(f"{out}: cannot write venue.json ({err.strerror or err})") from None
    return ImportReport(path, width, height, int(hit.sum()), warnings)


def _import_map(spec: ImportSpec, i: int, light, out: Path, half: bool, provenance: dict[str, str],
                warnings: list[str]) -> str:
    """Read, check, convert (Blender) and write one light's distance map; returns its venue path."""
    ref = light.shadow.channel
    field = f"lights[{i}].shadow"
    depth = _channels(spec, ref)[:, :, 0]
    h, w = depth.shape
    if w != 2 * h:
        raise spec.fail(field, f"{ref.file.name} is {w}x{h}: a lat-long distance map is twice as wide as high")
    nan = np.isnan(depth)
    if nan.any():
        y, x = np.argwhere(nan)[0]
        raise spec.fail(field, f"{ref.file.name}: {int(nan.sum())} texels are NaN (first at x={x}, y={y})")
    if (depth < 0).any():
        raise spec.fail(field, f"{ref.file.name}: {int((depth < 0).sum())} texels are negative "
                               f"(down to {float(depth.min()):.3g}); a distance is >= 0")
    if light.shadow.source == "blender":
        depth = blender_to_distance_map(depth, light.shadow.rotation_deg)
    depth = np.where(depth >= 1e30, np.inf, depth)
    if not np.isfinite(depth).any():
        warnings.append(f"{light.id}: the distance map hits nothing in any direction (no shadows in its beam)")
    rel = f"shadows/{light.id}.exr"
    write_distance_map(out / rel, depth, half=half, attributes=provenance)
    return rel


def blender_rotation(rotation_deg=BLENDER_ROTATION_DEG) -> np.ndarray:
    """(3, 3) object-to-world rotation of a Blender XYZ Euler rotation in degrees (X applied first)."""
    ax, ay, az = (math.radians(float(a)) for a in rotation_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


# Cycles' panorama frame -> the Blender camera object's frame (blender_camera_matrix in
# Cycles' Blender sync): the image centre (+X of the panorama) looks down the camera's -Z,
# the panorama's +Z (the image's top row) is the camera's +Y (up).
_PANORAMA_TO_CAMERA = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])


def blender_to_distance_map(depth: np.ndarray, rotation_deg=BLENDER_ROTATION_DEG) -> np.ndarray:
    """A FORMATS.md lat-long distance map from a Blender Cycles equirectangular Z render.

    ``depth``: ``(H, 2 H)`` float metres, row 0 the image's top, as read
    from the EXR: the Z pass of a Cycles panoramic camera is the distance
    from the camera's position to the surface (camera_z_depth), and
    ``1e10`` where the ray escaped. The camera has the default full range
    (latitude -90..90, longitude -180..180 degrees) and the XYZ Euler
    rotation ``rotation_deg`` (the default, 90, 0, -90, looks along world +X
    with +Z up).

    Cycles' pixel ``(x, y)`` looks along ``phi = pi - 2 pi (x + 0.5) / W``,
    polar angle ``theta = pi (y + 0.5) / H`` in its panorama frame, i.e. the
    image runs from the camera's back through its left, front and right: a
    view from inside, where our longitude runs the other way. Each of our
    texels takes the Blender pixel its direction falls in (nearest: depths
    are never blended). With the default rotation that is exactly our map
    mirrored left to right. Returns float32 ``(H, 2 H)``, ``inf`` = nothing hit.
    """
    import torch

    from showrender.kernel.shadow import texel_directions

    depth = np.asarray(depth, np.float32)
    h, w = depth.shape
    if w != 2 * h:
        raise ValueError(f"expected an (H, 2H) depth image, got {depth.shape}")
    world = texel_directions(h, w, dtype=torch.float64).numpy()
    # world -> camera object (R^T) -> panorama frame (the inverse of _PANORAMA_TO_CAMERA)
    pano = world @ blender_rotation(rotation_deg) @ _PANORAMA_TO_CAMERA
    phi = np.arctan2(pano[..., 1], pano[..., 0])
    theta = np.arccos(np.clip(pano[..., 2], -1.0, 1.0))
    col = np.floor((math.pi - phi) / (2 * math.pi) * w).astype(np.int64) % w
    row = np.clip(np.floor(theta / math.pi * h).astype(np.int64), 0, h - 1)
    out = depth[row, col]
    return np.where(out >= BLENDER_NOTHING_HIT * 0.999, np.float32(np.inf), out)
