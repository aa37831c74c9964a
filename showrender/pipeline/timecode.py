"""SMPTE timecode of a frame index: one function for every place a render writes one.

The caption, the contact sheet, the manifest, the EXR's ``showrender:timecode``
string and its standard ``timeCode`` attribute all come from
:func:`frame_timecode`, so a person reading any of them sees the same timecode.

- Up to 30 fps (24, 25, 30): ``HH:MM:SS:FF``, non-drop, FF from 0 to rate - 1.
- Above 30 fps (48, 50, 60): SMPTE 12M counts at most 30 frame numbers a second,
  so the count runs at 1/k of the rate (k = 2 at 50 and 60 fps) and ``.N`` names
  the frame within its group: ``00:00:01:22.1`` is frame 45 of its second at 60
  fps, the second of the pair numbered 22. The EXR ``timeCode`` stores the same:
  frame 22 with the field bit set (the bit 12M gives the second of a pair).
- 29.97 and 59.94 (30000/1001, 60000/1001): **drop-frame**, ``HH:MM:SS;FF``:
  frame numbers 0 and 1 are skipped at the start of every minute except each
  tenth, so the timecode keeps to the clock (an hour of frames reads
  01:00:00;00). 23.976 stays non-drop: SMPTE defines no drop-frame for it.
- Hours wrap at 24, as SMPTE 12M's do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from showrender.errors import ShowrenderError

# drop-frame rates: nominal whole rate -> frame numbers dropped each minute
_DROP = {30: 2, 60: 4}


def nominal_rate(fps: float) -> tuple[int, bool]:
    """The whole frame rate timecode counts at, and whether it is drop-frame (29.97, 59.94)."""
    whole = max(1, round(fps))
    ntsc = abs(fps - round(fps)) > 1e-6 and abs(fps * 1.001 - round(fps * 1.001)) < 2e-3
    if ntsc:
        whole = round(fps * 1.001)
    return whole, ntsc and whole in _DROP


def group_size(rate: int) -> int:
    """Frames per SMPTE 12M frame number: 1 up to 30 fps, ceil(rate / 30) above."""
    return max(1, math.ceil(rate / 30))


@dataclass(frozen=True)
class Timecode:
    """A frame's timecode: ``frames`` is SMPTE 12M's frame number (0..29), ``sub`` the
    frame within its group above 30 fps (0..k-1; always 0 at 30 fps and below)."""

    hours: int
    minutes: int
    seconds: int
    frames: int
    rate: int
    drop_frame: bool = False
    sub: int = 0

    def __str__(self) -> str:
        sep = ";" if self.drop_frame else ":"
        text = f"{self.hours:02d}:{self.minutes:02d}:{self.seconds:02d}{sep}{self.frames:02d}"
        return text + (f".{self.sub}" if group_size(self.rate) > 1 else "")

    @property
    def smpte_frame(self) -> tuple[int, bool]:
        """The EXR/SMPTE 12M frame number and field bit (set on the second of a pair)."""
        return self.frames, group_size(self.rate) == 2 and self.sub == 1


def frame_timecode(frame: int, fps: float) -> Timecode:
    """The timecode of frame ``frame`` (0 at 00:00:00:00) at ``fps``."""
    if frame < 0:
        raise ValueError(f"frame {frame} < 0")
    rate, drop = nominal_rate(fps)
    n = frame
    if drop:
        d = _DROP[rate]
        per_10min = 600 * rate - 9 * d
        per_min = 60 * rate - d
        tens, rest = divmod(n, per_10min)
        n += 9 * d * tens + (d * ((rest - d) // per_min) if rest > d else 0)
    s, ff = divmod(n, rate)
    k = group_size(rate)
    return Timecode(s // 3600 % 24, s // 60 % 60, s % 60, ff // k, rate, drop, ff % k)


def timecode(frame: int, fps: float) -> str:
    """``HH:MM:SS:FF`` (``;FF`` drop-frame) of ``frame``: see :func:`frame_timecode`."""
    return str(frame_timecode(frame, fps))


def timecode_frame(text: str, fps: float) -> int:
    """The frame index of ``HH:MM:SS:FF`` (``;FF`` drop-frame, ``FF.N`` above 30 fps, a bare
    ``FF`` meaning ``FF.0``) at ``fps``: the inverse of :func:`timecode`."""
    parts = text.strip().replace(";", ":").split(":")
    last = parts[-1].split(".") if parts else []
    try:
        if len(parts) != 4 or len(last) > 2:
            raise ValueError
        h, m, s = (int(p) for p in parts[:3])
        f, sub = int(last[0]), int(last[1]) if len(last) == 2 else 0
    except ValueError:
        raise ShowrenderError(f"timecode {text!r}: expected HH:MM:SS:FF") from None
    rate, drop = nominal_rate(fps)
    k = group_size(rate)
    numbers = math.ceil(rate / k)
    if min(h, m, s, f, sub) < 0 or m > 59 or s > 59 or f >= numbers or sub >= k:
        pairs = f" and .0-.{k - 1} for the frame within each number (SMPTE 12M above 30 fps)" if k > 1 else ""
        raise ShowrenderError(f"timecode {text!r} at {fps:g} fps: expected minutes and seconds 0-59, "
                              f"frames 0-{numbers - 1}{pairs}")
    ff = f * k + sub
    if ff >= rate:
        raise ShowrenderError(f"timecode {text!r}: at {fps:g} fps a second has {rate} frames")
    n = (h * 3600 + m * 60 + s) * rate + ff
    if drop:
        d = _DROP[rate]
        if s == 0 and ff < d and m % 10:
            raise ShowrenderError(f"timecode {text!r}: at {fps:g} fps (drop-frame) frame numbers 0-{d // k - 1} "
                                  f"of minute {m} do not exist; the minute starts at {d // k:02d}")
        minutes = h * 60 + m
        n -= d * (minutes - minutes // 10)
    return n
