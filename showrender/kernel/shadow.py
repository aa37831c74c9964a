"""The lat-long layout of a fixture position's distance map (FORMATS.md ``lights[].shadow``).

A map of ``H`` rows and ``W = 2 H`` columns around the light, world axes:
column ``i`` is longitude ``phi = 2 pi (i + 0.5) / W - pi`` (from +X toward
+Y), row ``j`` (top row first) latitude ``theta = pi/2 - pi (j + 0.5) / H``,
and the texel's direction ``(cos theta cos phi, cos theta sin phi, sin theta)``.
Texel centres sit at half-integer continuous coordinates, so a direction's
``(col, row)`` below is 0.5 at the centre of texel 0.
"""

from __future__ import annotations

import math

import torch

# A texel at or above this (or +inf) means: nothing hit in that direction.
NOTHING_HIT = 1e30


def texel_directions(height: int, width: int, dtype: torch.dtype = torch.float64,
                     device: torch.device | str = "cpu") -> torch.Tensor:
    """(H, W, 3) unit world direction through each texel's centre."""
    phi = 2.0 * math.pi * (torch.arange(width, dtype=dtype, device=device) + 0.5) / width - math.pi
    theta = math.pi / 2 - math.pi * (torch.arange(height, dtype=dtype, device=device) + 0.5) / height
    ct, st = torch.cos(theta)[:, None], torch.sin(theta)[:, None]
    return torch.stack(torch.broadcast_tensors(ct * torch.cos(phi), ct * torch.sin(phi), st), dim=-1)


def direction_texel(directions: torch.Tensor, height: int, width: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Continuous ``(col, row)`` of directions (..., 3), any length but not zero.

    ``col`` in [0, W) (longitude wraps: callers take it modulo W), ``row`` in
    [0, H]; the centre of texel ``(j, i)`` is ``(i + 0.5, j + 0.5)``.
    """
    x, y, z = directions.unbind(-1)
    phi = torch.atan2(y, x)
    theta = torch.atan2(z, torch.sqrt(x * x + y * y))
    col = (phi + math.pi) * (width / (2.0 * math.pi))
    row = (math.pi / 2 - theta) * (height / math.pi)
    return col, row


# The fog's depth bias (metres, and a fraction of the sample's distance): a fog
# sample where a camera ray meets a surface lies on that surface, and the 2x2
# filter compares it with texels up to one texel away, whose depth differs by the
# surface's slope; 1 % covers a surface seen 10 degrees off grazing from a
# 1024-row map (3 mrad per texel). Light leaks only this far behind an occluder.
FOG_BIAS_M = 0.02
FOG_BIAS_REL = 0.01


def shadow_lookup(texels: torch.Tensor, offset: torch.Tensor, rows: torch.Tensor,
                  wx: torch.Tensor, wy: torch.Tensor, wz: torch.Tensor, dist: torch.Tensor,
                  bias_m: float = FOG_BIAS_M, bias_rel: float = FOG_BIAS_REL) -> torch.Tensor:
    """Fraction of a light seen from points, by percentage-closer filtering of its distance map.

    The 2x2 texels around the point's direction are each compared with its distance
    (lit where the map's distance is at least ``dist - bias_m - bias_rel * dist``)
    and the four answers are interpolated bilinearly, longitude wrapping at the
    map's left and right edges, latitude clamped at the poles. Written as nested
    lerps, so where all four are lit the answer is exactly 1.0 (a map that hits
    nothing changes nothing, bit for bit).

    Args (broadcastable to one shape R, except ``texels``):
        texels: (T,) every map of the scene, flattened row-major one after the other,
            metres (float16 or float32; ``>= NOTHING_HIT`` or inf: nothing hit).
        offset: R long, where the point's light's map starts in ``texels``.
        rows: R long, that map's height H (its width is 2 H).
        wx, wy, wz: R, point minus light position, world axes, metres.
        dist: R, ``|(wx, wy, wz)|`` (metres, > 0).

    Returns:
        R float32 in [0, 1].
    """
    height = rows.to(dist.dtype)
    scale = height * (1.0 / math.pi)
    # Continuous texel coordinates (FORMATS.md), less 0.5 to texel centres:
    # col = (phi + pi) W / (2 pi) = phi H / pi + H, row = (pi/2 - theta) H / pi = acos(z / |w|) H / pi.
    x = torch.atan2(wy, wx).mul_(scale).add_(height - 0.5)
    y = torch.acos((wz / dist).clamp_(-1.0, 1.0)).mul_(scale).sub_(0.5)
    x0, y0 = torch.floor(x), torch.floor(y)
    fx, fy = x.sub_(x0), y.sub_(y0)
    # Indices in int32 (a fifth of int64's cost here; a scene's maps hold fewer than 2^31 texels).
    # x in [-0.5, W - 0.5], so x0 in [-1, W - 1]: the wrap is one step, not a remainder.
    width = (2 * rows).to(torch.int32)
    c0 = x0.to(torch.int32)
    c0 = torch.where(c0 < 0, c0 + width, c0)  # longitude wraps
    c1 = c0 + 1
    c1 = torch.where(c1 == width, 0, c1)
    r0 = y0.to(torch.int32)  # y in [-0.5, H - 0.5]: latitude clamps at the poles
    r1 = torch.minimum(r0 + 1, (rows - 1).to(torch.int32))
    base0 = r0.clamp_(min=0).mul_(width).add_(offset.to(torch.int32))
    base1 = r1.mul_(width).add_(offset.to(torch.int32))
    shape = base0.shape
    limit = (dist * (1.0 - bias_rel) - bias_m).expand(shape).reshape(-1)

    # index_select on the flat buffer: three times faster on a CPU than advanced indexing
    def seen(index):
        return (texels.index_select(0, index.reshape(-1)) >= limit).to(dist.dtype).reshape(shape)

    upper = torch.lerp(seen(base0 + c0), seen(base0 + c1), fx)
    lower = torch.lerp(seen(base1 + c0), seen(base1 + c1), fx)
    return torch.lerp(upper, lower, fy)


# ---- Bounds: which fog samples are certainly fully lit or fully shadowed ----
#
# The 2x2 filter above answers exactly 1 when all four texels it reads are at least the
# sample's limit and exactly 0 when all four are below it. A table per map holds, for each
# cell of a cube around the light (6 faces of N x N cells, N from the map's height), the
# minimum and the maximum of every texel the filter can read for any direction in that cell.
# A sample whose limit is at most the minimum is lit (1) and one whose limit is above the
# maximum is shadowed (0), exactly what the filter says, without the filter: finding the cell
# takes one division, where the lat-long texel takes an atan2 and an acos (the fused kernel's
# cost, docs/rendering.md). Only samples near a shadow's edge (or near a surface, within the
# bias) need the filter. The table changes no result. It is not part of the file format:
# the fused kernel makes it from the map on first use (``fused_fog.shadow_bounds``, some
# milliseconds a map) and keeps it with the map buffer; the torch code does not use it.

# A face of the table has 2 cells per this many map rows (1024 rows: 128 x 128 cells a face,
# a cell about 5 texels across at the equator): 0.19 H^2 pairs, a tenth of the map's 2 H^2.
BOUND_CELL_ROWS = 16


def bound_cells(rows: int) -> int:
    """Cells along a cube face's edge in the bound table of a map of ``rows`` rows (even, >= 2,
    so that each pole is a corner of four cells)."""
    return 2 * max(1, rows // BOUND_CELL_ROWS)


def cube_cell(wx: torch.Tensor, wy: torch.Tensor, wz: torch.Tensor, cells: int) -> torch.Tensor:
    """Index ``(face * N + v) * N + u`` of the bound-table cell of directions (wx, wy, wz), any length.

    Faces 0..5 are +X, -X, +Y, -Y, +Z, -Z (the largest component; ties go to Z, then Y);
    ``(u, v)`` are the other two components in order (y, z on the X faces, x, z on the Y
    faces, x, y on the Z faces) over the largest's magnitude, from [-1, 1] to [0, N).
    The fused kernel's ``cube_cell`` is this in float32 (it may round differently at a cell's edge,
    where a direction belongs to both cells' tables).
    """
    ax, ay, az = wx.abs(), wy.abs(), wz.abs()
    on_z = (az >= ax) & (az >= ay)
    on_y = ~on_z & (ay >= ax)
    major = torch.where(on_z, wz, torch.where(on_y, wy, wx))
    a = torch.where(on_z | on_y, wx, wy)
    b = torch.where(on_z, wy, wz)
    face = torch.where(on_z, 4, torch.where(on_y, 2, 0)) + (major < 0).long()
    half = 0.5 * cells
    scale = half / major.abs().clamp_min(1e-30)
    u = (a * scale + half).long().clamp(0, cells - 1)
    v = (b * scale + half).long().clamp(0, cells - 1)
    return (face * cells + v) * cells + u


# ---- Ray runs: where along a camera ray every point is certainly lit or shadowed ----
#
# The bound table still costs each sample its world position, a cube cell (one division) and
# two fetches: as much, on this CPU, as the rest of the shadowed march's extra work. But the
# camera rays and a fixture's position and map do not change from frame to frame (only pan,
# tilt, zoom and gobo do, which move the beam along the rays), so the fused kernel finds once
# per fixture position and camera, for each 2 x 2 block of fog rays, the runs of the ray
# parameter s (metres from the camera) over which every point of every ray of the block is
# exactly lit (the filter gives 1.0, with the march's own float32 arithmetic and bias) or
# exactly shadowed (0.0): it walks the block's cone from the camera, each piece bounded by a
# ball (the piece's half length plus the cone's spread), whose cap seen from the light gives
# the box of texels the filter may read (rows and columns of direction_texel, widened by a
# tenth of a texel and by the filter's second row and column; a cap over a pole takes every
# column), whose least and greatest texel (from windows of 4 and 16 texels, or a pyramid)
# are compared with the largest and least limit of the ball's points. The pieces double
# after a proof and halve after a failure down to 5 mm. Each 4 x 4 block is walked first; its
# four 2 x 2 blocks start from its runs (true of their rays too) and walk only where it failed,
# with cones half as wide, so a shadow's edge leaves a band of unsettled samples about half as
# wide (the cone's spread, not the filter, sets that width). Two lit runs and one shadowed run a
# block are kept, the widest seen from the light (a beam's samples fill the part of a ray
# inside its cone, so a run's share of them goes with its angle): lit, lit end, shadowed,
# shadowed end, lit, lit end, ends rounded inwards. A sample inside a run needs a few compares
# (made for every sample of an item before its march); the others, gathered into one list of
# all steps, go to the bound table and the filter. The runs change no result. They
# are not part of the file format: ``fused_fog.ray_runs`` makes them, ``fused_fog.scene_runs``
# keeps them with the camera rays; the torch code does not use them.
