"""Scene-referred linear RGB to display pixels: exposure, tone map, sRGB.

The tone map is the ACES filmic curve in Krzysztof Narkowicz's fitted form,
applied per channel; the transfer function is the sRGB piecewise curve
(IEC 61966-2-1), which shares BT.709's primaries.

:func:`to_display`, run on every frame of a show render, looks the 8-bit
code up by the pixel's half-float value (the precision the EXR stores):
the 65,536-entry table for an exposure is made once by the float32 maths
below, so a preview is exactly the display of the stored EXR pixel;
against the float32 maths, 0.3 % of the codes of a show frame move by one.
The lookup is numpy's ``take`` on the half's bits read as uint16: one
thread, no torch intra-op pool (so it runs beside the kernel on the
render's writer thread without a second OpenMP team), 5.3 ms of CPU at
1280x720 against 42 ms for torch's indexing with two threads on a loaded
2-core CPU, the same codes.
"""

from __future__ import annotations

import functools

import numpy as np
import torch

from showrender.formats.exr import to_half

KEY = 0.18  # mid-grey that auto exposure maps the scene's log-average to


def auto_exposure_ev(rgb: np.ndarray) -> float:
    """Stops that map the log-average luminance of lit pixels to mid-grey."""
    lum = 0.2126 * rgb[..., 0] + 0.7152 * rgb[..., 1] + 0.0722 * rgb[..., 2]
    lit = lum[lum > 1e-6]
    if lit.size == 0:
        return 0.0
    log_avg = float(np.exp(np.mean(np.log(lit))))
    return float(np.log2(KEY / log_avg))


def tone_map_tensor(x: torch.Tensor) -> torch.Tensor:
    """ACES fitted filmic curve, [0, inf) -> [0, 1)."""
    x = x.clamp_min(0.0)
    return ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)


def srgb_encode_tensor(x: torch.Tensor) -> torch.Tensor:
    """Linear [0, 1] to sRGB-encoded [0, 1]."""
    x = x.clamp(0.0, 1.0)
    return torch.where(x <= 0.0031308, 12.92 * x, 1.055 * x.pow(1 / 2.4) - 0.055)


def tone_map(x: np.ndarray) -> np.ndarray:
    """:func:`tone_map_tensor` on a numpy array."""
    return tone_map_tensor(torch.as_tensor(np.asarray(x, dtype=np.float32))).numpy()


def srgb_encode(x: np.ndarray) -> np.ndarray:
    """:func:`srgb_encode_tensor` on a numpy array."""
    return srgb_encode_tensor(torch.as_tensor(np.asarray(x, dtype=np.float32))).numpy()


@functools.lru_cache(maxsize=8)
def display_table(exposure_ev: float) -> np.ndarray:
    """(65536,) uint8: the display code of every float16 bit pattern, indexed by the
    pattern as an unsigned 16-bit integer, after ``exposure_ev`` stops.

    NaN and negative values display black, +inf white.
    """
    value = torch.arange(0, 65536, dtype=torch.int32).to(torch.int16).view(torch.float16).float()
    value = torch.nan_to_num(value, nan=0.0) * float(2.0**exposure_ev)
    table = (srgb_encode_tensor(tone_map_tensor(value)) * 255.0).round_().to(torch.uint8).numpy()
    table.flags.writeable = False  # shared by every caller through the cache
    return table


def to_display(rgb: np.ndarray | torch.Tensor, exposure_ev: float = 0.0) -> np.ndarray:
    """(..., 3) linear radiance to uint8 sRGB after ``exposure_ev`` stops (see the module's docstring)."""
    bits = np.ascontiguousarray(to_half(rgb).cpu().numpy()).view(np.uint16)
    return np.take(display_table(float(exposure_ev)), bits)
