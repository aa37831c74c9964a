"""Single-scattering fog inside a beam cone, ray-marched per pixel.

Every camera ray is written in the frame of one fixture: with the ray
``x(t) = o + t d`` (``|d| = 1``) and ``w(t) = x(t) - apex``,

    z(t)   = w . axis = z0 + t * zd
    |w|^2  = c0 + 2 b t + t^2,   c0 = |o - apex|^2,  b = (o - apex) . d

so both the cone intersection and the march need only these scalars.
"""

from __future__ import annotations

import math

import torch

from showrender.kernel.beam import gobo_uv, sample_gobo
from showrender.kernel.shadow import shadow_lookup

_BIG = 1e30
# Distances from the fixture below this (metres) count as this: a point
# source's 1/r^2 is unbounded, a real fixture's lens is some centimetres.
MIN_DISTANCE = 0.01


def cone_interval(
    cos_half: torch.Tensor,
    z0: torch.Tensor,
    zd: torch.Tensor,
    c0: torch.Tensor,
    b: torch.Tensor,
    t_max: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Where a camera ray segment ``[0, t_max]`` lies inside a beam cone.

    Analytic: the roots of ``z(t)^2 = cos^2(h) |w(t)|^2`` split the segment
    into at most three pieces, each wholly inside or outside the cone; the
    pieces whose midpoints are inside the forward nappe give the interval.
    A cone narrower than a hemisphere is convex, so the answer is one
    interval; for a wider one the whole segment is returned.

    Args (all broadcastable to one shape, metres):
        cos_half: cos of the beam half-angle.
        z0, zd, c0, b: the ray in the fixture's frame (module docstring).
        t_max: ray length (to the surface, or the far limit).

    Returns:
        ta, tb: the interval, ``ta == tb`` where the ray misses the cone.
    """
    cos2 = cos_half * cos_half
    qa = zd * zd - cos2
    qb = 2.0 * (z0 * zd - cos2 * b)
    qc = z0 * z0 - cos2 * c0
    disc = qb * qb - 4.0 * qa * qc
    root = disc.clamp_min(0.0).sqrt()
    # Numerically stable roots: q / a and c / q.
    q = -0.5 * (qb + torch.where(qb >= 0, root, -root))
    t1 = torch.where(qa.abs() > 1e-12, q / torch.where(qa == 0, 1.0, qa), _BIG)
    t2 = torch.where(q.abs() > 1e-30, qc / torch.where(q == 0, 1.0, q), _BIG)
    real = disc >= 0
    lo = torch.where(real, torch.minimum(t1, t2), 0.0)
    hi = torch.where(real, torch.maximum(t1, t2), 0.0)
    c1 = torch.minimum(lo.clamp_min(0.0), t_max)
    c2 = torch.minimum(hi.clamp_min(0.0), t_max)

    def inside(t: torch.Tensor) -> torch.Tensor:
        z = z0 + t * zd
        r = (c0 + 2.0 * b * t + t * t).clamp_min(0.0).sqrt()
        return (z >= cos_half * r) & (z > 0)

    m0 = inside(0.5 * c1)
    m1 = inside(0.5 * (c1 + c2))
    m2 = inside(0.5 * (c2 + t_max))
    zero = torch.zeros_like(c1)
    ta = torch.where(m0, zero, torch.where(m1, c1, torch.where(m2, c2, zero)))
    tb = torch.where(m2, t_max, torch.where(m1, c2, torch.where(m0, c1, zero)))
    wide = cos_half <= 0
    ta = torch.where(wide, zero, ta)
    tb = torch.where(wide, t_max + zero, tb)
    return ta, tb


def march_fog(
    ta: torch.Tensor,
    tb: torch.Tensor,
    jitter: torch.Tensor,
    origin_frame: torch.Tensor,
    dir_frame: torch.Tensor,
    b: torch.Tensor,
    half_angle: torch.Tensor,
    inv_soft_width: torch.Tensor,
    cos_half: torch.Tensor,
    tan_half: torch.Tensor,
    gobo_index: torch.Tensor,
    gobos: torch.Tensor | None,
    sigma_t: torch.Tensor,
    anisotropy: torch.Tensor,
    shadow_texels: torch.Tensor | None = None,
    shadow_offset: torch.Tensor | None = None,
    shadow_rows: torch.Tensor | None = None,
    origin_world: torch.Tensor | None = None,
    dir_world: torch.Tensor | None = None,
) -> torch.Tensor:
    """In-scattered light along camera rays, for a unit-intensity beam.

    Marches ``K`` stratified, jittered steps inside ``[ta, tb]`` and sums
    ``mask * gobo * phase * exp(-sigma_t (r + t)) / r^2`` times the step
    (times, with a distance map, the fraction of the fixture that sees the
    sample: :func:`~showrender.kernel.shadow.shadow_lookup`); the caller
    multiplies by ``sigma_s`` and the beam's intensity (cd). ``r`` is kept
    at MIN_DISTANCE or more.

    Shapes: every argument broadcasts to the rays' shape R (for example
    (items, pixels)), with a trailing axis where noted.

    Args:
        ta, tb: R, the interval on each ray, metres.
        jitter: R + (K,), offsets in [0, 1) inside each stratum.
        origin_frame: R + (3,), camera minus fixture position on the beam
            frame's (right, up, forward) axes.
        dir_frame: R + (3,), unit ray directions on the same axes.
        b: (camera - fixture) . ray direction.
        half_angle, inv_soft_width, cos_half, tan_half: the beam.
        gobo_index: long into ``gobos`` (G, S, S, C), or ``gobos`` None for
            open beams.
        sigma_t, anisotropy: extinction (1/m) and Henyey-Greenstein g.
        shadow_texels: (T,) the scene's distance maps, flattened, or None:
            unshadowed (no fetch at all).
        shadow_offset, shadow_rows: R long, where each ray's light's map
            starts in ``shadow_texels`` and its height (width = 2 x height).
        origin_world, dir_world: R + (3,), camera minus fixture position and
            the unit ray direction on world axes (the maps' axes).

    Returns:
        R + (C,), radiance per unit sigma_s and per candela (C = 1 when open).
    """
    steps = jitter.shape[-1]
    strata = torch.arange(steps, dtype=jitter.dtype, device=jitter.device)
    length = tb - ta
    t = ta[..., None] + (strata + jitter) * (length / steps)[..., None]  # R + (K,)
    ox, oy, oz = (origin_frame[..., i, None] for i in range(3))
    dx, dy, dz = (dir_frame[..., i, None] for i in range(3))
    z = oz + t * dz
    # |w|^2 as (closest approach)^2 + (t + b)^2: the plain c0 + 2bt + t^2
    # cancels catastrophically in float32 for rays passing near the fixture.
    perp = origin_frame - b[..., None] * dir_frame
    b = b[..., None]
    r2 = ((perp * perp).sum(-1)[..., None] + (t + b) ** 2).clamp_min(MIN_DISTANCE**2)
    r = r2.sqrt()
    # Per-ray constants keep the per-step work small: the linear-in-angle
    # profile with a hard edge as a very steep ramp (the surface term keeps
    # the exact edge; in fog a 1e-9 rad sliver is invisible), and the
    # Henyey-Greenstein terms that depend on g alone.
    ramp = torch.where(inv_soft_width > 0, inv_soft_width, torch.full_like(inv_soft_width, 1e9))[..., None]
    mask = ((half_angle[..., None] - torch.acos((z / r).clamp(-1.0, 1.0))) * ramp).clamp(0.0, 1.0)
    g = anisotropy[..., None]
    hg_a, hg_b = 1.0 + g * g, 2.0 * g
    hg_num = (1.0 - g * g) / (4.0 * math.pi)
    cos_phase = (-(b + t) / r).clamp(-1.0, 1.0)
    denom = hg_a - hg_b * cos_phase  # 1 + g^2 - 2 g cos
    weight = mask * hg_num * torch.exp(-sigma_t[..., None] * (r + t)) / (r2 * denom * denom.sqrt())
    if shadow_texels is not None:
        # World offsets from the light (3 multiply-adds a step), not the beam frame's.
        wx, wy, wz = (torch.addcmul(origin_world[..., i, None], t, dir_world[..., i, None]) for i in range(3))
        weight = weight * shadow_lookup(shadow_texels, shadow_offset[..., None], shadow_rows[..., None],
                                        wx, wy, wz, r)
    if gobos is None:  # open beams
        return (weight.sum(dim=-1) * (length / steps))[..., None]
    u, v = gobo_uv(ox + t * dx, oy + t * dy, z, tan_half[..., None])
    pattern = sample_gobo(gobos, gobo_index[..., None], u, v)
    return (pattern * weight[..., None]).sum(dim=-2) * (length / steps)[..., None]
