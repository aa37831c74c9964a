"""Bake a venue v1 folder with Mitsuba 3 (``scalar_rgb``).

Input: a Mitsuba scene dict holding only shapes, BSDFs and textures (no
emitters, sensor or integrator), a venue camera dict (FORMATS.md "Camera")
and fixture positions ``{"id", "position", "pass_intensity"}``. Output: the
position pass, one point-light pass per fixture, ``venue.json`` and the
gobo images (FORMATS.md "Venue").

World frame: right-handed, Z up, metres. Angles in degrees unless a name
says ``_rad``. Intensities are radiant intensities (W/sr, read as candela).

Conventions measured with Mitsuba 3.9.1 (docs/baking.md has the numbers):

- ``perspective`` with ``to_world = look_at(position, look_at, up)`` gives
  image column 0 on the camera's left and row 0 at the top, i.e. exactly
  the FORMATS.md pinhole (right = forward x up); no mirroring is needed.
- The ``stratified`` sampler with one sample and ``jitter=False`` puts the
  sample at the pixel centre, so each pass is a point sample of the same
  ray as the position pass.
- ``spot`` and ``point`` ``intensity`` are the radiant intensity on the
  axis (W/sr); a spot's ``texture`` projects rotated 180 degrees relative to
  the FORMATS.md gobo convention (:func:`spot_emitter` compensates).
"""

from __future__ import annotations

import math
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from showrender.bake.images import write_exr, write_png
from showrender.errors import FormatError, ShowrenderError
from showrender.formats.bake_yaml import SHADOW_NEAR_M, SHADOW_RESOLUTION, SHADOW_SUPERSAMPLE
from showrender.formats.distance_map import write_distance_map  # noqa: F401  (part of the baker's API)
from showrender.formats.venue_json import write_venue_json

VARIANT = "scalar_rgb"

# Plugin names that make a dict entry a light source; the scene given to the
# baker must have none (each pass adds exactly one point light).
_EMITTER_TYPES = {"point", "spot", "directional", "constant", "envmap", "area",
                  "projector", "sunsky", "directionalarea"}


@dataclass(frozen=True)
class Fixture:
    """A fixture position to bake: ``position`` world metres, ``pass_intensity`` W/sr (cd)."""

    id: str
    position: tuple[float, float, float]
    pass_intensity: float = 1000.0


_variant = VARIANT


def mitsuba():
    """Import Mitsuba with the chosen variant (``scalar_rgb`` unless :func:`use_variant`), or raise one clear line."""
    try:
        import mitsuba as mi
    except ImportError as err:
        raise ShowrenderError("baking needs Mitsuba 3: pip install 'showrender[bake]'") from err
    if mi.variant() != _variant:
        # scalar_rgb: deterministic and safe here (llvm_ad_rgb crashes in LLVM codegen).
        mi.set_variant(_variant)
    return mi


def variant() -> str:
    """The Mitsuba variant the baker renders with."""
    return _variant


def probe_variant(name: str, timeout_s: float = 120.0) -> str | None:
    """Render a tiny scene with variant ``name`` in a subprocess; None if it worked, else why not.

    A subprocess, because a broken JIT backend (``llvm_ad_rgb`` with this
    machine's libLLVM) crashes the whole interpreter instead of raising.
    """
    import signal
    import subprocess
    import sys

    code = ("import mitsuba as mi; mi.set_variant(%r); "
            "s = mi.load_dict({'type': 'scene', 'b': {'type': 'sphere'}, "
            "'l': {'type': 'point', 'position': [0, 0, 3]}, 'integrator': {'type': 'path'}, "
            "'sensor': {'type': 'perspective', 'to_world': mi.ScalarTransform4f().look_at("
            "origin=[0, -4, 0], target=[0, 0, 0], up=[0, 0, 1]), "
            "'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}}}); "
            "import numpy as np; assert np.isfinite(np.array(mi.render(s, spp=1))).all()" % name)
    try:
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return f"the probe render did not finish in {timeout_s:.0f} s"
    if done.returncode == 0:
        return None
    if done.returncode < 0:
        try:
            return f"the probe render crashed ({signal.Signals(-done.returncode).name})"
        except ValueError:
            return f"the probe render crashed (signal {-done.returncode})"
    lines = [ln for ln in done.stderr.strip().splitlines() if ln.strip()]
    return f"the probe render failed: {lines[-1][:200] if lines else f'exit {done.returncode}'}"


def use_variant(name: str) -> None:
    """Render with Mitsuba variant ``name``; any other than ``scalar_rgb`` is probed first."""
    global _variant
    if name != VARIANT:
        mi = mitsuba()
        if name not in mi.variants():
            raise ShowrenderError(f"--variant: Mitsuba {mi.__version__} has no variant {name!r} "
                                  f"(installed: {', '.join(mi.variants())})")
        why = probe_variant(name)
        if why is not None:
            raise ShowrenderError(f"--variant {name}: {why}; use the default scalar_rgb")
    _variant = name


def mitsuba_version() -> str:
    """The installed Mitsuba version string, e.g. ``"3.9.1"``."""
    return mitsuba().__version__


# --------------------------------------------------------------------------- validation

def _vec3(value: Any, field: str) -> tuple[float, float, float]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        out = ()
    if len(out) != 3 or not all(math.isfinite(v) for v in out):
        raise FormatError(None, field, f"expected 3 finite numbers, found {value!r}")
    return out  # type: ignore[return-value]


def check_camera(camera: Mapping[str, Any]) -> dict[str, Any]:
    """Validate a venue camera dict (world metres, ``fov_deg`` degrees) and return it normalised."""
    if not isinstance(camera, Mapping):
        raise FormatError(None, "camera", f"expected an object, found {type(camera).__name__}")
    for key in ("position", "look_at", "up", "fov_deg", "width", "height"):
        if key not in camera:
            raise FormatError(None, f"camera.{key}", "missing")
    out = {
        "position": list(_vec3(camera["position"], "camera.position")),
        "look_at": list(_vec3(camera["look_at"], "camera.look_at")),
        "up": list(_vec3(camera["up"], "camera.up")),
        "fov_deg": float(camera["fov_deg"]),
        "fov_axis": str(camera.get("fov_axis", "x")),
        "width": camera["width"],
        "height": camera["height"],
    }
    if not 0.0 < out["fov_deg"] < 180.0:
        raise FormatError(None, "camera.fov_deg", f"expected 0 < fov_deg < 180, found {out['fov_deg']}")
    if out["fov_axis"] not in ("x", "y"):
        raise FormatError(None, "camera.fov_axis", f"expected 'x' or 'y', found {out['fov_axis']!r}")
    for key in ("width", "height"):
        if not isinstance(out[key], int) or isinstance(out[key], bool) or out[key] < 1:
            raise FormatError(None, f"camera.{key}", f"expected a positive integer, found {out[key]!r}")
    forward = np.subtract(out["look_at"], out["position"])
    if np.linalg.norm(forward) == 0:
        raise FormatError(None, "camera.look_at", "equals camera.position")
    if np.linalg.norm(np.cross(forward, out["up"])) < 1e-9 * np.linalg.norm(forward) * max(np.linalg.norm(out["up"]), 1e-30):
        raise FormatError(None, "camera.up", "is parallel to the view direction")
    return out


def check_scene(scene: Mapping[str, Any]) -> None:
    """Refuse a scene dict that already has a light, sensor or integrator."""
    if not isinstance(scene, Mapping):
        raise FormatError(None, "scene", f"expected a Mitsuba scene dict, found {type(scene).__name__}")
    for key, value in scene.items():
        if not isinstance(value, Mapping):
            continue
        kind = value.get("type")
        if kind in _EMITTER_TYPES or "emitter" in value:
            raise FormatError(None, f"scene.{key}", "has a light; the baker adds one point light per pass")
        if kind in ("perspective", "thinlens", "orthographic") or key in ("sensor", "integrator"):
            raise FormatError(None, f"scene.{key}", "the baker adds the sensor and integrator itself")


def check_fixtures(fixtures: Iterable[Fixture | Mapping[str, Any]]) -> list[Fixture]:
    """Normalise fixture entries to :class:`Fixture`; ids must be unique, intensities > 0."""
    out: list[Fixture] = []
    for i, item in enumerate(fixtures):
        if not isinstance(item, Fixture):
            if "id" not in item or "position" not in item:
                raise FormatError(None, f"lights[{i}]", "needs 'id' and 'position'")
            item = Fixture(str(item["id"]), _vec3(item["position"], f"lights[{i}].position"),
                           float(item.get("pass_intensity", 1000.0)))
        if not item.pass_intensity > 0:
            raise FormatError(None, f"lights[{i}].pass_intensity", f"expected > 0, found {item.pass_intensity}")
        if any(f.id == item.id for f in out):
            raise FormatError(None, f"lights[{i}].id", f"duplicate id {item.id!r}")
        if not item.id or "/" in item.id or "\\" in item.id or item.id.startswith("."):
            raise FormatError(None, f"lights[{i}].id", f"not usable as a file name: {item.id!r}")
        out.append(item)
    if not out:
        raise FormatError(None, "lights", "expected at least one fixture")
    return out


# --------------------------------------------------------------------------- Mitsuba dicts

def look_at(origin: Sequence[float], target: Sequence[float], up: Sequence[float]):
    """``ScalarTransform4f.look_at``: local +Z to the target, +Y to ``up``, +X = left."""
    mi = mitsuba()
    return mi.ScalarTransform4f().look_at(origin=list(map(float, origin)),
                                         target=list(map(float, target)), up=list(map(float, up)))


def sampler_dict(spp: int | None = None) -> dict[str, Any]:
    """``spp=None``: one deterministic sample at each pixel centre; else ``spp`` independent random samples."""
    if spp is None:
        return {"type": "stratified", "sample_count": 1, "jitter": False}
    if int(spp) < 1:
        raise ShowrenderError(f"spp must be >= 1, found {spp}")
    return {"type": "independent", "sample_count": int(spp)}


def sensor_dict(camera: Mapping[str, Any], spp: int | None = None,
                medium: Mapping[str, Any] | None = None, pixel_format: str = "rgb") -> dict[str, Any]:
    """A Mitsuba ``perspective`` sensor for a venue camera (world, Z up, metres).

    ``box`` filter so each sample only lands in its own pixel. ``medium``
    (a dict or ``{"type": "ref"}``) puts the camera inside a volume.
    """
    cam = check_camera(camera)
    sensor = {
        "type": "perspective",
        "fov": cam["fov_deg"],
        "fov_axis": cam["fov_axis"],
        "near_clip": 1e-3,
        "to_world": look_at(cam["position"], cam["look_at"], cam["up"]),
        "film": {"type": "hdrfilm", "width": cam["width"], "height": cam["height"],
                 "rfilter": {"type": "box"}, "pixel_format": pixel_format,
                 "component_format": "float32"},
        "sampler": sampler_dict(spp),
    }
    if medium is not None:
        sensor["medium"] = dict(medium)
    return sensor


def point_emitter(position: Sequence[float], intensity: float) -> dict[str, Any]:
    """Isotropic point light, ``intensity`` W/sr (cd) at ``position`` (world metres)."""
    return {"type": "point", "position": list(map(float, position)),
            "intensity": {"type": "rgb", "value": [float(intensity)] * 3}}


def spot_emitter(position: Sequence[float], aim: Sequence[float], up: Sequence[float],
                 intensity: float, field_angle_deg: float, softness: float = 0.0,
                 gobo: str | Path | None = None, medium: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Mitsuba ``spot`` matching a FORMATS.md look light (world metres, degrees).

    ``intensity`` W/sr on the axis; cutoff_angle = h = field/2, beam_width =
    (1 - softness) h. ``gobo`` is an image file shown with gobo_rotation 0 in
    showrender terms: Mitsuba projects its texture rotated 180 degrees
    relative to that, so the look that matches this emitter carries
    ``gobo_rotation_deg = 180`` (measured, docs/baking.md). The texture is
    used as-is; pre-rotate the image to get other rotations.
    """
    if not 0.0 < field_angle_deg < 180.0:
        raise ShowrenderError(f"field_angle_deg must be in (0, 180), found {field_angle_deg}")
    if not 0.0 <= softness <= 1.0:
        raise ShowrenderError(f"softness must be in [0, 1], found {softness}")
    half = 0.5 * float(field_angle_deg)
    emitter: dict[str, Any] = {
        "type": "spot",
        "to_world": look_at(position, aim, up),
        "intensity": {"type": "rgb", "value": [float(intensity)] * 3},
        "cutoff_angle": half,
        "beam_width": (1.0 - float(softness)) * half,
    }
    if gobo is not None:
        # clamp: bilinear lookups at the cone's edge must not wrap around.
        emitter["texture"] = {"type": "bitmap", "filename": str(gobo), "wrap_mode": "clamp",
                              "raw": True}
    if medium is not None:
        emitter["medium"] = dict(medium)
    return emitter


def fog_medium(density: float, albedo: float, anisotropy: float) -> dict[str, Any]:
    """Homogeneous medium: ``density`` = sigma_t (1/m), ``albedo`` = sigma_s/sigma_t, HG ``g``."""
    return {"type": "homogeneous", "sigma_t": float(density), "albedo": float(albedo),
            "phase": {"type": "hg", "g": float(anisotropy)}}


def with_medium(scene: Mapping[str, Any], medium_id: str) -> dict[str, Any]:
    """Copy of ``scene`` whose every top-level shape has ``medium_id`` on both sides.

    Both sides, so that shadow rays leaving any surface (whatever way its
    normal faces) are attenuated by the fog, as FORMATS.md requires.
    """
    out: dict[str, Any] = {}
    ref = {"type": "ref", "id": medium_id}
    for key, value in scene.items():
        if isinstance(value, Mapping) and value.get("type") in _SHAPE_TYPES:
            value = dict(value, interior=dict(ref), exterior=dict(ref))
        out[key] = value
    return out


_SHAPE_TYPES = {"rectangle", "cube", "sphere", "cylinder", "disk", "obj", "ply", "serialized",
                "mesh", "shapegroup", "instance", "bsplinecurve", "linearcurve", "sdfgrid"}


# --------------------------------------------------------------------------- rendering

def _load(scene: Mapping[str, Any], sensor: Mapping[str, Any], integrator: Mapping[str, Any],
          extra: Mapping[str, Any] | None = None):
    mi = mitsuba()
    full = {"type": "scene", **{k: v for k, v in scene.items() if k != "type"},
            "sensor": dict(sensor), "integrator": dict(integrator)}
    if extra:
        full.update(extra)
    try:
        # optimize=False: Mitsuba 3.9.1 merges meshes that share a BSDF and
        # fails ("the two meshes are incompatible") when one has flip_normals.
        return mi.load_dict(full, optimize=False)
    except Exception as err:  # Mitsuba raises RuntimeError with its own long text
        text = str(err).strip()
        first = text.splitlines()[0][:300] if text else type(err).__name__
        raise ShowrenderError(f"Mitsuba could not load the scene: {first}") from err


def load_shapes(scene: Mapping[str, Any]):
    """Load a scene dict of shapes and BSDFs alone (no sensor, integrator or light): for ray casting."""
    check_scene(scene)
    mi = mitsuba()
    try:
        return mi.load_dict({"type": "scene", **{k: v for k, v in scene.items() if k != "type"}}, optimize=False)
    except Exception as err:  # Mitsuba raises RuntimeError with its own long text
        text = str(err).strip()
        first = text.splitlines()[0][:300] if text else type(err).__name__
        raise ShowrenderError(f"Mitsuba could not load the scene: {first}") from err


def render(scene: Mapping[str, Any], camera: Mapping[str, Any], integrator: Mapping[str, Any],
           extra: Mapping[str, Any] | None = None, spp: int | None = None,
           sensor_medium: Mapping[str, Any] | None = None, seed: int = 0) -> np.ndarray:
    """Render ``scene`` + ``extra`` (emitters, media) seen by ``camera``.

    Returns float32 ``(H, W, C)``, row 0 the top of the image; C is 3 for
    radiance integrators (linear RGB, W/(m^2 sr)).
    """
    mi = mitsuba()
    loaded = _load(scene, sensor_dict(camera, spp, medium=sensor_medium), integrator, extra)
    image = np.array(mi.render(loaded, seed=seed), dtype=np.float32)
    return image


def render_position_pass(scene: Mapping[str, Any], camera: Mapping[str, Any]) -> np.ndarray:
    """Position pass ``(H, W, 4)`` float32: RGB = world XYZ (metres) of the first
    surface on the pixel-centre ray, A = 1 hit / 0 escaped (RGB 0 there)."""
    check_scene(scene)
    image = render(scene, camera, {"type": "aov", "aovs": "p:position,t:depth"})
    if image.shape[2] != 4:
        raise RuntimeError(f"aov integrator returned {image.shape[2]} channels, expected 4 (p.XYZ, t)")
    depth = image[:, :, 3]
    hit = np.isfinite(depth) & (depth > 0)  # Mitsuba writes depth 0 where the ray escaped
    out = np.zeros(image.shape, np.float32)
    out[:, :, :3] = np.where(hit[:, :, None], image[:, :, :3], 0.0)
    out[:, :, 3] = hit
    return out


def render_light_pass(scene: Mapping[str, Any], camera: Mapping[str, Any], position: Sequence[float],
                      intensity: float, spp: int | None = None) -> np.ndarray:
    """Direct light from one isotropic point light: ``(H, W, 3)`` linear RGB radiance.

    ``position`` world metres, ``intensity`` W/sr (cd). ``path`` with
    ``max_depth 2`` (camera -> surface -> light, no interreflection).
    ``spp=None`` is one pixel-centre sample (exact for a point light and
    aligned with the position pass).
    """
    check_scene(scene)
    return render(scene, camera, {"type": "path", "max_depth": 2, "hide_emitters": True},
                  {"bake_light": point_emitter(position, intensity)}, spp=spp)[:, :, :3]


# --------------------------------------------------------------------------- distance maps

# Defaults of a distance map, the bake file's (formats/bake_yaml.py): 2048 x 1024;
# surfaces within 5 cm of the lens (the fixture's own lens, yoke and body) are
# ignored, so they do not shadow everything (docs/baking.md); 2 x 2 rays per
# texel at depth edges.
DISTANCE_HEIGHT = SHADOW_RESOLUTION[1]
DISTANCE_NEAR_M = SHADOW_NEAR_M
DISTANCE_SUPERSAMPLE = SHADOW_SUPERSAMPLE
DISTANCE_BANDS = 16     # progress steps per map (plus one for the edge refinement)
# A texel is at a depth edge when the distances in its 3 x 3 neighbourhood
# span more than this fraction (or some rays escape and some hit).
DISTANCE_EDGE = 0.05


def distance_map_steps(height: int, supersample: int = DISTANCE_SUPERSAMPLE) -> int:
    """How many times :func:`render_distance_map` calls ``on_band`` (for a progress bar)."""
    return min(DISTANCE_BANDS, height) + (1 if supersample > 1 else 0)


def render_distance_map(scene, position: Sequence[float], height: int = DISTANCE_HEIGHT,
                        supersample: int = DISTANCE_SUPERSAMPLE, adaptive: bool = True,
                        near_m: float = DISTANCE_NEAR_M, on_band=None) -> np.ndarray:
    """The lat-long distance map around ``position`` (FORMATS.md ``lights[].shadow``).

    ``scene``: a loaded Mitsuba scene (``mi.load_dict``/``load_file``; only
    its shapes matter, emitters and sensors are ignored), any variant: a
    scalar variant casts one ray at a time, a vectorised one (``llvm_*``,
    ``cuda_*``) all rays of a band at once. ``position``: world metres.

    Returns float32 ``(height, 2 * height)``: texel ``(j, i)`` holds the
    distance in metres from ``position`` to the first surface along the
    direction :func:`showrender.kernel.shadow.texel_directions` gives that
    texel, ``+inf`` where the ray escapes. Surfaces nearer than ``near_m``
    are ignored (those rays are cast again from ``near_m`` out), so the
    fixture's own body around its lens does not shadow everything.

    Aliasing: one ray goes through each texel centre. Where the distances
    around a texel span more than ``DISTANCE_EDGE`` (a silhouette, a thin
    stand, a truss chord) ``supersample x supersample`` more rays go through
    it (the centres of a ``supersample``-times finer map of the same layout,
    so they lie inside the texel) and the texel keeps the **minimum**: it is
    as near as the nearest surface in its footprint, so an occluder thinner
    than a texel still shadows (an average of depths would put a surface in
    mid-air). ``adaptive=False`` supersamples every texel (slower; the same
    answer at edges). ``supersample=1``: texel centres only.
    ``on_band()`` is called :func:`distance_map_steps` times as it goes.
    """
    import torch

    from showrender.kernel.shadow import texel_directions

    for name, value in (("height", height), ("supersample", supersample)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise ShowrenderError(f"distance map {name} must be a positive integer, found {value!r}")
    if not near_m >= 0:
        raise ShowrenderError(f"distance map near_m must be >= 0, found {near_m!r}")
    origin = np.asarray(_vec3(position, "position"), np.float64)
    import mitsuba as mi  # the scene's own variant, whatever it is: never switched here

    cast = _cast_scalar if mi.variant().startswith("scalar") else _cast_vectorised
    width = 2 * height

    # Texel centres, band by band.
    centres = texel_directions(height, width, dtype=torch.float32).numpy()
    t = np.empty((height, width), np.float32)
    edges = np.linspace(0, height, min(DISTANCE_BANDS, height) + 1).astype(int)
    for top, bottom in zip(edges[:-1], edges[1:]):
        d = centres[top:bottom].reshape(-1, 3).astype(np.float64)
        t[top:bottom] = cast(scene, origin, d, near_m).reshape(bottom - top, width)
        if on_band is not None:
            on_band()
    del centres
    if supersample == 1:
        return t

    # Edge texels: s x s rays on the finer grid (fine row s j + a lies inside row j), minimum kept.
    s = supersample
    rows, cols = np.nonzero(depth_edges(t) if adaptive else np.ones(t.shape, bool))
    if rows.size:
        fine = texel_directions(s * height, s * width, dtype=torch.float32).numpy()
        k = np.arange(s)
        sub = fine[(s * rows)[:, None, None] + k[None, :, None], (s * cols)[:, None, None] + k[None, None, :]]
        del fine
        found = cast(scene, origin, sub.reshape(-1, 3).astype(np.float64), near_m).reshape(rows.size, s * s)
        t[rows, cols] = np.minimum(t[rows, cols], found.min(axis=1))
    if on_band is not None:
        on_band()
    return t


def depth_edges(distances: np.ndarray, spread: float = DISTANCE_EDGE) -> np.ndarray:
    """(H, W) bool: texels whose 3 x 3 neighbourhood (longitude wrapping) spans more than ``spread``.

    ``distances`` (H, W) metres, ``inf`` = nothing hit; a neighbourhood with
    both hits and escapes is an edge.
    """
    big = np.where(np.isfinite(distances), distances, np.float32(1e30))
    pad = np.pad(big, ((1, 1), (0, 0)), mode="edge")
    pad = np.concatenate([pad[:, -1:], pad, pad[:, :1]], axis=1)  # longitude wraps
    h, w = distances.shape
    near = np.full((h, w), np.inf, np.float32)
    far = np.zeros((h, w), np.float32)
    for dy in range(3):
        for dx in range(3):
            window = pad[dy:dy + h, dx:dx + w]
            np.minimum(near, window, out=near)
            np.maximum(far, window, out=far)
    return far > near * (1.0 + spread)


def _cast_scalar(scene, origin: np.ndarray, directions: np.ndarray, near_m: float) -> np.ndarray:
    """Distances (N,) along unit ``directions`` (N, 3) from ``origin``, ignoring surfaces nearer than ``near_m``."""
    import mitsuba as mi

    ray, vector, hit = mi.Ray3f, mi.Vector3f, scene.ray_intersect_preliminary
    start = mi.Point3f(*map(float, origin))
    # Preliminary intersections: only t is needed (the full surface
    # interaction doubles the cost per ray). Every ray starts at the light
    # itself (one shared origin is a third faster than one per ray); the few
    # that stop within near_m are cast again from near_m out below.
    # Three lists of floats zipped: 1.4 us a ray here, against 2.3 us unpacking rows (measured).
    xs, ys, zs = (directions[:, k].tolist() for k in range(3))
    out = np.fromiter((hit(ray(start, vector(x, y, z))).t for x, y, z in zip(xs, ys, zs)), np.float64,
                      count=len(directions))
    near = np.flatnonzero(out < near_m)
    if near.size:
        out[near] = _cast_scalar_from(scene, origin + near_m * directions[near], directions[near]) + near_m
    return out.astype(np.float32)  # inf stays inf


def _cast_scalar_from(scene, starts: np.ndarray, directions: np.ndarray) -> np.ndarray:
    import mitsuba as mi

    ray, point, vector, hit = mi.Ray3f, mi.Point3f, mi.Vector3f, scene.ray_intersect_preliminary
    columns = [starts[:, k].tolist() for k in range(3)] + [directions[:, k].tolist() for k in range(3)]
    return np.fromiter((hit(ray(point(ox, oy, oz), vector(x, y, z))).t for ox, oy, oz, x, y, z in zip(*columns)),
                       np.float64, count=len(starts))


def _cast_vectorised(scene, origin: np.ndarray, directions: np.ndarray, near_m: float) -> np.ndarray:
    """As :func:`_cast_scalar`, all rays in one call (rays start ``near_m`` out: Mitsuba rays have no mint)."""
    import mitsuba as mi

    starts = (origin + near_m * directions).astype(np.float32)
    d = directions.astype(np.float32)
    rays = mi.Ray3f(mi.Point3f(starts[:, 0], starts[:, 1], starts[:, 2]), mi.Vector3f(d[:, 0], d[:, 1], d[:, 2]))
    t = np.asarray(scene.ray_intersect_preliminary(rays).t.numpy(), np.float64)
    return (t + near_m).astype(np.float32)


# --------------------------------------------------------------------------- venue folder

def _rounded(values: Iterable[float], digits: int = 6) -> list[float]:
    return [round(float(v), digits) + 0.0 for v in values]


def bake_venue(folder: str | Path, name: str, scene: Mapping[str, Any], camera: Mapping[str, Any],
               fixtures: Iterable[Fixture | Mapping[str, Any]], marks: Sequence[Mapping[str, Any]] = (),
               gobos: Mapping[str, np.ndarray | str | Path] | None = None, spp: int | None = None,
               half: bool = True, log=print, shadow_height: int | None = None) -> Path:
    """Render and write a complete venue v1 folder; returns the ``venue.json`` path.

    ``camera`` is a FORMATS.md camera dict (world, Z up, metres, degrees);
    ``fixtures`` give id, world position (metres) and pass_intensity (cd);
    ``marks`` are written as given (position metres, radius metres, optional
    height). ``gobos`` maps a name to an image array ``(H, W)``/``(H, W, 3)``
    in [0, 1] (written as ``gobos/<name>.png``) or to an existing file
    (copied into ``gobos/``). Passes are ZIP EXRs, float16 unless ``half`` is
    False. ``shadow_height``: also write each fixture's distance map
    (:func:`render_distance_map`, ``shadow_height x 2 shadow_height``) as
    ``shadows/<id>.exr`` and record it as ``lights[].shadow``. ``log`` gets
    one progress line per pass (None for silence).
    """
    folder = Path(folder)
    cam = check_camera(camera)
    check_scene(scene)
    lights = check_fixtures(fixtures)
    folder.mkdir(parents=True, exist_ok=True)
    provenance = {"software": f"showrender bake (Mitsuba {mitsuba_version()} {_variant})"}

    positions = render_position_pass(scene, cam)
    write_exr(folder / "position.exr", positions, "RGBA", half=half, attributes=provenance)
    if log:
        log(f"position.exr: {int(positions[:, :, 3].sum())} of {cam['width'] * cam['height']} pixels hit")

    entries = []
    for light in lights:
        image = render_light_pass(scene, cam, light.position, light.pass_intensity, spp=spp)
        rel = f"lights/{light.id}.exr"
        write_exr(folder / rel, image, "RGB", half=half,
                  attributes={**provenance, "showrenderPassIntensity": f"{light.pass_intensity:g}"})
        entries.append({"id": light.id, "position": _rounded(light.position), "pass": rel,
                        "pass_intensity": light.pass_intensity})
        if log:
            log(f"{rel}: max radiance {float(image.max()):.4g}")

    if shadow_height is not None:
        shapes = load_shapes(scene)
        for light, entry in zip(lights, entries):
            rel = f"shadows/{light.id}.exr"
            write_distance_map(folder / rel, render_distance_map(shapes, light.position, shadow_height),
                               half=half, attributes=provenance)
            entry["shadow"] = rel
            if log:
                log(f"{rel}: {shadow_height * 2}x{shadow_height} distance map")

    gobo_entries = {}
    for gname, source in (gobos or {}).items():
        if not gname or "/" in gname or gname.startswith("."):
            raise FormatError(None, f"gobos.{gname}", "not usable as a file name")
        if isinstance(source, (str, Path)):
            source = Path(source)
            if not source.is_file():
                raise FormatError(source, f"gobos.{gname}", "no such image file")
            rel = f"gobos/{gname}{source.suffix.lower()}"
            (folder / "gobos").mkdir(exist_ok=True)
            if source.resolve() != (folder / rel).resolve():
                shutil.copyfile(source, folder / rel)
        else:
            rel = f"gobos/{gname}.png"
            write_png(folder / rel, source)
        gobo_entries[gname] = rel

    return write_venue_json(folder, name, cam, entries, [dict(m) for m in marks], gobo_entries)
