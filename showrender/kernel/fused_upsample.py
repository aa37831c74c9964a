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
import os

import torch

from showrender.kernel.fused_surface import load_entry
from showrender.kernel.upsample import UpsampleGuide, check_samples

_SOURCE = r"""
#include <cstdint>

// image[n, p, c] += sum_k weight[k, p] * samples[n, index[k, p], c], k = 0..3, summed in
// that order (as upsample.upsample's multiply and three addcmul_, then relight's add).
extern "C" void showrender_upsample_add(
    int64_t looks, int64_t samples, int64_t pixels, int64_t channels, const float* src,
    const int32_t* index, const float* weight, float* image, int threads) {
    #pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t p = 0; p < pixels; ++p) {
        const int64_t i0 = index[p] * channels, i1 = index[pixels + p] * channels;
        const int64_t i2 = index[2 * pixels + p] * channels, i3 = index[3 * pixels + p] * channels;
        const float w0 = weight[p], w1 = weight[pixels + p], w2 = weight[2 * pixels + p];
        const float w3 = weight[3 * pixels + p];
        for (int64_t n = 0; n < looks; ++n) {
            const float* s = src + n * samples * channels;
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
"""

_I64, _PTR, _INT = ctypes.c_int64, ctypes.c_void_p, ctypes.c_int
_ARGTYPES = [_I64] * 4 + [_PTR] * 4 + [_INT]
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
    if tuple(image.shape) != (n, guide.height, guide.width, channels) or image.dtype != torch.float32:
        raise ValueError(f"a float32 image of {(n, guide.height, guide.width, channels)} expected, "
                         f"found {image.dtype} {tuple(image.shape)}")
    pixels = guide.height * guide.width
    if "index" not in guide.fused:  # once per guide: int32 halves what the kernel reads
        index = guide.index
        if tuple(index.shape) != (4, pixels) or tuple(guide.weight.shape) != (4, pixels):
            raise ValueError(f"a guide of (4, {pixels}) indices and weights expected")
        if pixels and not (0 <= int(index.min()) and int(index.max()) < h * w):
            raise ValueError(f"guide indices outside the {h * w} samples")
        guide.fused["index"] = index.to(torch.int32).contiguous()
        guide.fused["weight"] = guide.weight.float().contiguous()
    index, weight = guide.fused["index"], guide.fused["weight"]
    image = image.contiguous()
    src = samples.detach().contiguous().float()
    entry(n, h * w, pixels, channels, src.data_ptr(), index.data_ptr(), weight.data_ptr(), image.data_ptr(),
          torch.get_num_threads())
    return image
