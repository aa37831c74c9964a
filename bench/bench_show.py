"""Show render throughput with and without the per-fixture cache (a benchmark, not a test).

A synthetic show excerpt on a synthetic 1280x720 floor venue: 24 fixtures
(12 moving spots with gobos, 12 moving washes), fog with 8 steps, two
cues of a 2 s fade and a 3 s hold after a starting look, so 40 % of the
time is in fades. Each fade cross-fades 8 fixtures' intensity, recolours 4
washes and moves 2 spots (pan/tilt), as a busy song might. Everything runs through the real
pipeline: cue list -> DMX playback -> fixture models -> looks -> pixels.

Measured in one run (the machine is shared: compare ratios, not absolutes):

1. cached: every frame of the excerpt through ``ContributionCache``
   (one still per hold, every transition frame), pixels only;
2. uncached: ``render_looks`` (all lit fixtures every frame) on every
   ``--uncached-every``-th transition frame of the same excerpt;
3. with files: the same excerpt through the show renderer itself
   (``Renderer`` and ``Movie``): EXR (half, ZIP) + PNG per image, every
   frame into the H.264 movie, holds repeated from their still;
4. 1 of 96: a 96-fixture venue (``--ratio-size``) where one fixture moves
   per frame, cached against uncached per frame.

The 2-hour figure extrapolates the excerpt's composition (40 % fades, a
cue every 5 s) to 216,000 frames at 30 fps.

``--workers N`` measures the scale-out and the whole show instead
(:func:`bench_workers`): excerpts of ``--cues`` lengths (default 2 and 12 cues
of the same composition, one unit of 61 images each) written to disk as a
venue folder and a show file and rendered by ``render_show`` itself, every
file written (EXR, the holds' PNG previews, movie segments and the join,
contact sheet, manifest), three ways one after the other (issue 16's three): in this
process with torch's default thread count (``--threads`` the cores: the default when
the issue was filed; ``--skip-default-threads`` leaves it out), in this process with one
kernel thread beside the writer (``--workers 1``, the default below ``--workers auto``'s
threshold) and on a new local Dask cluster of N one-thread worker processes; a line through (units, seconds) per way gives
the fixed cost, the cost per unit, the 2-hour show (1,440 units and its join),
the speed-up and the excerpt length where N workers start to win. Then the
machinery's cost: the cluster's start, bytes sent per task, per-unit
scheduling overhead and joining a 2-hour movie from segments. The load
average and CPU seconds (children included) are printed beside each figure.

    python bench/bench_show.py [--width 1280 --height 720 --steps 8 --device cpu]
    python bench/bench_show.py --workers 2 [--cues 2,12] [--eager]   (the whole-show figure, docs/show.md)
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from showrender.model.look import Fog  # noqa: E402
from showrender.model.patch import Mounting, PatchedFixture  # noqa: E402
from showrender.model.show import Cue, FixtureLevels, RenderSettings, Show  # noqa: E402
from showrender.model.venue import Camera, VenueLight, VenueSpec  # noqa: E402
from showrender.pipeline.cache import ContributionCache, resolve_dtype  # noqa: E402
from showrender.pipeline.playback import DmxShow, fixture_models  # noqa: E402
from showrender.pipeline.render import render_looks  # noqa: E402
from showrender.pipeline.rig import Rig  # noqa: E402
from showrender.pipeline.venue import Venue  # noqa: E402
from synthetic import floor_hits, floor_radiance  # noqa: E402

FPS = 30
SHOW_FRAMES = 2 * 3600 * FPS


def make_venue(width: int, height: int, count: int) -> Venue:
    """A floor seen from the audience, ``count`` fixtures on two overhead trusses."""
    camera = {"position": [0.0, -10.0, 3.0], "look_at": [0.0, 1.0, 0.8], "up": [0, 0, 1],
              "fov_deg": 60.0, "fov_axis": "x", "width": width, "height": height}
    points, hit = floor_hits(camera)
    half = count // 2
    xs = np.linspace(-6, 6, half)
    positions = [(float(x), 0.0, 6.0) for x in xs] + [(float(x), 3.0, 6.5) for x in xs]
    positions += [(0.0, 1.5, 7.0)] * (count - len(positions))
    passes = np.stack([floor_radiance(points, hit, np.array(p), 1000.0, 0.5) for p in positions]).astype(np.float16)
    lights = tuple(VenueLight(f"L{i + 1}", p, Path("-"), 1000.0) for i, p in enumerate(positions))
    spec = VenueSpec(path=Path("-"), name=f"bench-{count}", camera=Camera(
        tuple(camera["position"]), tuple(camera["look_at"]), (0.0, 0.0, 1.0), 60.0, width, height, "x"),
        position_pass=Path("-"), lights=lights, fog_far_m=40.0)
    venue = Venue(spec=spec, positions=torch.from_numpy(points.astype(np.float32)), hit=torch.from_numpy(hit),
                  passes=torch.from_numpy(passes))
    c = (np.arange(256) + 0.5) / 256 - 0.5
    r = np.hypot(c[None], c[:, None])
    venue.gobo_images["rings"] = torch.from_numpy((np.sin(r * 60) > 0).astype(np.float32)[..., None])
    venue.gobo_images["breakup"] = torch.from_numpy(
        (np.sin(c[None] * 40) * np.cos(c[:, None] * 33) > 0.1).astype(np.float32)[..., None])
    return venue


def make_show(venue: Venue, count: int, moving: int = 2, fade: float = 2.0, hold: float = 3.0,
              cues: int = 2) -> Show:
    """Spots on the front truss, washes on the back; ``cues`` cues of ``fade`` + ``hold`` after the
    starting look (a cue every 5 s, as the 2-hour benchmark show: 1,440 of them). The random
    draws are made cue after cue, so the first cues are the same whatever ``cues`` is."""
    half = count // 2
    patch = []
    for i, light in enumerate(venue.spec.lights):
        spot = i < half
        patch.append(PatchedFixture(f"{'spot' if spot else 'wash'}{i + 1}",
                                    "generic/moving-spot" if spot else "generic/moving-wash",
                                    1 + i // 21, 1 + (i % 21) * 24,
                                    light=light.id, mode="standard", mounting=Mounting("hanging")))
    rng = np.random.default_rng(1)
    aim = lambda: (float(rng.uniform(-4, 4)), float(rng.uniform(-1, 4)), 0.0)  # noqa: E731
    first = {}
    for fx in patch:
        if fx.id.startswith("spot"):
            first[fx.id] = FixtureLevels(intensity=0.6, aim=aim(), zoom_deg=16, gobo="rings" if len(first) % 2 else "breakup")
        else:
            first[fx.id] = FixtureLevels(intensity=0.5, aim=aim(), color=(0.4, 0.25, 0.1), zoom_deg=30)
    count_cues, cues = cues, [Cue(1, "1", "look A", hold=0.0, levels=first)]  # the excerpt starts with a fade
    ids = [fx.id for fx in patch]
    spots = [i for i in ids if i.startswith("spot")]
    washes = [i for i in ids if i.startswith("wash")]
    for n in range(2, count_cues + 2):
        lv = {}
        for fid in rng.choice(ids, 8, replace=False):
            lv[str(fid)] = FixtureLevels(intensity=float(rng.uniform(0.1, 1.0)))
        for fid in rng.choice(washes, 4, replace=False):
            old = lv.get(str(fid), FixtureLevels())
            lv[str(fid)] = FixtureLevels(intensity=old.intensity, color=tuple(float(c) for c in rng.uniform(0.05, 0.45, 3)))
        for fid in rng.choice(spots, moving, replace=False):
            old = lv.get(str(fid), FixtureLevels())
            lv[str(fid)] = FixtureLevels(intensity=old.intensity, aim=aim())
        cues.append(Cue(n, str(n), f"look {n}", up=fade, down=fade, move=fade, hold=hold, levels=lv))
    return Show(path=ROOT / "bench" / "bench_show.yaml", name="bench", venue=Path("-"), fps=FPS, patch=tuple(patch),
                fog=Fog(0.03, 0.9, 0.3), cues=tuple(cues), render=RenderSettings(fog_steps=8))


def excerpt(venue: Venue, show: Show):
    models = fixture_models(show, {l.id: l.position for l in venue.spec.lights})
    dmx = DmxShow(show, models)
    rig = Rig(show, models, {l.id: l.pass_intensity for l in venue.spec.lights})
    return dmx, rig


def render_cached(venue, dmx, rig, device, steps, dtype, compiled=False):
    """Every unit as the renderer plans it (one still per hold, each transition with the
    hold after it, one cold cache per unit); pixels only, no files."""
    from showrender.pipeline.show_render import Chunk, plan_units

    times, light_frames, stills, moving, cache_bytes = 0.0, 0, 0, 0, 0
    images = []
    chunks = [Chunk(seg, seg.start, seg.stop) for seg in dmx.segments()]
    for unit in plan_units(chunks):
        frames = [i for c in unit for i in ([c.start] if c.still else range(c.start, c.stop))]
        looks = [rig.look(dmx.state_at(i / FPS), i / FPS) for i in frames]
        cache = ContributionCache(venue, device, steps, 0, rig.show.fog, dtype, compiled=compiled)
        t0 = time.perf_counter()
        out = cache.render(looks)
        if device.type == "cuda":
            torch.cuda.synchronize()
        times += time.perf_counter() - t0
        light_frames += cache.light_frames
        cache_bytes = max(cache_bytes, cache.bytes_held)
        stills += sum(c.still for c in unit)
        moving += sum(c.stop - c.start for c in unit if not c.still)
        images.append((unit, frames, out))
    return times, light_frames, stills, moving, cache_bytes, images


# -- frame writes, step by step (issue 17) ------------------------------------------------------------

def _clock():
    """(CPU seconds of the whole process, all its threads; wall seconds)."""
    return time.process_time(), time.perf_counter()


def _timed(fn, items, repeat: int = 3):
    """Best of ``repeat`` passes of ``fn`` over ``items``: (CPU ms, wall ms) per item, taken
    from the pass with the least CPU time (the machine is shared: the least-disturbed pass)."""
    return _timed_together({"": fn}, items, repeat)[""]


def _timed_together(fns: dict, items, repeat: int = 3) -> dict:
    """:func:`_timed` of each of ``fns`` (name: function), their passes interleaved (pass 1 of
    each, then pass 2 of each...), so that a change in the machine's load between them
    weighs on all alike and their ratio holds."""
    best: dict = {}
    for _ in range(repeat):
        for name, fn in fns.items():
            c0, w0 = _clock()
            for item in items:
                fn(item)
            c1, w1 = _clock()
            run = ((c1 - c0) / len(items) * 1000, (w1 - w0) / len(items) * 1000)
            if name not in best or run[0] < best[name][0]:
                best[name] = run
    return best


def fade_frames(width: int, height: int, count: int, steps: int, device: torch.device, fixtures: int = 24):
    """``count`` consecutive frames of the benchmark show's first fade (2 spots moving, 8
    fixtures fading, 4 washes recolouring) at ``width`` x ``height``: the frames, the
    kernel's CPU and wall ms per frame (cache warm: the fade's moving fixtures only), the
    prepared show and the renderer's chunk of those frames."""
    from showrender.pipeline.show_render import Chunk, Prepared

    venue = make_venue(width, height, fixtures)
    show = make_show(venue, fixtures)
    dmx, rig = excerpt(venue, show)
    seg = next(s for s in dmx.segments() if s.kind == "transition")
    frames = list(range(seg.start, min(seg.stop, seg.start + count + 1)))
    looks = [rig.look(dmx.state_at(i / FPS), i / FPS) for i in frames]
    cache = ContributionCache(venue, device, steps, 0, show.fog, resolve_dtype("auto", device))
    images = cache.render(looks[:1])  # the cold start: every lit fixture once, not a fade frame's cost
    c0, w0 = _clock()
    images += cache.render(looks[1:])
    c1, w1 = _clock()
    n = len(looks) - 1
    prep = Prepared(show, venue, rig, FPS, dmx.frame_count, dmx.segments(), dmx.state_at)
    return images[1:], ((c1 - c0) / n * 1000, (w1 - w0) / n * 1000), prep, Chunk(seg, frames[1], frames[-1] + 1)


def write_steps(sizes: list[tuple[int, int]], count: int, steps: int, device: torch.device) -> None:
    """Per-frame CPU and wall ms of each step of writing a fade frame, at each size, beside
    the kernel's time for the same frames; EXR bytes per frame per compression."""
    import os

    import OpenEXR

    from showrender.formats.display_image import write_png
    from showrender.formats.exr import COMPRESSIONS, to_half, write_exr
    from showrender.formats.video import VideoWriter
    from showrender.pipeline.display import to_display
    from showrender.pipeline.show_render import Renderer, RenderOptions

    from showrender.pipeline.frame_writes import EXR_ZIP_LEVEL, kernel_threads

    torch.set_num_threads(kernel_threads())  # the render's split: the writer's core is not the kernel's
    print(f"frame writes, step by step: {count} fade frames per size, best of 3; CPU = the process's CPU time "
          f"(all threads), wall = elapsed; torch {torch.get_num_threads()} threads, load average "
          + _load_average())
    print(f"{'size':>10} {'step':<32} {'CPU ms':>8} {'wall ms':>8} {'bytes':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for width, height in sizes:
            images, kernel, prep, chunk = fade_frames(width, height, count, steps, device)
            renderer = Renderer(prep, Path(tmp), RenderOptions(out=Path(tmp), device=str(device), progress=False))
            headers = [renderer.header(chunk, chunk.start + k, "0" * 64) for k in range(len(images))]
            size = f"{width}x{height}"

            def row(step, t, nbytes=None):
                print(f"{size:>10} {step:<32} {t[0]:8.1f} {t[1]:8.1f} {'' if nbytes is None else f'{nbytes:10.0f}'}",
                      flush=True)

            row(f"kernel (fog {steps}, 2 moving)", kernel)
            halves = [to_half(img) for img in images]
            row("half conversion", _timed(to_half, images))
            row("display transform", _timed(lambda h: to_display(h, 0.0), halves))
            rgb8 = [to_display(h, 0.0) for h in halves]
            png = Path(tmp) / "f.png"
            row("PNG (zlib 3, Sub)", _timed(lambda r: write_png(png, r), rgb8), png.stat().st_size)
            items = list(zip(halves, headers))
            # each compression as the render writes it (ZIP at EXR_ZIP_LEVEL) on the one pool
            # thread, ZIP at OpenEXR's default level beside it, and ZIP on two pool threads
            ways = [(1, comp, EXR_ZIP_LEVEL if comp in ("zip", "zips") else None) for comp in COMPRESSIONS]
            ways[1:1] = [(1, "zip", None)]
            ways += [(2, "zip", EXR_ZIP_LEVEL), (2, "zip", None)]
            exr = Path(tmp) / "f.exr"
            sizes_b: dict = {}

            def way(threads, comp, level):
                def one(item):
                    OpenEXR.set_global_thread_count(threads)
                    write_exr(exr, item[0], header=item[1], compression=comp, zip_level=level)
                    sizes_b[(threads, comp, level)] = exr.stat().st_size
                return one

            found = _timed_together({w: way(*w) for w in ways}, items, repeat=5)
            for (threads, comp, level), t in found.items():
                name = f"EXR {comp}" + ("" if comp not in ("zip", "zips") else f" level {level or 4}")
                row(f"{name}, {threads} thr", t, sizes_b[(threads, comp, level)])
            OpenEXR.set_global_thread_count(os.cpu_count() or 1)

            # a unit's movie as the show writes it: the fade's 60 frames (cycled), then its
            # hold's still repeated over the hold's 90 frames (3 s), which x264 encodes frame
            # by frame; x264 as the render runs it (one thread) and on its own thread count
            # (what libavcodec's default gives on this machine: the setting before)
            clip = (rgb8 * (60 // len(rgb8) + 1))[:60]
            best: dict = {}
            for _ in range(3):  # interleaved, the least CPU of 3 kept
                for label, threads in (("1 thread", None), ("auto threads", "0")):
                    w = VideoWriter(Path(tmp) / "m.mp4", width, height, FPS, "h264", 18)
                    if threads is not None:
                        w.stream.options = {**w.stream.options, "threads": threads}
                    c0, w0 = _clock()
                    for r in clip:
                        w.write(r)
                    c1, w1 = _clock()
                    w.write(rgb8[-1], repeat=90)
                    w.close()
                    c2, w2 = _clock()
                    run = ((c1 - c0) / len(clip) * 1000, (w1 - w0) / len(clip) * 1000,
                           (c2 - c1) / 90 * 1000, (w2 - w1) / 90 * 1000, (Path(tmp) / "m.mp4").stat().st_size)
                    if label not in best or run[0] + run[2] * 1.5 < best[label][0] + best[label][2] * 1.5:
                        best[label] = run
            for label, run in best.items():
                row(f"H.264 fade, {label}", run[:2])
                row(f"H.264 hold repeat, {label}", run[2:4], run[4])


def write_split(size: tuple[int, int], frames: int, moving: int, steps: int, device: torch.device,
                configs: list[tuple[int, int, int]]) -> None:
    """The renderer's own loop (kernel, files, movie) over ``frames`` frames of the first fade,
    once per (torch threads, OpenEXR threads, frames written ahead) in ``configs``: which
    split of the 2 cores writes a frame soonest. Same frames, same process, one after another."""
    import os

    from showrender.formats.exr import set_threads
    from showrender.pipeline.show_render import Chunk, Movie, Prepared, Renderer, RenderOptions

    width, height = size
    venue = make_venue(width, height, 24)
    show = make_show(venue, 24, moving=moving)
    dmx, rig = excerpt(venue, show)
    segs = dmx.segments()
    seg = next(s for s in segs if s.kind == "transition")
    unit = [Chunk(seg, seg.start, min(seg.stop, seg.start + frames))]
    prep = Prepared(show, venue, rig, FPS, dmx.frame_count, segs, dmx.state_at)
    threads0 = torch.get_num_threads()
    print(f"write split at {width}x{height}, {frames} frames of a fade with {moving} spot(s) moving, EXR + PNG + "
          f"H.264 (the renderer's loop, cold cache each time), load average "
          + _load_average())
    print(f"{'torch thr':>9} {'EXR thr':>7} {'ahead':>5} {'CPU ms/frame':>12} {'wall ms/frame':>13}")
    with tempfile.TemporaryDirectory() as tmp:
        for torch_threads, exr_threads, ahead in configs:
            opts = RenderOptions(out=Path(tmp), device=str(device), fog_steps=steps, progress=False, write_ahead=ahead)
            renderer = Renderer(prep, Path(tmp), opts)
            renderer.thread_split = lambda depth, split=(torch_threads, exr_threads): split  # this run's split
            movie = Movie(prep, Path(tmp), "h264", 18, caption=False)
            c0, w0 = _clock()
            segment = movie.segment(unit, "")
            renderer.render(unit, segment)
            segment.close()
            c1, w1 = _clock()
            n = unit[0].stop - unit[0].start
            print(f"{torch_threads:>9} {exr_threads:>7} {ahead:>5} {(c1 - c0) / n * 1000:12.0f} "
                  f"{(w1 - w0) / n * 1000:13.0f}", flush=True)
    torch.set_num_threads(threads0)
    set_threads(None)


def write_sizes(folders: list[Path], every: int, fades: int = 86_400, holds: int = 1_440,
                levels: tuple[int, ...] = (1, 2, 3, 4, 6, 9)) -> None:
    """Bytes and write time per compression on real rendered frames: every ``every``-th EXR
    of each render folder (holds and fade frames apart) read back and written again with
    each compression (ZIP at each of ``levels``), and a 2-hour show's total (``fades`` fade
    frames and ``holds`` hold stills, as the benchmark show's composition gives) at the
    folder's size and at 1280x720 (bytes scaled by the pixel count)."""
    import os

    from showrender.formats.exr import COMPRESSIONS, read_exr, read_exr_header, to_half, write_exr

    from showrender.formats.exr import set_threads, zip_level_settable

    print(f"EXR bytes and write time per compression on rendered frames (every {every}-th), OpenEXR pool as the "
          f"render sets it beside the writer (1 thread); 2-hour show = {fades} fade frames + {holds} hold stills; "
          f"ZIP level settable: {zip_level_settable()}; load average " + _load_average())

    set_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        for folder in folders:
            kinds = {"hold": sorted((folder / "holds").glob("*.exr"))[::1],
                     "fade": sorted((folder / "frames").glob("*.exr"))[::every]}
            print(f"{folder}: {len(kinds['hold'])} hold stills, {len(kinds['fade'])} fade frames")
            images = {k: [] for k in kinds}
            for kind, paths in kinds.items():
                for path in paths:
                    pixels, _ = read_exr(path)
                    header = {k: v for k, v in read_exr_header(path).items()
                              if k.startswith("showrender:") or k == "timeCode"}  # ours, as the render writes them
                    images[kind].append((to_half(pixels[:, :, :3]), header))
            h, w = images["fade"][0][0].shape[:2] if images["fade"] else images["hold"][0][0].shape[:2]
            to_hd = 1280 * 720 / (w * h)
            print(f"{'compression':>11} {'hold MB':>8} {'fade MB':>8} {'CPU ms':>7} {'wall ms':>8} "
                  f"{'GB/2h here':>10} {'GB/2h 720p':>10}   ({w}x{h})")
            # ZIP at each deflate level, then the other compressions; the levels two rounds,
            # interleaved, the least CPU of the two kept (the machine is shared)
            ways = [("zip", level) for level in levels] * 2 + [(comp, None) for comp in COMPRESSIONS if comp != "zip"]
            found: dict = {}
            for comp, level in ways:
                sizes = {k: [] for k in kinds}
                c0, w0 = _clock()
                for kind, items in images.items():
                    for n, (half, header) in enumerate(items):
                        out = write_exr(Path(tmp) / f"{kind}{n}.exr", half, header=header, compression=comp,
                                        zip_level=level)
                        sizes[kind].append(out.stat().st_size)
                c1, w1 = _clock()
                count = sum(len(v) for v in sizes.values())
                cpu = (c1 - c0) / count * 1000
                if (comp, level) in found and found[(comp, level)][0] <= cpu:
                    continue
                found[(comp, level)] = (cpu, (w1 - w0) / count * 1000, sizes)
            for (comp, level), (cpu, wall, sizes) in found.items():
                mb = {k: (sum(v) / len(v) / 1e6 if v else 0.0) for k, v in sizes.items()}
                total = (mb["fade"] * fades + mb["hold"] * holds) / 1000
                name = comp if level is None else f"{comp} {level}"
                print(f"{name:>11} {mb['hold']:8.3f} {mb['fade']:8.3f} {cpu:7.1f} "
                      f"{wall:8.1f} {total:10.1f} {total * to_hd:10.1f}", flush=True)
            pngs = sorted((folder / "frames").glob("*.png"))[::every]
            if pngs:
                mb_png = sum(p.stat().st_size for p in pngs) / len(pngs) / 1e6
                print(f"  PNG previews of fades: {mb_png:.3f} MB each, {mb_png * fades / 1000:.1f} GB per 2-hour show "
                      f"here ({mb_png * fades / 1000 * to_hd:.1f} GB at 1280x720) with render.previews: all")
            for movie in sorted(folder.glob("*.mp4")):
                print(f"  movie {movie.name}: {movie.stat().st_size / 1e6:.1f} MB")
    set_threads(None)


def render_units_with_movie(renderer, movie, units, show: Show) -> float:
    """Every unit and its movie segment through one movie encoder, then the segments joined,
    as render_show's in-process run does (its Ctrl-C and error handling included); returns
    the seconds spent after the last unit on its movie frames, behind the files."""
    from showrender.pipeline.show_render import movie_encoding, render_unit

    with movie_encoding(show.exposure_ev, renderer.write_depth()) as encoder:
        for unit in units:
            render_unit(renderer, movie, unit, "", None, encoder)
        t1 = time.perf_counter()
    closing = time.perf_counter() - t1
    movie.join(units, [""] * len(units))
    return closing


def show_with_files(size: tuple[int, int], moving: int, steps: int, device: torch.device, ahead: int | None,
                    compression: str | None, previews: str | None) -> None:
    """The benchmark excerpt through the renderer as ``showrender render`` runs it (the
    default split, EXR + PNG per ``render.previews`` + the H.264 movie), and the 2-hour
    show it extrapolates to (the excerpt's time x 720). CPU is split into the caller's
    thread (the kernel, the cache, the half conversion) and the rest (the writer thread,
    OpenEXR's pool, x264's threads): on an idle machine the two overlap, so the wall
    time there is at least the larger of them and at least half their sum."""
    import os

    from showrender.pipeline.show_render import Chunk, Movie, Prepared, Renderer, RenderOptions, keep_freed_memory, \
        plan_units

    width, height = size
    venue = make_venue(width, height, 24)
    show = make_show(venue, 24, moving=moving)
    dmx, rig = excerpt(venue, show)
    segs = dmx.segments()
    prep = Prepared(show, venue, rig, FPS, dmx.frame_count, segs, dmx.state_at)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        opts = RenderOptions(out=Path(tmp), device=str(device), fog_steps=steps, progress=False, write_ahead=ahead,
                             exr_compression=compression, previews=previews)
        renderer = Renderer(prep, Path(tmp), opts)
        movie = Movie(prep, Path(tmp), "h264", 18, caption=False)
        units = plan_units([Chunk(seg, seg.start, seg.stop) for seg in segs])
        images = sum(1 if c.still else c.stop - c.start for u in units for c in u)
        # the fog march render_show picks for the 2-hour show's images (the fused kernel from
        # COMPILE_MIN_IMAGES on), not the excerpt's own few
        note = renderer.choose_march(images * SHOW_FRAMES // dmx.frame_count)
        if note:
            print(f"warning: {note}")
        keep_freed_memory()  # as render_show's units run
        c0, w0, t0 = time.process_time(), time.perf_counter(), time.thread_time()
        closing = render_units_with_movie(renderer, movie, units, show)
        cpu, wall, mine = time.process_time() - c0, time.perf_counter() - w0, time.thread_time() - t0
        split = renderer.thread_split(2 if ahead is None else ahead)
    rest = cpu - mine
    scale = SHOW_FRAMES / dmx.frame_count / 3600
    print(f"with files at {width}x{height} ({moving} spots moving per fade; fog march {renderer.march}; EXR "
          f"{renderer.compression}, previews "
          f"{renderer.previews}, H.264; written ahead {ahead if ahead is not None else 'default'}, torch/OpenEXR "
          f"threads {split[0]}/{split[1]}): {images} images of {dmx.frame_count} frames in {wall:.1f} s wall, "
          f"{cpu:.1f} s CPU ({mine:.1f} s kernel thread, {rest:.1f} s writing threads); load average "
          + _load_average(load0) + " before, " + _load_average()
          + " after")
    behind = renderer.exr_threads_behind() if hasattr(renderer, "exr_threads_behind") else split[1]
    print(f"the kernel's thread waited on the writer {renderer.writer_wait_s:.1f} s of the {wall:.1f} s wall "
          f"(a full queue, each unit's last files; OpenEXR's pool {behind} thread(s) meanwhile) and waited for "
          f"the last movie frames {closing:.1f} s")
    print(f"2-hour show ({SHOW_FRAMES} frames): {wall * scale:.2f} h wall at this load; CPU {cpu * scale:.2f} h "
          f"(kernel thread {mine * scale:.2f} h, writing {rest * scale:.2f} h), so on the idle 2-core machine at "
          f"least {max(mine, rest, cpu / 2) * scale:.2f} h")


def add_write_options(ap: argparse.ArgumentParser) -> None:
    """The frame-write measurements' options (each runs alone, instead of the excerpt)."""
    ap.add_argument("--write-steps", metavar="WxH,...", help="time each step of writing a fade frame at these "
                    "sizes (e.g. 960x540,1280x720,1920x1080) and stop")
    ap.add_argument("--write-frames", type=int, default=8, help="fade frames per size for --write-steps")
    ap.add_argument("--write-split", metavar="WxH", help="the renderer's loop at this size once per thread split "
                    "(--split-configs) and stop")
    ap.add_argument("--split-frames", type=int, default=30, help="fade frames per split for --write-split")
    ap.add_argument("--write-sizes", metavar="DIR,...", help="EXR bytes and write time per compression on the "
                    "frames of these render folders (e.g. a demo render) and stop")
    ap.add_argument("--sizes-every", type=int, default=4, help="every n-th fade frame for --write-sizes")
    ap.add_argument("--with-files", metavar="WxH", help="only the excerpt through the renderer with its files "
                    "and movie at this size, and the 2-hour figure, and stop")
    ap.add_argument("--write-ahead", type=int, default=None, help="frames written ahead for --with-files (0: serial)")
    ap.add_argument("--exr-compression", default=None, help="EXR compression for --with-files")
    ap.add_argument("--previews", default=None, help="render.previews for --with-files (holds, all, none)")
    ap.add_argument("--split-configs", default="2:2:0,2:2:2,2:1:2,2:0:2,1:1:2,1:0:2,1:2:0",
                    help="TORCH_THREADS:EXR_THREADS:FRAMES_AHEAD,... (ahead 0: the serial loop)")


def run_write_options(args, device: torch.device) -> bool:
    """Runs the frame-write measurement asked for; False when none was."""
    if args.write_steps:
        sizes = [tuple(int(v) for v in s.split("x")) for s in args.write_steps.split(",")]
        write_steps(sizes, args.write_frames, args.steps, device)
        return True
    if args.with_files:
        show_with_files(tuple(int(v) for v in args.with_files.split("x")), args.moving, args.steps, device,
                        args.write_ahead, args.exr_compression, args.previews)
        return True
    if args.write_sizes:
        write_sizes([Path(p) for p in args.write_sizes.split(",")], args.sizes_every)
        return True
    if args.write_split:
        configs = [tuple(int(v) for v in c.split(":")) for c in args.split_configs.split(",")]
        write_split(tuple(int(v) for v in args.write_split.split("x")), args.split_frames, args.moving, args.steps,
                    device, configs)
        return True
    return False


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--fixtures", type=int, default=24)
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--cache-dtype", default="auto", choices=["auto", "float16", "float32"])
    ap.add_argument("--uncached-every", type=int, default=20, help="uncached: every n-th transition frame")
    ap.add_argument("--ratio-size", default="640x360", help="venue size of the 1-of-96 measurement")
    ap.add_argument("--ratio-frames", type=int, default=8)
    ap.add_argument("--moving", type=int, default=2, help="spots re-aimed in each fade")
    ap.add_argument("--compile", action="store_true", help="fuse the fog march with torch.compile")
    ap.add_argument("--motion-samples", type=int, default=1, help="motion blur samples in the with-files pass")
    ap.add_argument("--skip-ratio", action="store_true", help="leave out the 1-of-96 measurement")
    ap.add_argument("--workers", type=int, default=0,
                    help="measure the render on a local Dask cluster of N one-thread workers against one process, "
                         "every file written, and the 2-hour figure of each (bench_workers) instead")
    ap.add_argument("--skip-default-threads", action="store_true", help="--workers: leave out the one-process run "
                    "with torch's default thread count")
    ap.add_argument("--cues", default="2,12", help="--workers: the excerpt lengths, in cues of 5 s (one unit each)")
    ap.add_argument("--eager", action="store_true", help="--workers: march fog eagerly (default: as the 2-hour "
                    "show, the fused kernel)")
    add_write_options(ap)
    args = ap.parse_args()
    if args.workers:
        bench_workers(args)
        return
    device = torch.device(args.device)
    dtype = resolve_dtype(args.cache_dtype, device)
    print(f"machine: {platform.machine()}, {torch.get_num_threads()} torch threads, {platform.processor() or '?'}; "
          f"torch {torch.__version__}; device {device}"
          + (f" ({torch.cuda.get_device_name(device)})" if device.type == "cuda" else ""))
    if run_write_options(args, device):
        return

    venue = make_venue(args.width, args.height, args.fixtures)
    show = make_show(venue, args.fixtures, moving=args.moving)
    dmx, rig = excerpt(venue, show)
    segs = dmx.segments()
    fade_frames = sum(s.frames for s in segs if s.kind == "transition")
    print(f"excerpt: {dmx.frame_count} frames ({dmx.end_s:g} s at {FPS} fps), {fade_frames} in fades "
          f"({100 * fade_frames / dmx.frame_count:.0f} %), {sum(s.kind == 'hold' for s in segs)} holds, "
          f"{args.moving} spots moving per fade; "
          f"{args.fixtures} fixtures, {args.width}x{args.height}, fog {args.steps} steps; cache {str(dtype)[6:]}")

    if args.compile:  # compiling is a one-off per process: keep it out of the figures
        from showrender.kernel.relight import compiled_march_problem

        t0 = time.perf_counter()
        problem = compiled_march_problem(args.steps, device)
        if problem:
            sys.exit(f"torch.compile fails here: {problem}")
        print(f"torch.compile of the fog march: {time.perf_counter() - t0:.1f} s (once per process)")
    t_cached, light_frames, stills, moving, cache_bytes, images = render_cached(
        venue, dmx, rig, device, args.steps, dtype, args.compile)
    print(f"cached:   {stills} stills + {moving} transition frames in {t_cached:.1f} s "
          f"= {(stills + moving) / t_cached:.2f} images/s; {light_frames} fixture renders "
          f"({light_frames / max(1, moving + stills):.2f} per image); cache {cache_bytes / 1e6:.0f} MB")

    sample = [i for s in segs if s.kind == "transition" for i in range(s.start, s.stop)][::args.uncached_every]
    looks = [rig.look(dmx.state_at(i / FPS), i / FPS) for i in sample]
    render_looks(venue, looks[:1], device=device, fog_steps=args.steps, batch=1)  # warm-up
    t0 = time.perf_counter()
    reference = render_looks(venue, looks, device=device, fog_steps=args.steps, batch=1)
    t_uncached = (time.perf_counter() - t0) / len(sample)
    cached_frames = {i: img for _, frames, out in images for i, img in zip(frames, out)}
    worst = max(float(np.abs(cached_frames[i] - r).max() / max(1e-9, float(np.abs(r).max())))
                for i, r in zip(sample, reference))
    print(f"uncached: {t_uncached:.2f} s per frame ({len(sample)} transition frames sampled); "
          f"cached/uncached worst pixel difference {worst:.1e} of the peak")
    print(f"          cache speed-up in fades: {t_uncached / (t_cached / max(1, moving + stills)):.1f}x per image")

    # the same excerpt through the real renderer, files and all: EXR + PNG per image,
    # every frame of the excerpt into the H.264 movie (holds repeated from their still)
    from showrender.pipeline.show_render import Chunk, Movie, Prepared, Renderer, RenderOptions, plan_units

    prep = Prepared(show, venue, rig, FPS, dmx.frame_count, segs, dmx.state_at)
    with tempfile.TemporaryDirectory() as tmp:
        opts = RenderOptions(out=Path(tmp), device=args.device, fog_steps=args.steps, progress=False,
                             compile=args.compile, motion_samples=args.motion_samples)
        renderer = Renderer(prep, Path(tmp), opts)
        renderer.choose_march(0)
        movie = Movie(prep, Path(tmp), "h264", 18, caption=False)
        t0 = time.perf_counter()
        units = plan_units([Chunk(seg, seg.start, seg.stop) for seg in segs])
        render_units_with_movie(renderer, movie, units, show)
        t_files = time.perf_counter() - t0
    print(f"with files ({args.motion_samples} motion sample(s) per moving frame): "
          f"the excerpt's {dmx.frame_count} frames ({stills + moving} images) in {t_files:.1f} s, "
          f"{t_files / (stills + moving) * 1000:.0f} ms per image; writing and encoding"
          + (" and the extra motion samples " if args.motion_samples > 1 else " ")
          + f"{(t_files - t_cached) / (stills + moving) * 1000:.0f} ms per image")

    # extrapolation to a 2-hour show of the same composition
    cues_per_show = SHOW_FRAMES / (dmx.frame_count / max(1, stills))
    trans = SHOW_FRAMES * fade_frames / dmx.frame_count
    hours_files = t_files * SHOW_FRAMES / dmx.frame_count / 3600
    hours_cached = t_cached * SHOW_FRAMES / dmx.frame_count / 3600
    per_write = (t_files - t_cached) / (stills + moving)
    hours_uncached = (trans + cues_per_show) * (t_uncached + per_write) / 3600
    print(f"2-hour show ({SHOW_FRAMES} frames, {trans:.0f} in fades, {cues_per_show:.0f} holds): "
          f"{hours_files:.1f} h with the cache, files and movie ({hours_cached:.1f} h of it rendering); "
          f"{hours_uncached:.1f} h without the cache (holds rendered once either way)")

    if args.skip_ratio:
        return
    # 1 of 96 fixtures changing
    rw, rh = (int(v) for v in args.ratio_size.split("x"))
    big = make_venue(rw, rh, 96)
    bshow = make_show(big, 96, moving=0)
    _, brig = excerpt(big, bshow)
    bdmx = DmxShow(bshow, brig.models)
    base = brig.look(bdmx.states[1], 0.0)
    from dataclasses import replace

    looks96 = []
    for k in range(args.ratio_frames + 1):
        lights = dict(base.lights)
        l1 = lights["L1"]
        lights["L1"] = replace(l1, direction=(0.05 * k, 0.3, -1.0), aim=None)
        looks96.append(replace(base, lights=lights))
    cache = ContributionCache(big, device, args.steps, 0, bshow.fog, dtype)
    cache.render(looks96[:1])  # warm: all 96 rendered once
    t0 = time.perf_counter()
    cache.render(looks96[1:])
    t_one = (time.perf_counter() - t0) / args.ratio_frames
    t0 = time.perf_counter()
    render_looks(big, looks96[1:3], device=device, fog_steps=args.steps, batch=1)
    t_all = (time.perf_counter() - t0) / 2
    print(f"1 of 96 changing ({rw}x{rh}): cached {t_one:.3f} s per frame, uncached {t_all:.2f} s per frame: "
          f"{t_all / t_one:.0f}x; cache {cache.bytes_held / 1e6:.0f} MB "
          f"({cache.bytes_held / 1e6 * 1280 * 720 / (rw * rh):.0f} MB at 1280x720)")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this run: {rss:.0f} MB")


def write_project(root: Path, venue: Venue, show: Show) -> Path:
    """``venue`` as a venue folder and ``show`` as a show file under ``root``; returns the show file.
    (What a worker process loads: the distributed render takes paths, not objects.)"""
    import yaml

    from showrender.formats.exr import write_exr
    from showrender.formats.venue_json import write_venue_json

    vdir = root / "venues" / venue.spec.name
    rgba = np.concatenate([venue.positions.numpy(), venue.hit.numpy()[..., None].astype(np.float32)], axis=2)
    write_exr(vdir / "position.exr", rgba.astype(np.float32), half=False, channels="RGBA")
    lights = []
    for light, img in zip(venue.spec.lights, venue.passes.numpy()):
        write_exr(vdir / "lights" / f"{light.id}.exr", img.astype(np.float32), half=True)
        lights.append({"id": light.id, "position": list(light.position), "pass": f"lights/{light.id}.exr",
                       "pass_intensity": light.pass_intensity})
    gobos = {}
    for name, img in venue.gobo_images.items():
        write_exr(vdir / "gobos" / f"{name}.exr", np.repeat(img.numpy(), 3, axis=2), half=False)
        gobos[name] = f"gobos/{name}.exr"
    cam = venue.spec.camera
    write_venue_json(vdir, venue.spec.name, {"position": cam.position, "look_at": cam.look_at, "up": cam.up,
                                             "fov_deg": cam.fov_deg, "fov_axis": cam.fov_axis, "width": cam.width,
                                             "height": cam.height}, lights, [], gobos, venue.spec.fog_far_m)

    def levels(lv):
        doc = {"intensity": lv.intensity, "aim": None if lv.aim is None else list(lv.aim),
               "color": None if lv.color is None else list(lv.color), "zoom_deg": lv.zoom_deg, "gobo": lv.gobo}
        return {k: v for k, v in doc.items() if v is not None}

    doc = {"showrender": 1, "name": show.name, "venue": f"../venues/{venue.spec.name}", "fps": show.fps,
           "fog": {"density": show.fog.density, "albedo": show.fog.albedo, "anisotropy": show.fog.anisotropy},
           "render": {"fog_steps": show.render.fog_steps},
           "patch": [{"fixture": fx.id, "profile": fx.profile, "mode": fx.mode, "universe": fx.universe,
                      "address": fx.address, "light": fx.light} for fx in show.patch],
           "cues": [{"cue": int(c.number) if c.number == int(c.number) else c.number, "label": c.label, "up": c.up, "down": c.down, "move": c.move, "hold": c.hold,
                     "levels": {fid: levels(lv) for fid, lv in c.levels.items()}} for c in show.cues]}
    path = root / "cues" / "bench.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _load() -> str:
    return "load %.1f %.1f %.1f" % os.getloadavg()


def _load_average(values: tuple[float, float, float] | None = None) -> str:
    """``uptime``'s three load averages (now, or ``values`` read earlier), two decimals."""
    return " ".join(f"{x:.2f}" for x in (values or os.getloadavg()))


def _cpu_with_children() -> float:
    """CPU seconds of this process and of its finished children (a local cluster's nanny and
    worker processes, once it is closed), all threads, user + system."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


UNIT_FRAMES = 150  # one cue of the benchmark composition: a 2 s fade and a 3 s hold at 30 fps
SHOW_UNITS = SHOW_FRAMES // UNIT_FRAMES  # 1,440: the 2-hour show's units


def _fit(runs: list[tuple[int, float]]) -> tuple[float, float]:
    """(fixed, per unit) of the least-squares line through (units, seconds)."""
    n = np.array([r[0] for r in runs], float)
    t = np.array([r[1] for r in runs], float)
    per, fixed = np.polyfit(n, t, 1)
    return float(fixed), float(per)


def bench_workers(args) -> None:
    """The scale-out and whole-show figures (see the module docstring), in one run.

    For each excerpt length of ``--cues`` (cues of the benchmark composition, one unit of
    61 images each) the show is written to disk and rendered by ``render_show`` as
    ``showrender render`` runs it, every file written (EXR, the holds' PNG previews, each
    unit's movie segment, the join, contact sheet, manifest): in this process (``--workers
    1``) and on a new local cluster of ``--workers`` N one-thread processes (its start
    included), one after the other. A line through (units, seconds) per way gives the
    fixed cost and the cost per unit; the 2-hour show is 1,440 units plus its measured join.
    """
    from showrender.formats.show_yaml import read_show
    from showrender.formats.video import join_segments
    from showrender.pipeline.show_render import AUTO_MIN_MEGAPIXELS, RenderOptions, plan_chunks, plan_units, prepare, \
        render_show, unit_frames

    lengths = sorted({int(c) for c in args.cues.split(",")})
    if len(lengths) < 2 or lengths[0] < 1:
        sys.exit("--cues: give at least two excerpt lengths in cues, e.g. 2,12")
    march = "eager" if args.eager else "fused"
    venue = make_venue(args.width, args.height, args.fixtures)
    print(f"scale-out and whole-show bench: excerpts of {', '.join(map(str, lengths))} cues of the benchmark "
          f"composition (a 2 s fade and a 3 s hold each: one unit of 61 images), {args.width}x{args.height}, "
          f"{args.fixtures} fixtures, fog {args.steps} steps, march {march} (as the 2-hour show: "
          f"{'--eager' if args.eager else 'compile on'}), EXR + hold PNGs + movie segments + join; "
          f"{os.cpu_count()} cores; torch {torch.get_num_threads()} threads by default; {_load()}")
    # the C++ kernels are built (or found in the extension cache) before anything is timed, so no
    # way's first excerpt pays a compile the others do not
    from showrender.kernel.fused_fog import fused_fog_problem
    from showrender.kernel.fused_surface import fused_surface_problem
    from showrender.kernel.fused_upsample import fused_upsample_problem

    for problem in (fused_surface_problem, fused_fog_problem, fused_upsample_problem):
        if problem():
            print(f"note: {problem()}")
    # the 2-hour show marches as render_show decides for 87,840 images: the fused kernel (or compile)
    base = dict(fog_steps=args.steps, progress=False, compile=not args.eager, motion_samples=args.motion_samples)
    # (key, name, workers, torch threads of the kernel): the three ways, in one run
    cores = os.cpu_count() or 1
    ways = [("default", f"1 process, torch's default {cores} threads (--workers 1 --threads {cores}: the "
                        "default when issue 16 was filed)", 1, cores),
            ("1", "1 process, 1 kernel thread beside the writer (--workers 1, today's in-process path)", 1, None),
            ("n", f"{args.workers} one-thread workers (--workers {args.workers}, a new local cluster each run)",
             args.workers, None)]
    if args.skip_default_threads:
        ways = ways[1:]
    runs: dict[str, list[tuple[int, float, float]]] = {key: [] for key, *_ in ways}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print(f"{'way':<11} {'cues':>4} {'images':>6} {'wall s':>7} {'CPU s':>7} {'CPU s/unit':>10}  load before / after")
        last = None
        for cues in lengths:
            show = make_show(venue, args.fixtures, moving=args.moving, cues=cues)
            show_file = write_project(tmp / f"project{cues}", venue, show)
            loaded = read_show(show_file)
            for key, name, workers, threads in ways:
                out = tmp / f"r{cues}-{key}"
                before, c0, t0 = _load(), _cpu_with_children(), time.perf_counter()
                s = render_show(loaded, RenderOptions(out=out, workers=workers, threads=threads, **base),
                                echo=lambda line: None)
                wall, cpu = time.perf_counter() - t0, _cpu_with_children() - c0
                units = cues
                runs[key].append((units, wall, cpu))
                label = {"default": f"1 proc {threads}t", "1": "in-process"}.get(key, f"{workers} workers")
                print(f"{label:<11} {cues:>4} {s.stills + s.transition_frames:>6} {wall:7.1f} {cpu:7.1f} "
                      f"{cpu / units:10.2f}  {before} / {_load()}", flush=True)
                if workers != 1:
                    last = (s, out, plan_units(plan_chunks(prepare(loaded, RenderOptions(out=out)),
                                                           RenderOptions(out=out))[0]), loaded)
                else:
                    shutil_rmtree(out)

        # joining a 2-hour movie: the last excerpt's segments over and over, 216,000 frames
        s, out, units, loaded = last
        segments = sorted((out / "segments").glob("*.mp4"))
        pieces = [(p, unit_frames(u)) for p, u in zip(segments, units)]
        per_excerpt = sum(f for _, f in pieces)
        reps = max(1, SHOW_FRAMES // per_excerpt)
        t0, c0 = time.perf_counter(), time.process_time()
        movie = join_segments(pieces * reps, tmp / "two-hours.mp4", FPS)
        t_join = time.perf_counter() - t0
        print(f"join: {len(pieces) * reps} segments, {per_excerpt * reps} frames ({per_excerpt * reps / FPS / 3600:.2f} "
              f"h) into {movie.stat().st_size / 1e6:.0f} MB in {t_join:.1f} s wall, {time.process_time() - c0:.1f} "
              f"CPU s; {_load()}")
        written = sum(p.stat().st_size for sub in ("frames", "holds") for p in (out / sub).iterdir())
        print(f"bytes written per image (EXR + the holds' PNG previews): "
              f"{written / (s.stills + s.transition_frames) / 1e6:.2f} MB; movie segments "
              f"{sum(p.stat().st_size for p in segments) / s.frames / 1e3:.1f} kB per frame")
        _machinery(args, loaded, tmp / "machinery")

    print("fit, seconds = fixed + per unit x units (least squares over the excerpts):")
    hours = {}
    for key, name, *_ in ways:
        fixed, per = _fit([(u, w) for u, w, _ in runs[key]])
        cpu_fixed, cpu_per = _fit([(u, c) for u, _, c in runs[key]])
        # the 2-hour show: its units, the fixed cost once, and the join of its movie measured above
        # (the excerpts' own joins are in their fixed cost already, so the small ones are not counted twice)
        hours[key] = (fixed + per * SHOW_UNITS + t_join) / 3600
        print(f"  {name}: wall {fixed:.1f} s + {per:.2f} s per unit; CPU {cpu_fixed:.1f} s + {cpu_per:.2f} s per unit "
              f"({cpu_per / 61 * 1000:.0f} ms per image); 2-hour show ({SHOW_UNITS} units + the join): "
              f"**{hours[key]:.2f} h** wall at this load")
    many = runs["n"][-1]
    for key, what in (("default", "the default when the issue was filed (one process, torch's own threads)"),
                      ("1", "today's in-process path (--workers 1)")):
        if key in runs:
            one = runs[key][-1]
            print(f"speed-up of {args.workers} workers over {what}: {one[1] / many[1]:.2f}x on the {one[0]}-cue "
                  f"excerpt, {hours[key] / hours['n']:.2f}x for the 2-hour show (target 1.7x)")
    fixed1, per1 = _fit([(u, w) for u, w, _ in runs["1"]])
    fixedn, pern = _fit([(u, w) for u, w, _ in runs["n"]])
    if pern < per1:
        cross = max(0.0, (fixedn - fixed1) / (per1 - pern))
        mp = args.width * args.height / 1e6
        print(f"{args.workers} workers win from about {cross:.1f} units ({cross * 61:.0f} images at "
              f"{args.width}x{args.height}, {cross * 61 * mp:.0f} image-megapixels; showrender's --workers auto: "
              f"from {AUTO_MIN_MEGAPIXELS:g} image-megapixels, {AUTO_MIN_MEGAPIXELS / mp:.0f} images here)")
    else:
        print(f"{args.workers} workers do not win per unit here ({pern:.2f} s against {per1:.2f} s in one process)")
    best = min(hours, key=hours.get)
    print(f"best for the 2-hour show: {dict((k, n) for k, n, *_ in ways)[best]} "
          f"({hours[best]:.2f} h at load {os.getloadavg()[0]:.1f}; target under 2 h)")


def shutil_rmtree(path: Path) -> None:
    import shutil

    shutil.rmtree(path, ignore_errors=True)


def _noop(task) -> int:
    return task.index


def _machinery(args, loaded, out: Path) -> None:
    """The cost of the machinery: the cluster's start, bytes per task, scheduling per unit."""
    import logging
    import pickle

    from distributed import Client, LocalCluster
    from distributed.protocol import serialize_bytes

    from showrender.pipeline.distributed import UnitTask, make_job
    from showrender.pipeline.show_render import Movie, Renderer, RenderOptions, plan_chunks, plan_units, prepare

    t0 = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster, set_as_default=False) as client:
        client.run(lambda: __import__("torch").get_num_threads())  # the workers have imported torch
        print(f"local cluster of {args.workers} workers started (torch imported) in {time.perf_counter() - t0:.1f} s; "
              f"{_load()}")
        opts = RenderOptions(out=out, fog_steps=args.steps)
        prep = prepare(loaded, opts)
        units = plan_units(plan_chunks(prep, opts)[0])
        renderer = Renderer(prep, out, opts)
        job = make_job(prep, renderer, Movie(prep, out, "h264", 18, False), opts, False)
        task = UnitTask(job, 0, (units[0][0].start, units[0][-1].stop))
        print(f"bytes per task: {len(pickle.dumps(task))} pickled ({len(serialize_bytes(task))} as Dask "
              f"serialises it), for a unit of {units[0][-1].stop - units[0][0].start} frames")
        n = 400
        t0, c0 = time.perf_counter(), time.process_time()
        client.gather(client.map(_noop, [UnitTask(job, k, task.frames) for k in range(n)], pure=False))
        per = (time.perf_counter() - t0) / n
        print(f"scheduling overhead: {per * 1000:.1f} ms per unit ({n} no-op tasks with a unit's description, "
              f"client CPU {(time.process_time() - c0) / n * 1000:.1f} ms each); {_load()}")


if __name__ == "__main__":
    main()
