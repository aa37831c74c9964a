"""Illuminance at the venue's marks, analytic, for every distinct fixture state.

For a mark at floor point ``P`` with face height ``h`` two receivers are
evaluated: the floor at ``P`` (normal +Z: horizontal illuminance) and the
face at ``Q = P + h Z`` facing the camera (normal: the horizontal direction
from ``Q`` to the camera: vertical illuminance). From a fixture at ``L``
with on-axis intensity ``I`` candela (look intensity x the venue light's
``pass_intensity``, weighted by the Rec.709 luminance of its colour):

    E = I * mask(angle) * gobo(uv) * max(0, n . (L - X) / d) / d^2 * exp(-sigma_t d) * V

with the kernel's ``beam_mask``, ``gobo_uv`` and ``sample_gobo`` (so the
beam is exactly the rendered one), ``d = |L - X|`` metres, fog extinction
``sigma_t`` 1/m on the light's path, and the shadow factor ``V`` in [0, 1]:

- **From the fixture's pass** (where the point is visible to the camera:
  the surface at its pixel within two pixel footprints of it, or within the
  mark's radius horizontally and 10 cm vertically):
  the pass is the radiance of the scene under an isotropic point source of
  ``pass_intensity`` candela. For a diffuse surface, ``pass / (pass_intensity
  cos / d^2)`` is ``albedo / pi`` times the light's visibility; the albedo
  is the same for every light, so ``V_l = ratio_l / max_j ratio_j`` (the
  venue light that sees the point best is taken as unshadowed). Ratios are
  taken per pixel over the 3x3 pixels around the point's pixel and the
  median of the nine is kept (robust to render noise and to a shadow edge
  crossing the block); the normal comes from the position pass. The floor
  point is looked up directly; the face at its *shadow point*: where the ray from the light through the
  face meets the mark's floor plane (the face is lit if that point is: a
  conservative answer, since an occluder between face and floor would only
  darken the floor).
- **Otherwise** (the point hidden or outside the frame, the light below the
  face, no light reaching the pixel at all) from the venue's visibility data
  (``visibility`` argument: mark -> light -> V, as a venue's
  ``visibility.json`` gives it), else 1 (unoccluded), and the pair is named
  in ``LuxTable.assumed``.

All maths is torch, vectorised over states x marks x receivers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from showrender.kernel.camera import pixel_footprint, project_points
from showrender.kernel.illuminance import LUMA, illuminance
from showrender.model.look import Look
from showrender.pipeline.looks import beam_params, light_slots
from showrender.pipeline.venue import Venue
from showrender.checks.states import ShowStates

RECEIVERS = ("horizontal", "vertical")


def project(points: torch.Tensor, camera) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """World points (..., 3) to (col, row, depth) in the venue camera: :func:`~showrender.kernel.camera.project_points`."""
    f64 = torch.float64
    return project_points(points, torch.tensor(camera.position, dtype=f64), torch.tensor(camera.look_at, dtype=f64),
                          torch.tensor(camera.up, dtype=f64), camera.fov_deg, camera.width, camera.height,
                          camera.fov_axis)


def pass_visibility(venue: Venue, points: torch.Tensor, tolerance_px: float = 2.0,
                    radius: torch.Tensor | None = None, deck_m: float = 0.1) -> torch.Tensor:
    """Shadow factor of every venue light at each point, from the passes.

    Args:
        venue: the loaded venue (full resolution).
        points: (K, 3) world points on visible surfaces.
        tolerance_px: how far (in pixel footprints at the point's depth, at
            least 2 cm) the position pass may be from the point for it to
            count as seen by the camera.
        radius, deck_m: (K,) metres, or None: a point also counts as seen when
            the surface at its pixel faces up (normal z >= 0.7) and is within
            ``radius`` of it horizontally and ``deck_m`` vertically (the mark's
            own area: stage decks are often modelled a little above the marks).

    Returns:
        (L, K) float32 in [0, 1], NaN where the point is not seen by the camera
        or no light reaches its pixel.
    """
    cam = venue.spec.camera
    k = points.shape[0]
    lights = len(venue.spec.lights)
    out = torch.full((lights, k), float("nan"))
    if k == 0 or lights == 0:
        return out
    col, row, depth = project(points, cam)
    c, r = col.floor().long(), row.floor().long()
    inside = (depth > 0) & (c >= 1) & (c < cam.width - 1) & (r >= 1) & (r < cam.height - 1)
    light_pos = torch.tensor([l.position for l in venue.spec.lights], dtype=torch.float64)
    pass_cd = torch.tensor([l.pass_intensity for l in venue.spec.lights], dtype=torch.float64)
    for i in torch.nonzero(inside).flatten().tolist():
        ci, ri = int(c[i]), int(r[i])
        footprint = float(pixel_footprint(depth[i], cam.fov_deg, cam.width, cam.height, cam.fov_axis))
        seen = venue.positions[ri, ci].double()
        off = seen - points[i].double()
        near = float(off.norm()) <= max(0.02, tolerance_px * footprint)
        on_mark = radius is not None and float(off[:2].norm()) <= float(radius[i]) and abs(float(off[2])) <= deck_m
        if not bool(venue.hit[ri, ci]) or not (near or on_mark):
            continue
        normal = _normal(venue, ri, ci, cam)
        if not near and float(normal[2]) < 0.7:
            continue  # within the mark's radius but not its floor (a riser's front, a wall)
        block = (slice(ri - 1, ri + 2), slice(ci - 1, ci + 2))
        pos = venue.positions[block].double().reshape(-1, 3)
        hit = venue.hit[block].reshape(-1)
        rel = light_pos[:, None, :] - pos[None]  # (L, 9, 3)
        d2 = (rel * rel).sum(-1).clamp_min(1e-12)
        cos = ((rel * normal).sum(-1) / d2.sqrt()).clamp_min(0.0)
        analytic = pass_cd[:, None] * cos / d2  # (L, 9)
        luma = torch.tensor(LUMA, dtype=torch.float64)
        measured = venue.passes[(slice(None),) + block].double().reshape(lights, -1, 3) @ luma  # (L, 9)
        ratio = torch.where(analytic > 1e-12, measured / analytic.clamp_min(1e-12), torch.zeros_like(analytic))
        best = ratio.amax(dim=0)  # (9,) albedo / pi where some light sees the pixel
        usable = hit & (best > 0)
        if not bool(usable.any()):
            continue  # no light reaches this pixel: the passes cannot tell shadow from a black surface
        per_pixel = ratio[:, usable] / best[usable]
        out[:, i] = per_pixel.median(dim=1).values.clamp(0.0, 1.0).float()
    return out


def _normal(venue: Venue, r: int, c: int, cam) -> torch.Tensor:
    """Surface normal at pixel (r, c) from the position pass, facing the camera (+Z fallback)."""
    hit = venue.hit
    if bool(hit[r, c - 1] & hit[r, c + 1] & hit[r - 1, c] & hit[r + 1, c]):
        p = venue.positions.double()
        n = torch.linalg.cross(p[r, c + 1] - p[r, c - 1], p[r - 1, c] - p[r + 1, c])
        if float(n.norm()) > 1e-12:
            n = n / n.norm()
            to_cam = torch.tensor(cam.position, dtype=torch.float64) - p[r, c]
            return n if float(n @ to_cam) >= 0 else -n
    return torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)


@dataclass
class MarkGeometry:
    """Receivers of each mark: (M, 2, 3) points and unit normals (horizontal, vertical)."""

    names: list[str]
    points: torch.Tensor
    normals: torch.Tensor
    radii: torch.Tensor | None = None  # (M,) metres


def mark_geometry(venue: Venue, names: list[str] | None = None) -> MarkGeometry:
    marks = [m for m in venue.spec.marks if names is None or m.name in names]
    cam = torch.tensor(venue.spec.camera.position, dtype=torch.float64)
    pts, nrm = [], []
    for m in marks:
        p = torch.tensor(m.position, dtype=torch.float64)
        q = p + torch.tensor([0.0, 0.0, m.height], dtype=torch.float64)
        face = cam - q
        face[2] = 0.0
        face = face / face.norm() if float(face.norm()) > 1e-9 else torch.tensor([0.0, -1.0, 0.0], dtype=torch.float64)
        pts.append(torch.stack([p, q]))
        nrm.append(torch.stack([torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), face]))
    if not marks:
        return MarkGeometry([], torch.zeros((0, 2, 3), dtype=torch.float64), torch.zeros((0, 2, 3), dtype=torch.float64))
    return MarkGeometry([m.name for m in marks], torch.stack(pts), torch.stack(nrm),
                        torch.tensor([m.radius for m in marks], dtype=torch.float64))


def shadow_factors(venue: Venue, geom: MarkGeometry, visibility: dict | None = None
                   ) -> tuple[torch.Tensor, list[tuple[str, str, str]]]:
    """(L, M, 2) shadow factor per venue light, mark and receiver; and the
    (mark, light, receiver) triples that fell back to venue data or to 1."""
    lights = venue.spec.lights
    n_l, n_m = len(lights), len(geom.names)
    light_pos = torch.tensor([l.position for l in lights], dtype=torch.float64).reshape(n_l, 3)
    floor = geom.points[:, 0]  # (M, 3)
    face = geom.points[:, 1]
    # the face's shadow point: the ray light -> face continued to the mark's floor plane
    above = light_pos[:, None, 2] > face[None, :, 2] + 1e-6  # (L, M)
    t = (light_pos[:, None, 2] - floor[None, :, 2]) / (light_pos[:, None, 2] - face[None, :, 2]).clamp_min(1e-6)
    shadow_pt = light_pos[:, None] + (face[None] - light_pos[:, None]) * t[..., None]  # (L, M, 3)
    lookup = torch.cat([floor, shadow_pt.reshape(-1, 3)])
    radii = geom.radii if geom.radii is not None else torch.zeros(n_m, dtype=torch.float64)
    vis = pass_visibility(venue, lookup, radius=torch.cat([radii, radii.repeat(n_l)]))  # (L, M + L*M)
    out = torch.empty((n_l, n_m, 2), dtype=torch.float32)
    out[:, :, 0] = vis[:, :n_m]
    per_light = vis[:, n_m:].reshape(n_l, n_l, n_m)  # [light j at lookup of light l, mark]
    idx = torch.arange(n_l)
    out[:, :, 1] = torch.where(above, per_light[idx, idx], torch.tensor(float("nan")))
    assumed = []
    for li, light in enumerate(lights):
        for mi, mark in enumerate(geom.names):
            for ri, receiver in enumerate(RECEIVERS):
                if torch.isnan(out[li, mi, ri]):
                    v = (visibility or {}).get(mark, {}).get(light.id)
                    if isinstance(v, dict):
                        v = v.get(receiver)
                    if v is None:
                        assumed.append((mark, light.id, receiver))
                        v = 1.0
                    out[li, mi, ri] = float(v)
    return out, assumed


@dataclass
class LuxTable:
    """Lux at every mark for every frame of a show.

    per_state: (U, M, 2) lux of each distinct fixture state (receivers: horizontal, vertical).
    total: (F, M, 2) per frame, all fixtures.
    assumed: (mark, light, receiver) whose shadowing could not be seen in the passes.
    """

    marks: list[str]
    per_state: np.ndarray
    total: np.ndarray
    assumed: list[tuple[str, str, str]] = field(default_factory=list)

    def contributions(self, states: ShowStates, frame: int) -> np.ndarray:
        """(X, M, 2) lux from each fixture at ``frame``."""
        return self.per_state[states.index[frame]]


def mark_lux(venue: Venue, states: ShowStates, visibility: dict | None = None,
             marks: list[str] | None = None, chunk: int = 4096) -> LuxTable:
    """Lux at the venue's marks (or ``marks``) for every frame of ``states``."""
    geom = mark_geometry(venue, marks)
    shadow, assumed = shadow_factors(venue, geom, visibility)
    n_m = len(geom.names)
    per_state = torch.zeros((len(states.states), n_m, 2), dtype=torch.float32)
    light_row = {l.id: i for i, l in enumerate(venue.spec.lights)}
    sigma_t = states.fog.sigma_t if states.fog is not None else 0.0
    points = geom.points.reshape(-1, 3)
    normals = geom.normals.reshape(-1, 3)
    by_light: dict[int, list[int]] = {}
    for u in range(1, len(states.states)):
        light = states.fixtures[int(states.state_fixture[u])].light
        if light is not None and light in light_row:
            by_light.setdefault(light_row[light], []).append(u)
    dev = torch.device("cpu")
    with torch.inference_mode():
        for li, us in by_light.items():
            light = venue.spec.lights[li]
            for start in range(0, len(us), chunk):
                part = us[start:start + chunk]
                looks = [Look(lights={light.id: states.states[u]}) for u in part]
                slots = light_slots(venue, looks, [li])  # a prism: each facet's beam, summed
                beams, gobo_names = beam_params(venue, looks, slots, dev)
                gobos = venue.gobo_stack(gobo_names, dev) if gobo_names else None
                n = len(part)
                value = sum(illuminance(
                    points, normals, torch.tensor(light.position).expand(n, 3),
                    beams.rgb[:, k] * light.pass_intensity, beams.frame[:, k], beams.half_angle[:, k],
                    beams.cos_half[:, k], beams.tan_half[:, k], beams.inv_soft_width[:, k], beams.gobo[:, k],
                    gobos, sigma_t, shadow[li].reshape(1, -1).expand(n, -1),
                ) for k in range(len(slots)))
                per_state[torch.tensor(part)] = value.reshape(n, n_m, 2)
    table = per_state.numpy()
    total = np.zeros((states.frames, n_m, 2), dtype=np.float32)
    for start in range(0, states.frames, 65536):
        total[start:start + 65536] = table[states.index[start:start + 65536]].sum(axis=1)
    return LuxTable(geom.names, table, total, assumed)
