"""Inspect and validate a venue folder: ``showrender venue info`` and ``venue check``.

:func:`check_venue` reads every file a venue names and reports each
problem instead of stopping at the first: pass sizes, NaNs, the hit mask,
passes that are all black, marks outside the camera's view or hidden
behind geometry. World Z up, metres; pixels (0, 0) top-left, rays through
pixel centres (FORMATS.md camera).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from showrender.errors import ShowrenderError
from showrender.formats.exr import read_exr
from showrender.formats.venue_json import read_venue_json
from showrender.kernel.camera import project_points
from showrender.model.venue import Camera, VenueSpec


@dataclass(frozen=True)
class Finding:
    """``level`` "problem" (the venue is wrong) or "warning" (worth a look); ``where`` a file or field."""

    level: str
    where: str
    message: str

    def __str__(self) -> str:
        return f"{self.level}: {self.where}: {self.message}"


@dataclass
class CheckReport:
    venue: Path
    findings: list[Finding] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)

    @property
    def problems(self) -> list[Finding]:
        return [f for f in self.findings if f.level == "problem"]

    def add(self, level: str, where: str, message: str) -> None:
        self.findings.append(Finding(level, where, message))


def project(camera: Camera, point) -> tuple[float, float, float] | None:
    """Pixel coordinates (x, y, continuous; pixel i spans [i, i+1)) and distance (m) of a world
    point (not its depth along the view axis), or None at or behind the camera."""
    f64 = torch.float64
    pos = torch.tensor(camera.position, dtype=f64)
    p = torch.tensor(point, dtype=f64)
    col, row, depth = project_points(p, pos, torch.tensor(camera.look_at, dtype=f64),
                                     torch.tensor(camera.up, dtype=f64), camera.fov_deg, camera.width,
                                     camera.height, camera.fov_axis)
    if float(depth) <= 0:
        return None
    return float(col), float(row), float((p - pos).norm())


def check_venue(path: str | Path) -> CheckReport:
    """Every problem of the venue at ``path`` (folder or venue.json), without stopping at the first."""
    path = Path(path)
    report = CheckReport(path)
    try:
        spec = read_venue_json(path)
    except ShowrenderError as err:
        report.add("problem", str(path), str(err))
        return report
    cam = spec.camera
    vj = str(spec.path / "venue.json")
    report.checked.append(f"venue.json: {len(spec.lights)} lights, {len(spec.marks)} marks, {len(spec.gobos)} gobos")

    positions = hit = None
    img = _read(report, f"{vj}: position_pass", spec.position_pass)
    if img is not None and _size_ok(report, f"{vj}: position_pass", spec.position_pass, img, cam):
        where = f"position_pass {spec.position_pass.name}"
        if img.shape[2] < 4:
            report.add("problem", where, f"has {img.shape[2]} channels, expected RGBA (A = hit mask)")
        else:
            alpha = img[:, :, 3]
            fuzzy = ~(np.isclose(alpha, 0, atol=1e-3) | np.isclose(alpha, 1, atol=1e-3))
            if fuzzy.any():
                report.add("problem", where, f"hit mask (A) has {int(fuzzy.sum())} pixels neither 0 nor 1 "
                                             "(an antialiased mask mixes surfaces at silhouettes)")
            hit = alpha > 0.5
            xyz = img[:, :, :3]
            nan = hit & ~np.isfinite(xyz).all(axis=2)
            if nan.any():
                y, x = np.argwhere(nan)[0]
                report.add("problem", where, f"{int(nan.sum())} hit pixels have NaN or infinite positions (first x={x}, y={y})")
            if not hit.any():
                report.add("problem", where, "no pixel hits a surface: the camera sees nothing")
            stray = ~hit & np.isfinite(xyz).all(axis=2) & np.any(xyz != 0, axis=2)
            if stray.any():
                report.add("warning", where, f"{int(stray.sum())} pixels with A = 0 have non-zero positions (ignored)")
            positions = np.where(hit[:, :, None] & np.isfinite(xyz), xyz, 0.0)
            report.checked.append(f"{spec.position_pass.name}: {cam.width}x{cam.height}, "
                                  f"{100 * hit.mean():.1f} % of pixels hit")

    for i, light in enumerate(spec.lights):
        where = f"lights[{i}] {light.id}"
        if not light.pass_path.is_file():
            report.add("problem", where, f"pass file {light.pass_path.name} is missing")
            continue
        img = _read(report, where, light.pass_path)
        if img is None or not _size_ok(report, where, light.pass_path, img, cam):
            continue
        rgb = img[:, :, :3]
        finite = np.isfinite(rgb)
        if not finite.all():
            report.add("problem", where, f"{light.pass_path.name} has {int((~finite).any(axis=2).sum())} pixels "
                                         "with NaN or infinite values")
        if (rgb[finite] < 0).any():
            report.add("problem", where, f"{light.pass_path.name} has negative radiance (down to {float(rgb[finite].min()):.3g})")
        peak = float(rgb[finite].max()) if finite.any() else 0.0
        if peak <= 0:
            report.add("problem", where, f"{light.pass_path.name} is all black: the light at {list(light.position)} "
                                         "reaches nothing the camera sees (inside geometry? behind a wall?)")

    _check_shadow_maps(report, spec, Path(vj))

    for name, gobo in spec.gobos.items():
        if not gobo.is_file():
            report.add("problem", f"gobos.{name}", f"image {gobo.name} is missing")

    for i, mark in enumerate(spec.marks):
        where = f"marks[{i}] {mark.name}"
        face = (mark.position[0], mark.position[1], mark.position[2] + mark.height)
        seen = project(cam, face)
        if seen is None or not (0 <= seen[0] < cam.width and 0 <= seen[1] < cam.height):
            report.add("problem", where, f"the performer's face at {[round(c, 3) for c in face]} is outside the camera's view")
            continue
        if positions is None or hit is None:
            continue
        px, py, dist = int(seen[0]), int(seen[1]), seen[2]
        if hit[py, px]:
            surface = float(np.linalg.norm(positions[py, px] - np.asarray(cam.position)))
            if surface < dist - mark.radius:
                report.add("problem", where, f"hidden behind geometry: at pixel ({px}, {py}) the camera sees a "
                                             f"surface {surface:.2f} m away, the face is {dist:.2f} m away")
    return report


def _check_shadow_maps(report: CheckReport, spec: VenueSpec, venue_file: Path) -> None:
    """Each light's distance map, by load_venue's own validation; which lights have one."""
    from showrender.pipeline.venue import load_shadow_map

    mapped = []
    for i, light in enumerate(spec.lights):
        if light.shadow_path is None:
            continue
        try:
            depth = load_shadow_map(venue_file, f"lights[{i}].shadow", light.shadow_path)
        except ShowrenderError as err:
            report.add("problem", f"lights[{i}].shadow ({light.id})", getattr(err, "detail", str(err)))
            continue
        mapped.append(f"{light.id} {depth.shape[1]}x{depth.shape[0]}")
    without = [light.id for light in spec.lights if light.shadow_path is None]
    report.checked.append(shadow_summary(mapped, without))


def shadow_summary(mapped: list[str], without: list[str]) -> str:
    """One line: which lights have a distance map (fog shadowed inside their beams) and which do not."""
    line = f"distance maps (fog shadows in beams): {len(mapped)} of {len(mapped) + len(without)} lights"
    if mapped:
        line += f": {', '.join(mapped)}"
    if without and mapped:
        line += f"; unshadowed fog: {', '.join(without)}"
    return line


def _read(report: CheckReport, where: str, path: Path) -> np.ndarray | None:
    try:
        img, _ = read_exr(path)
    except ShowrenderError as err:
        report.add("problem", where, str(err))
        return None
    return img


def _size_ok(report: CheckReport, where: str, path: Path, img: np.ndarray, cam: Camera) -> bool:
    if img.shape[1] != cam.width or img.shape[0] != cam.height:
        report.add("problem", where, f"{path.name} is {img.shape[1]}x{img.shape[0]}, expected {cam.width}x{cam.height} "
                                     "(the camera's resolution)")
        return False
    return True


def venue_info(path: str | Path) -> dict:
    """What ``venue info`` prints: the spec, each light's notes, the bytes on disk by kind and each
    light's distance map (``shadows``: id -> "WxH", "missing" or None; the header alone is read)."""
    spec: VenueSpec = read_venue_json(path)
    notes = {light.id: light.notes for light in spec.lights}

    def size(p: Path) -> int:
        return p.stat().st_size if p.is_file() else 0

    sizes = {
        "position pass": size(spec.position_pass),
        "light passes": sum(size(light.pass_path) for light in spec.lights),
        "distance maps": sum(size(light.shadow_path) for light in spec.lights if light.shadow_path is not None),
        "gobos": sum(size(g) for g in spec.gobos.values()),
    }
    sizes["folder"] = sum(p.stat().st_size for p in spec.path.rglob("*") if p.is_file())
    return {"spec": spec, "notes": notes, "sizes": sizes,
            "shadows": {light.id: _map_size(light.shadow_path) for light in spec.lights}}


def _map_size(path: Path | None) -> str | None:
    if path is None:
        return None
    from showrender.formats.exr import open_image

    try:
        inp = open_image(path)
    except ShowrenderError:
        return "missing" if not path.is_file() else "unreadable"
    spec = inp.spec()
    inp.close()
    return f"{spec.width}x{spec.height}"
