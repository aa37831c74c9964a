"""Weighted sums of cached contributions in one pass over the image: a small C++/OpenMP kernel.

The per-fixture cache (``pipeline/cache.py``) makes each frame as

    image = base + sum_k rgb_k * unit_k

where ``base`` is the sum of the fixtures that do not change over a stretch
of frames (made once for the stretch, by this same function) and ``unit_k``
the cached unit contributions (intensity 1, white) of the fixtures that do,
with their frame's colour x intensity. Done as one torch multiply-add per
fixture, each pass reads and writes the whole float32 image again: a fade of
12 fixtures at 1280x720 moved about 400 MB per frame. This kernel reads
``base`` and each unit once and writes the image once, in blocks that stay in
the first-level cache, adding the units in the order given.

Contributions are (..., 3) interleaved RGB, float32 or float16 (the cache's
``dtype``), all of one size. Built like the other fused kernels
(``fused_surface.load_entry``, once per machine); where it cannot be built,
:func:`fused_composite_problem` says why in one line and :func:`composite`
runs the torch code (one ``add_`` per unit, the same sum to float32
rounding). ``SHOWRENDER_NO_FUSED_COMPOSITE=1`` turns it off.
"""

from __future__ import annotations

import ctypes
import os
from typing import Sequence

import torch

from showrender.kernel.fused_surface import load_entry

_SOURCE = r"""
#include <cstdint>

// out[i] = base[i] + sum_k rgb[k, i % 3] * unit_k[i] for i < values (= 3 x pixels), the units
// added in k's order, each product rounded before its add (no contraction). The work goes in
// blocks of BLOCK values (a multiple of 24, so that i % 3 repeats within the vector lanes).
// masks[k] (0: none) is unit k's segment mask (showrender_segment_mask): a segment of SEG values
// whose mask is 0 is all exact zeros, adds exactly nothing and is skipped.
constexpr int64_t SEG = 48;  // 16 pixels of RGB
constexpr int64_t BLOCK = 64 * SEG;

template <typename T, typename O>
static void composite(int64_t values, int64_t count, const float* base, const int64_t* units,
                      const int64_t* masks, const float* rgb, O* out, int threads) {
    const int64_t blocks = (values + BLOCK - 1) / BLOCK;
    #pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t b = 0; b < blocks; ++b) {
        const int64_t start = b * BLOCK, n = values - start < BLOCK ? values - start : BLOCK;
        float acc[BLOCK];
        if (base) {
            for (int64_t i = 0; i < n; ++i) acc[i] = base[start + i];
        } else {
            for (int64_t i = 0; i < n; ++i) acc[i] = 0.0f;
        }
        for (int64_t k = 0; k < count; ++k) {
            const T* u = reinterpret_cast<const T*>(units[k]) + start;
            const unsigned char* m = masks[k] ? reinterpret_cast<const unsigned char*>(masks[k]) + b * (BLOCK / SEG)
                                              : nullptr;
            float w[24];
            for (int q = 0; q < 24; ++q) w[q] = rgb[3 * k + q % 3];
            for (int64_t s0 = 0; s0 < n; s0 += SEG) {
                if (m && !m[s0 / SEG]) continue;
                const int64_t s1 = s0 + SEG < n ? s0 + SEG : n;
                int64_t j = s0;
                for (; j + 24 <= s1; j += 24) {
                    for (int q = 0; q < 24; ++q) acc[j + q] = acc[j + q] + w[q] * static_cast<float>(u[j + q]);
                }
                for (; j < s1; ++j) acc[j] = acc[j] + w[j % 24] * static_cast<float>(u[j]);
            }
        }
        if constexpr (sizeof(O) == 2) {  // half out: clamped to +-65504 (NaN stays NaN), rounded to nearest even
            for (int64_t i = 0; i < n; ++i) {
                const float v = acc[i] > 65504.0f ? 65504.0f : (acc[i] < -65504.0f ? -65504.0f : acc[i]);
                out[start + i] = static_cast<O>(v);
            }
        } else {
            for (int64_t i = 0; i < n; ++i) out[start + i] = acc[i];
        }
    }
}

extern "C" void showrender_composite(int64_t values, int64_t count, const float* base, const int64_t* units,
                                     const int64_t* masks, int halves, const float* rgb, void* out, int half_out,
                                     int threads) {
    if (half_out) {
        _Float16* o = static_cast<_Float16*>(out);
        if (halves) composite<_Float16>(values, count, base, units, masks, rgb, o, threads);
        else composite<float>(values, count, base, units, masks, rgb, o, threads);
    } else {
        float* o = static_cast<float*>(out);
        if (halves) composite<_Float16>(values, count, base, units, masks, rgb, o, threads);
        else composite<float>(values, count, base, units, masks, rgb, o, threads);
    }
}

// mask[s] = whether values [SEG s, SEG (s + 1)) of the unit hold anything but exact zeros.
template <typename T>
static void segment_mask(int64_t values, const T* u, unsigned char* mask, int threads) {
    const int64_t segs = (values + SEG - 1) / SEG;
    #pragma omp parallel for num_threads(threads) schedule(static)
    for (int64_t s = 0; s < segs; ++s) {
        const int64_t s1 = (s + 1) * SEG < values ? (s + 1) * SEG : values;
        unsigned char any = 0;
        for (int64_t j = s * SEG; j < s1; ++j) any |= static_cast<float>(u[j]) != 0.0f;
        mask[s] = any;
    }
}

extern "C" void showrender_segment_mask(int64_t values, int halves, const void* unit, unsigned char* mask,
                                        int threads) {
    if (halves) segment_mask(values, static_cast<const _Float16*>(unit), mask, threads);
    else segment_mask(values, static_cast<const float*>(unit), mask, threads);
}
"""

_I64, _PTR, _INT = ctypes.c_int64, ctypes.c_void_p, ctypes.c_int
_ARGTYPES = [_I64, _I64, _PTR, _PTR, _PTR, _INT, _PTR, _PTR, _INT, _INT]
_MASK_ARGTYPES = [_I64, _INT, _PTR, _PTR, _INT]
_SEG = 16  # pixels per segment of a mask
_ENTRY = None
_MASK = None
_PROBLEM: str | None = None


def _build():
    """The compiled entry point, built on first use (a second or two, once per machine)."""
    global _ENTRY, _MASK, _PROBLEM
    if _ENTRY is None and _PROBLEM is None:
        flags = (["-O3", "-fopenmp", "-march=native", "-ffp-contract=off"], ["-fopenmp"])
        _ENTRY, _PROBLEM = load_entry("showrender_fused_composite", [_SOURCE], *flags, "showrender_composite",
                                      _ARGTYPES)
        if _ENTRY is not None:  # the same library (cached by its sources): its second function
            _MASK, _PROBLEM = load_entry("showrender_fused_composite", [_SOURCE], *flags, "showrender_segment_mask",
                                         _MASK_ARGTYPES)
            if _MASK is None:
                _ENTRY = None
    return _ENTRY


def fused_composite_problem() -> str | None:
    """None when the fused composite is built (building it if needed), else why not, in one line."""
    if os.environ.get("SHOWRENDER_NO_FUSED_COMPOSITE"):
        return "SHOWRENDER_NO_FUSED_COMPOSITE is set"
    _build()
    return _PROBLEM


def segment_mask(unit: torch.Tensor) -> torch.Tensor | None:
    """(ceil(P / 16),) uint8: which runs of 16 pixels of a (..., 3) contribution hold anything
    but exact zeros (a beam lights part of the frame), for :func:`composite`; None where the
    fused composite is not available (the torch code reads every pixel)."""
    if unit.device.type != "cpu" or unit.dtype not in (torch.float32, torch.float16) or _build() is None \
            or os.environ.get("SHOWRENDER_NO_FUSED_COMPOSITE"):
        return None
    u = unit.contiguous()
    mask = torch.empty(-(-u.numel() // (3 * _SEG)), dtype=torch.uint8)
    _MASK(u.numel(), int(u.dtype == torch.float16), u.data_ptr(), mask.data_ptr(), torch.get_num_threads())
    return mask


def composite(units: Sequence[torch.Tensor], rgb: Sequence[Sequence[float]], base: torch.Tensor | None = None,
              shape: tuple[int, ...] | None = None, half: bool = False,
              masks: Sequence[torch.Tensor | None] | None = None) -> torch.Tensor:
    """``base + sum_k rgb[k] * units[k]``, a new float32 tensor (or, with ``half``, float16:
    the float32 sum clamped to +-65504 and rounded, as ``formats.exr.to_half`` makes it, without
    a float32 image in between).

    Args:
        units: K contributions, each (..., 3) of one shape, float32 or float16 (all alike).
        rgb: K (r, g, b) weights, one per unit.
        base: None (zero) or a float32 tensor of that shape.
        shape: the shape when there are neither units nor base (an all-black image).
        half: return float16.
        masks: per unit its :func:`segment_mask` or None: the runs of pixels it leaves at 0
            are skipped (exactly what adding them would give).
    """
    if len(units) != len(rgb) or (masks is not None and len(masks) != len(units)):
        raise ValueError(f"{len(units)} units and {len(rgb)} weights" + (f", {len(masks)} masks" if masks else ""))
    like = base if base is not None else (units[0] if units else None)
    if like is None:
        if shape is None:
            raise ValueError("no units, no base and no shape")
        return torch.zeros(shape, dtype=torch.float16 if half else torch.float32)
    shape, device = tuple(like.shape), like.device
    dtypes = {u.dtype for u in units}
    for u in units:
        if tuple(u.shape) != shape or u.device != device:
            raise ValueError(f"units of {shape} on {device} expected, found {tuple(u.shape)} on {u.device}")
    if base is not None and base.dtype != torch.float32:
        raise ValueError(f"a float32 base expected, found {base.dtype}")
    if not shape or shape[-1] != 3 or len(dtypes) > 1 or not dtypes <= {torch.float32, torch.float16}:
        raise ValueError(f"(..., 3) float32 or float16 units of one dtype expected, found {shape} {sorted(map(str, dtypes))}")
    entry = _build() if device.type == "cpu" and not os.environ.get("SHOWRENDER_NO_FUSED_COMPOSITE") else None
    if entry is None:
        out = base.clone() if base is not None else torch.zeros(shape, dtype=torch.float32, device=device)
        for u, w in zip(units, rgb):
            out.add_(u.float() * torch.tensor(w, dtype=torch.float32, device=device))
        return out.clamp_(-65504.0, 65504.0).half() if half else out
    keep = [u.contiguous() for u in units]  # alive (and contiguous) for the call
    base_c = base.contiguous() if base is not None else None
    addresses = torch.tensor([u.data_ptr() for u in keep], dtype=torch.int64)
    segs = -(-keep[0].numel() // (3 * _SEG)) if keep else 0
    masks = [m if m is not None and m.dtype == torch.uint8 and m.is_contiguous() and m.numel() == segs
             and m.device.type == "cpu" else None for m in (masks or [None] * len(keep))]
    mask_addresses = torch.tensor([m.data_ptr() if m is not None else 0 for m in masks], dtype=torch.int64)
    weights = torch.tensor([[float(c) for c in w] for w in rgb], dtype=torch.float32).reshape(-1)
    out = torch.empty(shape, dtype=torch.float16 if half else torch.float32)
    entry(out.numel(), len(keep), base_c.data_ptr() if base_c is not None else 0, addresses.data_ptr(),
          mask_addresses.data_ptr(), int(dtypes == {torch.float16}), weights.data_ptr(), out.data_ptr(), int(half),
          torch.get_num_threads())
    return out
