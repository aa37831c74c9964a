"""Illuminance on the performer at the venue's marks, analytic, for every distinct fixture state.

A mark is a performer: a cylinder of the mark's ``radius`` and face
``height`` standing on its floor point ``P``. Lux is taken at sample points
(:class:`MarkGeometry`): 19 on the floor disc (normal +Z: horizontal
illuminance) and 35 on the half of the cylinder facing the camera, at
torso, leg and face heights (the cylinder's outward normal: vertical
illuminance). Where the camera sees a surface inside the cylinder along a
point's ray (the performer figure of a baked venue), the point moves onto
that surface and takes its normal (the position pass): a top light on head
and shoulders counts as the camera sees it. From a fixture at ``L``
with on-axis intensity ``I`` candela (look intensity x the venue light's
``pass_intensity``, weighted by the Rec.709 luminance of its colour):

    E = I * mask(angle) * gobo(uv) * max(0, n . (L - X) / d) / d^2 * exp(-sigma_t d) * V

(:func:`showrender.kernel.illuminance.illuminance`: the kernel's beam mask
and gobo, so the beam is exactly the rendered one), ``d = |L - X|`` metres,
fog extinction ``sigma_t`` 1/m on the light's path, and the shadow factor
``V`` in [0, 1]:

- **From the light's distance map** (FORMATS.md ``lights[].shadow``) where
  the venue has one: 1 where the point is no farther than the first surface.
- **From the fixture's pass** where the camera sees the point (the floor
  disc: the surface at its pixel within two pixel footprints, or an upward
  surface within the mark's radius and 10 cm; the performer's surface):
  the pass is the radiance of the scene under an isotropic point source of
  ``pass_intensity`` candela. For a diffuse surface, ``pass / (pass_intensity
  cos / d^2)`` is ``albedo / pi`` times the light's visibility; the albedo
  is the same for every light, so ``V_l = ratio_l / max_j ratio_j`` (the
  venue light that sees the point best is taken as unshadowed). Ratios are
  taken per pixel over the 3x3 pixels around the point's pixel and the
  median of the nine is kept (robust to render noise and to a shadow edge
  crossing the block); the normal comes from the position pass.
- **Otherwise** from the venue's visibility data (``visibility`` argument:
  mark -> light -> V), else 1 (unoccluded), and the light is named in
  ``LuxTable.assumed``.

The figure per frame and receiver is the mean over the face points
(vertical) or the disc points (horizontal) (:data:`STATISTIC`), with the
best and worst point: a gobo's dark part or a beam edge crossing the
performer moves it by the share of the performer it darkens, not to zero.
All maths is torch, vectorised over states x marks x points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from showrender.kernel.camera import pixel_footprint, project_points
from showrender.kernel.illuminance import LUMA, distance_map_visibility, illuminance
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
        # (9,) albedo / pi where some light sees the pixel; only lights well above the surface
        # count (at grazing angles the ratio is a small cosine into a noisy normal, or the
        # pass's indirect light over almost nothing, and would darken every other light)
        best = torch.where(cos > 0.25, ratio, torch.zeros_like(ratio)).amax(dim=0)
        # only the pixels of the point's own surface: a 3x3 block across a performer's silhouette
        # holds the floor far behind, whose ratios under this normal mean nothing
        same = (pos - seen[None]).norm(dim=-1) <= max(0.05, 4.0 * footprint)
        usable = hit & same & (best > 0)
        if not bool(usable.any()):
            continue  # no light reaches this pixel: the passes cannot tell shadow from a black surface
        per_pixel = ratio[:, usable] / best[usable]
        out[:, i] = per_pixel.median(dim=1).values.clamp(0.0, 1.0).float()
    return out


def _normal(venue: Venue, r: int, c: int, cam) -> torch.Tensor:
    """Surface normal at pixel (r, c) from the position pass, facing the camera.

    Where a neighbour is missing or on another surface (a silhouette: farther than
    a few pixel footprints), the fallback is +Z for an upward-looking pixel's deck and
    the direction to the camera otherwise."""
    hit = venue.hit
    p = venue.positions[r - 1:r + 2, c - 1:c + 2].double()
    to_cam = torch.tensor(cam.position, dtype=torch.float64) - p[1, 1]
    if bool(hit[r, c - 1] & hit[r, c + 1] & hit[r - 1, c] & hit[r + 1, c]):
        dx, dy = p[1, 2] - p[1, 0], p[0, 1] - p[2, 1]
        reach = 4.0 * float(pixel_footprint(to_cam.norm(), cam.fov_deg, cam.width, cam.height, cam.fov_axis)) + 0.05
        n = torch.linalg.cross(dx, dy)
        if float(n.norm()) > 1e-12 and float(dx.norm()) < reach and float(dy.norm()) < reach:
            n = n / n.norm()
            return n if float(n @ to_cam) >= 0 else -n
    return to_cam / to_cam.norm()


# Sample layout of one mark (the same for every mark, so a table is (U, M, S)).
DISC_RINGS = ((0.0, 1), (0.5, 6), (0.95, 12))  # (fraction of the radius, points): the floor disc
BODY_AZIMUTHS_DEG = (-50.0, -25.0, 0.0, 25.0, 50.0)  # around the direction to the camera: its front
BODY_FRACTIONS = (0.3, 0.45, 0.6, 0.75)  # of the face height: torso and legs
FACE_BELOW_M = (0.15, 0.075, 0.0)  # below the face height: chin to eyes
MIN_PERFORMER_PIXELS = 12  # fewer pixels of a performer's part than this: the passes cannot tell
# The figure over a receiver's points: their mean, the average light on the face (or the
# floor disc). Not one point, nor a low quantile: a breakup or ring gobo leaves half the
# face dark and the face the camera sees is then half as bright, not black; and a bake's
# passes on a figure are spiky (most of a light's energy in a few pixels), so a quantile
# or trimmed mean of the points read from them says "dark" where the render is lit.
STATISTIC = "mean over the points"


@dataclass
class MarkGeometry:
    """The sample points of each mark on the performer.

    points, normals: (M, S, 3) world metres and unit normals; the first
    ``n_disc`` points of a mark lie on its floor disc (normal +Z: horizontal
    illuminance), the others on the camera-facing half of its cylinder
    (``radius``, face ``height``) with the cylinder's outward normal (vertical
    illuminance), or, where the camera sees a surface inside the cylinder along
    the point's ray (the performer), on that surface with its normal: the
    light the camera sees on the performer.
    face: (S,) bool, the vertical points at face height. seen: (M, S) bool,
    a vertical point placed on the performer the camera sees: where its part
    (body, face) shows in enough pixels, each of its points stands for a run
    of them (``pixels``) and the light it receives is read from the passes
    (:func:`measured_geometry`).
    """

    names: list[str]
    points: torch.Tensor
    normals: torch.Tensor
    radii: torch.Tensor
    n_disc: int
    face: torch.Tensor
    seen: torch.Tensor
    # per mark, for body and face: ((K, 2) (row, col) of the performer's pixels, [(point, its run of pixels)])
    pixels: list = field(default_factory=list)

    @property
    def samples(self) -> int:
        return int(self.points.shape[1])


def _body_points(mark, cam_pos: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Floor disc and camera-facing cylinder points of one mark: (points (S, 3), normals (S, 3), face (S,))."""
    f64 = torch.float64
    p = torch.tensor(mark.position, dtype=f64)
    to_cam = cam_pos - p
    to_cam[2] = 0.0
    facing = to_cam / to_cam.norm() if float(to_cam.norm()) > 1e-9 else torch.tensor([0.0, -1.0, 0.0], dtype=f64)
    base = math.atan2(float(facing[1]), float(facing[0]))
    pts, nrm, face = [], [], []
    for frac, count in DISC_RINGS:
        for k in range(count):
            a = 2 * math.pi * k / count
            pts.append(p + torch.tensor([frac * mark.radius * math.cos(a), frac * mark.radius * math.sin(a), 0.0], dtype=f64))
            nrm.append(torch.tensor([0.0, 0.0, 1.0], dtype=f64))
            face.append(False)
    heights = [f * mark.height for f in BODY_FRACTIONS] + [max(0.0, mark.height - b) for b in FACE_BELOW_M]
    for hi, z in enumerate(heights):
        for az in BODY_AZIMUTHS_DEG:
            a = base + math.radians(az)
            radial = torch.tensor([math.cos(a), math.sin(a), 0.0], dtype=f64)
            pts.append(p + mark.radius * radial + torch.tensor([0.0, 0.0, z], dtype=f64))
            nrm.append(radial)
            face.append(hi >= len(BODY_FRACTIONS))
    return torch.stack(pts), torch.stack(nrm), torch.tensor(face)


def mark_geometry(venue: Venue, names: list[str] | None = None) -> MarkGeometry:
    """The sample points of the venue's marks (or ``names``), see :class:`MarkGeometry`."""
    f64 = torch.float64
    marks = [m for m in venue.spec.marks if names is None or m.name in names]
    cam = venue.spec.camera
    cam_pos = torch.tensor(cam.position, dtype=f64)
    n_disc = sum(c for _, c in DISC_RINGS)
    if not marks:
        s = n_disc + len(BODY_AZIMUTHS_DEG) * (len(BODY_FRACTIONS) + len(FACE_BELOW_M))
        empty = torch.zeros((0, s, 3), dtype=f64)
        return MarkGeometry([], empty, empty.clone(), torch.zeros(0, dtype=f64), n_disc,
                            torch.zeros(s, dtype=torch.bool), torch.zeros((0, s), dtype=torch.bool))
    pts, nrm, seen, pixels = [], [], [], []
    face = None
    for m in marks:
        p, n, face = _body_points(m, cam_pos)
        seen_row = torch.zeros(p.shape[0], dtype=torch.bool)
        # the performer as the camera sees it (the figure of a baked venue): the pixels whose
        # surface lies inside the cylinder, body and face apart; their passes give each
        # light's shadowing of that part (shadow_factors)
        groups = []
        for part, (z0, z1) in ((~face, (0.05, m.height - 0.25)), (face, (m.height - 0.25, m.height + 0.15))):
            pix = _performer_pixels(venue, m, z0, z1)
            idx = torch.nonzero(part & (torch.arange(p.shape[0]) >= n_disc)).flatten()
            chunks = []
            if pix.shape[0] >= MIN_PERFORMER_PIXELS:
                # each point stands for one run of the part's pixels (row-major: a band across
                # the figure), placed at its middle pixel on the performer's surface
                for k, chunk in zip(idx.tolist(), torch.tensor_split(pix, idx.numel())):
                    mid = chunk[chunk.shape[0] // 2]
                    p[k] = venue.positions[int(mid[0]), int(mid[1])].double()
                    n[k] = _pixel_normals(venue, mid[None])[0]
                    seen_row[k] = True
                    chunks.append((k, chunk))
            groups.append((pix, chunks))
        pixels.append(groups)
        pts.append(p)
        nrm.append(n)
        seen.append(seen_row)
    return MarkGeometry([m.name for m in marks], torch.stack(pts), torch.stack(nrm),
                        torch.tensor([m.radius for m in marks], dtype=f64), n_disc, face, torch.stack(seen), pixels)


def _pixel_normals(venue: Venue, pix: torch.Tensor) -> torch.Tensor:
    """(K, 3) unit normals at pixels (K, 2) (row, col) from the position pass, facing the camera;
    the direction to the camera where a neighbour is missing or on another surface."""
    cam = venue.spec.camera
    r, c = pix[:, 0], pix[:, 1]
    P = venue.positions
    centre = P[r, c].double()
    to_cam = torch.tensor(cam.position, dtype=torch.float64) - centre
    dist = to_cam.norm(dim=-1, keepdim=True)
    reach = 4.0 * pixel_footprint(dist[:, 0], cam.fov_deg, cam.width, cam.height, cam.fov_axis) + 0.05
    dx = P[r, c + 1].double() - P[r, c - 1].double()
    dy = P[r - 1, c].double() - P[r + 1, c].double()
    n = torch.linalg.cross(dx, dy)
    ok = venue.hit[r, c - 1] & venue.hit[r, c + 1] & venue.hit[r - 1, c] & venue.hit[r + 1, c] & \
        (dx.norm(dim=-1) < reach) & (dy.norm(dim=-1) < reach) & (n.norm(dim=-1) > 1e-12)
    n = n / n.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    n = torch.where((n * to_cam).sum(-1, keepdim=True) < 0, -n, n)
    return torch.where(ok[:, None], n, to_cam / dist)


def performer_runs(geom: MarkGeometry) -> tuple[torch.Tensor, torch.Tensor]:
    """The pixels the seen points stand for: (Q, 2) long (row, col) and (Q,) long, the flat
    sample index (mark * S + point) each belongs to."""
    pix, owner = [], []
    for mi, groups in enumerate(geom.pixels):
        for _, chunks in groups:
            for k, chunk in chunks:
                pix.append(chunk)
                owner.append(torch.full((chunk.shape[0],), mi * geom.samples + k, dtype=torch.long))
    if not pix:
        return torch.zeros((0, 2), dtype=torch.long), torch.zeros(0, dtype=torch.long)
    return torch.cat(pix), torch.cat(owner)


def measured_geometry(venue: Venue, geom: MarkGeometry) -> torch.Tensor:
    """(L, Q) received fraction ``cos V / d^2`` (1/m^2) of each light at each pixel of
    :func:`performer_runs`, from the passes (NaN where the passes cannot tell).

    Over a part of the performer (body, face), ``sum pass / sum (pass_intensity cos / d^2)``
    is ``albedo / pi`` times the light's visibility of the part; the largest such ratio among
    the lights well above the surface is taken as the unshadowed one (the albedo). A pixel
    then receives ``pass / (albedo / pi) / pass_intensity`` of each light: the light the
    baked figure really gets, with its true surface (a top light on hair and shoulders, the
    nose's shadow) where the position pass's normals are too coarse to say. A point's lux
    is the mean over its run of pixels (with the beam and gobo at each): a bake's passes are
    noisy on a figure a few pixels wide, and a gobo varies across it.
    """
    lights = venue.spec.lights
    light_pos = torch.tensor([l.position for l in lights], dtype=torch.float64)
    pass_cd = torch.tensor([l.pass_intensity for l in lights], dtype=torch.float64)
    luma = torch.tensor(LUMA, dtype=torch.float64)
    out = []
    for groups in geom.pixels:
        for pix, chunks in groups:
            if not chunks:
                continue
            r, c = pix[:, 0], pix[:, 1]
            rel = light_pos[:, None, :] - venue.positions[r, c].double()[None]  # (L, K, 3)
            d2 = (rel * rel).sum(-1).clamp_min(1e-12)
            cos = ((rel * _pixel_normals(venue, pix)[None]).sum(-1) / d2.sqrt()).clamp_min(0.0)
            analytic = (pass_cd[:, None] * cos / d2).sum(-1)  # (L,)
            measured = venue.passes[:, r, c].double() @ luma  # (L, K)
            ratio = torch.where(analytic > 1e-9, measured.sum(-1) / analytic.clamp_min(1e-9), torch.zeros_like(analytic))
            facing = cos.mean(-1) > 0.15
            albedo = float(torch.where(facing, ratio, torch.zeros_like(ratio)).max()) if bool(facing.any()) else 0.0
            n_pix = sum(ch.shape[0] for _, ch in chunks)
            if albedo <= 0:  # no light reaches the figure in its passes: cannot tell
                out.append(torch.full((len(lights), n_pix), float("nan")))
                continue
            ordered = torch.cat([ch for _, ch in chunks])  # the runs cover pix in order
            m = venue.passes[:, ordered[:, 0], ordered[:, 1]].double() @ luma
            out.append((m / albedo / pass_cd[:, None]).float())
    return torch.cat(out, dim=1) if out else torch.zeros((len(lights), 0))


def _performer_pixels(venue: Venue, mark, z0: float, z1: float) -> torch.Tensor:
    """(K, 2) long (row, col) of the pixels whose surface lies inside the mark's cylinder between
    ``z0`` and ``z1`` metres above it, away from the image border, in row-major order."""
    cam = venue.spec.camera
    f64 = torch.float64
    base = torch.tensor(mark.position, dtype=f64)
    ring = torch.tensor([[math.cos(a), math.sin(a), 0.0] for a in torch.linspace(0, 2 * math.pi, 13).tolist()], dtype=f64)
    corners = torch.cat([base + mark.radius * ring + torch.tensor([0.0, 0.0, z], dtype=f64) for z in (z0, z1)])
    col, row, depth = project(corners, cam)
    if not bool((depth > 0).all()):
        return torch.zeros((0, 2), dtype=torch.long)
    c0, c1 = max(1, int(col.min().floor())), min(cam.width - 2, int(col.max().ceil()))
    r0, r1 = max(1, int(row.min().floor())), min(cam.height - 2, int(row.max().ceil()))
    if c1 < c0 or r1 < r0:
        return torch.zeros((0, 2), dtype=torch.long)
    off = venue.positions[r0:r1 + 1, c0:c1 + 1].double() - base
    inside = venue.hit[r0:r1 + 1, c0:c1 + 1] & (off[..., :2].norm(dim=-1) <= mark.radius) & \
        (off[..., 2] >= z0) & (off[..., 2] <= z1)
    return torch.nonzero(inside) + torch.tensor([r0, c0])


def _distance_map(venue: Venue, light) -> torch.Tensor | None:
    """The light's lat-long distance map (FORMATS.md ``lights[].shadow``), or None."""
    path = getattr(light, "shadow_path", None)
    if path is None:
        return None
    cache = venue._device_cache
    key = ("shadow", light.id)
    if key not in cache:
        from showrender.formats.exr import read_exr

        pixels, names = read_exr(path)
        channel = names.index("Z") if "Z" in names else 0
        cache[key] = torch.from_numpy(np.ascontiguousarray(pixels[..., channel], dtype=np.float32))
    return cache[key]


def shadow_factors(venue: Venue, geom: MarkGeometry, visibility: dict | None = None
                   ) -> tuple[torch.Tensor, dict[str, list[str]], list[str]]:
    """(L, M, S) shadow factor per venue light, mark and sample point.

    From the light's distance map where the venue has one; else from the passes
    where the camera sees the point (the floor disc, the performer's surface);
    else the venue's visibility data (mark -> light -> V or {receiver: V}), else 1.

    Returns:
        the factors; light id -> the "mark/receiver" pairs (most of whose points)
        fell back to venue data or to 1; the light ids with a distance map.
    """
    lights = venue.spec.lights
    n_l, n_m, n_s = len(lights), len(geom.names), geom.samples
    out = torch.full((n_l, n_m, n_s), float("nan"), dtype=torch.float32)
    flat = geom.points.reshape(-1, 3)
    mapped = []
    for li, light in enumerate(lights):
        dist = _distance_map(venue, light)
        if dist is not None:
            out[li] = distance_map_visibility(dist, torch.tensor(light.position), flat).reshape(n_m, n_s)
            mapped.append(light.id)
    if len(mapped) < n_l and n_m:
        seen = torch.zeros((n_m, n_s), dtype=torch.bool)
        seen[:, :geom.n_disc] = True
        which = torch.nonzero(seen.reshape(-1)).flatten()
        radius = geom.radii[:, None].expand(n_m, n_s).reshape(-1)[which]
        vis = pass_visibility(venue, flat[which], radius=radius)  # (L, K): the floor disc, point by point
        passes = torch.full((n_l, n_m, n_s), float("nan"), dtype=torch.float32)
        passes.reshape(n_l, -1)[:, which] = vis
        _, owner = performer_runs(geom)
        known = ~torch.isnan(measured_geometry(venue, geom))  # (L, Q)
        for li in range(n_l):
            flat_li = passes[li].reshape(-1)
            flat_li[owner[known[li]]] = 1.0  # the light read from the passes carries the shadowing
        for li, light in enumerate(lights):
            if light.id not in mapped:
                out[li] = passes[li]
    assumed: dict[str, list[str]] = {}
    for li, light in enumerate(lights):
        for mi, mark in enumerate(geom.names):
            for ri, receiver in enumerate(RECEIVERS):
                part = slice(0, geom.n_disc) if ri == 0 else slice(geom.n_disc, n_s)
                block = out[li, mi, part]
                missing = torch.isnan(block)
                if not bool(missing.any()):
                    continue
                v = (visibility or {}).get(mark, {}).get(light.id)
                if isinstance(v, dict):
                    v = v.get(receiver)
                if v is None:
                    if float(missing.float().mean()) > 0.5:
                        assumed.setdefault(light.id, []).append(f"{mark}/{receiver}")
                    v = 1.0
                block[missing] = float(v)
    return out, assumed, mapped


@dataclass
class LuxTable:
    """Lux on the performer at every mark for every frame of a show.

    per_state: (U, M, S) lux at each sample point (:class:`MarkGeometry`) of each distinct
        fixture state.
    total: (F, M, 2) the robust figure per frame, all fixtures (receivers: horizontal over
        the floor disc, vertical over the face points): :data:`STATISTIC`.
    best, worst: (F, M, 2) the brightest and darkest point of the same points.
    mean: (F, M, 2) the mean over the same points (what :meth:`contributions` splits).
    assumed: light id -> "mark/receiver" pairs whose shadowing is not known (taken as 1).
    """

    marks: list[str]
    per_state: np.ndarray
    total: np.ndarray
    best: np.ndarray
    worst: np.ndarray
    geometry: MarkGeometry
    assumed: dict[str, list[str]] = field(default_factory=dict)
    mapped: list[str] = field(default_factory=list)
    statistic: str = STATISTIC

    def receiver_points(self, receiver: int) -> np.ndarray:
        """Sample indices of receiver 0 (the floor disc) or 1 (the face)."""
        g = self.geometry
        if receiver == 0:
            return np.arange(g.n_disc)
        return np.flatnonzero(g.face.numpy()) if g.face.numel() else np.zeros(0, dtype=int)

    def contributions(self, states: ShowStates, frame: int) -> np.ndarray:
        """(X, M, 2) each fixture's share at ``frame``: its mean lux over each receiver's points."""
        per = self.per_state[states.index[frame]]  # (X, M, S)
        return np.stack([per[..., self.receiver_points(r)].mean(axis=-1) for r in range(2)], axis=-1)


def _figures(samples: np.ndarray, disc: np.ndarray, face: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, M, S) lux at the points -> robust figure, best, worst: (R, M, 2) each."""
    out = []
    for fn in (lambda a: a.mean(axis=-1), lambda a: a.max(axis=-1), lambda a: a.min(axis=-1)):
        out.append(np.stack([fn(samples[..., disc]), fn(samples[..., face])], axis=-1).astype(np.float32))
    return out[0], out[1], out[2]


def mark_lux(venue: Venue, states: ShowStates, visibility: dict | None = None,
             marks: list[str] | None = None, chunk: int = 4096) -> LuxTable:
    """Lux on the performer at the venue's marks (or ``marks``) for every frame of ``states``."""
    geom = mark_geometry(venue, marks)
    shadow, assumed, mapped = shadow_factors(venue, geom, visibility)
    n_m, n_s = len(geom.names), geom.samples
    # the points, then the performer's pixels the seen points stand for (their lux is
    # the mean over them: `spread` maps the extended set back to the points)
    run_pix, owner = performer_runs(geom)
    n_p, n_q = n_m * n_s, run_pix.shape[0]
    points = torch.cat([geom.points.reshape(-1, 3), venue.positions[run_pix[:, 0], run_pix[:, 1]].double()])
    normals = torch.cat([geom.normals.reshape(-1, 3), _pixel_normals(venue, run_pix) if n_q else
                         torch.zeros((0, 3), dtype=torch.float64)])
    received = torch.cat([torch.full((len(venue.spec.lights), n_p), float("nan")), measured_geometry(venue, geom)], 1)
    shadow = torch.cat([shadow.reshape(len(venue.spec.lights), -1), torch.ones((len(venue.spec.lights), n_q))], 1)
    for li, light in enumerate(venue.spec.lights):
        if light.id in mapped:
            # Where the passes show what the baked figure receives, they carry its shadowing and
            # its true surface; the map shadows the figure's pixels they cannot tell (as the
            # analytic points in shadow_factors), with the analytic geometry there.
            unknown = torch.isnan(received[li, n_p:])
            vis = distance_map_visibility(_distance_map(venue, light), torch.tensor(light.position), points[n_p:])
            shadow[li, n_p:] = torch.where(unknown, vis, torch.ones_like(vis))
    spread = torch.eye(n_p, n_p + n_q)
    if n_q:
        spread[owner] = 0.0
        counts = torch.bincount(owner, minlength=n_p).float()
        spread[owner, n_p + torch.arange(n_q)] = 1.0 / counts[owner]
    per_state = torch.zeros((len(states.states), n_m, n_s), dtype=torch.float32)
    light_row = {l.id: i for i, l in enumerate(venue.spec.lights)}
    sigma_t = states.fog.sigma_t if states.fog is not None else 0.0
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
                    received[li].reshape(1, -1).expand(n, -1),
                ) for k in range(len(slots)))
                per_state[torch.tensor(part)] = (value @ spread.T).reshape(n, n_m, n_s)
    table = per_state.numpy()
    disc = np.arange(geom.n_disc)
    face = np.flatnonzero(geom.face.numpy()) if n_m else np.zeros(0, dtype=int)
    shape = (states.frames, n_m, 2)
    total, best, worst = (np.zeros(shape, dtype=np.float32) for _ in range(3))
    if n_m and states.frames:
        # a frame's figure depends only on its row of states: holds repeat one row
        rows, inverse = np.unique(states.index, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        fig = [np.zeros((rows.shape[0], n_m, 2), dtype=np.float32) for _ in range(3)]
        step = max(1, 2_000_000 // max(1, rows.shape[1] * n_m * n_s))
        for a in range(0, rows.shape[0], step):
            summed = table[rows[a:a + step]].sum(axis=1)  # (R, M, S)
            for dst, src in zip(fig, _figures(summed, disc, face)):
                dst[a:a + step] = src
        total, best, worst = (f[inverse] for f in fig)
    return LuxTable(geom.names, table, total, best, worst, geom, assumed, mapped)
