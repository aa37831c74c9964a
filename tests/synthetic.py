"""Synthetic venues with exact answers: a Lambertian floor seen by a pinhole camera.

The position pass is the analytic ray/plane hit; each light's pass is the
exact radiance ``albedo / pi * I * cos / d^2`` of the floor under an
isotropic point source, so every kernel result can be checked by hand.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from showrender.formats.exr import write_exr


def pinhole_rays(camera: dict) -> np.ndarray:
    """(H, W, 3) float64 unit rays through pixel centres (FORMATS.md camera)."""
    pos = np.array(camera["position"], float)
    fwd = np.array(camera["look_at"], float) - pos
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, camera.get("up", [0, 0, 1]))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    w, h = camera["width"], camera["height"]
    tx = math.tan(math.radians(camera["fov_deg"]) / 2)
    ty = tx * h / w
    sx = ((np.arange(w) + 0.5) / w * 2 - 1) * tx
    sy = (1 - (np.arange(h) + 0.5) / h * 2) * ty
    d = fwd + sx[None, :, None] * right + sy[:, None, None] * up
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def floor_hits(camera: dict) -> tuple[np.ndarray, np.ndarray]:
    """World positions on the plane z = 0 and the hit mask."""
    rays = pinhole_rays(camera)
    pos = np.array(camera["position"], float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -pos[2] / rays[..., 2]
    hit = np.isfinite(t) & (t > 0)
    p = pos + np.where(hit, t, 0)[..., None] * rays
    return np.where(hit[..., None], p, 0.0), hit


def floor_radiance(points: np.ndarray, hit: np.ndarray, light: np.ndarray, intensity: float, albedo: float) -> np.ndarray:
    """Lambertian floor (normal +Z) under an isotropic point light, (H, W, 3)."""
    rel = light - points
    d2 = (rel**2).sum(-1)
    cos = np.clip(rel[..., 2] / np.sqrt(d2), 0, None)
    value = np.where(hit, albedo / math.pi * intensity * cos / d2, 0.0)
    return np.repeat(value[..., None], 3, axis=2)


def make_floor_venue(
    root: Path,
    width: int = 96,
    height: int = 64,
    lights: list[tuple[str, tuple[float, float, float]]] | None = None,
    pass_intensity: float = 100.0,
    albedo: float = 0.5,
    camera: dict | None = None,
    gobos: dict[str, np.ndarray] | None = None,
    half: bool = False,
) -> Path:
    """Write a complete venue v1 folder for a floor at z = 0; returns the folder."""
    root.mkdir(parents=True, exist_ok=True)
    camera = camera or {"position": [0.0, -6.0, 4.0], "look_at": [0.0, 0.0, 0.0], "up": [0, 0, 1],
                        "fov_deg": 60.0, "fov_axis": "x", "width": width, "height": height}
    lights = lights or [("L1", (0.0, 0.0, 5.0)), ("L2", (-2.0, 1.0, 4.0))]
    points, hit = floor_hits(camera)
    rgba = np.concatenate([points, hit[..., None].astype(float)], axis=2)
    write_exr(root / "position.exr", rgba.astype(np.float32), half=False, channels="RGBA")
    doc = {
        "format": "showrender-venue/1", "name": root.name, "units": "m", "up": "z",
        "camera": camera, "position_pass": "position.exr", "lights": [],
        "marks": [{"name": "C", "position": [0, 0, 0], "radius": 0.5, "height": 1.7}],
        "gobos": {},
    }
    for light_id, pos in lights:
        img = floor_radiance(points, hit, np.array(pos, float), pass_intensity, albedo)
        write_exr(root / "lights" / f"{light_id}.exr", img.astype(np.float32), half=half)
        doc["lights"].append({"id": light_id, "position": list(pos), "pass": f"lights/{light_id}.exr",
                              "pass_intensity": pass_intensity})
    for name, img in (gobos or {}).items():
        write_exr(root / "gobos" / f"{name}.exr", img.astype(np.float32), half=False)
        doc["gobos"][name] = f"gobos/{name}.exr"
    (root / "venue.json").write_text(json.dumps(doc, indent=1))
    return root


def write_venue_json_only(root: Path, light_ids, position=(0.0, 0.0, 6.0)) -> Path:
    """A whole ``venue.json`` (camera, position pass, lights) without the pass files, for
    what reads the file alone (a patch check); returns the folder."""
    root.mkdir(parents=True, exist_ok=True)
    doc = {"format": "showrender-venue/1", "position_pass": "position.exr",
           "camera": {"position": [0, -8, 3], "look_at": [0, 0, 1], "fov_deg": 50, "width": 64, "height": 36},
           "lights": [{"id": i, "position": list(position), "pass": f"{i}.exr", "pass_intensity": 100}
                      for i in light_ids]}
    (root / "venue.json").write_text(json.dumps(doc))
    return root


def box_distance_map(light, lo, hi, rows: int, floor: bool = True) -> np.ndarray:
    """(rows, 2 rows) float32 lat-long distance map (FORMATS.md ``lights[].shadow``) seen from
    ``light``: the exact ray/box distance to the axis-aligned box ``lo``..``hi`` (metres,
    world), else to the floor z = 0 when ``floor``, else NOTHING_HIT."""
    from showrender.kernel.shadow import NOTHING_HIT, texel_directions

    dirs = texel_directions(rows, 2 * rows).numpy()
    t_box = ray_box_distance(np.asarray(light, float), dirs, lo, hi)
    dist = np.full(dirs.shape[:2], NOTHING_HIT)
    if floor:
        with np.errstate(divide="ignore", invalid="ignore"):
            t_floor = -light[2] / dirs[..., 2]
        dist = np.where(np.isfinite(t_floor) & (t_floor > 0), t_floor, dist)
    return np.minimum(dist, t_box).astype(np.float32)


def ray_box_distance(origin: np.ndarray, dirs: np.ndarray, lo, hi) -> np.ndarray:
    """(...) distance along unit ``dirs`` (..., 3) from ``origin`` to the box ``lo``..``hi``, inf on a miss (slabs)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / dirs
        a, b = (lo - origin) * inv, (hi - origin) * inv
    near = np.nanmax(np.minimum(a, b), axis=-1)
    far = np.nanmin(np.maximum(a, b), axis=-1)
    hit = (far >= near) & (far > 0)
    return np.where(hit, np.maximum(near, 0.0), np.inf)
