"""Fog at reduced resolution: which pixels are marched, and the depth-aware upsample back.

The fog term of a pixel is an integral along its camera ray; it changes
slowly across the image except where the ray's length jumps (a performer
in front of a beam shaft: the rays that end on the performer cross little
fog, the ones beside it the whole shaft). So it is marched on every
``step``-th pixel in each direction, the *samples* (full-resolution pixel
``(step i + step // 2, step j + step // 2)`` is sample ``(i, j)``: real
pixels, with their own ray, length and jitter), and brought back to full
resolution by a joint bilateral filter: each pixel takes the four samples
around it with bilinear weights, each multiplied by how close the sample's
ray length is to the pixel's own,

    w_k = bilinear_k * exp(-0.5 ((t_k - t) / (sigma * t))^2)

normalised. A pixel whose four samples all lie at another depth (a sliver
thinner than ``step``) takes the sample nearest its depth.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch

# Relative ray-length difference at which a sample's weight falls to exp(-0.5):
# depth along a floor seen at a grazing angle changes a few percent between
# samples four pixels apart, a silhouette by tens of percent.
DEPTH_SIGMA = 0.05
# Below this total weight a pixel has no sample at its depth (a thin sliver).
_ALONE = 1e-4


@dataclass
class UpsampleGuide:
    """Where each full-resolution pixel takes its fog from, fixed for a venue.

    index: (4, H * W) long, flat indices into the (h * w) samples (not to be changed
        once the fused upsample has used the guide: it keeps a checked copy).
    weight: (4, H * W) float32, summing to 1 over the first axis.
    step: pixels between samples; height, width: the full image size;
    sample_height, sample_width: h, w.
    """

    index: torch.Tensor
    weight: torch.Tensor
    step: int
    height: int
    width: int
    sample_height: int
    sample_width: int
    # the fused upsample's checked int32 copy of ``index`` (kernel/fused_upsample.py), made once
    fused: dict = field(default_factory=dict, repr=False, compare=False)


def sample_pixels(size: int, step: int, device: torch.device | str = "cpu") -> torch.Tensor:
    """(ceil(size / step),) long: the full-resolution rows (or columns) that are samples."""
    return (torch.arange(0, size, step, device=device) + step // 2).clamp_max(size - 1)


def subsample(image: torch.Tensor, step: int) -> torch.Tensor:
    """(..., H, W, C) image order to the (..., h, w, C) samples (a gather, no filtering)."""
    rows = sample_pixels(image.shape[-3], step, image.device)
    cols = sample_pixels(image.shape[-2], step, image.device)
    return image.index_select(-3, rows).index_select(-2, cols)


def bilateral_guide(depth: torch.Tensor, step: int, sigma: float = DEPTH_SIGMA) -> UpsampleGuide:
    """The joint bilateral weights for upsampling samples every ``step`` pixels.

    Args:
        depth: (H, W) the camera ray's length at each full-resolution pixel,
            metres (to the surface, or the fog's far limit where it escapes).
        step: 1, 2, 4...: pixels between samples.
        sigma: relative depth difference of a one-sigma range weight.
    """
    height, width = depth.shape
    device = depth.device
    rows, cols = sample_pixels(height, step, device), sample_pixels(width, step, device)
    h, w = rows.numel(), cols.numel()

    def neighbours(size, count):
        # Continuous sample coordinate of each pixel: sample i sits at step i + step // 2.
        pos = (torch.arange(size, device=device, dtype=torch.float32) - step // 2) / step
        lo = pos.floor().clamp(0, count - 1)
        frac = (pos - lo).clamp(0.0, 1.0)
        i0 = lo.long()
        i1 = (i0 + 1).clamp_max(count - 1)
        return i0, i1, frac

    y0, y1, fy = neighbours(height, h)
    x0, x1, fx = neighbours(width, w)
    corners = [(y0, x0, (1 - fy)[:, None] * (1 - fx)[None]), (y0, x1, (1 - fy)[:, None] * fx[None]),
               (y1, x0, fy[:, None] * (1 - fx)[None]), (y1, x1, fy[:, None] * fx[None])]
    sample_depth = depth.float()[rows][:, cols]  # (h, w)
    own = depth.float().clamp_min(1e-6)
    index, spatial, range_w, gap = [], [], [], []
    for yi, xi, bil in corners:
        idx = yi[:, None] * w + xi[None]  # (H, W)
        d = sample_depth.reshape(-1)[idx]
        rel = (d - own) / (sigma * own)
        index.append(idx)
        spatial.append(bil)
        range_w.append(torch.exp(-0.5 * rel * rel))
        gap.append(rel.abs())
    index = torch.stack(index)
    weight = torch.stack(spatial) * torch.stack(range_w)
    total = weight.sum(0)
    # No sample at this pixel's depth: the one nearest in depth, alone.
    nearest = torch.nn.functional.one_hot(torch.stack(gap).argmin(0), 4).movedim(-1, 0).float()
    alone = total < _ALONE
    weight = torch.where(alone, nearest, weight / total.clamp_min(_ALONE))
    return UpsampleGuide(index.reshape(4, -1), weight.reshape(4, -1).contiguous(), step,
                         height, width, h, w)


def check_samples(samples: torch.Tensor, guide: UpsampleGuide) -> tuple[int, int, int, int]:
    """(N, h, w, C) of ``samples``, which must be the guide's sample grid (ValueError if not)."""
    n, h, w, channels = samples.shape
    if (h, w) != (guide.sample_height, guide.sample_width):
        raise ValueError(f"samples are {w}x{h}, the guide expects {guide.sample_width}x{guide.sample_height}")
    return n, h, w, channels


def upsample(samples: torch.Tensor, guide: UpsampleGuide) -> torch.Tensor:
    """(N, h, w, C) fog at the samples to (N, H, W, C) at full resolution."""
    n, h, w, channels = check_samples(samples, guide)
    flat = samples.reshape(n, h * w, channels)
    out = flat[:, guide.index[0]] * guide.weight[0][None, :, None]
    for k in range(1, 4):
        out.addcmul_(flat[:, guide.index[k]], guide.weight[k][None, :, None])
    return out.reshape(n, guide.height, guide.width, channels)
