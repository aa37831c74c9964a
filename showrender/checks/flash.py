"""Flash safety: WCAG 2.x success criterion 2.3.1 general and red flashes (pure torch).

Definitions (WCAG 2.2, "general flash and red flash thresholds"; the
broadcast guidance of ITU-R BT.1702 is the same test with the area taken
as a quarter of the whole screen):

- **Relative luminance** ``L = 0.2126 R + 0.7152 G + 0.0722 B`` of linear
  sRGB components in [0, 1] (here: the frame after the show's exposure and
  the tone map, i.e. what the display shows, before the sRGB encoding that
  the definition's formula undoes).
- **Transition**: the change in L between adjacent peaks and valleys of L
  over time. A **general flash** is a pair of opposing transitions each of
  at least 0.1 (10 % of the maximum, 1.0) where the darker state is below
  0.8. Peaks and valleys are found per pixel with a hysteresis of that same
  0.1: a reversal smaller than 0.1 does not end a transition (so sensor or
  render noise does not split one transition into several).
- **Red flash**: a pair of opposing transitions involving a saturated red;
  WCAG 2.2's working definition (after ISO 9241-391): a transition to or from
  a state with ``R / (R + G + B) >= 0.8`` whose two states differ by more than
  0.2 in CIE 1976 u'v' chromaticity. Black has no chromaticity; a pixel with
  L below 1e-4 is taken at the D65 white point, so a red strobe on black
  counts (it is the classic red flash).
- **Too many**: more than three flashes (six transitions) in any one-second
  period...
- **...over a large enough area**: flashing concurrently over more than
  0.006 sr within any 10 degree visual field, i.e. more than 25 % of any
  10 degree field; WCAG's note: a 341 x 256 rectangle of a 1024 x 768
  screen, a third of the width by a third of the height. Here: a pixel
  "flashes" at a frame when it counts more than six transitions in the
  second ending at that frame; the frame fails when the flashing pixels
  cover more than ``area_fraction`` of some window of a third of the
  frame's width and height (``window="wcag"``) or of the whole frame
  (``window="screen"``, ITU-R BT.1702).

:class:`FlashAnalyzer` is fed the frames in order and keeps, per pixel,
the state of its current transition and a one-second ring of transition
events, so hours of frames stream through in constant memory.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

LUMA = (0.2126, 0.7152, 0.0722)
_XYZ = ((0.4124, 0.3576, 0.1805), (0.2126, 0.7152, 0.0722), (0.0193, 0.1192, 0.9505))  # linear sRGB -> XYZ
D65_UV = (0.19784, 0.46832)


def relative_luminance(rgb: torch.Tensor) -> torch.Tensor:
    """(..., 3) linear sRGB in [0, 1] -> (...) WCAG relative luminance."""
    return rgb @ torch.tensor(LUMA, dtype=rgb.dtype, device=rgb.device)


def chromaticity_uv(rgb: torch.Tensor, dark: float = 1e-4) -> torch.Tensor:
    """(..., 3) linear sRGB -> (..., 2) CIE 1976 u'v'; pixels with Y < ``dark`` at D65."""
    xyz = rgb @ torch.tensor(_XYZ, dtype=rgb.dtype, device=rgb.device).T
    den = xyz[..., 0] + 15.0 * xyz[..., 1] + 3.0 * xyz[..., 2]
    ok = (xyz[..., 1] >= dark) & (den > 0)
    den = torch.where(ok, den, torch.ones_like(den))
    u = torch.where(ok, 4.0 * xyz[..., 0] / den, torch.full_like(den, D65_UV[0]))
    v = torch.where(ok, 9.0 * xyz[..., 1] / den, torch.full_like(den, D65_UV[1]))
    return torch.stack([u, v], dim=-1)


def red_ratio(rgb: torch.Tensor) -> torch.Tensor:
    """(..., 3) -> (...) R / (R + G + B), 0 for black."""
    s = rgb.sum(-1)
    return torch.where(s > 0, rgb[..., 0] / s.clamp_min(1e-12), torch.zeros_like(s))


@dataclass
class FlashFrame:
    """One frame's verdict: ``failing`` when the area rule is broken; ``area`` the largest
    window fraction covered by flashing pixels, ``flashes`` the most flashes in the last
    second of any pixel in that area."""

    failing: bool
    area: float
    flashes: float
    mask: torch.Tensor | None = None
    events: float = 0.0  # fraction of pixels with a new transition at this frame


class _Ring:
    def __init__(self, window: int, pixels: int, device):
        self.events = torch.zeros((window, pixels), dtype=torch.int16, device=device)
        self.count = torch.zeros(pixels, dtype=torch.int16, device=device)
        self.k = 0
        self.busy = [False] * window  # which slots hold any event: a held frame costs nothing

    def push(self, new: torch.Tensor | None) -> None:
        if self.busy[self.k]:
            self.count -= self.events[self.k]
        if new is None or not bool(new.any()):
            if self.busy[self.k]:
                self.events[self.k].zero_()
            self.busy[self.k] = False
        else:
            self.events[self.k] = new.to(torch.int16)
            self.count += self.events[self.k]
            self.busy[self.k] = True
        self.k = (self.k + 1) % self.events.shape[0]

    @property
    def empty(self) -> bool:
        """No event in the last second: every count is 0."""
        return not any(self.busy)


class FlashAnalyzer:
    """Streaming general and red flash test over frames of one size.

    Args:
        height, width: frame size in pixels.
        fps: frames per second (the one-second window is ``round(fps)`` frames).
        max_flashes: more than this many flashes (pairs of transitions) in a second fails.
        luminance_change, dark_limit: the general flash's 0.1 and 0.8.
        red_ratio_limit, red_chroma_change: the red flash's 0.8 and 0.2.
        area_fraction, window: the area rule (module docstring).
    """

    def __init__(self, height: int, width: int, fps: float, max_flashes: int = 3, luminance_change: float = 0.1,
                 dark_limit: float = 0.8, red_ratio_limit: float = 0.8, red_chroma_change: float = 0.2,
                 area_fraction: float = 0.25, window: str = "wcag", device="cpu"):
        self.h, self.w = height, width
        self.window = max(1, int(round(fps)))
        self.limit = 2 * max_flashes  # transitions
        self.theta, self.dark = luminance_change, dark_limit
        self.red_limit, self.red_change = red_ratio_limit, red_chroma_change
        self.area_fraction = area_fraction
        if window == "wcag":
            self.box = (max(1, round(height / 3)), max(1, round(width / 3)))
        else:
            self.box = (height, width)
        p = height * width
        self.started = False
        self.lo = torch.zeros(p, device=device)  # anchor (valley or peak the transition started from)
        self.ext = torch.zeros(p, device=device)  # the extreme reached by the current transition
        self.dir = torch.zeros(p, dtype=torch.int8, device=device)
        self.counted = torch.zeros(p, dtype=torch.bool, device=device)
        self.uv = torch.zeros((p, 2), device=device)
        self.red = torch.zeros(p, dtype=torch.bool, device=device)
        self.red_started = False
        self.general = _Ring(self.window, p, device)
        self.redring = _Ring(self.window, p, device)

    def step(self, rgb: torch.Tensor | None) -> tuple[FlashFrame, FlashFrame]:
        """Feed the next frame ((H, W, 3) display-linear RGB in [0, 1]), or None for a frame
        equal to the previous one. Returns the (general, red) verdicts for this frame."""
        if rgb is None and not self.started:
            raise ValueError("the first frame must be given")
        if rgb is None:
            self.general.push(None)
            self.redring.push(None)
            ge = re = 0.0
        else:
            x = rgb.reshape(-1, 3).float()
            g, r = self._luminance_events(relative_luminance(x)), self._red_events(x)
            self.general.push(g)
            self.redring.push(r)
            ge, re = float(g.float().mean()), float(r.float().mean())
        general, red = self._verdict(self.general), self._verdict(self.redring)
        general.events, red.events = ge, re
        return general, red

    def _luminance_events(self, x: torch.Tensor) -> torch.Tensor:
        if not self.started:
            self.lo, self.ext = x.clone(), x.clone()
            self.started = True
            return torch.zeros_like(self.counted)
        t = self.theta
        d = self.dir
        # undecided pixels: lo = min and ext = max seen so far
        und = d == 0
        start_up = und & (x - self.lo >= t)
        start_dn = und & ~start_up & (self.ext - x >= t)
        lo = torch.where(und & ~start_up & ~start_dn, torch.minimum(self.lo, x), self.lo)
        ext = torch.where(und & ~start_up & ~start_dn, torch.maximum(self.ext, x), self.ext)
        lo = torch.where(start_dn, self.ext, lo)
        # running transitions extend, or reverse by at least t
        up, dn = d == 1, d == -1
        ext = torch.where((up & (x > ext)) | (dn & (x < ext)), x, ext)
        rev_dn = up & (ext - x >= t)
        rev_up = dn & (x - ext >= t)
        rev = rev_dn | rev_up
        lo = torch.where(rev, ext, lo)
        new_run = rev | start_up | start_dn
        ext = torch.where(new_run, x, ext)
        d = torch.where(start_up | rev_up, torch.ones_like(d), d)
        d = torch.where(start_dn | rev_dn, -torch.ones_like(d), d)
        counted = self.counted & ~new_run
        event = (d != 0) & ~counted & ((ext - lo).abs() >= t) & (torch.minimum(lo, ext) < self.dark)
        self.lo, self.ext, self.dir, self.counted = lo, ext, d, counted | event
        return event

    def _red_events(self, x: torch.Tensor) -> torch.Tensor:
        red = red_ratio(x) >= self.red_limit
        if self.red_started and not bool((red | self.red).any()):
            # No saturated red now or at the last event: no pixel can have a red
            # transition, and nothing stored changes (most frames of most shows).
            return torch.zeros_like(red)
        uv = chromaticity_uv(x)
        if not self.red_started:
            self.uv, self.red, self.red_started = uv, red, True
            return torch.zeros_like(red)
        event = (red | self.red) & ((uv - self.uv).norm(dim=-1) > self.red_change)
        self.uv = torch.where(event[:, None], uv, self.uv)
        self.red = torch.where(event, red, self.red)
        return event

    def _verdict(self, ring: _Ring) -> FlashFrame:
        if ring.empty:
            return FlashFrame(False, 0.0, 0.0)
        count = ring.count
        most = int(count.max())
        if most <= self.limit:
            return FlashFrame(False, 0.0, most / 2.0)
        mask = (count > self.limit).reshape(self.h, self.w)
        best = float(box_max(mask, self.box)) / (self.box[0] * self.box[1])
        return FlashFrame(best > self.area_fraction, best, float(count[mask.reshape(-1)].max()) / 2.0, mask)


def box_max(mask: torch.Tensor, box: tuple[int, int]) -> torch.Tensor:
    """The most True pixels of (H, W) ``mask`` inside any (kh, kw) window wholly within it
    (a 0-d int64 tensor), from an integral image: the same windows as a stride-1 box filter,
    exact counts, and O(H W) whatever the window's size."""
    kh, kw = box
    s = torch.zeros((mask.shape[0] + 1, mask.shape[1] + 1), dtype=torch.int64, device=mask.device)
    s[1:, 1:] = mask.to(torch.int64).cumsum(0).cumsum(1)
    window = s[kh:, kw:] - s[:-kh, kw:] - s[kh:, :-kw] + s[:-kh, :-kw]
    return window.max()
