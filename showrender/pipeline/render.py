"""Rendering looks: the public Python entry points."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from showrender.errors import ShowrenderError
from showrender.kernel.relight import relight
from showrender.model.look import Look
from showrender.model.show import FOG_SCALES
from showrender.pipeline.device import resolve_device
from showrender.pipeline.looks import active_lights, as_look, beam_params, fog_params, light_slots
from showrender.pipeline.venue import Venue
from showrender.pipeline.venue import load_venue as _load_venue

DEFAULT_FOG_STEPS = 8
MAX_FOG_STEPS = 256


def load_venue(path: str | Path) -> Venue:
    """Load a venue folder (``venue.json`` and its EXR passes)."""
    return _load_venue(path)


def render_looks(
    venue: Venue | str | Path,
    looks: Sequence[Look | dict | str | Path],
    device: str | torch.device = "cpu",
    fog_steps: int | None = None,
    seed: int = 0,
    batch: int | None = None,
    compile: bool = False,
    fog_scale: float = 1.0,
) -> np.ndarray:
    """Render N looks in batched kernel calls.

    Args:
        venue: a loaded Venue or a venue folder.
        looks: Look objects, parsed look JSON objects or look file paths.
        device: "cpu", "cuda", "cuda:N" or "auto".
        fog_steps: ray-march steps inside each beam (default 8).
        seed: fixes the per-pixel jitter of the fog march.
        batch: looks per kernel call (default: all, up to 16).
        compile: fuse the fog march with torch.compile (for many frames;
            the first call in a process pays some seconds of compilation).
        fog_scale: march the fog at this fraction of the width and height
            (1, 0.5 or 0.25) and upsample it guided by the depth
            (``kernel/upsample.py``).

    Returns:
        (N, H, W, 3) float32 linear radiance.
    """
    venue = venue if isinstance(venue, Venue) else _load_venue(venue)
    looks = [as_look(look) for look in looks]
    steps = DEFAULT_FOG_STEPS if fog_steps is None else int(fog_steps)
    if not 0 <= steps <= MAX_FOG_STEPS:
        raise ShowrenderError(f"fog steps must be in 0..{MAX_FOG_STEPS}, found {steps}")
    fog_step = fog_step_of(fog_scale)
    dev = resolve_device(device)
    out = np.zeros((len(looks), venue.height, venue.width, 3), dtype=np.float32)
    batch = batch or min(16, max(1, len(looks)))
    with torch.inference_mode():
        for start in range(0, len(looks), batch):
            chunk = looks[start : start + batch]
            index = active_lights(venue, chunk)
            if not index:
                continue  # every light off: black
            slots = light_slots(venue, chunk, index)  # a light with a prism: a beam per facet
            beams, gobo_names = beam_params(venue, chunk, slots, dev)
            fog = fog_params(chunk, dev)
            scene = venue.scene(dev, steps if fog is not None else 0, seed, [light for light, _ in slots], fog_step)
            if gobo_names:
                scene.gobos = venue.gobo_stack(gobo_names, dev)
            images = relight(scene, beams, fog, steps=steps, compiled=compile)
            out[start : start + len(chunk)] = images.cpu().numpy()
    return out


def render_look(
    venue: Venue | str | Path,
    look: Look | dict | str | Path,
    device: str | torch.device = "cpu",
    fog_steps: int | None = None,
    seed: int = 0,
    fog_scale: float = 1.0,
) -> np.ndarray:
    """Render one look; returns (H, W, 3) float32 linear radiance."""
    return render_looks(venue, [look], device=device, fog_steps=fog_steps, seed=seed, fog_scale=fog_scale)[0]


def fog_step_of(fog_scale: float) -> int:
    """Pixels between fog samples for a ``fog_scale`` of 1, 0.5 or 0.25 (``model.show.FOG_SCALES``)."""
    if float(fog_scale) in FOG_SCALES:
        return round(1.0 / float(fog_scale))
    raise ShowrenderError(f"fog scale must be one of {', '.join(f'{s:g}' for s in FOG_SCALES)}, found {fog_scale:g}")


def save_exr(path: str | Path, image: np.ndarray, full_float: bool = False, compression: str = "zip") -> Path:
    """Write a linear (H, W, 3) image as an EXR (half float unless ``full_float``)."""
    from showrender.formats.exr import write_exr

    return write_exr(path, np.asarray(image), half=not full_float, compression=compression)


def save_preview(path: str | Path, image: np.ndarray, exposure_ev: float | str = "auto") -> Path:
    """Write a display preview PNG of a linear (H, W, 3) image.

    ``exposure_ev`` is stops of exposure before the tone map, or ``"auto"``
    (the log-average brought to mid-grey), as ``showrender still --png``.
    """
    from showrender.formats.display_image import write_png
    from showrender.pipeline.display import auto_exposure_ev, to_display

    image = np.asarray(image)
    ev = auto_exposure_ev(image) if exposure_ev == "auto" else float(exposure_ev)
    return write_png(path, to_display(image, ev))
