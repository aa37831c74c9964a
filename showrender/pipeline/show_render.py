"""The batch render of a show: every hold once, every transition frame, EXR/PNG/MP4.

Stages (each a function, composed by :func:`render_show`):

1. :func:`prepare` - load the venue (scaled for drafts), the fixture models,
   the DMX source (cue list playback or a recording) and its segments;
2. :func:`plan_chunks` - the frame range as chunks: one per hold (a single
   still), transitions cut into pieces of at most ``chunk_frames`` frames;
   :func:`plan_units` renders a transition's last chunk together with the
   hold still that follows it. A unit needs nothing from any other unit;
3. :meth:`Renderer.render` - DMX -> looks (``Rig``) -> pixels
   (``ContributionCache``, cold for each unit) -> EXR + PNG, atomically,
   and the display frame to the unit's movie segment (:class:`Movie`: each
   unit encodes its own, a unit a resumed render skips keeps its segment or
   has one encoded from its files). The units run in this process
   (:func:`render_here`) or as Dask tasks (``pipeline/distributed.py``);
   ``part`` renders every N-th unit for a farm, ``assemble`` only joins;
4. the segments joined into the movie (packets remuxed, nothing re-encoded),
   :func:`write_contact_sheet`, the manifest.

One render writes into a folder at a time (``pipeline/render_lock.py``).

Output folder (default ``renders/<show name>/``)::

    holds/cue_<n>.exr|.png        one still per hold
    frames/f<frame>.exr            every transition frame (and its .png with render.previews: all)
    <show>.mp4                     the whole range at fps, holds repeated
    segments/u<first>-<last>.<key>.mp4   each unit's part of the movie
    contact_sheet.png              every hold's still, labelled
    cues.txt, cues.json            the holds and transitions (the cue split)
    manifest.json                  every file with its cue, frames and time

Drafts (``scale`` < 1) default to ``renders/<show name>-draft/``. A folder
holds one render (``render.json``: show, size, fog steps, motion samples);
a render with other settings is refused (``pipeline/provenance.py``).

Every EXR carries its unit's fingerprint (what made it: see
``pipeline/provenance.py``). ``resume`` keeps a unit whose files all exist
with this render's fingerprint (writes are atomic, so a file that exists is
complete) and renders every other unit again from its cold start, so the
frames it rewrites are byte-identical to an uninterrupted render.
"""

from __future__ import annotations

import json
import math
import os
import re
import resource
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from showrender.errors import ShowrenderError
from showrender.formats.atomic import TEMP_NAME, write_text_atomic
from showrender.model.look import Look
from showrender.model.show import PREVIEWS, Segment, Show
from showrender.pipeline.cache import ContributionCache, ContributionStore, resolve_dtype
from showrender.pipeline.display import to_display
from showrender.pipeline.playback import (
    DmxShow, TimelineSampler, describe_segments, fixture_models, open_timeline, split_states,
)
from showrender.pipeline.render import fog_step_of
from showrender.pipeline.provenance import (
    UnitHasher, check_folder, file_stamp, profile_stamp, venue_stamp, write_folder,
)
from showrender.pipeline.rig import Rig
from showrender.pipeline.timecode import frame_timecode, timecode, timecode_frame
from showrender.pipeline.venue import Venue, load_venue

CAPTION_MODES = ("movie", "previews", "both", "none")


@dataclass
class RenderOptions:
    out: Path | None = None
    device: str = "cpu"
    resume: bool = False
    cues: tuple[float, float] | None = None
    start_s: float | None = None
    end_s: float | None = None
    scale: float = 1.0
    fog_steps: int | None = None
    fog_scale: float | None = None  # None: the show's render.fog_scale
    video: bool = True
    codec: str | None = None
    caption: bool | None = None  # the movie's caption on/off over the show's render.caption
    captions: str | None = None  # movie | previews | both | none, over the show's render.caption
    exr_compression: str | None = None
    progress: bool = True
    progress_every: float = 30.0  # seconds between plain progress lines when stderr is not a terminal
    fps: float | None = None
    compile: bool | None = None  # fog march through torch.compile; None: from COMPILE_MIN_IMAGES images on
    motion_samples: int | None = None  # None: the show's render.motion_samples
    workers: int | None = 1  # 1: this process; N: a local Dask cluster of N one-thread workers; None: auto
    scheduler: str | None = None  # tcp://HOST:8786: the units go to that Dask cluster
    part: tuple[int, int] | None = None  # (I, N): only the I-th of N parts (whole units), no movie
    assemble: bool = False  # movie, contact sheet and manifest from finished parts; renders nothing
    connect_timeout_s: float = 20.0  # reaching a --scheduler
    split: bool = True  # False: a recording's hold split is left to the caller (segments [], the
    # timeline's warnings not yet added): showrender check splits in its one pass over the file
    previews: str | None = None  # holds | all | none, over the show's render.previews
    write_ahead: int | None = None  # frames written on a thread beside the kernel; None: frame_writes.WRITE_AHEAD
    threads: int | None = None  # torch intra-op threads while rendering; None: the cores but the writer's


@dataclass
class Chunk:
    """Frames ``[start, stop)`` of one segment; a hold's chunk renders one still."""

    segment: Segment
    start: int
    stop: int
    live: bool = False

    @property
    def still(self) -> bool:
        return self.segment.kind == "hold" and not self.live


@dataclass
class Prepared:
    show: Show
    venue: Venue
    rig: Rig
    fps: float
    frame_count: int
    segments: list[Segment]
    state_at: Callable[[float], dict]
    warnings: list[str] = field(default_factory=list)
    source: object = None


# torch.compile takes 10-20 s once per process and then marches fog about 1.5x
# faster (bench/bench_show.py); below this many images it does not pay. The fused C++
# kernel (kernel/fused_fog.py) is built once per machine and is used from the same count.
COMPILE_MIN_IMAGES = 500


def parse_time(text: str, fps: float) -> float:
    """Seconds from ``12.5`` (seconds), ``HH:MM:SS:FF`` timecode (``;FF`` drop-frame, as
    :func:`timecode` writes it) or ``MM:SS`` / ``HH:MM:SS``."""
    text = text.strip()
    if ":" not in text and ";" not in text:
        try:
            return float(text)
        except ValueError:
            raise ShowrenderError(f"time {text!r}: expected seconds or HH:MM:SS:FF") from None
    parts = text.replace(";", ":").split(":")
    if len(parts) == 4:
        return timecode_frame(text, fps) / fps
    try:
        nums = [int(p) for p in parts]
    except ValueError:
        raise ShowrenderError(f"time {text!r}: expected seconds or HH:MM:SS:FF") from None
    if len(nums) in (2, 3):
        nums = [0] * (3 - len(nums)) + nums
        return nums[0] * 3600 + nums[1] * 60 + nums[2]
    raise ShowrenderError(f"time {text!r}: expected seconds or HH:MM:SS:FF")


def scale_venue(venue: Venue, scale: float) -> Venue:
    """A draft venue at ``scale`` = 1/k (k whole): passes box-filtered, positions point-sampled
    at each block's centre pixel, the camera's size divided by k."""
    if scale == 1:
        return venue
    k = round(1 / scale)
    if k < 1 or abs(1 / k - scale) > 1e-6:
        raise ShowrenderError(f"--scale {scale:g}: expected 1/k for a whole k (0.5, 0.25, ...)")
    h, w = venue.height // k, venue.width // k
    if h < 1 or w < 1:
        raise ShowrenderError(f"--scale {scale:g} leaves no pixels of a {venue.width}x{venue.height} camera")
    passes = venue.passes[:, : h * k, : w * k].float().reshape(-1, h, k, w, k, 3).mean(dim=(2, 4)).half()
    c = k // 2
    positions = venue.positions[c: h * k: k, c: w * k: k].contiguous()
    hit = venue.hit[c: h * k: k, c: w * k: k].contiguous()
    cam = venue.spec.camera
    # keep the field of view of the kept pixels: the cropped width is w * k of the original
    from showrender.kernel.camera import fov_tangents

    fov = cam.fov_deg
    tan_x, tan_y = fov_tangents(cam.fov_deg, cam.width, cam.height, cam.fov_axis)
    if cam.fov_axis == "x" and w * k != cam.width:
        fov = math.degrees(2 * math.atan(tan_x * w * k / cam.width))
    if cam.fov_axis == "y" and h * k != cam.height:
        fov = math.degrees(2 * math.atan(tan_y * h * k / cam.height))
    spec = replace(venue.spec, camera=replace(cam, width=w, height=h, fov_deg=fov))
    # distance maps are per fixture position, not per pixel: a draft keeps them as they are
    return Venue(spec=spec, positions=positions, hit=hit, passes=passes, shadows=venue.shadows,
                 gobo_images=venue.gobo_images)


def prepare(show: Show, opts: RenderOptions) -> Prepared:
    """Venue, models, DMX source and segments for ``show``."""
    from showrender.formats.video import MediaGobo

    venue = scale_venue(load_venue(show.venue), opts.scale)
    positions = {l.id: l.position for l in venue.spec.lights}
    models = fixture_models(show, positions)
    media = {m.fixture: MediaGobo(m.fixture, m.path, venue, m.loop, m.start_s) for m in show.media}
    rig = Rig(show, models, {l.id: l.pass_intensity for l in venue.spec.lights}, media, gobos=venue.spec.gobos)
    fps = opts.fps or show.fps
    warnings = list(rig.warnings)
    for fid, model in models.items():
        warnings += [f"{fid}: {w}" for w in model.warnings]
    if show.cues:
        dmx = DmxShow(show, models)
        warnings += dmx.warnings
        if abs(fps - show.fps) > 1e-9:
            raise ShowrenderError("a cue list renders at the show's fps")
        return Prepared(show, venue, rig, fps, dmx.frame_count, dmx.segments(), dmx.state_at, warnings, dmx)
    timeline = open_timeline(show.timeline)  # a .showrec streams: memory does not grow with its length
    universes = {fx.universe for fx in show.patch}
    sampler = TimelineSampler(timeline, universes)
    count = math.floor(sampler.duration_s * fps + 1e-6) + 1
    fixtures = [(fx.universe, fx.address - 1, fx.address - 1 + models[fx.id].mode.footprint) for fx in show.patch]

    def patched(state):  # only the patched slots decide holds
        return tuple(state[u][a:b] for u, a, b in fixtures)

    if not opts.split:
        return Prepared(show, venue, rig, fps, count, [], sampler.state_at, warnings, sampler)
    segments = split_states((sampler.state_at(i / fps) for i in range(count)), fps, show.render.min_hold_s, patched)
    warnings += timeline.warnings  # a streamed file's are all known once the split has read it
    return Prepared(show, venue, rig, fps, count, segments, sampler.state_at, warnings, sampler)


def _in_cues(seg: Segment, cues: tuple[float, float] | None) -> bool:
    if cues is None:
        return True
    try:
        n = float(seg.cue)
    except ValueError:
        return False
    return cues[0] - 1e-9 <= n <= cues[1] + 1e-9


def plan_chunks(prep: Prepared, opts: RenderOptions) -> tuple[list[Chunk], int, int]:
    """Chunks of the selected range, and the range ``[first, last)`` in frames."""
    first = 0 if opts.start_s is None else max(0, math.ceil(opts.start_s * prep.fps - 1e-6))
    last = prep.frame_count if opts.end_s is None else min(prep.frame_count, math.ceil(opts.end_s * prep.fps - 1e-6))
    chunks: list[Chunk] = []
    size = prep.show.render.chunk_frames
    for seg in prep.segments:
        if not _in_cues(seg, opts.cues):
            continue
        a, b = max(seg.start, first), min(seg.stop, last)
        if b <= a:
            continue
        if seg.kind == "hold":
            t = seg.start / prep.fps
            live = prep.rig.is_live(prep.state_at(t)) or (isinstance(prep.source, DmxShow) and prep.source.moving_at(t))
            if not live:
                chunks.append(Chunk(seg, a, b))
                continue
        else:
            live = False
        for s in range(a, b, size):
            chunks.append(Chunk(seg, s, min(b, s + size), live))
    if chunks:
        first, last = chunks[0].start, chunks[-1].stop
    return chunks, first, last


def plan_units(chunks: list[Chunk]) -> list[list[Chunk]]:
    """Chunks rendered together with one cache: a transition's last chunk and the hold
    still that directly follows it (the hold is the transition's end state, so its still
    costs no kernel call there); every other chunk alone. Units are independent."""
    units: list[list[Chunk]] = []
    for c in chunks:
        prev = units[-1][-1] if units else None
        if c.still and prev is not None and not prev.still and prev.segment.kind == "transition" \
                and prev.stop == c.start and len(units[-1]) == 1:
            units[-1].append(c)
        else:
            units.append([c])
    return units


def hold_name(seg: Segment) -> str:
    return f"holds/cue_{seg.cue.replace('.', '_')}_f{seg.start:06d}"


def frame_name(i: int) -> str:
    return f"frames/f{i:06d}"


def has_preview(chunk: Chunk, previews: str | bool) -> bool:
    """Whether ``chunk``'s images get a PNG beside their EXR under ``render.previews``
    (``holds``: a hold's still only, not a live hold's frames; ``all``; ``none``; a bool
    is the older ``png`` switch: True is ``all``)."""
    if isinstance(previews, bool):
        return previews
    return previews == "all" or (previews == "holds" and chunk.still)


def chunk_files(chunk: Chunk, previews: str | bool) -> list[str]:
    """The files of ``chunk``, EXR then PNG (if ``previews`` gives it one, :func:`has_preview`)."""
    names = [hold_name(chunk.segment)] if chunk.still else [frame_name(i) for i in range(chunk.start, chunk.stop)]
    exts = [".exr", ".png"] if has_preview(chunk, previews) else [".exr"]
    return [n + ext for n in names for ext in exts]


class Renderer:
    """Renders chunks of one prepared show into ``out``."""

    def __init__(self, prep: Prepared, out: Path, opts: RenderOptions):
        from showrender.pipeline.device import resolve_device

        self.prep, self.out, self.opts = prep, out, opts
        self.show = prep.show
        self.device = resolve_device(opts.device)
        self.steps = self.show.render.fog_steps if opts.fog_steps is None else opts.fog_steps
        self.fog_scale = self.show.render.fog_scale if opts.fog_scale is None else opts.fog_scale
        self.fog_step = fog_step_of(self.fog_scale)
        self.dtype = resolve_dtype(self.show.render.cache_dtype, self.device)
        self.compression = opts.exr_compression or self.show.render.exr_compression
        self.previews = opts.previews or self.show.render.previews
        if self.previews not in PREVIEWS:
            raise ShowrenderError(f"previews {self.previews!r}: expected one of {', '.join(PREVIEWS)}")
        self.png = self.previews != "none"  # any previews (the fingerprint's "png", as before render.previews)
        self.samples = opts.motion_samples or self.show.render.motion_samples
        mode = opts.captions or self.show.render.caption
        if mode not in CAPTION_MODES:
            raise ShowrenderError(f"captions {mode!r}: expected one of {', '.join(CAPTION_MODES)}")
        self.movie_caption = mode in ("movie", "both") if opts.caption is None else opts.caption
        self.preview_caption = self.png and mode in ("previews", "both")
        self.light_frames = 0
        self.cache_bytes = 0
        # the fixtures' contributions a unit ends with, for the next unit this process renders
        # (pipeline/cache.py: the same pixels as a cold start, without rendering them again)
        self.store = ContributionStore()
        self.writer_wait_s = 0.0  # wall seconds the kernel's thread waited on the writer thread
        self.compiled = False
        self.march = "eager"  # eager | compiled (torch.compile) | fused (the C++ kernel)

    def compile_wanted(self, images: int) -> bool:
        """Whether the fog march is compiled: when asked, or by default for a render of
        ``images`` >= COMPILE_MIN_IMAGES, counted over the whole range so a resumed render
        (and every worker of a distributed one) decides alike."""
        wanted = self.opts.compile if self.opts.compile is not None else images >= COMPILE_MIN_IMAGES
        return bool(wanted) and self.show.fog is not None and self.steps > 0

    def choose_march(self, images: int) -> str | None:
        """Compile the fog march if :meth:`compile_wanted`; returns a warning when
        compiling was wanted but fails."""
        if not self.compile_wanted(images):
            return None
        from showrender.kernel.fused_fog import fused_fog_problem
        from showrender.kernel.relight import compiled_march_problem

        fused = fused_fog_problem() if self.device.type == "cpu" else "not on a CPU"
        if fused is None:  # the fused C++ kernel (kernel/fused_fog.py), built once per machine
            self.compiled, self.march = True, "fused"
            return None
        shadows = any(m is not None for m in self.prep.venue.shadows)  # the shadowed graphs too
        problem = compiled_march_problem(self.steps, self.device, shadows=shadows)
        self.compiled = problem is None
        self.march = "compiled" if self.compiled else "eager"
        cpu_note = f" (the fused fog kernel: {fused})" if self.device.type == "cpu" else ""
        if problem is None:
            return f"the fused fog kernel is not available ({fused}); fog is marched with torch.compile" \
                if cpu_note else None
        return f"torch.compile is not available ({problem}); fog is marched eagerly{cpu_note}"

    def header(self, chunk: Chunk, frame: int, fingerprint: str) -> dict:
        import OpenEXR

        from showrender.version import __version__

        fps = self.prep.fps
        tc = frame_timecode(frame, fps)
        exr_tc = OpenEXR.TimeCode()
        exr_tc.hours, exr_tc.minutes, exr_tc.seconds = tc.hours, tc.minutes, tc.seconds
        exr_tc.frame, second_of_pair = tc.smpte_frame
        exr_tc.dropFrame = tc.drop_frame
        if second_of_pair:
            exr_tc.fieldPhase = True
        seg = chunk.segment
        return {
            "timeCode": exr_tc,
            "showrender:version": __version__,
            "showrender:show": self.show.name,
            "showrender:venue": self.prep.venue.name,
            "showrender:cue": seg.cue,
            "showrender:cue_label": seg.label,
            "showrender:kind": "hold" if chunk.still else seg.kind,
            "showrender:frame": frame,
            "showrender:frames": f"{chunk.start}-{chunk.stop - 1}" if chunk.still else str(frame),
            "showrender:time_s": frame / fps,
            "showrender:timecode": str(tc),
            "showrender:fps": float(fps),
            "showrender:fog_steps": self.steps,
            "showrender:fog_scale": float(self.fog_scale),
            "showrender:fog_march": self.march,
            "showrender:motion_samples": 1 if chunk.still else self.samples,
            "showrender:seed": self.show.render.seed,
            "showrender:fingerprint": fingerprint,
        }

    def sample_times(self, chunk: Chunk, frame: int) -> list[float]:
        """Show times (s) whose DMX makes ``frame``: its start, or the start of each of its
        ``motion_samples`` equal slices of the exposure."""
        t = frame / self.prep.fps
        if chunk.still or self.samples == 1:
            return [t]
        step = self.prep.rig.exposure / self.samples
        return [t + k * step for k in range(self.samples)]

    def settings(self) -> dict:
        """What a folder's render is (``provenance.FOLDER_KEYS``)."""
        return {"show": self.show.name, "width": self.prep.venue.width, "height": self.prep.venue.height,
                "scale": float(self.opts.scale), "fog_steps": self.steps, "fog_scale": float(self.fog_scale),
                "motion_samples": self.samples}

    def fingerprints(self, units: list[list[Chunk]]) -> list[str]:
        """Each unit's fingerprint (``pipeline/provenance.py``), in one pass forward in time
        (a streamed recording is read once more, not once per unit)."""
        from showrender.version import __version__

        prep, show = self.prep, self.show
        models = prep.rig.models
        base = {
            "version": __version__, "settings": self.settings(), "venue": venue_stamp(prep.venue.spec),
            "fps": prep.fps, "exposure_ev": show.exposure_ev, "fog": repr(show.fog), "seed": show.render.seed,
            "shutter_deg": show.render.shutter_deg, "cache_dtype": str(self.dtype), "compression": self.compression,
            "png": self.png, "preview_caption": self.preview_caption,
            "patch": [repr(fx) for fx in show.patch],
            "profiles": {fid: profile_stamp(m.profile) for fid, m in sorted(models.items())},
            "media": [[m.fixture, file_stamp(m.path), m.loop, m.start_s] for m in show.media],
        }
        hasher = UnitHasher(base)
        out = []
        for unit in units:
            chunks = [[c.segment.kind, c.segment.cue, c.segment.label, c.start, c.stop, c.live] for c in unit]
            states = [prep.state_at(t) for c in unit for i in ([c.start] if c.still else range(c.start, c.stop))
                      for t in self.sample_times(c, i)]
            out.append(hasher.unit(chunks, states))
        return out

    def frame_looks(self, chunk: Chunk, frame: int) -> list[Look]:
        """The looks whose mean is ``frame``: one (a hold's still, or no motion blur), or
        ``motion_samples`` equal slices of the exposure, each with the DMX at its start."""
        rig, times = self.prep.rig, self.sample_times(chunk, frame)
        if len(times) == 1:
            return [rig.look(self.prep.state_at(times[0]), times[0], name=f"f{frame}")]
        step = rig.exposure / self.samples
        return [rig.look(self.prep.state_at(t), t, name=f"f{frame}.{k}", exposure=step) for k, t in enumerate(times)]

    def _frames(self, images, jobs):
        """The renderer's images, a frame's motion samples averaged into one."""
        images = iter(images)
        for chunk, _ in jobs:
            n = 1 if chunk.still else self.samples
            img = next(images)
            if n > 1:
                img = img.copy()
                for _ in range(n - 1):
                    img += next(images)
                img /= n
            yield img

    def status(self, unit: list[Chunk], fingerprint: str) -> str:
        """``complete`` (every file there and whole, every EXR with ``fingerprint``), ``changed``
        (an EXR made by something else: another show content, venue, profile, option or
        version), ``incomplete`` (files missing or cut short, the rest right) or ``new`` (none
        there)."""
        from showrender.formats.display_image import png_complete
        from showrender.formats.exr import chunks_complete, read_exr_header

        names = [(n, has_preview(c, self.previews)) for c in unit for n in chunk_files(c, False)]
        found = missing = 0
        for name, png in names:
            path = self.out / name
            if not path.is_file():
                missing += 1
                continue
            found += 1
            try:
                made_by = read_exr_header(path).get("showrender:fingerprint")
            except (OSError, RuntimeError, ValueError):  # not an EXR we can read: not ours to trust
                made_by = None
            if made_by != fingerprint:
                return "changed"
            # a file cut short keeps its header (a copy interrupted, a full disk before the writers
            # checked their files): its unit is rendered again, as for one missing
            if not chunks_complete(path, self.prep.venue.height, self.compression) or \
                    png and not png_complete(path.with_suffix(".png")):
                missing += 1
        if found == 0:
            return "new"
        return "incomplete" if missing else "complete"

    def render(self, unit: list[Chunk], movie: MovieSegment | None = None, fingerprint: str = "",
               on_image: Callable[[Chunk, int], None] | None = None, encoder: MovieEncoder | None = None) -> int:
        """Render and write one unit of chunks with one cold cache, passing each display
        frame to ``movie`` and calling ``on_image(chunk, frame)`` after each image's files;
        returns the EXRs written. Every file of the unit is written (a file from an
        earlier render is replaced), the PNG before the EXR: the EXR, which carries the
        fingerprint, is the mark that the frame is complete.

        The files are written on a writer thread while the kernel renders the next
        frames (``pipeline/frame_writes.py``; ``RenderOptions.write_ahead`` frames in
        flight, 0: in this thread), in order and byte-identical to the serial loop. The
        movie's frames go from that writer to a :class:`MovieEncoder`'s thread: ``encoder``'s,
        which goes on encoding after this returns (the caller closes the segment through it),
        else one of this call's own, finished before it returns."""
        from showrender.formats.exr import set_threads, to_half
        from showrender.pipeline.frame_writes import EXR_THREADS_AHEAD, WriteAhead, split_threads

        prep = self.prep
        jobs = [(c, i) for c in unit for i in ([c.start] if c.still else range(c.start, c.stop))]
        looks = [look for c, i in jobs for look in self.frame_looks(c, i)]
        cache = ContributionCache(prep.venue, self.device, self.steps, self.show.render.seed, self.show.fog,
                                  self.dtype, compiled=self.compiled, fog_step=self.fog_step, store=self.store)
        written = 0

        def write(job) -> None:
            nonlocal written
            if depth > 0:  # the kernel waiting on the writer leaves its core to the compression
                set_threads(behind_pool if writer.behind() else EXR_THREADS_AHEAD)
            written += self._write_frame(*job, fingerprint, frames_to)

        depth = self.write_depth()
        behind_pool = self.exr_threads_behind()
        # without the caller's encoder, one of this call's own; it leaves the block after the
        # writer (which alone feeds it) has stopped: finished on success, else aborted
        with split_threads(*self.thread_split(depth)), \
                movie_encoding(self.show.exposure_ev, depth, encoder is None and movie is not None) as own:
            encoder = own if encoder is None else encoder
            frames_to = encoder.feed(movie) if encoder is not None and movie is not None else movie
            writer = WriteAhead(write, depth)
            try:
                # half once, here beside the kernel, for the EXR and the display alike: written by the
                # cache's composite itself when a frame is one look (no float32 image in between)
                one_look = self.samples == 1
                frames = cache.iter_render(looks, half=True) if one_look else self._frames(cache.iter_render(looks), jobs)
                for (chunk, i), img in zip(jobs, frames):
                    self.cache_bytes = max(self.cache_bytes, cache.bytes_held)
                    for done in writer.put((chunk, i, img if one_look else to_half(img))):
                        if on_image is not None:
                            on_image(done[0], done[1])
                for done in writer.finish():
                    if on_image is not None:
                        on_image(done[0], done[1])
            finally:
                writer.abort()  # Ctrl-C or a kernel error: the writer stops before we go on
                self.writer_wait_s += writer.waited_s
        self.light_frames += cache.light_frames
        return written

    def write_depth(self) -> int:
        """Frames written ahead of the kernel (``RenderOptions.write_ahead``, else
        ``frame_writes.WRITE_AHEAD``; 0: the serial loop)."""
        from showrender.pipeline.frame_writes import WRITE_AHEAD

        return WRITE_AHEAD if self.opts.write_ahead is None else self.opts.write_ahead

    def thread_split(self, depth: int) -> tuple[int, int]:
        """(torch intra-op threads, OpenEXR pool threads) while a unit renders: with a writer
        thread, the kernel leaves it one core (``frame_writes.kernel_threads``) and OpenEXR
        compresses on one pool thread; serially, torch's own count and one pool thread per
        core, as before. ``RenderOptions.threads`` sets torch's count."""
        from showrender.pipeline.frame_writes import EXR_THREADS_AHEAD, kernel_threads, usable_cores

        import torch

        if depth > 0:  # never more than the caller's count: a Dask worker runs torch on one thread
            return self.opts.threads or min(torch.get_num_threads(), kernel_threads()), EXR_THREADS_AHEAD
        return self.opts.threads or torch.get_num_threads(), usable_cores()

    def exr_threads_behind(self) -> int:
        """OpenEXR's pool while the kernel's thread waits on the writer thread: the cores the
        kernel and the writer have between them (torch's count before the split, or
        ``RenderOptions.threads`` + the writer's), at most this process's cores. A Dask
        worker runs torch on one thread, so its writer keeps one pool thread (the other
        core is the other worker's)."""
        from showrender.pipeline.frame_writes import EXR_THREADS_AHEAD, usable_cores

        import torch

        share = self.opts.threads + 1 if self.opts.threads else torch.get_num_threads()
        return max(EXR_THREADS_AHEAD, min(usable_cores(), share))

    def _write_frame(self, chunk: Chunk, i: int, half, fingerprint: str, movie: Movie | None) -> int:
        """One image's files (PNG if previews are on, then the EXR) and its movie frame;
        returns the EXRs written (1). A write error is one line saying what is safe."""
        from showrender.formats.display_image import write_png
        from showrender.formats.exr import write_exr
        from showrender.pipeline.frame_writes import EXR_ZIP_LEVEL

        name = hold_name(chunk.segment) if chunk.still else frame_name(i)
        exr, png = self.out / f"{name}.exr", self.out / f"{name}.png"
        try:
            png_too = has_preview(chunk, self.previews)
            # a movie encoded on its own thread makes its display frame there, unless the preview has it
            own_display = isinstance(movie, SegmentFeed) and not png_too
            rgb8 = to_display(half, self.show.exposure_ev) if png_too or (movie is not None and not own_display) \
                else None
            if png_too:
                write_png(png, _caption(rgb8, caption_text(chunk, i, self.prep.fps)) if self.preview_caption else rgb8)
            else:  # an earlier render's preview (other previews setting) is not this frame's: it goes first
                _remove_old(png)
            write_exr(exr, half, header=self.header(chunk, i, fingerprint), half=True, compression=self.compression,
                      zip_level=EXR_ZIP_LEVEL)
            if own_display:
                movie.add_half(chunk, i, half)
            elif movie is not None:
                movie.add(chunk, i, rgb8)
        except ShowrenderError as err:
            raise _write_error(err) from None
        return 1


def _remove_old(path: Path) -> None:
    """Remove a file an earlier render left that this render does not write (one line if it cannot)."""
    try:
        path.unlink(missing_ok=True)
    except IsADirectoryError:
        raise ShowrenderError(f"{path}: is a folder where this render's output goes") from None
    except OSError as err:
        raise ShowrenderError(f"{path}: cannot remove this file of an earlier render: {err.strerror or err}") from None


def _write_error(err: ShowrenderError) -> ShowrenderError:
    """A file's write error as the render's one line: what it was, and that what is written stands."""
    return ShowrenderError(f"{err} (every file already written is complete; free some space and rerun with --resume)")


def caption_text(chunk: Chunk, frame: int, fps: float) -> str:
    """``cue <n> <label>  HH:MM:SS:FF``, burnt into the movie and, if asked, the previews."""
    label = f" {chunk.segment.label}" if chunk.segment.label else ""
    return f"cue {chunk.segment.cue}{label}  {timecode(frame, fps)}"


def _caption(rgb8: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    img = Image.fromarray(rgb8)
    draw = ImageDraw.Draw(img)
    size = max(10, img.height // 24)
    try:
        font = ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType: the fixed bitmap font
        font = ImageFont.load_default()
    box = draw.textbbox((0, 0), text, font=font)
    pad = size // 3
    y = img.height - (box[3] - box[1]) - 3 * pad
    draw.rectangle([pad, y - pad, pad * 3 + box[2] - box[0], img.height - pad], fill=(0, 0, 0))
    draw.text((pad * 2, y - box[1]), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


def _display_of(out: Path, name: str, exposure_ev: float, from_png: bool = True) -> np.ndarray:
    """A written frame's display pixels: from its PNG (unless the previews carry a caption)
    or its EXR, equal to the pixels the render had in memory."""
    from showrender.formats.display_image import read_image
    from showrender.formats.exr import read_exr

    png = out / f"{name}.png"
    if from_png and png.is_file():
        return np.round(read_image(png)[:, :, :3] * 255.0).astype(np.uint8)
    img, _ = read_exr(out / f"{name}.exr")
    return to_display(img[:, :, :3], exposure_ev)


def unit_frames(unit: list[Chunk]) -> int:
    """The show frames a unit covers (a hold's still counts for its whole hold)."""
    return sum(c.stop - c.start for c in unit)


def unit_images(unit: list[Chunk]) -> int:
    """The images a unit renders (one per still, one per moving frame)."""
    return sum(1 if c.still else c.stop - c.start for c in unit)


class Movie:
    """``<show>.mp4`` (``.mov`` for ProRes): every frame of the range at fps, in order,
    a hold's still repeated over its frames.

    Each render unit encodes its own segment (:meth:`segment`) into
    ``segments/u<first>-<last>.<key><ext>``, ``key`` from the unit's fingerprint and
    the movie's settings, so a segment is reused exactly when it would be encoded
    alike. A fresh encoder per segment starts it on a key frame, with the settings
    every segment shares. :meth:`join` remuxes the segments into the movie without
    decoding them (``formats/video.py``). A unit a resumed render skips keeps its
    segment, or has one encoded from its files (:meth:`ensure_segment`).
    """

    def __init__(self, prep: Prepared, out: Path, codec: str, crf: int, caption: bool, png_clean: bool = True):
        from showrender.formats.video import CODECS

        if codec not in CODECS:
            raise ShowrenderError(f"codec {codec!r}: expected one of {', '.join(CODECS)}")
        self.prep, self.out, self.codec, self.crf = prep, out, codec, crf
        self.caption, self.png_clean = caption, png_clean
        self.suffix = CODECS[codec][2]
        self.path = out / f"{prep.show.name}{self.suffix}"

    def settings(self) -> dict:
        """What a worker needs to encode segments alike (plain values)."""
        return {"codec": self.codec, "crf": self.crf, "caption": self.caption, "png_clean": self.png_clean}

    def segment_path(self, unit: list[Chunk], fingerprint: str) -> Path:
        import hashlib

        from showrender.formats.video import encoder_options

        # the encoder's options too: a segment another setting encoded (x264 on the machine's
        # thread count, before) is encoded again rather than joined to these
        width = self.prep.venue.width + self.prep.venue.width % 2
        options = encoder_options(self.codec, self.crf, width)
        key = hashlib.sha256(json.dumps([fingerprint, self.codec, self.crf, self.caption, options]).encode()
                             ).hexdigest()[:16]
        return self.out / "segments" / f"u{unit[0].start:06d}-{unit[-1].stop - 1:06d}.{key}{self.suffix}"

    def segment(self, unit: list[Chunk], fingerprint: str) -> MovieSegment:
        """A writer for ``unit``'s segment; ``close`` renames it into place."""
        return MovieSegment(self, self.segment_path(unit, fingerprint))

    def ensure_segment(self, unit: list[Chunk], fingerprint: str) -> bool:
        """Encode the segment of a finished unit from its files unless it is there;
        returns whether it was encoded."""
        if self.segment_path(unit, fingerprint).is_file():
            return False
        seg = self.segment(unit, fingerprint)
        try:
            seg.add_from_files(unit)
        except BaseException:
            seg.abort()
            raise
        seg.close()
        return True

    def join(self, units: list[list[Chunk]], prints: list[str]) -> Path:
        """The movie from the units' segments, in order; the superseded segments of these
        units (another fingerprint or setting) are removed."""
        from showrender.formats.video import join_segments

        paths = [self.segment_path(u, f) for u, f in zip(units, prints)]
        missing = [p for p in paths if not p.is_file()]
        if missing:
            raise ShowrenderError(f"{missing[0]}: movie segment missing ({len(missing)} of {len(paths)}); "
                                  "render again with --resume")
        join_segments([(p, unit_frames(u)) for p, u in zip(paths, units)], self.path, self.prep.fps,
                      metadata={"title": self.prep.show.name, "comment": "rendered by showrender"})
        keep = {p.name for p in paths}
        ranges = {p.name.split(".")[0] for p in paths}
        for old in (self.out / "segments").glob(f"u*{self.suffix}"):
            if old.name not in keep and old.name.split(".")[0] in ranges:
                old.unlink(missing_ok=True)
        return self.path


class MovieSegment:
    """One unit's part of the movie: frames come from the renderer's memory (:meth:`add`)
    or, for a unit a resumed render skipped, from its files (:meth:`add_from_files`)."""

    def __init__(self, movie: Movie, path: Path):
        from showrender.formats.video import VideoWriter

        self.movie = movie
        prep = movie.prep
        self.writer = VideoWriter(path, prep.venue.width, prep.venue.height, prep.fps, movie.codec, movie.crf)

    def add(self, chunk: Chunk, frame: int, rgb8: np.ndarray) -> None:
        """The display frame of ``frame`` (a still chunk: its whole hold)."""
        frames = range(chunk.start, chunk.stop) if chunk.still else range(frame, frame + 1)
        if not self.movie.caption:
            self.writer.write(rgb8, repeat=len(frames))
            return
        for i in frames:
            self.writer.write(_caption(rgb8, caption_text(chunk, i, self.movie.prep.fps)))

    def add_from_files(self, unit: list[Chunk]) -> None:
        m = self.movie
        for chunk in unit:
            for i in ([chunk.start] if chunk.still else range(chunk.start, chunk.stop)):
                name = hold_name(chunk.segment) if chunk.still else frame_name(i)
                self.add(chunk, i, _display_of(m.out, name, m.prep.show.exposure_ev, m.png_clean))

    def close(self) -> Path:
        return self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


class MovieEncoder:
    """The movie's frames encoded on a thread of their own (``showrender-movie``), in order,
    behind the files' writer thread, which hands it each display frame (or the half frame,
    whose display transform is then made here too).

    x264 (on one thread, so a segment's bytes do not depend on the machine) then runs
    beside the EXR compression instead of after it. One encoder may serve a run of units:
    :meth:`close` queues a segment's close, so a unit's last frames (a hold's repeats,
    about 0.7 s of x264 a 1280x720 unit) are encoded while the next unit renders. An
    encoding error is raised, as the render's one line, at the writer's next frame, at
    :meth:`close` or at :meth:`finish`; :meth:`abort` (Ctrl-C, an error elsewhere) stops
    after the frame it is on and aborts the segments it had not closed (the next
    ``--resume`` encodes them from the unit's files). :func:`movie_encoding` makes one
    for a block, finished or aborted as the block ends."""

    def __init__(self, exposure_ev: float, depth: int):
        """``depth``: the files' writer's (at least 1); the encoder's queue holds at least
        ``frame_writes.MOVIE_AHEAD`` frames."""
        from showrender.pipeline.frame_writes import MOVIE_AHEAD, WriteAhead

        self.exposure_ev = exposure_ev
        self._open: list[MovieSegment] = []  # segments fed and not yet closed, in order
        self._finished = False
        self._thread = WriteAhead(self._encode, max(depth, MOVIE_AHEAD), name="showrender-movie")

    def _encode(self, item) -> None:
        seg, chunk, frame, rgb8, half = item
        if chunk is None:  # the segment's end
            seg.close()
            self._open.remove(seg)
            return
        seg.add(chunk, frame, to_display(half, self.exposure_ev) if rgb8 is None else rgb8)

    def put(self, seg: MovieSegment, chunk: Chunk | None, frame: int = 0, rgb8: np.ndarray | None = None,
            half=None) -> None:
        """Queue ``seg``'s display frame ``rgb8``, or its (H, W, 3) float16 ``half`` frame to
        be transformed here (``chunk`` None: close ``seg``); raises an earlier encoding error
        as it was (the writer's ``_write_frame`` makes it the render's line)."""
        self._thread.put((seg, chunk, frame, rgb8, half))

    def feed(self, seg: MovieSegment) -> SegmentFeed:
        """What the writer thread hands ``seg``'s frames to."""
        self._open.append(seg)
        return SegmentFeed(self, seg)

    def close(self, seg: MovieSegment) -> None:
        """Close ``seg`` after its last frame (on the encoder's thread); raises an earlier
        encoding error as the render's one line."""
        try:
            self.put(seg, None)
        except ShowrenderError as err:
            raise _write_error(err) from None

    def finish(self) -> None:
        """Wait until every queued frame and close is done."""
        try:
            self._thread.finish()
        except ShowrenderError as err:
            raise _write_error(err) from None
        self._finished = True

    def abort(self) -> None:
        """Stop after the frame being encoded; abort every segment not closed (a no-op after
        :meth:`finish`)."""
        if self._finished:
            return
        self._thread.abort()
        for seg in self._open:
            seg.abort()
        self._open = []


@contextmanager
def movie_encoding(exposure_ev: float, depth: int, wanted: bool = True):
    """A :class:`MovieEncoder` for the block (``depth``: the files' writer's), or None when
    it is not ``wanted`` (no movie) or the frames are written serially (``depth`` 0: the
    movie is encoded in the writing thread). The block's end finishes it (every queued frame
    and close done; an encoding error leaves as the render's one line); any exception,
    Ctrl-C included, aborts it instead (the segments it had not closed are removed, the
    next ``--resume`` encodes them from the units' files). Whoever feeds it (the files'
    writer) must have stopped inside the block."""
    if not wanted or depth <= 0:
        yield None
        return
    encoder = MovieEncoder(exposure_ev, depth)
    try:
        yield encoder
        encoder.finish()
    finally:
        encoder.abort()  # a no-op once finish() has returned


class SegmentFeed:
    """One segment's frames on their way to a :class:`MovieEncoder` (what
    :meth:`Renderer._write_frame` hands a frame to)."""

    def __init__(self, encoder: MovieEncoder, seg: MovieSegment):
        self.encoder, self.seg = encoder, seg

    def add(self, chunk: Chunk, frame: int, rgb8: np.ndarray) -> None:
        self.encoder.put(self.seg, chunk, frame, rgb8=rgb8)

    def add_half(self, chunk: Chunk, frame: int, half) -> None:
        self.encoder.put(self.seg, chunk, frame, half=half)


def write_contact_sheet(prep: Prepared, chunks: list[Chunk], out: Path, png_clean: bool = True) -> Path | None:
    """Every hold's still in a grid, labelled with its cue."""
    from PIL import Image, ImageDraw, ImageFont

    from showrender.formats.display_image import write_png

    stills = [c for c in chunks if c.still]
    if not stills:
        return None
    cols = min(4, len(stills))
    tw = min(320, prep.venue.width)
    th = max(1, round(prep.venue.height * tw / prep.venue.width))
    label_h = 18
    rows = math.ceil(len(stills) / cols)
    sheet = Image.new("RGB", (cols * tw, rows * (th + label_h)), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=12)
    except TypeError:
        font = ImageFont.load_default()
    for n, c in enumerate(stills):
        img = Image.fromarray(_display_of(out, hold_name(c.segment), prep.show.exposure_ev, png_clean)).resize((tw, th))
        x, y = (n % cols) * tw, (n // cols) * (th + label_h)
        sheet.paste(img, (x, y))
        text = f"cue {c.segment.cue} {c.segment.label}  {timecode(c.start, prep.fps)}"
        draw.text((x + 4, y + th + 2), text, fill=(230, 230, 230), font=font)
    return write_png(out / "contact_sheet.png", np.asarray(sheet))


def _write_json(path: Path, doc) -> None:
    write_text_atomic(path, json.dumps(doc, indent=1) + "\n")


def _srgb_hex(rgb) -> str:
    """``#rrggbb`` of a linear colour's hue at full brightness (sRGB encoded), as a desk shows it."""
    peak = max(max(rgb), 1e-12)
    enc = [c / peak * 12.92 if c / peak <= 0.0031308 else 1.055 * (c / peak) ** (1 / 2.4) - 0.055 for c in rgb]
    return "#" + "".join(f"{round(min(1.0, max(0.0, c)) * 255):02x}" for c in enc)


def _aim(position, direction, field_deg: float, marks) -> dict:
    """Where a beam goes: the marks inside its cone (nearest the axis first), and the
    point where its axis meets the floor (z = 0), if it points down. World, Z up, metres."""
    p, d = np.asarray(position, float), np.asarray(direction, float)
    d = d / max(np.linalg.norm(d), 1e-12)
    lit = []
    half = math.radians(max(field_deg, 0.1) / 2)
    for m in marks:
        # a performer's middle, between the floor and the face
        target = np.asarray(m.position, float) + np.array([0.0, 0.0, m.height / 2])
        v = target - p
        along = float(v @ d)
        if along <= 0:
            continue
        off = float(np.linalg.norm(v - along * d))
        if off <= along * math.tan(half) + m.radius:
            lit.append((off, m.name))
    floor = None
    if d[2] < -1e-6:
        t = -p[2] / d[2]
        floor = [round(float(p[0] + t * d[0]), 2), round(float(p[1] + t * d[1]), 2)]
    return {"marks": [name for _, name in sorted(lit)], "floor_m": floor}


def cue_summary(prep: Prepared) -> list[dict]:
    """Per cue, the state it settles in (its hold, else the end of its transition): every
    fixture that is on, its level (0..1: dimmer x brightest emitter), colour (linear RGB,
    and its hue as sRGB hex), zoom, gobo, pan/tilt (degrees) and where it aims."""
    lights = {l.id: l for l in prep.venue.spec.lights}
    marks = prep.venue.spec.marks
    rig = prep.rig
    chosen: dict[str, tuple[Segment, int]] = {}
    for seg in prep.segments:
        if seg.kind == "hold":
            chosen[seg.cue] = (seg, seg.start)
        elif seg.cue not in chosen:
            chosen[seg.cue] = (seg, seg.stop - 1)
    order = list(dict.fromkeys(seg.cue for seg in prep.segments))
    out = []
    for cue in order:
        seg, frame = chosen[cue]
        state = prep.state_at(frame / prep.fps)
        fixtures, off = [], []
        for fx in prep.show.patch:
            b = rig.beam(fx.id, rig.fixture_slots(state, fx))
            # the light that leaves the lens: an RGBW par has no dimmer, its emitters are its level
            level = float(b.intensity) * max(float(c) for c in b.color)
            if level <= 0 or b.shutter == "closed":
                off.append(fx.id)
                continue
            entry = {"fixture": fx.id, "light": fx.light, "level": round(level, 4),
                     "dimmer": round(float(b.intensity), 4),
                     "color": [round(float(c), 4) for c in b.color], "color_hex": _srgb_hex(b.color),
                     "shutter": b.shutter, "strobe_hz": b.strobe_hz if b.shutter == "strobe" else None,
                     "zoom_deg": round(float(b.field_angle_deg), 1),
                     "gobo": next((g.name for g in b.gobos if g.name and g.name.lower() != "open"), None),
                     "pan_deg": round(float(b.pan_deg), 2), "tilt_deg": round(float(b.tilt_deg), 2)}
            light = lights.get(fx.light or "")
            entry["aim"] = _aim(light.position, b.direction, b.field_angle_deg, marks) if light else None
            fixtures.append(entry)
        out.append({"cue": cue, "label": seg.label, "frame": frame, "timecode": timecode(frame, prep.fps),
                    "from": "hold" if seg.kind == "hold" else "end of transition", "on": fixtures, "off": off})
    return out


def describe_cues(summary: list[dict]) -> list[str]:
    """The per-cue summary as text, one line per fixture that is on."""
    lines = []
    for cue in summary:
        lines.append(f"cue {cue['cue']} {cue['label']}".rstrip() + f" ({cue['from']} at {cue['timecode']}): "
                     f"{len(cue['on'])} on" + (f", off: {', '.join(cue['off'])}" if cue["off"] else ""))
        for f in cue["on"]:
            aim = f["aim"]
            where = ""
            if aim is not None:
                if aim["marks"]:
                    where = "on " + ", ".join(aim["marks"])
                elif aim["floor_m"] is not None:
                    where = f"floor at ({aim['floor_m'][0]:.1f}, {aim['floor_m'][1]:.1f}) m"
                else:
                    where = "pointing up (its axis meets no floor)"
            level = f"{100 * f['level']:.0f} %" + (f" strobe {f['strobe_hz']:g} Hz" if f["strobe_hz"] else "")
            gobo = f" gobo {f['gobo']}" if f["gobo"] else ""
            lines.append(f"    {f['fixture']:<10} {level:>6}  {f['color_hex']}  zoom {f['zoom_deg']:g} deg{gobo}  "
                         f"pan {f['pan_deg']:+.0f} tilt {f['tilt_deg']:+.0f}  {where}".rstrip())
    return lines


def write_cue_split(prep: Prepared, out: Path) -> list[str]:
    """cues.txt and cues.json: the segments, then what each cue looks like (:func:`cue_summary`)."""
    lines = describe_segments(prep.segments, prep.fps)
    summary = cue_summary(prep)
    write_text_atomic(out / "cues.txt", "\n".join(lines + ["", "What each cue looks like:"] + describe_cues(summary))
                      + "\n")
    _write_json(out / "cues.json", {"fps": prep.fps, "segments": [
        {"kind": s.kind, "cue": s.cue, "label": s.label, "start_frame": s.start, "stop_frame": s.stop,
         "start_s": s.start / prep.fps, "stop_s": s.stop / prep.fps} for s in prep.segments], "cues": summary})
    return lines


def manifest(prep: Prepared, chunks: list[Chunk], out: Path, extra: dict[str, str], png: str | bool,
             prints: dict[int, str] | None = None) -> dict:
    """The folder's index; ``png``: ``render.previews`` (or the older bool); ``prints``:
    id(chunk) -> its unit's fingerprint, given to its files."""
    files = []
    for c in chunks:
        seg = c.segment
        fp = {} if prints is None else {"fingerprint": prints[id(c)]}
        exts = [".exr", ".png"] if has_preview(c, png) else [".exr"]
        if c.still:
            for ext in exts:
                files.append({"path": hold_name(seg) + ext, "kind": "hold", "cue": seg.cue, "label": seg.label,
                              "frames": [c.start, c.stop], "time_s": c.start / prep.fps,
                              "timecode": timecode(c.start, prep.fps), "duration_s": (c.stop - c.start) / prep.fps,
                              **fp})
        else:
            for i in range(c.start, c.stop):
                for ext in exts:
                    files.append({"path": frame_name(i) + ext, "kind": "live hold" if c.live else seg.kind,
                                  "cue": seg.cue, "label": seg.label, "frame": i, "time_s": i / prep.fps,
                                  "timecode": timecode(i, prep.fps), **fp})
    for kind, name in extra.items():
        files.append({"path": name, "kind": kind})
    return {
        "format": "showrender-render/1", "show": prep.show.name, "show_file": str(prep.show.path),
        "venue": prep.venue.name, "width": prep.venue.width, "height": prep.venue.height, "fps": prep.fps,
        "range": {"first_frame": chunks[0].start if chunks else 0, "last_frame": chunks[-1].stop - 1 if chunks else -1},
        "segments": [{"kind": s.kind, "cue": s.cue, "label": s.label, "start_frame": s.start,
                      "stop_frame": s.stop} for s in prep.segments],
        "files": files,
    }


@dataclass
class Summary:
    frames: int
    stills: int
    transition_frames: int
    skipped_chunks: int  # units reused by --resume (their fingerprints matched)
    images_written: int
    light_frames: int
    seconds: float
    out: Path
    movie: Path | None
    peak_rss_mb: float
    cache_mb: float
    lines: list[str]
    rendered: dict[str, int] = field(default_factory=dict)  # units rendered, by status before (new, changed, ...)


def progress_where(chunk: Chunk, frame: int, fps: float) -> str:
    """``cue <n> <kind> HH:MM:SS:FF``: where a render is, for its progress."""
    kind = "hold" if chunk.still else chunk.segment.kind
    return f"cue {chunk.segment.cue} {kind} {timecode(frame, fps)}"


def _hms(seconds: float) -> str:
    s = max(0, int(round(seconds)))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class Progress:
    """The render's progress in the show's frames (a hold's still counts for its frames),
    with the current cue and timecode, updated as each image is written.

    On a terminal: a tqdm bar. Otherwise (a log file, a pipe, a service's journal): one
    plain line every ``every_s`` seconds and one at the end, with frames done, the
    rates and the time left (from the images left at this run's image rate, since a
    hold's still covers many frames at once and a fade's frames one each).
    """

    def __init__(self, name: str, fps: float, total_frames: int, done_frames: int, total_images: int,
                 every_s: float = 30.0, stream=None, clock: Callable[[], float] = time.monotonic,
                 tty: bool | None = None):
        self.name, self.fps = name, fps
        self.total, self.done, self.images_total = total_frames, done_frames, total_images
        self.start_done = done_frames
        self.images = 0
        self.every_s, self.clock = every_s, clock
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)()) if tty is None else tty
        self.started = self.last = clock()
        self.where = ""
        self.bar = None
        if self.tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total_frames, initial=done_frames, unit="frame", dynamic_ncols=True, desc=name,
                            file=self.stream,
                            bar_format="{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} frames "
                                       "[{elapsed}<{remaining}, {rate_fmt}] {postfix}")

    def image(self, chunk: Chunk, frame: int) -> None:
        """One image written: a hold's still (its whole hold) or one frame."""
        self.advance(chunk.stop - chunk.start if chunk.still else 1, 1, progress_where(chunk, frame, self.fps))

    def advance(self, frames: int, images: int, where: str) -> None:
        """``frames`` more show frames done in ``images`` images (from any worker); ``where``
        the latest cue, kind and timecode."""
        self.done += frames
        self.images += images
        self.where = where or self.where
        if self.bar is not None:
            self.bar.set_postfix_str(self.where, refresh=False)
            self.bar.update(frames)
            return
        now = self.clock()
        if now - self.last >= self.every_s:
            self.last = now
            self._line(now)

    def line(self, now: float | None = None) -> str:
        now = self.clock() if now is None else now
        elapsed = max(now - self.started, 1e-9)
        frames = self.done - self.start_done
        pct = 100.0 * self.done / self.total if self.total else 100.0
        left = (self.images_total - self.images) * elapsed / self.images if self.images else None
        return (f"{self.name}: {self.done}/{self.total} frames ({pct:.1f} %), {frames / elapsed:.2f} frames/s "
                f"({self.images / elapsed:.2f} images/s), {self.where or 'starting'}, {_hms(elapsed)} elapsed, "
                + ("time left unknown" if left is None else f"{_hms(left)} left"))

    def _line(self, now: float) -> None:
        print(self.line(now), file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        else:
            self._line(self.clock())


def sweep_stale_temps(out: Path, everyone: bool = False) -> int:
    """Remove the temp files a killed render left in ``out`` (their writer's process is
    gone; a running render's own are kept); returns how many went. ``everyone``: every
    temp, whatever its pid (a distributed render at its end, holding the folder's lock
    with every task finished: what is left came from a worker killed on any host)."""
    gone = 0
    if not out.is_dir():
        return 0
    for path in out.rglob(".*.tmp*"):
        m = TEMP_NAME.match(path.name)
        if m is None or not path.is_file():
            continue
        try:
            if not everyone:
                os.kill(int(m.group(1)), 0)
                continue  # that process still runs
        except ProcessLookupError:
            pass
        except (PermissionError, OverflowError, ValueError):
            continue
        try:
            path.unlink()
            gone += 1
        except OSError:
            pass
    return gone


# The names of the images a render writes (frame_name, hold_name), .exr and .png
IMAGE_NAME = {"frames": re.compile(r"f\d{6,}\.(exr|png)"), "holds": re.compile(r"cue_.+_f\d{6,}\.(exr|png)")}


def sweep_old_images(out: Path, keep: set[str]) -> list[str]:
    """Remove from ``out``'s frames/ and holds/ every image by this renderer's names that is
    not in ``keep`` (the manifest's paths): after a whole show is rendered, what an earlier
    render of it left there (frames past a shortened show's end, holds under their old frame
    number, previews the settings no longer make) would otherwise lie among its files,
    listed nowhere, and be read as the show by anything that takes the folder's image
    sequence. Other files are left alone. Returns the removed paths, relative to ``out``."""
    gone = []
    for sub, pattern in IMAGE_NAME.items():
        folder = out / sub
        if not folder.is_dir():
            continue
        for path in sorted(folder.iterdir()):
            rel = f"{sub}/{path.name}"
            if rel in keep or not pattern.fullmatch(path.name) or not path.is_file():
                continue
            _remove_old(path)
            gone.append(rel)
    return gone


def default_out(show: Show, scale: float) -> Path:
    """``renders/<show>/``, or ``renders/<show>-draft/`` for a draft (``scale`` < 1)."""
    return Path("renders") / (show.name if scale == 1 else f"{show.name}-draft")


@dataclass
class UnitResult:
    """What became of one unit: its fingerprint, its status before (``complete``: reused,
    else ``render``/``new``/``changed``/``incomplete``), the EXRs written, and figures."""

    index: int
    fingerprint: str
    status: str
    written: int = 0
    light_frames: int = 0
    cache_bytes: int = 0
    peak_rss_mb: float = 0.0
    error: str | None = None   # a user error on a worker, as its one line
    warnings: tuple[str, ...] = ()


# --workers auto: a local cluster from this much work, in images x megapixels (a render's
# images times its width x height / 1e6), and from one unit per worker. Below it the
# cluster's start (worker processes importing torch, each loading the venue: 14-24 s of
# wall at load 3-4 here, 8-15 CPU s) costs more than the second core saves. Measured with
# bench/bench_show.py --workers 2 (docs/show.md, scale-out figures): 2 workers win from 3
# units (182 images, 168 image-megapixels) at 1280x720 and from 18 units (1,106 images,
# 255) at 640x360; per unit they save about the same share of a unit's cost, so the
# start is paid back after about this much work whatever the size.
AUTO_MIN_MEGAPIXELS = 250.0
# ... and from this many cores. On 2 cores one process keeps about 1.8 of them busy (the
# kernel's thread, the files' writer and the movie's encoder overlap) and a unit costs 2
# workers more CPU (two processes sharing one L3 and memory bus), so one process won the
# whole-show bench three runs in a row (1.72 h against 1.84 h and 2.12 against 2.64 h on
# 2026-12-17, 2.16 against 2.42 h the session before; docs/show.md); with more cores than one
# process can use, a worker per core takes them (not measured here: this machine has 2).
AUTO_MIN_CORES = 3


def parse_part(text: str) -> tuple[int, int]:
    """``I/N`` -> (I, N), 1 <= I <= N."""
    i, sep, n = text.partition("/")
    try:
        part = int(i), int(n)
    except ValueError:
        part = None
    if not sep or part is None or not 1 <= part[0] <= part[1]:
        raise ShowrenderError(f"--part {text!r}: expected I/N with 1 <= I <= N (the I-th of N parts), e.g. 3/8")
    return part


def part_units(count: int, part: tuple[int, int] | None) -> list[int]:
    """The indices of the units of part (I, N): every N-th unit from the (I-1)-th, so
    each part gets a share of every stretch of the show (fog-heavy or not)."""
    if part is None:
        return list(range(count))
    i, n = part
    return list(range(i - 1, count, n))


def choose_workers(opts: RenderOptions, images: int, pixels: int, units: int) -> int:
    """Worker processes for a local render: ``opts.workers``, or by default (``--workers
    auto``) one per core for a render of ``images`` images of ``pixels`` pixels each in
    ``units`` units, from AUTO_MIN_CORES cores, AUTO_MIN_MEGAPIXELS of work and at least
    one unit per core; one (this process) for less."""
    if opts.workers is not None:
        if opts.workers < 1:
            raise ShowrenderError(f"--workers {opts.workers}: expected 1 or more")
        return opts.workers
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    work = images * pixels / 1e6
    return cores if cores >= AUTO_MIN_CORES and units >= cores and work >= AUTO_MIN_MEGAPIXELS else 1


# glibc's mallopt parameters (malloc.h): a block above M_MMAP_THRESHOLD bytes is its own mmap,
# and free memory at the heap's top beyond M_TRIM_THRESHOLD goes back to the kernel.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
# The kernel's temporaries at 1280x720 reach a few hundred MB: below this they are reused.
MMAP_THRESHOLD = 512 * 2**20
TRIM_THRESHOLD = 2 * MMAP_THRESHOLD


def keep_freed_memory() -> bool:
    """Let this process's malloc reuse the render's freed large blocks instead of mapping fresh
    zeroed pages for each one; True when the setting was made. Once per render process (this
    one for ``--workers 1``, each Dask worker), before its first unit; it stays for the process.

    glibc maps every block above its mmap threshold on its own and unmaps it on free; its
    self-tuning raises the threshold to at most 32 MB, and setting any threshold (a Dask
    nanny starts its workers with ``MALLOC_TRIM_THRESHOLD_=65536``) leaves it at 128 kB. The
    kernel's frame-sized and larger temporaries were then page-faulted in anew for every
    frame. Measured (``bench/bench_show.py``'s excerpt, one process, load 3-6): at 640x360 the
    Dask variable made a unit 7 -> 10 CPU s (system time 0.9 -> 7.1 s for two units); at
    1280x720, without it, a unit 24.3 CPU s with 4.1 million page faults for two units, with
    this setting 21.5 CPU s and 0.3 million, peak resident memory 2.0 -> 2.4 GB. The threshold
    is MMAP_THRESHOLD (512 MB), freed memory kept up to TRIM_THRESHOLD. Nothing is done where
    the user set ``MALLOC_MMAP_THRESHOLD_`` (theirs to keep) or the C library is not glibc."""
    if "MALLOC_MMAP_THRESHOLD_" in os.environ or not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        return bool(libc.mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) \
            and bool(libc.mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD))
    except (OSError, AttributeError):  # not glibc: its malloc has its own rules
        return False


def render_unit(renderer: Renderer, movie: Movie | None, unit: list[Chunk], fingerprint: str,
                on_image: Callable[[Chunk, int], None] | None,
                encoder: MovieEncoder | None = None) -> tuple[int, int]:
    """Render one unit and its movie segment (closed when the unit is complete, removed
    when it is not); returns (EXRs written, light-frames computed). With ``encoder`` the
    segment is closed by it, once its last frames are encoded, while the next unit renders
    (the caller finishes the encoder)."""
    seg = movie.segment(unit, fingerprint) if movie is not None else None
    before = renderer.light_frames
    try:
        written = renderer.render(unit, seg, fingerprint, on_image, encoder)
        if seg is not None:
            if encoder is not None:
                encoder.close(seg)
            else:
                seg.close()
    except BaseException:
        if seg is not None and encoder is None:  # an encoder aborts the segments it holds
            seg.abort()
        raise
    return written, renderer.light_frames - before


def render_here(renderer: Renderer, movie: Movie | None, units: list[list[Chunk]], mine: list[int],
                opts: RenderOptions, progress: Callable[[int], Progress | None]) -> list[UnitResult]:
    """Render units ``mine`` in this process, one after another (``--workers 1``):
    fingerprints in one pass forward in time, then each unit's status (``--resume``),
    render or reuse, and its movie segment. ``progress(done_frames)`` makes the bar."""
    keep_freed_memory()
    prints = renderer.fingerprints([units[k] for k in mine])
    status = [renderer.status(units[k], f) if opts.resume else "render" for k, f in zip(mine, prints)]
    bar = progress(sum(unit_frames(units[k]) for k, st in zip(mine, status) if st == "complete"))
    results = []
    try:
        # one movie encoder for the run: a unit's last movie frames are encoded beside the next unit's kernel
        with movie_encoding(renderer.show.exposure_ev, renderer.write_depth(), movie is not None) as encoder:
            for k, f, st in zip(mine, prints, status):
                unit = units[k]
                if st == "complete":
                    if movie is not None:
                        movie.ensure_segment(unit, f)
                    results.append(UnitResult(k, f, st))
                    continue
                written, light_frames = render_unit(renderer, movie, unit, f, None if bar is None else bar.image,
                                                    encoder)
                results.append(UnitResult(k, f, st, written, light_frames, renderer.cache_bytes))
    finally:
        if bar is not None:
            bar.close()
    return results


def assemble_check(renderer: Renderer, movie: Movie | None, units: list[list[Chunk]]) -> list[UnitResult]:
    """``--assemble``: every unit must be complete (as ``--resume`` judges it); their
    segments are encoded from the files where a part left none."""
    prints = renderer.fingerprints(units)
    results, missing = [], []
    for k, (unit, f) in enumerate(zip(units, prints)):
        st = renderer.status(unit, f)
        if st != "complete":
            missing.append((k, unit, st))
        results.append(UnitResult(k, f, st))
    if missing:
        k, unit, st = missing[0]
        raise ShowrenderError(
            f"{renderer.out}: {len(missing)} of {len(units)} unit(s) not finished, the first unit {k + 1} "
            f"(frames {unit[0].start}-{unit[-1].stop - 1}, cue {unit[0].segment.cue}: {st}); render the parts "
            "again (or this command with --resume instead of --assemble)")
    if movie is not None:
        for unit, f in zip(units, prints):
            movie.ensure_segment(unit, f)
    return results


def render_show(show: Show, opts: RenderOptions, echo: Callable[[str], None] = print) -> Summary:
    """Render ``show`` as described in this module's docstring; returns the summary.

    The units run in this process (``opts.workers`` 1), on a local Dask cluster
    (``workers`` N) or on ``opts.scheduler``'s cluster (``pipeline/distributed.py``);
    ``opts.part`` renders one part of a farm's split, ``opts.assemble`` only joins."""
    from showrender.pipeline.render_lock import RenderLock

    started = time.perf_counter()
    if opts.part is not None and opts.assemble:
        raise ShowrenderError("--part and --assemble: a part renders, --assemble joins the parts; use one")
    if opts.part is not None and not 1 <= opts.part[0] <= opts.part[1]:
        raise ShowrenderError(f"--part {opts.part[0]}/{opts.part[1]}: expected I/N with 1 <= I <= N")
    prep = prepare(show, opts)
    for w in prep.warnings:
        echo(f"warning: {w}")
    out = opts.out or default_out(show, opts.scale)
    chunks, first, last = plan_chunks(prep, opts)
    if not chunks:
        raise ShowrenderError(f"{show.path}: nothing to render in the range asked for "
                              f"(the show has {prep.frame_count} frames, {len(prep.segments)} segments)")
    renderer = Renderer(prep, out, opts)
    hint = f"by default {default_out(show, 1)}/ for a full render, {default_out(show, 0.5)}/ for a draft"
    check_folder(out, renderer.settings(), hint)
    with RenderLock(out, opts.part, echo):
        return _render_locked(prep, opts, out, chunks, first, last, renderer, echo, started)


def _render_locked(prep: Prepared, opts: RenderOptions, out: Path, chunks: list[Chunk], first: int, last: int,
                   renderer: Renderer, echo: Callable[[str], None], started: float) -> Summary:
    from showrender.version import __version__

    show = prep.show
    whole = opts.part is None
    if whole:  # a part leaves the sweep to the whole render: other parts' temps may be live on other hosts
        swept = sweep_stale_temps(out)
        if swept:
            echo(f"removed {swept} temp file(s) an interrupted render left in {out}")
    try:
        write_folder(out, renderer.settings(), __version__)
        lines = write_cue_split(prep, out)
    except OSError as err:
        raise ShowrenderError(f"{out}: cannot write: {err.strerror or err}") from None
    echo(f"{show.name}: {prep.frame_count} frames at {prep.fps:g} fps ({prep.frame_count / prep.fps:.2f} s), "
         f"{sum(s.kind == 'hold' for s in prep.segments)} holds, "
         f"{sum(s.kind == 'transition' for s in prep.segments)} transitions; {prep.venue.width}x{prep.venue.height}")
    for line in lines:
        echo("  " + line)
    units = plan_units(chunks)
    mine = part_units(len(units), opts.part)
    all_images = sum(unit_images(u) for u in units)
    workers = 1 if opts.assemble or opts.scheduler else choose_workers(
        opts, sum(unit_images(units[k]) for k in mine), prep.venue.width * prep.venue.height, len(mine))
    here = opts.assemble or (workers == 1 and not opts.scheduler)
    if here:
        note = renderer.choose_march(all_images)
        if note:
            echo(f"warning: {note}")
    video = show.render.video
    movie = None
    if opts.video:
        movie = Movie(prep, out, opts.codec or video.codec, video.crf, renderer.movie_caption,
                      png_clean=not renderer.preview_caption)
    if opts.part is not None:
        echo(f"part {opts.part[0]} of {opts.part[1]}: {len(mine)} of {len(units)} unit(s), "
             f"{sum(unit_images(units[k]) for k in mine)} of {all_images} images")

    def progress(done_frames: int) -> Progress | None:
        if not opts.progress:
            return None
        return Progress(show.name, prep.fps, sum(unit_frames(units[k]) for k in mine), done_frames,
                        sum(unit_images(units[k]) for k in mine), every_s=opts.progress_every)

    if opts.assemble:
        results = assemble_check(renderer, movie, units)
    elif here:
        results = render_here(renderer, movie, units, mine, opts, progress)
    else:
        from showrender.pipeline.distributed import render_distributed

        results = render_distributed(prep, renderer, movie, units, mine, opts, workers,
                                     renderer.compile_wanted(all_images), progress, echo)
    movie_path = sheet = None
    if whole:
        prints = [r.fingerprint for r in sorted(results, key=lambda r: r.index)]
        if movie is not None:
            movie_path = movie.join(units, prints)
        extra = {"cue split": "cues.txt", "cue split (json)": "cues.json", "render settings": "render.json"}
        if movie_path is not None:
            extra["movie"] = movie_path.name
        sheet = write_contact_sheet(prep, chunks, out, png_clean=not renderer.preview_caption)
        if sheet is not None:
            extra["contact sheet"] = sheet.name
        by_chunk = {id(c): f for u, f in zip(units, prints) for c in u}
        index = manifest(prep, chunks, out, extra, renderer.previews, by_chunk)
        _write_json(out / "manifest.json", index)
        if opts.cues is None and opts.start_s is None and opts.end_s is None:
            old = sweep_old_images(out, {f["path"] for f in index["files"]})
            if old:
                echo(f"removed {len(old)} image(s) of an earlier render that this show no longer has "
                     f"({', '.join(old[:3])}{', ...' if len(old) > 3 else ''})")
        if not here:
            sweep_stale_temps(out, everyone=True)  # a killed worker's, from any host (the lock is ours)
    return _summary(prep, opts, out, chunks, units, mine, results, renderer, movie_path, sheet, first, last,
                    time.perf_counter() - started, echo)


def _summary(prep: Prepared, opts: RenderOptions, out: Path, chunks: list[Chunk], units: list[list[Chunk]],
             mine: list[int], results: list[UnitResult], renderer: Renderer, movie: Path | None,
             sheet: Path | None, first: int, last: int, seconds: float, echo: Callable[[str], None]) -> Summary:
    show = prep.show
    skipped = sum(r.status == "complete" for r in results)
    rendered: dict[str, int] = {}
    for r in results:
        if r.status != "complete":
            rendered[r.status] = rendered.get(r.status, 0) + 1
    written = sum(r.written for r in results)
    light_frames = sum(r.light_frames for r in results)
    cache_mb = max([r.cache_bytes for r in results] + [0]) / 1e6
    images = sum(unit_images(units[r.index]) for r in results if r.status != "complete")
    mine_chunks = [c for k in mine for c in units[k]]
    stills = sum(1 for c in mine_chunks if c.still)
    moving = sum(c.stop - c.start for c in mine_chunks if not c.still)
    rss = max([resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024] + [r.peak_rss_mb for r in results])
    summary = Summary(sum(unit_frames(units[k]) for k in mine), stills, moving, skipped, written, light_frames,
                      seconds, out, movie, rss, cache_mb, [], rendered)
    rate = images / seconds
    lines = [
        f"rendered {show.name}: frames {first}-{last - 1} ({timecode(first, prep.fps)}-{timecode(last - 1, prep.fps)}), "
        f"{stills} hold stills + {moving} transition frames"
        + (f" (part {opts.part[0]} of {opts.part[1]})" if opts.part else "")
        + (" (assembled from finished units)" if opts.assemble else "")
    ]
    if opts.resume:
        why = ", ".join(f"{n} {st}" for st, n in sorted(rendered.items()))
        lines.append(f"  resume: {skipped} of {len(results)} unit(s) already complete (reused: every file there with "
                     f"this render's fingerprint), {len(results) - skipped} re-rendered" + (f" ({why})" if why else ""))
    lines += [
        f"  {written} EXR written, {light_frames} fixture contributions computed by the kernel, "
        f"{rate:.2f} images/s, {seconds:.1f} s",
        f"  memory: peak {rss:.0f} MB resident (per process), fixture cache {cache_mb:.0f} MB",
    ]
    if opts.part is not None:
        lines.append(f"  out: {out}/ (this part's frames and movie segments; the movie, contact sheet and manifest "
                     "come with --assemble once every part is done)")
    else:
        lines.append(f"  out: {out}/ (manifest.json" + (f", {movie.name}" if movie else "")
                     + (", contact_sheet.png" if sheet else "") + ")")
    summary.lines = lines
    for line in summary.lines:
        echo(line)
    return summary
