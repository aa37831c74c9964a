"""Image checks on a reduced-resolution render of every frame: clipping and flashes.

The venue is reduced by an integer factor ``k = round(1 / scale)`` (default
scale 1/4: a quarter of the width and height) as ``showrender render
--scale`` does: each reduced pixel's pass radiance is the mean of its k x k
block, its position and hit mask those of the block's centre pixel.
Frames are composed from one-light renders made through
:func:`showrender.pipeline.render.render_looks` (the same kernel and venue
cache as ``showrender render``; see :class:`FrameComposer`); runs of equal
frames are composed once and stepped through the flash test as repeats.

Display: ``tone_map(rgb * 2**exposure_ev)`` (pipeline.display), the linear
light a display shows. A pixel *clips* when any channel of its 8-bit PNG
value would be 255, i.e. its exposed value is at least :data:`CLIP_LINEAR`
(found once from :func:`~showrender.pipeline.display.to_display`).
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import torch

from showrender.checks.config import FlashConfig, ImagesConfig, OverexposureConfig
from showrender.checks.flash import FlashAnalyzer
from showrender.checks.problems import Problem, bridge, frame_runs
from showrender.checks.states import ShowStates
from showrender.model.look import Look
from showrender.pipeline.display import to_display
from showrender.pipeline.display import tone_map_tensor as tone_map_t
from showrender.pipeline.render import render_looks
from showrender.pipeline.venue import Venue


def _clip_linear() -> float:
    lo, hi = 0.0, 1000.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if to_display(np.array([mid], np.float32))[0] >= 255:
            hi = mid
        else:
            lo = mid
    return hi


CLIP_LINEAR = _clip_linear()  # the smallest exposed linear value whose PNG channel is 255


def reduce_venue(venue: Venue, scale: float) -> tuple[Venue, int]:
    """The venue at 1/k of its resolution, ``k = round(1 / scale)`` (the renderer's draft
    reduction, :func:`showrender.pipeline.show_render.scale_venue`), and k."""
    from showrender.pipeline.show_render import scale_venue

    k = max(1, int(round(1.0 / scale)))
    k = min(k, venue.width, venue.height)
    return scale_venue(venue, 1.0 / k), k


@dataclass
class ImageScan:
    """Per-frame image measures of a show.

    clipped: (F,) fraction of clipped pixels.
    highlight: (F,) fraction of the stage's pixels at or above the highlight level (washed out).
    clip_box: frame -> (x0, y0, x1, y1) full-resolution box of the clipped pixels (worst frames only).
    general, red: (F,) bool failing frames; *_area, *_flashes: (F,) float32 their measures.
    """

    clipped: np.ndarray
    general: np.ndarray
    general_area: np.ndarray
    general_flashes: np.ndarray
    red: np.ndarray
    red_area: np.ndarray
    red_flashes: np.ndarray
    general_events: np.ndarray
    red_events: np.ndarray
    factor: int
    rendered: int
    highlight: np.ndarray | None = None
    highlight_level: float = 0.6
    boxes: dict = field(default_factory=dict)
    small: Venue | None = None
    composer: object = None


def _box(mask: torch.Tensor, k: int):
    ys, xs = torch.nonzero(mask, as_tuple=True)
    if ys.numel() == 0:
        return None
    return (int(xs.min()) * k, int(ys.min()) * k, (int(xs.max()) + 1) * k, (int(ys.max()) + 1) * k)


class FrameComposer:
    """Frames of a show as sums of one-light renders.

    The kernel is linear in each light's ``intensity x colour`` (surface and
    fog terms alike, with the jitter fixed by the seed), so a frame is
    ``sum_l rgb_l * U_l`` where ``U_l`` is the render of light l alone at
    intensity 1 and white with the frame's beam geometry (direction, field,
    softness, gobo). Fades and strobes then cost no rendering at all; a move
    renders only the moving light's new positions. One-light renders are
    kept in an LRU cache of ``cache_size`` (float16).
    """

    def __init__(self, small: Venue, states: ShowStates, images: ImagesConfig, cache_size: int = 1024):
        self.small, self.states, self.images = small, states, images
        self.cache: OrderedDict[int, torch.Tensor] = OrderedDict()
        self.cache_size = cache_size
        self.rendered = 0
        geo: dict[tuple, int] = {}
        n = len(states.states)
        self.geo_of = np.zeros(n, dtype=np.int64)
        self.rgb = np.zeros((n, 3), dtype=np.float32)
        self.geo_look: list = [None]
        for u in range(1, n):
            s = states.states[u]
            light = states.fixtures[int(states.state_fixture[u])].light
            if light is None or light not in small.light_ids:
                continue
            unit = dataclasses.replace(s, intensity=1.0, color=(1.0, 1.0, 1.0))
            key = (light, unit)
            g = geo.get(key)
            if g is None:
                g = geo[key] = len(self.geo_look)
                self.geo_look.append(Look(name=f"unit{g}", lights={light: unit}, fog=states.fog))
            self.geo_of[u] = g
            self.rgb[u] = np.array(s.color, dtype=np.float32) * s.intensity

    def prefetch(self, rows: np.ndarray) -> None:
        """Render the one-light images ``rows`` (M, X) need that are not cached; those
        ``rows`` need stay cached (the cache grows past its size for one call if it must)."""
        used = [int(g) for g in np.unique(self.geo_of[rows]) if g]
        need = []
        for g in used:
            if g in self.cache:
                self.cache.move_to_end(g)
            else:
                need.append(g)
        for b0 in range(0, len(need), 64):
            part = need[b0:b0 + 64]
            rgb = render_looks(self.small, [self.geo_look[g] for g in part], device=self.images.device,
                               fog_steps=self.images.fog_steps, batch=16)
            self.rendered += len(part)
            for g, img in zip(part, torch.from_numpy(rgb)):
                self.cache[g] = img.half()
        while len(self.cache) > max(self.cache_size, len(used)):
            self.cache.popitem(last=False)

    def frame(self, row: np.ndarray) -> torch.Tensor:
        """(h, w, 3) linear radiance of the frame whose state row is ``row``."""
        out = torch.zeros((self.small.height, self.small.width, 3))
        for u in row:
            g = int(self.geo_of[u])
            if g:
                if g not in self.cache:
                    self.prefetch(np.array([[u]]))
                self.cache.move_to_end(g)
                out += self.cache[g].float() * torch.from_numpy(self.rgb[u])
        return out


def scan_images(venue: Venue, states: ShowStates, images: ImagesConfig, flash: FlashConfig,
                chunk: int = 512, progress=None, highlight_level: float = 0.6) -> ImageScan:
    """Every frame at reduced resolution through the clipping and flash measures (module docstring)."""
    small, k = reduce_venue(venue, images.scale)
    h, w = small.height, small.width
    n = states.frames
    gain = 2.0 ** states.exposure_ev
    analyzer = FlashAnalyzer(h, w, states.fps, flash.max_flashes, flash.luminance_change, flash.dark_limit,
                             flash.red_ratio, flash.red_chroma_change, flash.area_fraction, flash.window)
    out = ImageScan(np.zeros(n, np.float32), np.zeros(n, bool), np.zeros(n, np.float32), np.zeros(n, np.float32),
                    np.zeros(n, bool), np.zeros(n, np.float32), np.zeros(n, np.float32),
                    np.zeros(n, np.float32), np.zeros(n, np.float32), k, 0,
                    highlight=np.zeros(n, np.float32), highlight_level=highlight_level)
    composer = FrameComposer(small, states, images)
    stage = small.hit
    stage_pixels = max(1, int(stage.sum()))
    luma = torch.tensor((0.2126, 0.7152, 0.0722))
    with torch.inference_mode():
        prev = None
        clipped = highlight = 0.0
        for c0 in range(0, n, chunk):
            rows = states.index[c0: c0 + chunk]
            changed = np.ones(rows.shape[0], dtype=bool)
            changed[1:] = (rows[1:] != rows[:-1]).any(axis=1)
            if prev is not None:
                changed[0] = bool((rows[0] != prev).any())
            composer.prefetch(rows[changed])
            for i in range(rows.shape[0]):
                f = c0 + i
                display = None
                if changed[i]:
                    exposed = composer.frame(rows[i]) * gain
                    clipped = float((exposed.amax(-1) >= CLIP_LINEAR).float().mean())
                    display = tone_map_t(exposed)
                    highlight = float((((display @ luma) >= highlight_level) & stage).sum()) / stage_pixels
                out.clipped[f] = clipped
                out.highlight[f] = highlight
                g, r = analyzer.step(display)
                out.general[f], out.general_area[f], out.general_flashes[f] = g.failing, g.area, g.flashes
                out.red[f], out.red_area[f], out.red_flashes[f] = r.failing, r.area, r.flashes
                out.general_events[f], out.red_events[f] = g.events, r.events
                if g.failing and g.mask is not None:
                    out.boxes[("flash", f)] = _box(g.mask, k)
                if r.failing and r.mask is not None:
                    out.boxes[("red_flash", f)] = _box(r.mask, k)
            prev = rows[-1]
            if progress is not None:
                progress(min(n, c0 + chunk), n)
    out.rendered = composer.rendered
    out.small = small
    out.composer = composer
    return out


def frame_image(scan: ImageScan, states: ShowStates, frame: int) -> torch.Tensor:
    """(h, w, 3) reduced linear radiance of ``frame``, from the scan's one-light renders."""
    with torch.inference_mode():
        return scan.composer.frame(states.index[frame])


def clip_box(scan: ImageScan, states: ShowStates, frame: int):
    """Full-resolution box of the clipped pixels of ``frame``."""
    mask = frame_image(scan, states, frame) * 2.0 ** states.exposure_ev
    return _box(mask.amax(-1) >= CLIP_LINEAR, scan.factor)


def _event_window(states: ShowStates) -> np.ndarray:
    """(F,) frames: gaps shorter than this between two runs of a frame problem make one event
    (a strobe's period, and at least a second: flicker programmed as levels, a chase)."""
    return np.maximum(states.strobe_window(), max(1, int(round(states.fps))))


def _runs_over(measure: np.ndarray, limit: float, states: ShowStates) -> list[tuple[int, int, int]]:
    """``[start, stop)`` runs of frames whose ``measure`` (F,) exceeds ``limit``, gaps shorter
    than a strobe's period or a second bridged (:func:`_event_window`), split per cue, each with
    its worst frame: the one loop of the clipping and the washed-out checks."""
    over = bridge(measure > limit, _event_window(states))
    return [(a, b, a + int(np.argmax(measure[a:b]))) for a, b in frame_runs(over, states.cue_of_frame())]


def overexposure(scan: ImageScan, states: ShowStates, cfg: OverexposureConfig, images: ImagesConfig) -> list[Problem]:
    """Frames whose clipped fraction exceeds ``max_clipped_fraction``: one problem per run per cue."""
    if not cfg.enabled:
        return []
    out = []
    for a, b, worst in _runs_over(scan.clipped, cfg.max_clipped_fraction, states):
        box = clip_box(scan, states, worst)
        out.append(Problem(
            "overexposure", cfg.severity, states.cue_name(a), a / states.fps, b / states.fps,
            f"{100 * scan.clipped[worst]:.1f} % of the frame clips at {states.exposure_ev:+g} EV "
            f"(limit {100 * cfg.max_clipped_fraction:g} %), worst at frame {worst}"
            + (f", pixels x {box[0]}..{box[2]}, y {box[1]}..{box[3]}" if box else ""),
            measured=round(float(scan.clipped[worst]), 5), limit=cfg.max_clipped_fraction, frame=worst,
            unit="fraction", detail={"box": box},
        ))
    return out


def output_transitions(level: np.ndarray, hysteresis: float = 0.1) -> np.ndarray:
    """Frames at which a transition of one fixture's output (F,) fraction is counted: peaks and
    valleys with a hysteresis of ``hysteresis`` of its range (at least 0.1 x 0.1), each counted
    at the frame where it has changed by that much, as the frame test counts luminance
    (:class:`~showrender.checks.flash.FlashAnalyzer`)."""
    if level.size < 2:
        return np.zeros(0, dtype=np.int64)
    span = float(level.max() - level.min())
    if span <= 1e-6:
        return np.zeros(0, dtype=np.int64)
    step = hysteresis * max(span, 0.1)
    counted, direction = [], 0
    lo = hi = float(level[0])
    for f, v in enumerate(level[1:].tolist(), start=1):
        if direction == 0:
            lo, hi = min(lo, v), max(hi, v)
            if v - lo >= step:
                counted.append(f)
                direction, hi = 1, v
            elif hi - v >= step:
                counted.append(f)
                direction, lo = -1, v
        elif direction == 1:
            if v > hi:
                hi = v
            elif hi - v >= step:
                counted.append(f)
                direction, lo = -1, v
        else:
            if v < lo:
                lo = v
            elif v - lo >= step:
                counted.append(f)
                direction, hi = 1, v
    return np.array(counted, dtype=np.int64)


def output_flash_rate(level: np.ndarray, fps: float, hysteresis: float = 0.1) -> float:
    """Mean flashes per second (pairs of opposing transitions) of one fixture's output (F,)
    fraction over its frames (:func:`output_transitions`)."""
    if level.size < 2:
        return 0.0
    return output_transitions(level, hysteresis).size / 2.0 / (level.size / fps)


def peak_flash_rate(level: np.ndarray, fps: float, hysteresis: float = 0.1) -> float:
    """The most flashes (transitions / 2) of one fixture's output (F,) fraction in any one-second
    period (``round(fps)`` frames), as the frame test counts them: a strobe a little faster
    than 3 Hz (a DMX step above it) holds seven transitions in some seconds and six in most,
    so its mean rate is about 3 and its peak 3.5."""
    at = output_transitions(level, hysteresis)
    if at.size == 0:
        return 0.0
    window = max(1, int(round(fps)))
    return float((np.searchsorted(at, at + window) - np.arange(at.size)).max()) / 2.0


def flashing_fixtures(levels: np.ndarray, states: ShowStates, flash_rate: float, max_flashes: int):
    """[(fixture column, flashes/s)] of the fixtures whose output flashes at the frames' flash
    rate: more than ``max_flashes`` in some one-second period and at least half the rate seen
    in the frames (both the peak in any one second, as the frame test counts), the closest to
    that rate and the brightest first."""
    out = []
    for x in range(levels.shape[1]):
        rate = peak_flash_rate(levels[:, x], states.fps)
        if rate > max_flashes and rate >= 0.5 * flash_rate:
            out.append((x, rate, float(levels[:, x].max() - levels[:, x].min())))
    out.sort(key=lambda t: (abs(t[1] - flash_rate) > 0.25 * flash_rate, -t[2]))
    return [(x, rate) for x, rate, _ in out]


def washed_out(scan: ImageScan, states: ShowStates, cfg: OverexposureConfig, faces=None) -> list[Problem]:
    """Frames where more than ``max_highlight_fraction`` of the stage is at or above the highlight
    level (detail lost short of clipping): one problem per run per cue, naming the fixtures
    whose light makes most of the highlights. ``faces``: (F, M) stops above mid-grey of each
    mark's face and the mark names, to name the faces above their limit too."""
    if not cfg.enabled or scan.highlight is None:
        return []
    out = []
    for a, b, worst in _runs_over(scan.highlight, cfg.max_highlight_fraction, states):
        top = highlight_fixtures(scan, states, worst)
        most = ", ".join(f"{f} {100 * share:.0f} %" for f, share in top[:3])
        hot = ""
        if faces is not None:
            stops, names = faces
            over = [f"{n} {stops[worst, m]:+.1f}" for m, n in enumerate(names) if stops[worst, m] > cfg.max_face_stops]
            hot = f"; faces above {cfg.max_face_stops:+g} stops: {', '.join(over)}" if over else ""
        cue = states.cue_name(a)
        out.append(Problem(
            "overexposure", cfg.severity, cue, a / states.fps, b / states.fps,
            f"cue {cue} washes out at {states.exposure_ev:+g} EV: {100 * scan.highlight[worst]:.0f} % of the stage at or "
            f"above {cfg.highlight_level:g} of display white (limit {100 * cfg.max_highlight_fraction:g} %), detail lost "
            f"short of clipping; most of the highlights from: {most or 'none'}{hot}",
            fixture=top[0][0] if top else None, measured=round(float(scan.highlight[worst]), 5),
            limit=cfg.max_highlight_fraction, frame=worst, unit="fraction", detail={"box": highlight_box(scan, states, worst)},
        ))
    return out


def _highlight_mask(scan: ImageScan, states: ShowStates, frame: int) -> torch.Tensor:
    display = tone_map_t(frame_image(scan, states, frame) * 2.0 ** states.exposure_ev)
    return ((display @ torch.tensor((0.2126, 0.7152, 0.0722))) >= scan.highlight_level) & scan.small.hit


def highlight_box(scan: ImageScan, states: ShowStates, frame: int):
    """Full-resolution box of the highlight pixels of ``frame``."""
    with torch.inference_mode():
        return _box(_highlight_mask(scan, states, frame), scan.factor)


def highlight_fixtures(scan: ImageScan, states: ShowStates, frame: int) -> list[tuple[str, float]]:
    """[(fixture id, share)] of the linear light on the highlight pixels of ``frame``, largest first."""
    composer = scan.composer
    with torch.inference_mode():
        mask = _highlight_mask(scan, states, frame)
        if not bool(mask.any()):
            return []
        luma = torch.tensor((0.2126, 0.7152, 0.0722))
        shares = []
        for x, u in enumerate(states.index[frame]):
            g = int(composer.geo_of[u])
            if not g:
                continue
            if g not in composer.cache:
                composer.prefetch(np.array([[u]]))
            light = (composer.cache[g].float() * torch.from_numpy(composer.rgb[u])) @ luma
            shares.append((states.fixtures[x].id, float(light[mask].sum())))
    total = sum(v for _, v in shares) or 1.0
    return sorted(((f, v / total) for f, v in shares if v > 0), key=lambda t: -t[1])


def flashes(scan: ImageScan, states: ShowStates, cfg: FlashConfig) -> list[Problem]:
    """General and red flashing: one problem per cue and cause.

    A frame fails for the second that ends at it, so a run of failing frames
    starts some transitions into the flashing and lasts up to a second past
    it; a run's range is from the first to the last frame with transitions
    in that second (the flashing itself). Runs of one cue whose flashing
    comes from the same fixtures are one problem (a strobe just above three
    flashes a second fails in bursts, each time its beat with the frame rate
    puts a seventh transition in one second: one cause, one problem, the
    bursts counted in the message); its cue is the cue where it starts.
    """
    if not cfg.enabled:
        return []
    window = max(1, int(round(states.fps)))
    levels = states.levels()
    out = []
    for kind, failing, area, count, events in (
            ("flash", scan.general, scan.general_area, scan.general_flashes, scan.general_events),
            ("red_flash", scan.red, scan.red_area, scan.red_flashes, scan.red_events)):
        # one run: failing frames under a second apart (the area hovering about its limit
        # frame to frame as fades cross a strobe)
        groups: list[dict] = []
        for a, b in frame_runs(bridge(failing, _event_window(states)), np.zeros(states.frames, np.int32)):
            lo = max(0, a - window + 1)
            active = np.flatnonzero(events[lo:b] > 0) + lo
            first, last = (int(active[0]), int(active[-1])) if active.size else (a, b - 1)
            worst = a + int(np.argmax(count[a:b]))
            # the fixtures over the flashing and a second either side: a transition the frames
            # count at the range's edge starts (or ends) outside it in the fixture's output
            around = levels[max(0, first - window):min(states.frames, last + 1 + window)]
            flashers = flashing_fixtures(around, states, float(count[worst]), cfg.max_flashes)
            cue = states.cue_name(first)
            cause = tuple(x for x, _ in flashers)
            run = {"first": first, "last": last, "worst": worst, "flashers": flashers, "cue": cue, "bursts": 1}
            prev = groups[-1] if groups else None
            if prev is not None and prev["cue"] == cue and cause and prev["cause"] == cause:
                prev["last"], prev["bursts"] = last, prev["bursts"] + 1
                if count[worst] > count[prev["worst"]] or (count[worst] == count[prev["worst"]]
                                                           and area[worst] > area[prev["worst"]]):
                    prev["worst"], prev["flashers"] = worst, flashers
                continue
            run["cause"] = cause
            groups.append(run)
        what = "general" if kind == "flash" else "red"
        field_text = "a third of the frame's width and height" if cfg.window == "wcag" else "the frame"
        for g in groups:
            first, last, worst, flashers = g["first"], g["last"], g["worst"], g["flashers"]
            names = ", ".join(f"{states.fixtures[x].id} {rate:.1f}/s" for x, rate in flashers[:8])
            more = f" and {len(flashers) - 8} more" if len(flashers) > 8 else ""
            bursts = (f", in {g['bursts']} bursts from {first / states.fps:.1f} s to {(last + 1) / states.fps:.1f} s"
                      if g["bursts"] > 1 else "")
            out.append(Problem(
                kind, cfg.severity, g["cue"], first / states.fps, (last + 1) / states.fps,
                f"{what} flashing at {count[worst]:.1f} flashes/s (more than {cfg.max_flashes} in a second) "
                f"over {100 * area[worst]:.0f} % of {field_text} (limit {100 * cfg.area_fraction:g} %){bursts}"
                + (f"; output flashing at that rate: {names}{more}" if flashers else ""),
                fixture=states.fixtures[flashers[0][0]].id if flashers else None,
                measured=round(float(count[worst]), 3), limit=float(cfg.max_flashes), frame=worst, unit="flashes/s",
                detail={"box": scan.boxes.get((kind, worst)), "area": float(area[worst])},
            ))
    return out
