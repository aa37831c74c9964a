"""Screen-space relighting: mask each fixture's pass by its beam and add fog.

For look n and light l, at a pixel whose surface is at P:

    surface = pass_l(P) * rgb_nl * mask(angle) * gobo(P) * exp(-sigma_t (d_light + d_camera))
    fog     = sigma_s * I_l * rgb_nl * integral over the camera ray (see fog.py)

summed over the lights, for all N looks in one call.

Work is organised in square tiles of pixels. A beam lights only part of
the frame, so each (look, light, tile) is first tested conservatively
against the beam cone (the tile's surface points inside a bounding sphere;
its camera rays inside a chain of spheres), and only the items that pass
are shaded, in chunks, gathered and scattered with index operations. The
chunks keep temporaries near the cache; the CPU is memory bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import torch

from showrender.kernel.beam import beam_mask, gobo_uv, sample_gobo
from showrender.kernel.fog import cone_interval, march_fog
from showrender.kernel.fused_fog import fused_fog_add, fused_fog_problem
from showrender.kernel.fused_surface import fused_surface, fused_surface_problem
from showrender.kernel.fused_upsample import fused_upsample_problem, upsample_add, upsample_add_tiles
from showrender.kernel.upsample import UpsampleGuide, bilateral_guide, subsample, upsample

TILE = 16  # pixels along a tile's edge
_FOG_SPHERES = 16  # spheres covering one tile's camera rays, for culling
_SURFACE_CHUNK = 1 << 17  # pixel evaluations per chunk
_FOG_CHUNK = 1 << 18  # pixel x step evaluations per chunk
_ANGLE_SLACK = 1e-4  # radians added to culling tests so float error never drops a lit tile


@dataclass
class SceneTensors:
    """Everything fixed about a venue, in tile order: Nt tiles of S = TILE^2 pixels.

    positions: (Nt, S, 3) world XYZ of the surface seen, metres (0 if none).
    hit: (Nt, S) 1 where a surface was hit, 0 where the ray escaped or padding.
    passes: (L_all, Nt, S, 3) linear radiance under each venue light's point
        source (float16 storage is fine; maths is float32).
    light_index: (L,) long, which of the venue lights the L axis of the
        beams refers to.
    light_pos: (L, 3) their positions; pass_intensity: (L,) candela.
    camera_pos: (3,); view_dirs: (Nt, S, 3) unit camera ray per pixel.
    t_max: (Nt, S) camera distance to the surface, or the fog far limit.
    gobos: (G, Sg, Sg, C) gobo images; index 0 is open white.
    jitter: (Nt, S, K_max) fog stratum offsets in [0, 1), fixed by a seed.
    tile_center, tile_radius: (Nt, 3), (Nt,) bounding sphere of the tile's
        hit surface points (radius < 0 where the tile hits nothing).
    tile_axis, tile_spread: (Nt, 3), (Nt,) mean camera ray of the tile and
        the tangent of the largest angle of any of its rays to it.
    height, width: the image size.
    shadow_texels: (T,) the distance maps of the lights that have one
        (FORMATS.md ``lights[].shadow``), each flattened row-major, one after
        the other, metres (float16 storage is fine: +inf is "nothing hit");
        None when no light has one.
    shadow_offset, shadow_rows: (L,) long, where light l's map starts in
        ``shadow_texels`` and its height H (width 2 H); rows 0 = no map, the
        fog of that light is unshadowed and fetches nothing.
    coarse: None, or the fog's samples (``kernel/upsample.py``): a scene of
        every ``guide.step``-th pixel whose per-pixel fields (``PIXEL_FIELDS``)
        the fog is marched on; its per-light fields are unused (this scene's
        are). guide: how the samples' fog is upsampled back.
    view_planes: (5, 4) the view's frustum for ``beams_in_view`` (None: untested).
    """

    positions: torch.Tensor
    hit: torch.Tensor
    passes: torch.Tensor
    light_index: torch.Tensor
    light_pos: torch.Tensor
    pass_intensity: torch.Tensor
    camera_pos: torch.Tensor
    view_dirs: torch.Tensor
    t_max: torch.Tensor
    gobos: torch.Tensor
    jitter: torch.Tensor
    tile_center: torch.Tensor
    tile_radius: torch.Tensor
    tile_axis: torch.Tensor
    tile_spread: torch.Tensor
    height: int
    width: int
    shadow_texels: torch.Tensor | None = None
    shadow_offset: torch.Tensor | None = field(default=None)
    shadow_rows: torch.Tensor | None = field(default=None)
    coarse: SceneTensors | None = None
    guide: UpsampleGuide | None = None
    view_planes: torch.Tensor | None = None


# What a scene of the fog's samples replaces: everything per pixel or per tile.
PIXEL_FIELDS = ("positions", "hit", "view_dirs", "t_max", "jitter", "tile_center", "tile_radius",
                "tile_axis", "tile_spread", "height", "width", "view_planes")


@dataclass
class BeamParams:
    """Per look and light (N, L) beam parameters, world frame.

    rgb: (N, L, 3) intensity times colour (multiplier of the pass); 0 = off.
    frame: (N, L, 3, 3) rows right, up, forward of the gobo frame
        (gobo rotation already folded in).
    half_angle: (N, L) radians; cos_half, tan_half the same angle's cosine
        and tangent (tan is clamped for cones of 180 degrees and more).
    inv_soft_width: (N, L) 1 / (softness * half_angle), 0 for a hard edge.
    gobo: (N, L) long index into SceneTensors.gobos (0 = open).
    """

    rgb: torch.Tensor
    frame: torch.Tensor
    half_angle: torch.Tensor
    cos_half: torch.Tensor
    tan_half: torch.Tensor
    inv_soft_width: torch.Tensor
    gobo: torch.Tensor


@dataclass
class FogParams:
    """Per look (N,) homogeneous fog: sigma_t, sigma_s in 1/m, HG anisotropy g."""

    sigma_t: torch.Tensor
    sigma_s: torch.Tensor
    anisotropy: torch.Tensor


def to_tiles(image: torch.Tensor, height: int, width: int, fill: float = 0.0) -> torch.Tensor:
    """(..., H, W, C) image order to (..., Nt, TILE^2, C) tile order, padded with ``fill``."""
    lead, channels = image.shape[:-3], image.shape[-1]
    ty, tx = -(-height // TILE), -(-width // TILE)
    pad = image.new_full((*lead, ty * TILE, tx * TILE, channels), fill)
    pad[..., :height, :width, :] = image
    pad = pad.reshape(*lead, ty, TILE, tx, TILE, channels).movedim(-3, -4)
    return pad.reshape(*lead, ty * tx, TILE * TILE, channels)


def from_tiles(tiles: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """(..., Nt, TILE^2, C) tile order back to (..., H, W, C)."""
    lead, channels = tiles.shape[:-3], tiles.shape[-1]
    ty, tx = -(-height // TILE), -(-width // TILE)
    img = tiles.reshape(*lead, ty, tx, TILE, TILE, channels).movedim(-3, -4)
    return img.reshape(*lead, ty * TILE, tx * TILE, channels)[..., :height, :width, :]


def make_scene(
    positions: torch.Tensor,
    hit: torch.Tensor,
    passes: torch.Tensor,
    light_pos: torch.Tensor,
    pass_intensity: torch.Tensor,
    camera_pos: torch.Tensor,
    view_dirs: torch.Tensor,
    t_max: torch.Tensor,
    gobos: torch.Tensor | None = None,
    jitter: torch.Tensor | None = None,
    shadow_maps: list[torch.Tensor | None] | None = None,
) -> SceneTensors:
    """Build the tiled scene from image-order tensors.

    Args:
        positions: (H, W, 3); hit: (H, W) bool or 0/1; passes: (L, H, W, 3);
        light_pos: (L, 3); pass_intensity: (L,); camera_pos: (3,);
        view_dirs: (H, W, 3) unit; t_max: (H, W); gobos: (G, Sg, Sg, C) or
        None for open only; jitter: (H, W, K) or None.
        shadow_maps: per light, its (Hs, 2 Hs) lat-long distance map in
            metres (kept in its dtype) or None, or None for no maps at all.
    """
    height, width = hit.shape
    device = positions.device
    hit_t = to_tiles(hit.float()[..., None], height, width)[..., 0]
    pos_t = to_tiles(positions.float(), height, width)
    view_t = to_tiles(view_dirs.float(), height, width, fill=0.0)
    tmax_t = to_tiles(t_max.float()[..., None], height, width)[..., 0]
    if jitter is None:
        jitter = torch.zeros((height, width, 0), device=device)
    lit = hit_t > 0
    big = torch.tensor(float("inf"), device=device)
    lo = torch.where(lit[..., None], pos_t, big).amin(dim=1)
    hi = torch.where(lit[..., None], pos_t, -big).amax(dim=1)
    any_hit = lit.any(dim=1)
    center = torch.where(any_hit[:, None], 0.5 * (lo + hi), torch.zeros_like(lo))
    radius = torch.where(lit, (pos_t - center[:, None]).norm(dim=-1), torch.zeros_like(tmax_t)).amax(dim=1)
    radius = torch.where(any_hit, radius * 1.0001 + 1e-6, torch.full_like(radius, -1.0))
    real = view_t.norm(dim=-1) > 0.5  # padding pixels have no ray
    axis = (view_t * real[..., None]).sum(dim=1)
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    cos_spread = torch.where(real, (view_t * axis[:, None]).sum(-1), torch.ones_like(tmax_t)).amin(dim=1)
    cos_spread = cos_spread.clamp(1e-6, 1.0)
    spread = (1.0 - cos_spread * cos_spread).clamp_min(0).sqrt() / cos_spread
    texels, offset, rows = _flat_shadow_maps(shadow_maps, light_pos.shape[0], device)
    return SceneTensors(
        positions=pos_t, hit=hit_t, passes=to_tiles(passes, height, width),
        light_index=torch.arange(passes.shape[0], device=device),
        light_pos=light_pos.float(), pass_intensity=pass_intensity.float(), camera_pos=camera_pos.float(),
        view_dirs=view_t, t_max=tmax_t,
        gobos=gobos if gobos is not None else torch.ones((1, 1, 1, 1), device=device),
        jitter=to_tiles(jitter.float(), height, width),
        tile_center=center, tile_radius=radius, tile_axis=axis, tile_spread=spread,
        height=height, width=width, view_planes=view_planes(view_dirs.float(), t_max.float()),
        shadow_texels=texels, shadow_offset=offset, shadow_rows=rows,
    )


def _flat_shadow_maps(maps, lights, device):
    """One flat texel buffer for all maps (they may differ in size), with each light's offset and height."""
    offset = torch.zeros(lights, dtype=torch.long, device=device)
    rows = torch.zeros(lights, dtype=torch.long, device=device)
    if maps is None or all(m is None for m in maps):
        return None, offset, rows
    if len(maps) != lights:
        raise ValueError(f"{len(maps)} shadow maps for {lights} lights")
    parts, start = [], 0
    for l, m in enumerate(maps):
        if m is None:
            continue
        if m.ndim != 2 or m.shape[1] != 2 * m.shape[0]:
            raise ValueError(f"shadow map {l} has shape {tuple(m.shape)}, expected (H, 2H)")
        offset[l], rows[l] = start, m.shape[0]
        parts.append(m.reshape(-1))
        start += m.numel()
    return torch.cat(parts).to(device), offset, rows


def with_fog_samples(scene: SceneTensors, step: int) -> SceneTensors:
    """``scene`` with the fog marched on every ``step``-th pixel and upsampled (1: every pixel).

    The samples are real pixels of ``scene`` (their rays, lengths and
    jitter), so the fog at a sample is exactly the full-resolution fog there.
    """
    if step <= 1:
        return replace(scene, coarse=None, guide=None)
    height, width = scene.height, scene.width

    def image(tiles):  # (Nt, S) or (Nt, S, C) tile order to the (h, w, C) samples
        flat = tiles if tiles.ndim == 3 else tiles[..., None]
        return subsample(from_tiles(flat, height, width), step)

    view, jitter = image(scene.view_dirs), image(scene.jitter)
    coarse = make_scene(
        image(scene.positions), image(scene.hit)[..., 0],
        scene.passes.new_zeros((0, *view.shape)), scene.light_pos, scene.pass_intensity,
        scene.camera_pos, view, image(scene.t_max)[..., 0], None, jitter,
    )
    guide = bilateral_guide(from_tiles(scene.t_max[..., None], height, width)[..., 0], step)
    return replace(scene, coarse=coarse, guide=guide)


def _fog_scene(scene: SceneTensors) -> SceneTensors:
    """The scene the fog is marched on: ``scene`` itself, or its samples with its lights."""
    if scene.coarse is None:
        return scene
    return replace(scene, coarse=None, guide=None, **{f: getattr(scene.coarse, f) for f in PIXEL_FIELDS})


def _cone_hits_spheres(apex, axis, half, center, radius):
    """Whether spheres touch the beam cones; broadcasting over any leading axes.

    The sphere at distance d subtends an angle asin(r / d) about its centre's
    direction; it meets the cone when that direction is within h of the axis
    plus that angle (exact for an infinite cone of any angle).
    """
    v = center - apex
    d = v.norm(dim=-1)
    cos_a = (v * axis).sum(-1) / d.clamp_min(1e-12)
    alpha = torch.acos(cos_a.clamp(-1.0, 1.0))
    beta = torch.asin((radius / d.clamp_min(1e-12)).clamp(0.0, 1.0))
    return (radius >= 0) & ((d <= radius) | (alpha - beta <= half + _ANGLE_SLACK))


def surface_items(scene: SceneTensors, beams: BeamParams) -> torch.Tensor:
    """(A, 3) long (look, light, tile) whose tile may be lit by the beam."""
    on = beams.rgb.amax(dim=-1) > 0  # (N, L)
    apex = scene.light_pos[None, :, None, :]  # (1, L, 1, 3)
    axis = beams.frame[:, :, 2, None, :]  # (N, L, 1, 3)
    hits = _cone_hits_spheres(apex, axis, beams.half_angle[..., None], scene.tile_center, scene.tile_radius)
    return (hits & on[..., None]).nonzero()


def _ray_spheres(origin, axis, spread, length):
    """Spheres covering the ray segments from ``origin`` within the cone of tangent
    ``spread`` about ``axis``, up to ``length``: centres (..., M, 3) and radii (..., M)."""
    step = length / _FOG_SPHERES
    s = (torch.arange(_FOG_SPHERES, device=length.device) + 0.5) * step[..., None]  # (..., M)
    centers = origin + s[..., None] * axis[..., None, :]
    radii = ((0.5 * step[..., None]) ** 2 + ((s + 0.5 * step[..., None]) * spread[..., None]) ** 2).sqrt()
    return centers, radii * 1.0001 + 1e-6


def view_planes(view_dirs: torch.Tensor, t_max: torch.Tensor) -> torch.Tensor:
    """(5, 4) the camera's view as half-spaces through the camera: outward unit normal n
    and margin m, so that every point x on a camera ray has ``n . (x - camera) <= m``.

    The four sides pass through the rays of the image's corner pixels (exact for
    a pinhole: a row's or column's rays lie in one plane), the fifth is the
    plane behind the camera; m is the largest overhang of any ray (0 for a
    pinhole, some millimetres where a position pass's rays wander).

    Args:
        view_dirs: (H, W, 3) unit rays, image order; t_max: (H, W) their lengths.
    """
    tl, tr, bl, br = view_dirs[0, 0], view_dirs[0, -1], view_dirs[-1, 0], view_dirs[-1, -1]
    forward = view_dirs.reshape(-1, 3).sum(0)
    forward = forward / forward.norm().clamp_min(1e-12)
    normals = []
    for a, b in ((tl, tr), (br, bl), (bl, tl), (tr, br)):
        n = torch.linalg.cross(a.double(), b.double()).float()
        n = n / n.norm().clamp_min(1e-12)
        normals.append(torch.where((n @ forward) > 0, -n, n))  # outward: away from the view's middle
    normals.append(-forward)
    normals = torch.stack(normals)  # (5, 3)
    reach = ((view_dirs.reshape(-1, 3) @ normals.T) * t_max.reshape(-1, 1)).amax(0).clamp_min(0.0)
    return torch.cat([normals, reach[:, None] * 1.001 + 1e-6], dim=1)


def beams_in_view(scene: SceneTensors, beams: BeamParams) -> torch.Tensor:
    """(N, L) bool: False where the beam's cone lies wholly outside one of the view's
    half-spaces (``scene.view_planes``), so it crosses no camera ray.

    A cone with apex p, axis a and half-angle h lies outside the half-space
    ``n . (x - camera) > m`` when its apex does and every direction in it
    points outward: the least ``n . d`` over the cone is
    ``cos(angle(a, n) + h)``. Five tests per beam, before any per-tile test.
    """
    if scene.view_planes is None:
        return torch.ones(beams.half_angle.shape, dtype=torch.bool, device=beams.half_angle.device)
    normal, margin = scene.view_planes[:, :3], scene.view_planes[:, 3]
    apex_out = ((scene.light_pos - scene.camera_pos) @ normal.T) > margin  # (L, 5)
    angle = torch.acos((beams.frame[:, :, 2] @ normal.T).clamp(-1.0, 1.0))  # (N, L, 5)
    least = torch.cos((angle + beams.half_angle[..., None] + _ANGLE_SLACK).clamp_max(torch.pi))
    return ~((least >= 0) & apex_out[None]).any(dim=-1)


def fog_items(scene: SceneTensors, beams: BeamParams) -> torch.Tensor:
    """(A, 3) long (look, light, tile) whose camera rays may cross the beam.

    A tile's ray segments lie inside the cone from the camera about the
    tile's mean ray with the tile's spread, up to the longest ray; that cone
    is covered by a chain of spheres, each tested against the beam. Beams
    outside the whole view (``beams_in_view``) skip the per-tile tests.
    """
    wanted = (beams.rgb.amax(dim=-1) > 0) & beams_in_view(scene, beams)  # (N, L)
    lights = wanted.any(dim=0).nonzero()[:, 0]  # the lights some look needs tested
    if lights.numel() == 0:
        return wanted.new_zeros((0, 3), dtype=torch.long)
    centers, radii = _ray_spheres(scene.camera_pos, scene.tile_axis, scene.tile_spread,
                                  scene.t_max.amax(dim=1))  # (Nt, M, 3), (Nt, M)
    # Distances and angles from each light are shared by all its looks: apex per light.
    apex = scene.light_pos[lights][None, :, None, None, :]  # (1, L', 1, 1, 3)
    axis = beams.frame[:, lights, 2, None, None, :]  # (N, L', 1, 1, 3)
    half = beams.half_angle[:, lights, None, None]
    hits = _cone_hits_spheres(apex, axis, half, centers, radii).any(dim=-1)  # (N, L', Nt)
    look, light, tile = (hits & wanted[:, lights, None]).nonzero().unbind(1)
    return torch.stack([look, lights[light], tile], dim=1)


def relight(
    scene: SceneTensors,
    beams: BeamParams,
    fog: FogParams | None = None,
    steps: int = 8,
    compiled: bool = False,
) -> torch.Tensor:
    """Relight the scene for N looks at once.

    Args:
        scene: the venue's tiled tensors.
        beams: (N, L) beam parameters, L matching ``scene.light_index``.
        fog: per-look fog or None; a look with sigma_t 0 has none.
        steps: ray-march steps per pixel and light inside the beam.
        compiled: march the fog through a compiled path: on a CPU the fused
            C++ kernel (``kernel/fused_fog.py``; built once per machine, a minute
            or more) where it builds, else (and on a GPU) ``march_fog`` through
            torch.compile (the first call in a process compiles, some seconds).
            The surface term is shaded by its fused C++ kernel on any CPU where
            it builds (``fused_surface_available``), compiled or not.

    Returns:
        (N, H, W, 3) linear radiance, float32.
    """
    n, lights = beams.rgb.shape[:2]
    tiles, size = scene.hit.shape
    marching = fog is not None and steps > 0 and bool((fog.sigma_s > 0).any())
    if marching and scene.jitter.shape[-1] < steps:
        raise ValueError(f"scene jitter has {scene.jitter.shape[-1]} steps, {steps} asked for")
    flat = _flat_beams(beams)
    sigma_t = fog.sigma_t if fog is not None else None
    # Fog marched on samples and added back by the fused upsample: the surface goes straight into
    # the image, and the upsample reads the fog in its tile order (no reordering copy of either).
    upsampled = marching and scene.coarse is not None and fused_upsample_available(scene.positions.device)
    if fused_surface_available(scene.positions.device):
        # One fused pass per (look, tile) in C++ (kernel/fused_surface.py), written straight
        # into the image when there is no fog to add to the tiles.
        out = fused_surface(scene, flat, surface_items(scene, beams), n, lights, sigma_t,
                            image_order=not marching or upsampled)
        if not marching:
            return out
        if upsampled:
            fog_scene = _fog_scene(scene)
            fog_out = torch.zeros((n * fog_scene.hit.shape[0], size, 3), dtype=torch.float32, device=out.device)
            _add_fog(fog_scene, beams, flat, fog, steps, compiled, fog_out)
            return upsample_add_tiles(out, fog_out, scene.guide)  # only tiles some fog reached
    else:
        out = torch.zeros((n * tiles, size, 3), dtype=torch.float32, device=scene.positions.device)
        for items in _by_gobo(surface_items(scene, beams), beams):
            chunk = max(1, _SURFACE_CHUNK // size)
            for start in range(0, items.shape[0], chunk):
                look, light, tile = items[start : start + chunk].unbind(1)
                value = _shade_surface(scene, flat, look, light, tile, lights, sigma_t)
                out.index_add_(0, look * tiles + tile, value)
        if not marching:
            return from_tiles(out.reshape(n, tiles, size, 3), scene.height, scene.width)
    fog_scene = _fog_scene(scene)
    fog_out = out if fog_scene is scene else torch.zeros_like(out[: n * fog_scene.hit.shape[0]])
    _add_fog(fog_scene, beams, flat, fog, steps, compiled, fog_out)
    image = from_tiles(out.reshape(n, tiles, size, 3), scene.height, scene.width)
    if fog_scene is not scene:
        samples = from_tiles(fog_out.reshape(n, -1, size, 3), fog_scene.height, fog_scene.width)
        if fused_upsample_available(samples.device):  # added in place, no full-size temporaries
            image = upsample_add(image, samples, scene.guide)
        else:
            image = image + upsample(samples, scene.guide)
    return image


def _add_fog(scene, beams, flat, fog, steps, compiled, out):
    """Add the fog of every (look, light) to ``out`` (N * Nt, S, 3), tile order of ``scene``."""
    lights = beams.rgb.shape[1]
    tiles, size = scene.hit.shape
    if compiled and fused_fog_available(out.device):
        # One fused pass per item in C++ (kernel/fused_fog.py): open, gobo and shadowed
        # items alike, added straight into the image (no per-item temporaries).
        fused_fog_add(scene, flat, fog, fog_items(scene, beams), lights, steps, out)
        return
    march = compiled_march() if compiled else march_fog
    for by_gobo in _by_gobo(fog_items(scene, beams), beams):
        for items, shadowed in _by_shadow(by_gobo, scene):
            chunk = max(1, _FOG_CHUNK // (size * steps))
            for start in range(0, items.shape[0], chunk):
                look, light, tile = items[start : start + chunk].unbind(1)
                value = _shade_fog(scene, flat, fog, look, light, tile, lights, steps, march, shadowed)
                out.index_add_(0, look * tiles + tile, value)


def fused_fog_available(device: torch.device | str) -> bool:
    """Whether ``relight(compiled=True)`` marches fog with the fused C++ kernel on ``device``
    (a CPU where it builds; :func:`~showrender.kernel.fused_fog.fused_fog_problem` says why not)."""
    return torch.device(device).type == "cpu" and fused_fog_problem() is None


def fused_upsample_available(device: torch.device | str) -> bool:
    """Whether ``relight`` adds the reduced-resolution fog back with the fused C++ upsample on
    ``device`` (a CPU where it builds; ``SHOWRENDER_NO_FUSED_UPSAMPLE`` turns it off)."""
    return torch.device(device).type == "cpu" and fused_upsample_problem() is None


def fused_surface_available(device: torch.device | str) -> bool:
    """Whether ``relight`` shades surfaces with the fused C++ kernel on ``device``: on a CPU
    where it builds (some seconds, once per machine) and ``SHOWRENDER_NO_FUSED_SURFACE`` is
    unset; :func:`~showrender.kernel.fused_surface.fused_surface_problem` says why not."""
    return torch.device(device).type == "cpu" and fused_surface_problem() is None


def _flat_beams(beams: BeamParams) -> dict[str, torch.Tensor]:
    n, lights = beams.rgb.shape[:2]
    return {
        "rgb": beams.rgb.reshape(n * lights, 3),
        "frame": beams.frame.reshape(n * lights, 3, 3),
        "half": beams.half_angle.reshape(-1),
        "cos": beams.cos_half.reshape(-1),
        "tan": beams.tan_half.reshape(-1),
        "isw": beams.inv_soft_width.reshape(-1),
        "gobo": beams.gobo.reshape(-1),
    }


def _by_gobo(items: torch.Tensor, beams: BeamParams) -> list[torch.Tensor]:
    """Items of open beams and items with a gobo, apart: open ones skip the lookups."""
    uses = beams.gobo[items[:, 0], items[:, 1]] > 0
    return [part for part in (items[~uses], items[uses]) if part.shape[0]]


def _by_shadow(items: torch.Tensor, scene: SceneTensors) -> list[tuple[torch.Tensor, bool]]:
    """Items of lights without a distance map and with one, apart: the former fetch nothing."""
    if scene.shadow_texels is None:
        return [(items, False)]
    has = scene.shadow_rows[items[:, 1]] > 0
    return [(part, flag) for part, flag in ((items[~has], False), (items[has], True)) if part.shape[0]]


def _shade_surface(scene, flat, look, light, tile, lights, sigma_t):
    """(A, S, 3) surface term of items (look, light, tile)."""
    nl = look * lights + light
    pos = scene.positions[tile]  # (A, S, 3)
    rel = pos - scene.light_pos[light][:, None]  # (A, S, 3)
    dist = rel.norm(dim=-1)  # (A, S)
    local = torch.einsum("asc,akc->ask", rel, flat["frame"][nl])  # (A, S, 3): right, up, forward
    half, cos_h, tan_h, isw = (flat[k][nl][:, None] for k in ("half", "cos", "tan", "isw"))
    weight = beam_mask(local[..., 2] / dist.clamp_min(1e-12), half, isw, cos_h)
    if sigma_t is not None:
        weight = weight * torch.exp(-sigma_t[look][:, None] * (dist + scene.t_max[tile]))
    weight = weight[..., None]
    gobo = flat["gobo"][nl]
    if bool((gobo > 0).any()):
        u, v = gobo_uv(local[..., 0], local[..., 1], local[..., 2], tan_h)
        weight = weight * sample_gobo(scene.gobos, gobo[:, None], u, v)
    passes = scene.passes.reshape(-1, *scene.passes.shape[2:])
    pass_px = passes[scene.light_index[light] * scene.passes.shape[1] + tile].float()
    return weight * pass_px * flat["rgb"][nl][:, None]


def _shade_fog(scene, flat, fog, look, light, tile, lights, steps, march, shadowed=False):
    """(A, S, 3) single-scattered light of items (look, light, tile); ``shadowed``: all
    their lights have distance maps, and the march fetches them."""
    nl = look * lights + light
    frame = flat["frame"][nl]  # (A, 3, 3)
    view = scene.view_dirs[tile]  # (A, S, 3)
    t_max = scene.t_max[tile]
    origin = scene.camera_pos - scene.light_pos[light]  # (A, 3)
    c0 = (origin * origin).sum(-1)[:, None]  # (A, 1)
    b = (view * origin[:, None]).sum(-1)  # (A, S)
    origin_frame = torch.einsum("ac,akc->ak", origin, frame)[:, None, :]  # (A, 1, 3)
    dir_frame = torch.einsum("asc,akc->ask", view, frame)  # (A, S, 3)
    half, cos_h, tan_h, isw = (flat[k][nl][:, None] for k in ("half", "cos", "tan", "isw"))
    ta, tb = cone_interval(cos_h, origin_frame[..., 2], dir_frame[..., 2], c0, b, t_max)
    # March only the rays that cross the beam: gather them into one list.
    item, pixel = (tb > ta).nonzero(as_tuple=True)
    out = torch.zeros((*ta.shape, 3), dtype=torch.float32, device=ta.device)
    if item.numel() == 0:
        return out
    gobo = flat["gobo"][nl][item]
    shadow = {}
    if shadowed:
        ray_light = light[item]
        shadow = dict(shadow_texels=scene.shadow_texels, shadow_offset=scene.shadow_offset[ray_light],
                      shadow_rows=scene.shadow_rows[ray_light], origin_world=origin[item], dir_world=view[item, pixel])
    scattered = march(
        ta[item, pixel], tb[item, pixel], scene.jitter[tile[item], pixel, :steps],
        origin_frame[item, 0], dir_frame[item, pixel], b[item, pixel],
        half[item, 0], isw[item, 0], cos_h[item, 0], tan_h[item, 0],
        gobo, scene.gobos if bool((gobo > 0).any()) else None,
        fog.sigma_t[look[item]], fog.anisotropy[look[item]], **shadow,
    )  # (M, C)
    scale = flat["rgb"][nl[item]] * (scene.pass_intensity[light[item]] * fog.sigma_s[look[item]])[:, None]
    out[item, pixel] = scattered * scale
    return out


_COMPILED_MARCH = None


def compiled_march():
    """``march_fog`` through torch.compile, with dynamic ray counts (one graph
    for open beams, one for gobos, and the same two with distance maps)."""
    global _COMPILED_MARCH
    if _COMPILED_MARCH is None:
        _COMPILED_MARCH = torch.compile(march_fog, dynamic=True)
    return _COMPILED_MARCH


def compiled_march_problem(steps: int, device: torch.device | str = "cpu", shadows: bool = False) -> str | None:
    """Compile the fog march's two graphs (open beams, gobos) on a few rays, and with
    ``shadows`` (a venue with distance maps) their two shadowed variants.

    Returns None when all run, else the reason in one line (on a CPU,
    torch.compile needs a C++ compiler; on a GPU, Triton). The graphs stay
    compiled for the render that follows: ray counts are dynamic, ``steps``
    is not.
    """
    rays = 37
    gen = torch.Generator().manual_seed(0)

    def rand(*shape):
        return torch.rand(*shape, generator=gen).to(device)

    ta = rand(rays)
    args = (ta, ta + 1.0, rand(rays, steps), rand(rays, 3) - 0.5, rand(rays, 3) - 0.5, rand(rays),
            rand(rays) + 0.1, rand(rays) + 1.0, rand(rays), rand(rays) + 0.1)
    gobo = torch.ones(rays, dtype=torch.long, device=device)
    try:
        march = compiled_march()
        march(*args, torch.zeros_like(gobo), None, rand(rays) * 0.1, rand(rays) * 0.5)
        march(*args, gobo, torch.ones((2, 64, 64, 1), device=device), rand(rays) * 0.1, rand(rays) * 0.5)
        if shadows:
            texels = rand(2 * 8 * 16).half() * 10.0
            shadow = dict(shadow_texels=texels, shadow_offset=(gobo * 128) % 256, shadow_rows=gobo * 8,
                          origin_world=rand(rays, 3) - 0.5, dir_world=rand(rays, 3) - 0.5)
            march(*args, torch.zeros_like(gobo), None, rand(rays) * 0.1, rand(rays) * 0.5, **shadow)
            march(*args, gobo, torch.ones((2, 64, 64, 1), device=device), rand(rays) * 0.1, rand(rays) * 0.5,
                  **shadow)
    except Exception as err:  # noqa: BLE001 - any compiler failure means: march eagerly
        text = str(err).strip().splitlines()
        return f"{type(err).__name__}: {text[0] if text else 'no reason given'}"
    return None
