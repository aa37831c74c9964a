"""Distance maps (FORMATS.md ``lights[].shadow``): writing the one-channel ``Z`` EXR.

A map is ``(H, 2 H)`` float metres in the lat-long layout of
:mod:`showrender.kernel.shadow`, ``inf`` where nothing is hit. The baker
(:mod:`showrender.bake.mitsuba_bake`) and the importer
(:mod:`showrender.pipeline.venue_import`) both write through here; the
venue loader reads and validates them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from showrender.formats.exr import write_exr
from showrender.formats.registry import Format, registry

CHANNEL = "Z"


def write_distance_map(path: str | Path, distances: np.ndarray, half: bool = True,
                       attributes: Mapping[str, str] | None = None) -> Path:
    """Write a distance map ``(H, 2 H)`` metres (``inf`` = nothing hit) as a one-channel ``Z`` EXR, ZIP.

    Half keeps 11 significant bits: at most 4 mm off below 16 m and 8 mm
    below 32 m (docs/baking.md), below any sensible shadow bias. ``inf`` is
    stored as ``inf`` (the pass writer's clamp to 65504 would turn "nothing
    hit" into a wall 65 km away), and so is anything beyond half's range.
    Atomic (temporary file, then rename), like every EXR written here.
    """
    distances = np.asarray(distances, np.float32)
    if distances.ndim != 2 or distances.shape[1] != 2 * distances.shape[0]:
        raise ValueError(f"expected an (H, 2H) distance map, got {distances.shape}")
    if half:
        with np.errstate(over="ignore"):
            distances = distances.astype(np.float16)  # float16 goes through unclamped
    header = {key: str(value) for key, value in (attributes or {}).items()}
    return write_exr(path, distances[:, :, None], header=header, half=half, compression="zip", channels=CHANNEL)


registry("shadow").register(Format(
    "distance-map-exr", "a fixture position's lat-long distance map (FORMATS.md lights[].shadow): EXR, channel Z",
    (".exr",), write=write_distance_map))
