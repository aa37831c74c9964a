"""Illuminance (lux) at receiver points from beams, and the lat-long shadow lookup.

Photometric conventions (FORMATS.md): a source of intensity ``I`` candela at
distance ``d`` metres gives ``I cos / d^2`` lux on a receiver whose normal
makes the angle with the direction to the source; linear Rec.709 RGB is
weighted to luminance by :data:`LUMA`.
"""

from __future__ import annotations

import torch

from showrender.kernel.beam import beam_mask, gobo_uv, sample_gobo
from showrender.kernel.shadow import direction_texel

LUMA = (0.2126, 0.7152, 0.0722)  # Rec.709 luminance weights: photometric share of linear RGB


def illuminance(points: torch.Tensor, normals: torch.Tensor, light_pos: torch.Tensor, candela_rgb: torch.Tensor,
                frame: torch.Tensor, half_angle: torch.Tensor, cos_half: torch.Tensor, tan_half: torch.Tensor,
                inv_soft_width: torch.Tensor, gobo: torch.Tensor, gobos: torch.Tensor | None,
                sigma_t: float, shadow: torch.Tensor, geometry: torch.Tensor | None = None) -> torch.Tensor:
    """Lux at receivers from N beams, with the renderer's beam shape and gobos.

        E = I * mask * gobo * max(0, n . (L - X) / d) / d^2 * exp(-sigma_t d) * shadow

    or, with ``geometry``, ``I * mask * gobo * geometry * exp(-sigma_t d) * shadow``.

    Args:
        points, normals: (P, 3) receivers, world metres and unit normals.
        light_pos: (N, 3) fixture positions, world metres.
        candela_rgb: (N, 3) on-axis candela of each linear RGB channel (intensity
            x pass_intensity x colour); the photometric value is their Rec.709 luminance.
        frame: (N, 3, 3) rows right, up, forward of the gobo frame.
        half_angle, cos_half, tan_half, inv_soft_width: (N,) the beam (see :func:`beam_mask`).
        gobo: (N,) long into ``gobos`` (G, S, S, C), 0 = open; ``gobos`` None: all open.
        sigma_t: fog extinction on the light's path, 1/m.
        shadow: (N, P) shadow factor in [0, 1].
        geometry: (N, P) 1/m^2 or None: the received fraction ``cos / d^2`` (times any
            shadowing) measured elsewhere (an illumination pass over the receiver's true
            surface) to use instead of the one from ``normals``; NaN entries keep it.

    Returns:
        (N, P) float32 lux.
    """
    rel = points[None].float() - light_pos[:, None].float()  # (N, P, 3) light -> receiver
    d2 = (rel * rel).sum(-1).clamp_min(1e-12)
    d = d2.sqrt()
    local = torch.einsum("npc,nkc->npk", rel, frame.float())
    mask = beam_mask(local[..., 2] / d, half_angle[:, None], inv_soft_width[:, None], cos_half[:, None])
    luma = torch.tensor(LUMA, dtype=torch.float32, device=rel.device)
    if gobos is not None and bool((gobo > 0).any()):
        u, v = gobo_uv(local[..., 0], local[..., 1], local[..., 2], tan_half[:, None])
        pattern = sample_gobo(gobos, gobo[:, None].expand_as(u), u, v)  # (N, P, C)
        photometric = (pattern * candela_rgb[:, None, :] * luma).sum(-1) if pattern.shape[-1] == 3 else \
            pattern[..., 0] * (candela_rgb @ luma)[:, None]
    else:
        photometric = (candela_rgb @ luma)[:, None].expand_as(d)
    received = (-(rel * normals[None].float()).sum(-1) / d).clamp_min(0.0) / d2
    if geometry is not None:
        received = torch.where(torch.isnan(geometry), received, geometry.float())
    return photometric * mask * received * torch.exp(-sigma_t * d) * shadow


def distance_map_visibility(distance: torch.Tensor, light_pos: torch.Tensor, points: torch.Tensor,
                            bias_m: float = 0.05, bias_rel: float = 0.01) -> torch.Tensor:
    """Whether each point is seen from the light, by its lat-long distance map (FORMATS.md ``lights[].shadow``).

    Column ``i`` of ``W`` is longitude ``phi = 2 pi (i + 0.5) / W - pi`` (from +X
    toward +Y), row ``j`` of ``H`` latitude ``theta = pi/2 - pi (j + 0.5) / H``.
    The map is sampled at its nearest texel; a point is lit when it is no farther
    than the first surface in its direction plus a bias (``bias_m + bias_rel * d``:
    a receiver on a surface must not shadow itself).

    Args:
        distance: (H, W) metres from the light to the first surface (>= 1e30 or inf: nothing).
        light_pos: (3,) world metres.
        points: (P, 3) world metres.

    Returns:
        (P,) float32, 1 lit and 0 shadowed.
    """
    rel = points.double() - light_pos.double()
    d = rel.norm(dim=-1)
    h, w = distance.shape
    col, row = direction_texel(rel, h, w)
    col = torch.floor(col).long() % w  # longitude wraps
    row = torch.floor(row).long().clamp(0, h - 1)
    first = distance.double()[row, col]
    return (d <= first + bias_m + bias_rel * d).float()
