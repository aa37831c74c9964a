"""Run a bake file: load the scene once, render the passes and distance maps that are missing or stale, write the venue.

Each pass is written atomically (temp file, then rename) with a
``showrender:bake_key`` header attribute: the sha256 of everything that
made it (scene files, materials, camera, resolution, light position and
intensity, samples, indirect, Mitsuba version and variant). A rerun skips
every pass whose file carries the key it would get now, so an interrupted
bake resumes where it stopped and a changed setting re-bakes exactly the
passes it affects. Distance maps (``shadows/<id>.exr``, FORMATS.md
``lights[].shadow``) resume the same way; their key leaves out the camera,
so a new pass resolution keeps them. ``venue.json`` is written once every
pass (and map) is present.

World Z up, metres; intensities candela (W/sr); radiance linear RGB.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, Sequence

import numpy as np

from showrender.bake import mitsuba_bake as mb
from showrender.bake.scene import build_shapes, inside_geometry, scene_digest
from showrender.errors import ShowrenderError
from showrender.formats.atomic import copy_file_atomic
from showrender.formats.bake_yaml import BakeSpec
from showrender.formats.exr import read_exr_header, write_exr
from showrender.formats.venue_json import write_venue_json

KEY_ATTR = "showrender:bake_key"
DIRECT_DEPTH = 2     # camera -> surface -> light
INDIRECT_DEPTH = 6   # up to five bounces of interreflection
INDIRECT_SPP = 64    # default samples per pixel with --indirect (bounced light is noisy)
MAX_BANDS = 16       # a pass renders in this many horizontal bands, one progress step each


class Progress(Protocol):
    """What the bake reports as it goes (the CLI draws bars; tests collect)."""

    def begin(self, label: str, steps: int) -> None: ...
    def step(self) -> None: ...
    def end(self, message: str) -> None: ...
    def warn(self, message: str) -> None: ...
    def info(self, message: str) -> None: ...


class Silent:
    def begin(self, label: str, steps: int) -> None: pass
    def step(self) -> None: pass
    def end(self, message: str) -> None: pass
    def warn(self, message: str) -> None: pass
    def info(self, message: str) -> None: pass


@dataclass
class PassRecord:
    """One pass or map of a bake run: ``status`` "baked", "up to date" or "not asked" (outside --only).

    ``kind``: "position", "light" (an illumination pass) or "shadow" (a distance map).
    """

    name: str
    file: Path
    status: str
    seconds: float = 0.0
    warning: str | None = None
    kind: str = "light"


@dataclass
class BakeReport:
    out: Path
    width: int
    height: int
    variant: str
    spp: int | None
    indirect: bool
    passes: list[PassRecord] = field(default_factory=list)
    venue_json: Path | None = None
    load_seconds: float = 0.0
    shadows: bool = True

    @property
    def baked(self) -> list[PassRecord]:
        return [p for p in self.passes if p.status == "baked"]


def run_bake(spec: BakeSpec, out: Path | None = None, only: Sequence[str] | None = None,
             indirect: bool | None = None, spp: int | None = None, width: int | None = None,
             height: int | None = None, progress: Progress | None = None, half: bool = True,
             shadows: bool = True) -> BakeReport:
    """Bake ``spec`` into the venue folder ``out`` (default: the bake file's ``out``).

    ``only``: light ids to re-bake even if up to date (the others are left as
    they are); the overrides replace the bake file's settings. ``half``:
    float16 passes and maps (else float32; half keeps about 1/2048 of a
    position's size, 2 mm at 5 m). ``shadows``: also make each light's
    distance map (at the bake file's ``shadow_maps`` resolution) and record
    it in ``venue.json``; False (``--no-shadows``) or ``shadow_maps: false``
    makes none and records none (map files already there are left alone).
    """
    progress = progress or Silent()
    out = Path(out) if out is not None else spec.out
    width = width or spec.width
    height = height or spec.height
    if (width is None) != (height is None) and not (spec.width and spec.height):
        raise ShowrenderError("give both --width and --height")
    if width is None or height is None:
        raise spec.fail("camera", "no resolution: give camera.width/height or resolution: [W, H] (or --width/--height)")
    indirect = spec.indirect if indirect is None else indirect
    spp = spp if spp is not None else spec.spp
    if indirect and spp is None:
        spp = INDIRECT_SPP
    ids = [light.id for light in spec.lights]
    if only:
        unknown = [i for i in only if i not in ids]
        if unknown:
            raise ShowrenderError(f"--only: no light {', '.join(map(repr, unknown))} in {spec.path} "
                                  f"(lights: {', '.join(ids)})")
    camera = {**spec.camera, "width": width, "height": height}
    mi = mb.mitsuba()
    maps = spec.shadow_maps if shadows else None
    report = BakeReport(out, width, height, mb.variant(), spp, indirect, shadows=maps is not None)

    started = time.perf_counter()
    shapes = build_shapes(spec, out / ".bake-cache")
    digest = scene_digest(spec)
    common = {"scene": digest, "camera": camera, "mitsuba": mi.__version__, "variant": mb.variant(), "half": half}
    position_key = _key({**common, "pass": "position"})
    depth = INDIRECT_DEPTH if indirect else DIRECT_DEPTH
    light_keys = {light.id: _key({**common, "pass": "light", "position": list(light.position),
                                  "intensity": light.pass_intensity, "spp": spp, "depth": depth})
                  for light in spec.lights}

    # A map depends on the scene and the light's position only: not on the camera or the pass settings.
    shadow_keys = {} if maps is None else {
        light.id: _key({"scene": digest, "mitsuba": mi.__version__, "variant": mb.variant(), "half": half,
                        "pass": "shadow", "position": list(light.position), "width": maps.width,
                        "height": maps.height, "supersample": maps.supersample, "near_m": maps.near_m})
        for light in spec.lights}

    todo_position = not _up_to_date(out / "position.exr", position_key)
    todo = [light for light in spec.lights
            if (light.id in only if only else not _up_to_date(out / "lights" / f"{light.id}.exr", light_keys[light.id]))]
    todo_maps = [light for light in spec.lights if light.id in shadow_keys and
                 (light.id in only if only else not _up_to_date(_shadow_file(out, light.id), shadow_keys[light.id]))]
    provenance = {"software": f"showrender bake (Mitsuba {mi.__version__} {mb.variant()})"}

    scene = None
    if todo_position or todo or todo_maps:
        full = {"type": "scene", **shapes,
                "integrator": {"type": "path", "max_depth": depth, "hide_emitters": True},
                "bake_light": mb.point_emitter((0.0, 0.0, 0.0), 1.0)}
        try:
            # Once for every pass; each pass only moves the light (optimize=False: see mitsuba_bake._load).
            scene = mi.load_dict(full, optimize=False)
        except Exception as err:
            raise spec.fail("scene", f"Mitsuba could not build the scene: {str(err).strip().splitlines()[-1][:300]}") from None
        report.load_seconds = time.perf_counter() - started
        progress.info(f"scene loaded in {report.load_seconds:.2f} s ({len(shapes)} shapes), "
                      f"{width}x{height}, {mb.variant()}, "
                      + (f"{spp} spp" if spp else "1 pixel-centre sample") + (", indirect" if indirect else ", direct"))

    if todo_position:
        t0 = time.perf_counter()
        sensor = mi.load_dict(mb.sensor_dict(camera, None))
        aov = mi.load_dict({"type": "aov", "aovs": "p:position,t:depth"})
        image = _render_bands(mi, scene, sensor, aov, "position", progress)
        depth_ch = image[:, :, 3]
        hit = np.isfinite(depth_ch) & (depth_ch > 0)
        if not hit.any():
            raise spec.fail("camera", "the camera sees nothing: every pixel's ray escapes the scene "
                                      "(check camera.position, look_at and fov_deg against the scene)")
        rgba = np.zeros(image.shape, np.float32)
        rgba[:, :, :3] = np.where(hit[:, :, None], image[:, :, :3], 0.0)
        rgba[:, :, 3] = hit
        write_exr(out / "position.exr", rgba, header={**provenance, KEY_ATTR: position_key}, channels="RGBA",
                  half=half)
        seconds = time.perf_counter() - t0
        progress.end(f"position.exr: {int(hit.sum())} of {width * height} pixels hit, {seconds:.2f} s")
        report.passes.append(PassRecord("position", out / "position.exr", "baked", seconds, kind="position"))
    else:
        report.passes.append(PassRecord("position", out / "position.exr", "up to date", kind="position"))

    params = mi.traverse(scene) if scene is not None else None
    sensor = mi.load_dict(mb.sensor_dict(camera, spp)) if todo else None
    count = 0
    for n, light in enumerate(spec.lights):
        path = out / "lights" / f"{light.id}.exr"
        if light not in todo:
            status = "not asked" if only else "up to date"
            report.passes.append(PassRecord(light.id, path, status))
            continue
        t0 = time.perf_counter()
        count += 1
        warning = None
        if inside_geometry(scene, light.position):
            warning = (f"{light.id} at {list(light.position)} is inside geometry "
                       "(every ray from it hits a surface from behind): its pass will be black")
            progress.warn(f"{spec.fail(f'lights[{n}].position', warning)}")
        params["bake_light.position"] = list(map(float, light.position))
        params["bake_light.intensity.value"] = [float(light.pass_intensity)] * 3
        params.update()
        image = _render_bands(mi, scene, sensor, None, f"{light.id} [{count}/{len(todo)}]",
                              progress, seed=n)[:, :, :3]
        write_exr(path, image, header={**provenance, KEY_ATTR: light_keys[light.id],
                                       "showrender:pass_intensity": f"{light.pass_intensity:g}"}, half=half)
        seconds = time.perf_counter() - t0
        peak = float(image.max())
        if peak <= 0 and warning is None:
            warning = f"{light.id}: the pass is black (the light reaches nothing the camera sees)"
            progress.warn(str(spec.fail(f"lights[{n}].position", warning)))
        progress.end(f"lights/{light.id}.exr: peak {peak:.4g}, {seconds:.2f} s")
        report.passes.append(PassRecord(light.id, path, "baked", seconds, warning))

    _bake_maps(spec, out, scene, maps, shadow_keys, todo_maps, only, half, provenance, progress, report)

    gobos = _copy_gobos(spec, out)
    missing = [p.name for p in report.passes if not p.file.is_file()]
    if missing:
        progress.warn(f"{out}: venue.json not written: passes still missing ({', '.join(missing)}); "
                      "run the bake again without --only")
    else:
        report.venue_json = _write_venue_json(spec, out, camera, gobos, shadows=maps is not None)
    shutil.rmtree(out / ".bake-cache", ignore_errors=True)
    return report


def _shadow_file(out: Path, light_id: str) -> Path:
    return out / "shadows" / f"{light_id}.exr"


def _bake_maps(spec: BakeSpec, out: Path, scene, maps, keys: dict[str, str], todo: list, only, half: bool,
               provenance: dict[str, str], progress: Progress, report: BakeReport) -> None:
    """Ray-cast and write each light's distance map in ``todo`` (the others are recorded as they are)."""
    if maps is None:
        return
    count = 0
    for light in spec.lights:
        path = _shadow_file(out, light.id)
        if light not in todo:
            report.passes.append(PassRecord(light.id, path, "not asked" if only else "up to date", kind="shadow"))
            continue
        count += 1
        t0 = time.perf_counter()
        progress.begin(f"{light.id} map [{count}/{len(todo)}]", mb.distance_map_steps(maps.height, maps.supersample))
        distances = mb.render_distance_map(scene, light.position, maps.height, maps.supersample,
                                           near_m=maps.near_m, on_band=progress.step)
        mb.write_distance_map(path, distances, half=half,
                              attributes={**provenance, KEY_ATTR: keys[light.id]})
        seconds = time.perf_counter() - t0
        hit = np.isfinite(distances)
        progress.end(f"shadows/{light.id}.exr: {maps.width}x{maps.height}, {100 * hit.mean():.0f} % of directions hit"
                     + (f", nearest {float(distances[hit].min()):.2f} m" if hit.any() else "") + f", {seconds:.2f} s")
        report.passes.append(PassRecord(light.id, path, "baked", seconds, kind="shadow"))


def _key(settings: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()


def _up_to_date(path: Path, key: str) -> bool:
    if not path.is_file():
        return False
    try:
        return str(read_exr_header(path).get(KEY_ATTR, "")) == key
    except Exception:  # an unreadable file is simply baked again
        return False


def _render_bands(mi, scene, sensor, integrator, label: str, progress: Progress, seed: int = 0) -> np.ndarray:
    """Render ``sensor``'s image in horizontal bands (film crop windows), one progress step each.

    The same rays as one full render (crop windows keep the full film's
    camera); ``(H, W, C)`` float32, row 0 at the top.
    """
    params = mi.traverse(sensor)
    width, height = (int(v) for v in params["film.size"])
    edges = np.linspace(0, height, min(MAX_BANDS, height) + 1).astype(int)
    progress.begin(label, len(edges) - 1)
    bands = []
    for b, (top, bottom) in enumerate(zip(edges[:-1], edges[1:])):
        params["film.crop_offset"] = [0, int(top)]
        params["film.crop_size"] = [width, int(bottom - top)]
        params.update()
        kwargs = {"sensor": sensor, "seed": seed * MAX_BANDS + b}
        if integrator is not None:
            kwargs["integrator"] = integrator
        bands.append(np.array(mi.render(scene, **kwargs), dtype=np.float32))
        progress.step()
    return np.concatenate(bands, axis=0)


def _copy_gobos(spec: BakeSpec, out: Path) -> dict[str, str]:
    entries = {}
    for name, source in spec.gobos.items():
        rel = f"gobos/{name}{source.suffix.lower()}"
        dest = out / rel
        if not dest.exists() or source.resolve() != dest.resolve():
            if not dest.exists() or dest.read_bytes() != source.read_bytes():
                copy_file_atomic(source, dest)
        entries[name] = rel
    return entries


def _write_venue_json(spec: BakeSpec, out: Path, camera: dict, gobos: dict[str, str], shadows: bool) -> Path:
    lights = []
    for light in spec.lights:
        entry = {"id": light.id, "position": list(light.position), "pass": f"lights/{light.id}.exr",
                 "pass_intensity": light.pass_intensity}
        if shadows:
            entry["shadow"] = f"shadows/{light.id}.exr"
        if light.notes:
            entry["notes"] = light.notes
        lights.append(entry)
    return write_venue_json(out, spec.name, camera, lights, spec.marks, gobos, spec.fog_far_m)
