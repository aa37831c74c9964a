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
