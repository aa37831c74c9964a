"""One way for the tests to compare images, and one table of tolerances per dtype.

:func:`compare_images` measures two linear HDR images of the same shape
(``(..., H, W, C)`` or ``(H, W)``, numpy or torch) the ways the tests judge
them: PSNR, the energy ratio, the worst pixel, and the fraction of pixels
off by more than a threshold, as OpenImageIO's test suite judges images
(``idiff -fail T -failpercent P -hardfail H``: an image fails when more than
P % of its pixels differ by more than T, or any one by more than H).
Differences are taken in one of two spaces, said in every message:

- ``"tonemapped"``: x / (1 + x) per channel, so a PSNR of an HDR image
  means the same at any exposure (peak 1);
- ``"peak"``: linear differences divided by the reference's peak.

:data:`TOLERANCES` is the (rtol, atol) of one dtype for results that should
agree to rounding (batched against one by one, cached against uncached):
atol is a fraction of the reference's peak, so the table holds for images
of any brightness. :func:`assert_images_close` applies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tolerance:
    rtol: float
    atol: float  # a fraction of the reference's peak


# From each dtype's machine epsilon (float16 9.8e-4, bfloat16 7.8e-3, float32
# 1.2e-7, float64 2.2e-16) with room for the few roundings a render adds up.
TOLERANCES: dict[str, Tolerance] = {
    "float16": Tolerance(rtol=2e-3, atol=1e-6),
    "bfloat16": Tolerance(rtol=1.6e-2, atol=1e-5),
    "float32": Tolerance(rtol=1e-5, atol=1e-7),
    "float64": Tolerance(rtol=1e-12, atol=1e-14),
}


def tolerance(dtype) -> Tolerance:
    """The table's entry for a numpy or torch dtype (``torch.float16``, ``np.float32``, "float32")."""
    name = str(dtype).removeprefix("torch.")
    if name not in TOLERANCES:
        name = np.dtype(dtype).name
    return TOLERANCES[name]


def _array(image) -> np.ndarray:
    if hasattr(image, "detach"):  # a torch tensor, on any device
        image = image.detach().float().cpu().numpy()
    return np.asarray(image, dtype=np.float64)


@dataclass(frozen=True)
class Comparison:
    """How far ``ours`` is from ``reference``; differences in ``space`` (see the module)."""

    space: str
    psnr_db: float          # 10 log10(1 / MSE), peak 1 in that space; inf when equal
    energy: float           # sum(ours) / sum(reference), linear
    worst: float            # the largest difference of any pixel (its channels' largest)
    worst_pixel: tuple      # its index, (y, x) or (n, y, x)
    threshold: float
    fraction_over: float    # fraction of pixels whose difference is over the threshold

    def __str__(self) -> str:
        return (f"PSNR {self.psnr_db:.1f} dB ({self.space}), energy ratio {self.energy:.4f}, "
                f"{100 * self.fraction_over:.3f} % of pixels off by more than {self.threshold:g}, "
                f"worst {self.worst:.4g} at {tuple(int(i) for i in self.worst_pixel)}")

    def passes(self, max_fraction: float, hard_limit: float) -> bool:
        """OIIO's rule: at most ``max_fraction`` of pixels over the threshold, none over ``hard_limit``."""
        return self.fraction_over <= max_fraction and self.worst <= hard_limit


def compare_images(ours, reference, space: str = "tonemapped", threshold: float = 0.02) -> Comparison:
    """Compare two images of one shape (channels last; a 2-D array is one channel)."""
    a, b = _array(ours), _array(reference)
    if a.shape != b.shape:
        raise ValueError(f"images of different shapes: {a.shape} and {b.shape}")
    if a.ndim == 2:
        a, b = a[..., None], b[..., None]
    if space == "tonemapped":
        da, db = a / (1 + a), b / (1 + b)
    elif space == "peak":
        peak = float(np.abs(b).max()) or 1.0
        da, db = a / peak, b / peak
    else:
        raise ValueError(f"unknown space {space!r} (tonemapped or peak)")
    diff = np.abs(da - db)
    mse = float(np.mean(diff ** 2))
    per_pixel = diff.max(axis=-1)
    total = float(b.sum())
    return Comparison(
        space=space,
        psnr_db=math.inf if mse == 0 else 10 * math.log10(1.0 / mse),
        energy=float(a.sum()) / total if total else (1.0 if float(a.sum()) == 0 else math.inf),
        worst=float(per_pixel.max()),
        worst_pixel=np.unravel_index(int(per_pixel.argmax()), per_pixel.shape),
        threshold=threshold,
        fraction_over=float((per_pixel > threshold).mean()),
    )


def assert_images_close(ours, reference, dtype=None) -> None:
    """Equal to rounding for ``dtype`` (default: that of ``ours``), by :data:`TOLERANCES`."""
    tol = tolerance(dtype if dtype is not None else ours.dtype)
    a, b = _array(ours), _array(reference)
    np.testing.assert_allclose(a, b, rtol=tol.rtol, atol=tol.atol * float(np.abs(b).max()),
                               err_msg=str(compare_images(a, b, "peak", threshold=tol.rtol)))
