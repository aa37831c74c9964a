"""The fog's joint bilateral upsample added into the image in one pass: a small C++/OpenMP kernel.

``upsample.upsample`` brings the fog marched at reduced resolution back to
full size with four gathers and four multiply-adds over (N, H, W, 3)
temporaries, and ``relight`` then adds the result to the surface image, a
fifth full-size pass. At 1280x720 that took about 75 ms of one core per
look, more than the fused fog march itself (``bench/bench_show.py``'s
excerpt: 16 of its 35 CPU seconds). This kernel reads each pixel's four
samples and weights once and adds the blend straight into the image, the
same sum in the same order as the torch code (sample 0 times its weight,
plus each further sample times its weight, then added to the pixel), with
no temporaries.

It is built like the fused surface kernel (``load_inline`` without torch's
headers, called through ``ctypes``; a second or two of g++ once per machine,
its name carrying the CPU tag and the sources' digest). Where it cannot be
built, :func:`fused_upsample_problem` says why in one line and ``relight``
uses the torch code, which stays the reference
(``tests/kernel/test_upsample.py`` holds this kernel to it).
``SHOWRENDER_NO_FUSED_UPSAMPLE=1`` turns it off.
"""

from __future__ import annotations

import ctypes
import math
import os

import torch

from showrender.kernel.fused_surface import load_entry
from showrender.kernel.upsample import UpsampleGuide, check_samples

_SOURCE = r"""
#include <cstdint>

// image[n, y, x, c] += sum_k weight[p, k] * src[n, index[p, k], c], p = y * width + x, k = 0..3,
// summed in that order (as upsample.upsample's multiply and three addcmul_, then relight's add),
// one image tile of edge x edge pixels at a time. With block > 0 the samples of a look lie in
// blocks of ``block`` consecutive samples (a coarse scene's tiles) and tile_blocks (T, 4) names
// the blocks that image tile t reads (-1: unknown, always done): a tile whose blocks are all
// exactly zero (no fog item touched them) adds exactly 0 and is skipped. index and weight are
// (P, 4), a pixel's four together: as four (P,) rows, 3.7 MB apart at 1280x720 (a multiple of
// 4 KiB), the eight streams fell into the same cache sets and the kernel ran at 1.5 GB/s.
extern "C" void showrender_upsample_add(
    int64_t looks, int64_t samples, int64_t height, int64_t width, int64_t channels, const float* src,
    const int32_t* index, const float* weight, float* image, int64_t edge, int64_t block,
    const int32_t* tile_blocks, unsigned char* lit, int threads) {
    const int64_t pixels = height * width;
    const int64_t ty = (height + edge - 1) / edge, tx = (width + edge - 1) / edge, tiles = ty * tx;
    const int64_t blocks = block > 0 ? samples / block : 0;
    if (block > 0) {  // which blocks of each look hold any fog (any value not exactly 0)
        #pragma omp parallel for num_threads(threads) schedule(static)
        for (int64_t nb = 0; nb < looks * blocks; ++nb) {
            const float* s = src + nb * block * channels;
            unsigned char any = 0;
            for (int64_t i = 0; i < block * channels; ++i) {
                if (s[i] != 0.0f) { any = 1; break; }
            }
            lit[nb] = any;
        }
    }
    #pragma omp parallel for num_threads(threads) schedule(dynamic, 16)
    for (int64_t nt = 0; nt < looks * tiles; ++nt) {
        const int64_t n = nt / tiles, t = nt % tiles;
        if (block > 0) {
            const int32_t* tb = tile_blocks + 4 * t;
            const unsigned char* l = lit + n * blocks;
            if (tb[0] >= 0 && !l[tb[0]] && !l[tb[1]] && !l[tb[2]] && !l[tb[3]]) continue;
        }
        const float* s = src + n * samples * channels;
        const int64_t y0 = (t / tx) * edge, x0 = (t % tx) * edge;
        const int64_t y1 = y0 + edge < height ? y0 + edge : height, x1 = x0 + edge < width ? x0 + edge : width;
        for (int64_t y = y0; y < y1; ++y) {
            for (int64_t x = x0; x < x1; ++x) {
                const int64_t p = y * width + x;
                const int32_t* ix = index + 4 * p;
                const float* wt = weight + 4 * p;
                const int64_t i0 = ix[0] * channels, i1 = ix[1] * channels, i2 = ix[2] * channels;
                const int64_t i3 = ix[3] * channels;
                const float w0 = wt[0], w1 = wt[1], w2 = wt[2], w3 = wt[3];
                float* out = image + (n * pixels + p) * channels;
                for (int64_t c = 0; c < channels; ++c) {
                    float v = s[i0 + c] * w0;
                    v = v + s[i1 + c] * w1;
                    v = v + s[i2 + c] * w2;
                    v = v + s[i3 + c] * w3;
                    out[c] = out[c] + v;
                }
            }
        }
    }
}
"""

_I64, _PTR, _INT = ctypes.c_int64, ctypes.c_void_p, ctypes.c_int
_ARGTYPES = [_I64] * 5 + [_PTR] * 4 + [_I64] * 2 + [_PTR] * 2 + [_INT]
_EDGE = 16  # image pixels along the edge of the tiles the kernel walks (and may skip)
_ENTRY = None  # the entry point, once built
_PROBLEM: str | None = None


def _build():
    """The compiled entry point, built on first use (a second or two, once per machine)."""
    global _ENTRY, _PROBLEM
    if _ENTRY is None and _PROBLEM is None:
        # no -ffast-math and no contraction: the torch code's roundings, in its order
        _ENTRY, _PROBLEM = load_entry("showrender_fused_upsample", [_SOURCE],
                                      ["-O3", "-fopenmp", "-march=native", "-ffp-contract=off"], ["-fopenmp"],
                                      "showrender_upsample_add", _ARGTYPES)
    return _ENTRY


def fused_upsample_problem() -> str | None:
    """None when the fused upsample is built (building it if needed), else why not, in one line."""
    if os.environ.get("SHOWRENDER_NO_FUSED_UPSAMPLE"):
        return "SHOWRENDER_NO_FUSED_UPSAMPLE is set"
    _build()
    return _PROBLEM


def _checked(guide: UpsampleGuide, h: int, w: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The guide's indices (int32: half what the kernel reads) and weights as (P, 4), checked once
    per guide."""
    pixels = guide.height * guide.width
    if "index" not in guide.fused:
        index = guide.index
        if tuple(index.shape) != (4, pixels) or tuple(guide.weight.shape) != (4, pixels):
            raise ValueError(f"a guide of (4, {pixels}) indices and weights expected")
        if pixels and not (0 <= int(index.min()) and int(index.max()) < h * w):
            raise ValueError(f"guide indices outside the {h * w} samples")
        guide.fused["index"] = index.to(torch.int32).T.contiguous()  # (P, 4): see the kernel
        guide.fused["weight"] = guide.weight.float().T.contiguous()
    return guide.fused["index"], guide.fused["weight"]


def _tile_layout(guide: UpsampleGuide, edge: int) -> tuple[torch.Tensor, torch.Tensor]:
    """For samples in tile order (``relight.to_tiles`` of the (h, w) samples, tiles of
    ``edge`` x ``edge``): each pixel's four sample numbers in that order, (H * W, 4) int32, and
    the blocks (sample tiles) each ``edge`` x ``edge`` image tile reads, (T, 4) int32 (-1: more
    than a 2 x 2 of blocks, never skipped). Once per guide and edge."""
    key = ("tiles", edge)
    if key not in guide.fused:
        _checked(guide, guide.sample_height, guide.sample_width)
        sw = guide.sample_width
        index = guide.index.long()
        i, j = index // sw, index % sw
        btx = -(-sw // edge)
        by, bx = i // edge, j // edge  # (4, P) the block row and column of each read sample
        tiled = ((by * btx + bx) * edge * edge + (i % edge) * edge + j % edge).to(torch.int32).T.contiguous()
        height, width = guide.height, guide.width
        ty, tx = -(-height // edge), -(-width // edge)
        rows = torch.arange(ty * edge).clamp_max(height - 1)  # the grid padded with its last row/column
        cols = torch.arange(tx * edge).clamp_max(width - 1)

        def per_tile(v):  # (4, P) -> (T,) the largest over each image tile's pixels and the 4 samples
            v = v.reshape(4, height, width).amax(0)
            v = v[rows][:, cols].reshape(ty, edge, tx, edge)
            return v.amax(3).amax(1).reshape(-1)

        # the least as minus the largest of minus: torch's amin over these axes took 1.1 s here
        lo_y, hi_y = -per_tile(-by), per_tile(by)
        lo_x, hi_x = -per_tile(-bx), per_tile(bx)
        blocks = torch.stack([lo_y * btx + lo_x, lo_y * btx + hi_x, hi_y * btx + lo_x, hi_y * btx + hi_x], dim=1)
        wide = ((hi_y - lo_y) > 1) | ((hi_x - lo_x) > 1)
        blocks[wide] = -1
        guide.fused[key] = (tiled, blocks.to(torch.int32).contiguous())
    return guide.fused[key]


def upsample_add(image: torch.Tensor, samples: torch.Tensor, guide: UpsampleGuide) -> torch.Tensor:
    """``image + upsample.upsample(samples, guide)``, computed in place into ``image`` (CPU).

    Args:
        image: (N, H, W, C) float32, the surface term; made contiguous if it is not (a copy),
            and returned.
        samples: (N, h, w, C) float32, the fog at the guide's samples.
        guide: the venue's :class:`~showrender.kernel.upsample.UpsampleGuide`.
    """
    entry = _build()
    if entry is None:
        raise RuntimeError(f"the fused upsample is not available: {_PROBLEM}")
    n, h, w, channels = check_samples(samples, guide)
    image = _checked_image(image, n, guide, channels)
    index, weight = _checked(guide, h, w)
    src = samples.detach().contiguous().float()
    entry(n, h * w, guide.height, guide.width, channels, src.data_ptr(), index.data_ptr(), weight.data_ptr(),
          image.data_ptr(), _EDGE, 0, 0, 0, torch.get_num_threads())
    return image


def upsample_add_tiles(image: torch.Tensor, tiles: torch.Tensor, guide: UpsampleGuide) -> torch.Tensor:
    """:func:`upsample_add` of samples in tile order, as ``relight`` marches them: (N * Nt, S, C)
    with S = edge^2 (``relight.TILE``), the (h, w) samples cut into edge x edge tiles row by
    row. Image tiles whose samples all lie in tiles that are exactly 0 (the fog of a beam
    covers part of the frame) are left as they are, which is what adding their zeros gives:
    the same pixels as :func:`upsample_add`, for a fraction of the work when one beam is lit.
    """
    entry = _build()
    if entry is None:
        raise RuntimeError(f"the fused upsample is not available: {_PROBLEM}")
    size = tiles.shape[1] if tiles.ndim == 3 else 0
    edge = math.isqrt(size)
    h, w = guide.sample_height, guide.sample_width
    per_look = -(-h // edge) * -(-w // edge) if edge else 0
    if tiles.ndim != 3 or edge * edge != size or edge == 0 or tiles.shape[0] % per_look:
        raise ValueError(f"samples in tiles (N * {per_look}, edge^2, C) expected, found {tuple(tiles.shape)}")
    n, channels = tiles.shape[0] // per_look, tiles.shape[2]
    image = _checked_image(image, n, guide, channels)
    _checked(guide, h, w)
    index, blocks = _tile_layout(guide, edge)
    weight = guide.fused["weight"]
    src = tiles.detach().contiguous().float()
    lit = torch.empty(n * per_look, dtype=torch.uint8)
    entry(n, per_look * size, guide.height, guide.width, channels, src.data_ptr(), index.data_ptr(),
          weight.data_ptr(), image.data_ptr(), _EDGE, size, blocks.data_ptr(), lit.data_ptr(), torch.get_num_threads())
    return image


def _checked_image(image: torch.Tensor, n: int, guide: UpsampleGuide, channels: int) -> torch.Tensor:
    if tuple(image.shape) != (n, guide.height, guide.width, channels) or image.dtype != torch.float32:
        raise ValueError(f"a float32 image of {(n, guide.height, guide.width, channels)} expected, "
                         f"found {image.dtype} {tuple(image.shape)}")
    return image.contiguous()
