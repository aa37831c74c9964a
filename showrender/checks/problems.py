"""What a check finds: one :class:`Problem` per thing to fix, with where and how bad.

Times are show seconds (frame ``i`` is at ``i / fps``); ``frame`` is the
worst frame of the problem's range. ``measured`` and ``limit`` are in the
unit of the check (lux, a fraction of pixels, stops, flashes per second,
seconds, a DMX value...), named in ``unit`` and in ``message``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

SEVERITIES = ("info", "warning", "error")

# Every kind a check can report (docs/checks.md).
KINDS = (
    "unlit_mark", "dark_stage", "face_overexposure", "overexposure", "flash", "red_flash",
    "live_move", "dmx_gap", "unpatched_data", "reserved_value", "no_data", "never_lit",
)

# The keys of one problem in the JSON report, in order (the schema).
JSON_KEYS = ("kind", "severity", "cue", "start_s", "end_s", "fixture", "mark", "measured", "limit", "frame")


@dataclass
class Problem:
    """One problem. ``message`` is the sentence people read; ``detail`` holds
    what the HTML report draws (pixel boxes, contributions) and is not in JSON."""

    kind: str
    severity: str
    cue: str | None
    start_s: float
    end_s: float
    message: str
    fixture: str | None = None
    mark: str | None = None
    measured: float | None = None
    limit: float | None = None
    frame: int | None = None
    unit: str = ""
    detail: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown problem kind {self.kind!r}")
        if self.severity not in SEVERITIES:
            raise ValueError(f"unknown severity {self.severity!r}")

    def to_json(self) -> dict:
        """Exactly :data:`JSON_KEYS`."""
        return {k: getattr(self, k) for k in JSON_KEYS}


def severity_rank(severity: str) -> int:
    return SEVERITIES.index(severity)


def bridge(mask, window) -> "np.ndarray":
    """``mask`` (F,) bool with each gap of False shorter than ``window`` (F,) int frames at its
    frames filled in: the dark frames between a strobe's pulses do not end a run."""
    import numpy as np

    mask = np.asarray(mask, bool).copy()
    on = np.flatnonzero(mask)
    if on.size < 2:
        return mask
    gaps = np.flatnonzero(np.diff(on) > 1)
    for g in gaps:
        a, b = on[g] + 1, on[g + 1]  # the gap [a, b)
        if b - a < int(np.max(window[a - 1:b + 1])):
            mask[a:b] = True
    return mask


def frame_runs(mask, cue_of_frame) -> list[tuple[int, int]]:
    """``[start, stop)`` runs of consecutive True frames, split where the cue changes.

    Args:
        mask: (F,) bool numpy array.
        cue_of_frame: (F,) int numpy array, the cue span index of each frame.
    """
    import numpy as np

    mask = np.asarray(mask, bool)
    if not mask.any():
        return []
    cue = np.asarray(cue_of_frame)
    edges = np.flatnonzero(np.diff(mask.astype(np.int8)) | (np.diff(cue) != 0)) + 1
    bounds = np.concatenate([[0], edges, [mask.size]])
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if mask[a]]
