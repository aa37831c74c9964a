"""Frame writes: the writer thread beside the kernel, previews of holds or of every frame, EXR compressions."""

from __future__ import annotations

import hashlib
import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from full_disk import files_at_most
from showfiles import make_project
from showrender.cli.main import cli
from showrender.errors import ShowrenderError
from showrender.formats.exr import COMPRESSIONS, read_exr, read_exr_header, write_exr
from showrender.formats.show_yaml import read_show
from showrender.model.show import DEFAULT_EXR_COMPRESSION, DEFAULT_PREVIEWS, PREVIEWS
from showrender.pipeline.frame_writes import WriteAhead
from showrender.pipeline.show_render import RenderOptions, render_show

FOG = "fog: {density: 0.05, albedo: 0.9, anisotropy: 0.2}\n"
CUES = """  - {cue: 1, label: Dark, fade: 0, hold: 1, levels: {dim1: {intensity: 0}, spot1: {intensity: 0.3, aim: C}}}
  - {cue: 2, label: Up, fade: 2, hold: 1, levels: {dim1: {intensity: 1}, spot1: {pan_deg: 20}}}
"""


def render(show_file, out, **kw):
    return render_show(read_show(show_file), RenderOptions(out=out, progress=False, **kw), echo=lambda s: None)


def files(out: Path) -> dict[str, str]:
    """Every file of a render folder (the movie included) by its sha256."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file()}


# -- WriteAhead ------------------------------------------------------------------------------------------

def test_writes_happen_in_order_on_another_thread_at_most_depth_behind():
    caller = threading.get_ident()
    gate = threading.Event()
    seen: list[tuple[int, int]] = []

    def write(item):
        gate.wait(5)
        seen.append((item, threading.get_ident()))

    w = WriteAhead(write, depth=2)
    w.put(0)
    w.put(1)
    w.put(2)                      # the writer holds 0, the queue 1 and 2: full
    t0 = time.monotonic()
    blocked = threading.Thread(target=w.put, args=(3,))
    blocked.start()
    blocked.join(0.3)
    assert blocked.is_alive()     # a fourth frame waits: the kernel never runs more than depth ahead
    gate.set()
    blocked.join(5)
    done = w.finish()
    assert [i for i, _ in seen] == [0, 1, 2, 3]
    assert all(ident != caller for _, ident in seen)
    assert time.monotonic() - t0 < 5
    assert done[-1] == 3


def test_behind_says_when_the_caller_waits_on_the_writer():
    gate = threading.Event()
    seen: list[tuple[int, bool]] = []

    def write(item):
        if item == 0:
            gate.wait(5)
        seen.append((item, w.behind()))

    w = WriteAhead(write, depth=2)
    w.put(0)
    for _ in range(100):          # the writer takes 0 and holds it
        if w._queue.empty():
            break
        time.sleep(0.01)
    assert not w.behind()         # the caller runs ahead freely
    w.put(1)
    w.put(2)                      # the queue is full: the caller's next put waits
    assert w.behind()
    blocked = threading.Thread(target=w.put, args=(3,))
    blocked.start()
    blocked.join(0.2)
    assert blocked.is_alive() and w.behind()
    gate.set()
    blocked.join(5)
    w.finish()
    assert [i for i, _ in seen] == [0, 1, 2, 3]
    assert seen[0][1]             # 0 finished with 1 and 2 queued and 3 waiting: behind
    assert not w.behind() and w.waited_s > 0.15

    held = threading.Event()
    in_finish: list[bool] = []

    def slow(item):
        held.wait(5)
        in_finish.append(w2.behind())

    w2 = WriteAhead(slow, depth=2)
    w2.put(0)
    threading.Timer(0.5, held.set).start()
    w2.finish()                   # the caller waits in finish(): what is left is written behind it
    assert in_finish == [True]


def test_the_exr_pool_takes_the_kernels_core_while_the_kernel_waits(tmp_path, monkeypatch):
    """With a writer slower than the kernel, OpenEXR's pool grows to the 2 cores the kernel
    and the writer share (``--threads 1`` + the writer) while the kernel waits, and back to
    one pool thread when it runs again; the files are those of the serial loop."""
    import showrender.formats.exr as exr
    from showrender.pipeline.frame_writes import usable_cores

    if usable_cores() < 2:
        pytest.skip("needs 2 usable cores")
    show = make_project(tmp_path / "p", CUES, fog=FOG)
    serial = files(render(show, tmp_path / "serial", write_ahead=0).out)
    pools: list[int] = []
    real_set, real_write = exr.set_threads, exr.write_exr

    def set_threads(count=None):
        pools.append(count)
        real_set(count)

    def slow_write(*args, **kw):
        time.sleep(0.05)          # a slow disk: the kernel (48x32 pixels) outruns the writer
        return real_write(*args, **kw)

    monkeypatch.setattr(exr, "set_threads", set_threads)
    monkeypatch.setattr(exr, "write_exr", slow_write)
    out = render(show, tmp_path / "ahead", write_ahead=2, threads=1).out
    assert 2 in pools and 1 in pools[1:]
    assert files(out) == serial


def test_a_failed_write_stops_the_writer_and_is_raised_in_the_callers_thread():
    written = []

    def write(item):
        if item == 2:
            raise ShowrenderError(f"frame {item}: cannot write EXR: No space left on device")
        written.append(item)

    w = WriteAhead(write, depth=2)
    with pytest.raises(ShowrenderError, match="frame 2: cannot write EXR"):
        for i in range(50):
            w.put(i)
            time.sleep(0.002)
        w.finish()
    w.abort()
    assert written == [0, 1]      # nothing after the failed frame is written


def test_abort_writes_nothing_more_and_stops_the_thread():
    started, release = threading.Event(), threading.Event()
    written = []

    def write(item):
        started.set()
        release.wait(5)
        written.append(item)

    w = WriteAhead(write, depth=2)
    w.put(0)
    w.put(1)
    w.put(2)
    started.wait(5)
    threading.Timer(0.2, release.set).start()
    w.abort()                      # 0 is being written: it finishes; 1 and 2 are dropped
    assert written == [0]
    assert not any(t.name == "showrender-writer" and t.is_alive() for t in threading.enumerate())


def test_abort_after_an_interrupted_finish_waits_for_the_write_in_flight():
    """Ctrl-C or SIGTERM while finish() waits: on Python 3.11 an interrupted Thread.join()
    marks the still running writer as stopped, so abort() returned at once and the process
    went on to exit with an EXR half written (and aborted inside OpenEXR). abort() must wait."""
    import signal

    started, release = threading.Event(), threading.Event()
    written = []

    def write(item):
        started.set()
        release.wait(5)
        time.sleep(0.1)
        written.append(item)

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    w = WriteAhead(write, depth=2)
    w.put(0)
    started.wait(5)
    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.2)  # lands while finish() waits on the writer
        with pytest.raises(KeyboardInterrupt):
            w.finish()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    release.set()
    w.abort()
    assert written == [0]
    assert not any(t.name == "showrender-writer" and t.is_alive() for t in threading.enumerate())


def test_depth_zero_writes_in_the_callers_thread():
    seen = []
    w = WriteAhead(lambda item: seen.append(threading.get_ident()), depth=0)
    assert w.put(1) == [1] and w.finish() == []
    assert seen == [threading.get_ident()]


# -- the render ------------------------------------------------------------------------------------------

def test_written_ahead_or_serially_the_files_are_byte_identical(tmp_path):
    show = make_project(tmp_path / "p", CUES, fog=FOG, width=64, height=40,
                        extra="render: {fog_steps: 3, chunk_frames: 6, previews: all}\n")
    serial = render(show, tmp_path / "serial", write_ahead=0)
    ahead = render(show, tmp_path / "ahead", write_ahead=2)
    a, b = files(serial.out), files(ahead.out)
    assert len([n for n in a if n.startswith("frames/") and n.endswith(".png")]) == 20
    assert a == b                  # EXRs, PNGs, the movie, the manifest, the contact sheet


def test_progress_is_reported_from_the_callers_thread_after_each_images_files(tmp_path):
    show = make_project(tmp_path / "p", CUES, fog=FOG, extra="render: {fog_steps: 2}\n")
    from showrender.pipeline import show_render

    prep = show_render.prepare(read_show(show), RenderOptions())
    out = tmp_path / "out"
    renderer = show_render.Renderer(prep, out, RenderOptions(out=out, write_ahead=2))
    chunks, _, _ = show_render.plan_chunks(prep, RenderOptions())
    caller, calls = threading.get_ident(), []

    def on_image(chunk, frame):
        name = show_render.hold_name(chunk.segment) if chunk.still else show_render.frame_name(frame)
        calls.append((threading.get_ident(), (out / f"{name}.exr").is_file()))

    written = sum(renderer.render(u, None, "f", on_image) for u in show_render.plan_units(chunks))
    assert written == len(calls) == 22
    assert all(ident == caller and there for ident, there in calls)


def test_the_kernel_leaves_the_writer_a_core_and_torch_threads_are_put_back(tmp_path):
    import torch

    from showrender.pipeline import show_render
    from showrender.pipeline.frame_writes import kernel_threads

    assert kernel_threads(2) == 1 and kernel_threads(1) == 1 and kernel_threads(16) == 15
    show = make_project(tmp_path / "p", CUES, fog=FOG, extra="render: {fog_steps: 2}\n")
    prep = show_render.prepare(read_show(show), RenderOptions())
    chunks, _, _ = show_render.plan_chunks(prep, RenderOptions())
    before = torch.get_num_threads()
    for ahead, threads, expected in ((2, None, kernel_threads()), (2, 3, 3), (0, None, before)):
        renderer = show_render.Renderer(prep, tmp_path / "out", RenderOptions(write_ahead=ahead, threads=threads))
        seen = []
        renderer.render(show_render.plan_units(chunks)[0], None, "f", lambda c, i: seen.append(torch.get_num_threads()))
        assert seen == [expected]
        assert torch.get_num_threads() == before


def test_ctrl_c_mid_render_stops_the_writer_and_resume_completes_it(tmp_path):
    """A KeyboardInterrupt in the kernel's thread: the writer finishes its frame and stops,
    no temp file is left and no file is written after; resume gives the clean render."""
    show = make_project(tmp_path / "p", CUES, fog=FOG, extra="render: {fog_steps: 2, chunk_frames: 30}\n")
    clean = render(show, tmp_path / "clean", video=False)
    out = tmp_path / "broken"
    from showrender.pipeline import show_render

    prep = show_render.prepare(read_show(show), RenderOptions())
    renderer = show_render.Renderer(prep, out, RenderOptions(out=out, write_ahead=2))
    chunks, _, _ = show_render.plan_chunks(prep, RenderOptions())
    unit = show_render.plan_units(chunks)[1]           # the fade and the hold after it
    count = {"n": 0}

    def interrupt(chunk, frame):
        count["n"] += 1
        if count["n"] == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        renderer.render(unit, None, renderer.fingerprints([unit])[0], interrupt)
    assert not any(t.name == "showrender-writer" and t.is_alive() for t in threading.enumerate())
    before = files(out)
    time.sleep(0.3)
    assert files(out) == before                          # nothing lands after the interrupt
    assert not list(out.rglob(".*tmp*"))
    for name in before:                                  # every EXR there is whole
        if name.endswith(".exr"):
            assert read_exr(out / name)[0].shape == (32, 48, 3)
    render(show, out, video=False, resume=True)
    assert {n: d for n, d in files(out).items() if n.endswith((".exr", ".png"))} == \
        {n: d for n, d in files(clean.out).items() if n.endswith((".exr", ".png"))}


# -- previews --------------------------------------------------------------------------------------------

def test_previews_holds_all_or_none_and_the_older_png_switch(tmp_path):
    assert DEFAULT_PREVIEWS in PREVIEWS
    expected = {"holds": (2, 0), "all": (2, 20), "none": (0, 0)}
    for mode, (holds, frames) in expected.items():
        show = make_project(tmp_path / mode, CUES, fog=FOG, extra=f"render: {{fog_steps: 2, previews: {mode}}}\n")
        s = render(show, tmp_path / f"out-{mode}")
        assert len(list((s.out / "holds").glob("*.png"))) == holds
        assert len(list((s.out / "frames").glob("*.png"))) == frames
        listed = {f["path"] for f in json.loads((s.out / "manifest.json").read_text())["files"]}
        assert {p for p in listed if p.endswith(".png") and "/" in p} == \
            {str(p.relative_to(s.out)) for p in s.out.rglob("*.png") if p.parent != s.out}
        assert (s.out / "contact_sheet.png").is_file() and s.movie.is_file()
    assert read_show(make_project(tmp_path / "old", CUES, extra="render: {png: false}\n")).render.previews == "none"
    assert read_show(make_project(tmp_path / "old2", CUES, extra="render: {png: true}\n")).render.previews == "holds"
    with pytest.raises(ShowrenderError, match=r"line \d+: render.previews: render.previews is 'all' but render.png "
                                              r"is false: give one of them"):
        read_show(make_project(tmp_path / "bad", CUES, extra="render: {png: false, previews: all}\n"))
    with pytest.raises(ShowrenderError, match=r"render.previews: input should be 'holds', 'all' or 'none', found 'fades'"):
        read_show(make_project(tmp_path / "bad2", CUES, extra="render: {previews: fades}\n"))


def test_resume_follows_the_previews_setting_and_the_movie_needs_no_fade_png(tmp_path):
    show = make_project(tmp_path / "p", CUES, fog=FOG, extra="render: {fog_steps: 2, chunk_frames: 30}\n")
    holds = render(show, tmp_path / "out")
    assert not list((holds.out / "frames").glob("*.png"))
    again = render(show, tmp_path / "out", resume=True)
    assert again.skipped_chunks == 2 and again.images_written == 0   # no fade PNG is missing under holds
    # the movie rebuilt from the EXRs of skipped units equals the one encoded from memory
    import av

    def decoded(movie):
        with av.open(str(movie)) as c:
            return np.stack([f.to_ndarray(format="rgb24") for f in c.decode(c.streams.video[0])])

    assert np.array_equal(decoded(again.movie), decoded(holds.movie))
    # asking for every preview makes the fades' units incomplete: rendered again, holds reused
    more = render(show, tmp_path / "out", resume=True, previews="all")
    assert more.rendered == {"incomplete": 1} and len(list((more.out / "frames").glob("*.png"))) == 20


# -- compressions ----------------------------------------------------------------------------------------

def test_every_compression_writes_a_file_readers_decode(tmp_path):
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:64, 0:96]
    img = np.stack([np.exp(np.sin(x / 7.0) * 3), np.exp(np.cos(y / 5.0) * 2), 0.1 + 0 * x], -1).astype(np.float32)
    img += rng.random(img.shape).astype(np.float32) * 0.01
    half = img.astype(np.float16).astype(np.float32)
    sizes = {}
    for comp in COMPRESSIONS:
        path = write_exr(tmp_path / f"{comp}.exr", img, header={"showrender:fingerprint": "x"}, compression=comp)
        back, names = read_exr(path)
        assert names == ["R", "G", "B"] and read_exr_header(path)["showrender:fingerprint"] == "x"
        if comp in ("dwaa", "dwab"):             # lossy: DCT of the half values, visually lossless at level 45
            rel = np.abs(back - half) / np.maximum(half, 1e-3)
            assert 0 < float(np.median(rel)) < 0.01 and float(rel.max()) < 0.2
        else:
            assert np.array_equal(back, half)
        sizes[comp] = path.stat().st_size
    assert sizes["none"] > max(v for k, v in sizes.items() if k != "none")
    assert DEFAULT_EXR_COMPRESSION in COMPRESSIONS


def test_a_compression_by_another_name_is_one_line_naming_the_choices(tmp_path):
    show = make_project(tmp_path / "p", CUES, extra="render: {exr_compression: dwa}\n")
    with pytest.raises(ShowrenderError, match=r"line \d+: render.exr_compression: input should be 'zip', 'zips', "
                                              r"'piz', 'dwaa', 'dwab' or 'none', found 'dwa'"):
        read_show(show)
    good = make_project(tmp_path / "q", CUES)
    r = CliRunner().invoke(cli, ["render", str(good), "--out", str(tmp_path / "o"), "--exr-compression", "b44"])
    assert r.exit_code == 2
    assert "'b44' is not one of 'zip', 'zips', 'piz', 'dwaa', 'dwab', 'none'" in r.output
    r = CliRunner().invoke(cli, ["render", str(good), "--out", str(tmp_path / "o"), "--previews", "fades"])
    assert r.exit_code == 2 and "'fades' is not one of 'holds', 'all', 'none'" in r.output
    with pytest.raises(ShowrenderError, match="compression: expected one of zip, zips, piz, dwaa, dwab, none"):
        write_exr(tmp_path / "x.exr", np.zeros((2, 2, 3), np.float32), compression="dwa")


def test_frames_are_zip_at_the_render_level_standard_and_bit_exact(tmp_path):
    """A show's EXRs are ZIP at EXR_ZIP_LEVEL (1: a third less CPU than OpenEXR's 4), the
    same standard ZIP: a frame read back (by OpenImageIO) and written again at that level
    with its header is byte for byte the rendered file; at OpenEXR's default it is not."""
    from showrender.pipeline.frame_writes import EXR_ZIP_LEVEL

    assert EXR_ZIP_LEVEL == 1
    show = make_project(tmp_path / "p", CUES, width=160, height=96, fog=FOG)
    out = render(show, tmp_path / "out").out
    frame = sorted((out / "frames").glob("*.exr"))[3]
    pixels, names = read_exr(frame)
    assert names == ["R", "G", "B"]
    header = {k: v for k, v in read_exr_header(frame).items() if k.startswith("showrender:") or k == "timeCode"}
    again = write_exr(tmp_path / "again.exr", pixels, header=header, zip_level=EXR_ZIP_LEVEL)
    assert again.read_bytes() == frame.read_bytes()
    default = write_exr(tmp_path / "default.exr", pixels, header=header)
    assert default.read_bytes() != frame.read_bytes() and default.stat().st_size < frame.stat().st_size
    assert np.array_equal(read_exr(default)[0], pixels)


def test_the_movie_is_the_same_bytes_on_any_number_of_cores(tmp_path):
    """x264 runs on one thread, so a segment encoded by a worker with other cores (here: this
    process on one core, then on two) is byte for byte the same; with x264's own thread
    count (the machine's cores, the setting before) the bytes differed."""
    import os

    from showrender.formats.video import VideoWriter, encoder_options

    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cores) < 2:
        pytest.skip("needs 2 usable cores to compare")
    assert encoder_options("h264", 18, 320)["threads"] == "1"
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:180, 0:320]
    frames = [np.clip(np.stack([(x * 1.5 + k * 3) % 255, (y * 2 + k) % 255, (x + y + 5 * k) % 255], -1)
                      + rng.integers(0, 30, (180, 320, 3)), 0, 255).astype(np.uint8) for k in range(30)]

    def encode(cpus: set[int]) -> bytes:
        before = os.sched_getaffinity(0)
        os.sched_setaffinity(0, cpus)  # x264 counts the cores it may use as the encoder opens
        try:
            w = VideoWriter(tmp_path / "m.mp4", 320, 180, 30, "h264", 18)
            for f in frames:
                w.write(f)
            w.write(frames[-1], repeat=20)
            return w.close().read_bytes()
        finally:
            os.sched_setaffinity(0, before)

    assert encode({cores[0]}) == encode(set(cores[:2]))


def test_the_movie_is_encoded_on_its_own_thread_beside_the_exr_writes(tmp_path, monkeypatch):
    """x264 runs on a thread of its own behind the files' writer, so a slow encoder and a
    slow EXR write overlap instead of adding up; the files and the movie are those of the
    serial loop."""
    import showrender.formats.exr as exr
    from showrender.formats import video

    show = make_project(tmp_path / "p", CUES, fog=FOG)
    serial = files(render(show, tmp_path / "serial", write_ahead=0).out)
    busy = {"exr": 0, "movie": 0, "both": 0}
    lock = threading.Lock()
    real_write, real_encode = exr.write_exr, video.VideoWriter.write

    def timed(kind, call, *args, **kw):
        with lock:
            busy[kind] += 1
            if busy["exr"] and busy["movie"]:
                busy["both"] += 1
        try:
            time.sleep(0.02)                   # each long enough for the other to start
            return call(*args, **kw)
        finally:
            with lock:
                busy[kind] -= 1

    encoders: set[str] = set()

    def encode(self, *args, **kw):
        encoders.add(threading.current_thread().name)
        return timed("movie", real_encode, self, *args, **kw)

    monkeypatch.setattr(exr, "write_exr", lambda *a, **kw: timed("exr", real_write, *a, **kw))
    monkeypatch.setattr(video.VideoWriter, "write", encode)
    ahead = render(show, tmp_path / "ahead", write_ahead=2)
    assert encoders == {"showrender-movie"}
    assert busy["both"] > 0                    # an EXR and a movie frame were written at once
    assert files(ahead.out) == serial


def test_a_movie_write_error_on_the_encoders_thread_is_one_line(tmp_path, monkeypatch):
    from showrender.errors import FormatError
    from showrender.formats import video

    show = make_project(tmp_path / "p", CUES, fog=FOG)
    calls = {"n": 0}
    real_encode = video.VideoWriter.write

    def full_disk(self, *args, **kw):
        calls["n"] += 1
        if calls["n"] == 5:
            raise FormatError(self.path, None, "cannot write video: [Errno 28] No space left on device")
        return real_encode(self, *args, **kw)

    monkeypatch.setattr(video.VideoWriter, "write", full_disk)
    with pytest.raises(ShowrenderError) as err:
        render(show, tmp_path / "out", write_ahead=2)
    line = str(err.value)
    assert "\n" not in line and "No space left on device" in line and "rerun with --resume" in line, line
    assert not [t for t in threading.enumerate() if t.name in ("showrender-movie", "showrender-writer")]
    for exr_file in (tmp_path / "out").rglob("*.exr"):    # what was written is whole
        read_exr(exr_file)


def _movie_files(found: dict[str, str]) -> dict[str, str]:
    return {n: d for n, d in found.items() if n.endswith(".mp4")}


def test_a_units_last_movie_frames_are_encoded_while_the_next_unit_renders(tmp_path, monkeypatch):
    """One encoder serves the run: a unit's segment is closed on the encoder's thread after
    the next unit has started, so a hold's repeats no longer hold up the kernel."""
    from showrender.pipeline import show_render

    show = make_project(tmp_path / "p", CUES, fog=FOG)
    serial = files(render(show, tmp_path / "serial", write_ahead=0).out)
    second = threading.Event()
    started = {"n": 0}
    real_render, real_close = show_render.Renderer.render, show_render.MovieSegment.close
    closes: list[tuple[str, bool]] = []

    def render_unit(self, *args, **kw):
        started["n"] += 1
        if started["n"] == 2:
            second.set()
        return real_render(self, *args, **kw)

    def close(self):  # the first unit's close waits for the second unit: a deadlock if it ran first
        closes.append((threading.current_thread().name, second.wait(5) if not closes else True))
        return real_close(self)

    monkeypatch.setattr(show_render.Renderer, "render", render_unit)
    monkeypatch.setattr(show_render.MovieSegment, "close", close)
    ahead = render(show, tmp_path / "ahead", write_ahead=2)
    assert started["n"] == 2
    assert closes == [("showrender-movie", True), ("showrender-movie", True)]
    assert files(ahead.out) == serial


def test_a_segment_that_fails_behind_the_next_unit_is_one_line_and_resume_encodes_it(tmp_path, monkeypatch):
    from showrender.errors import FormatError
    from showrender.pipeline import show_render

    show = make_project(tmp_path / "p", CUES, fog=FOG)
    serial = files(render(show, tmp_path / "serial", write_ahead=0).out)
    real_close = show_render.MovieSegment.close

    def full_disk(self):
        self.abort()
        raise FormatError(self.writer.path, None, "cannot write video: [Errno 28] No space left on device")

    monkeypatch.setattr(show_render.MovieSegment, "close", full_disk)
    out = tmp_path / "out"
    with pytest.raises(ShowrenderError) as err:
        render(show, out, write_ahead=2)
    line = str(err.value)
    assert "\n" not in line and "No space left on device" in line and line.count("rerun with --resume") == 1, line
    assert not [t for t in threading.enumerate() if t.name in ("showrender-movie", "showrender-writer")]
    assert not list(out.rglob(".*tmp*"))                 # no half-written segment is left
    for exr_file in out.rglob("*.exr"):                  # what was written is whole
        read_exr(exr_file)
    monkeypatch.setattr(show_render.MovieSegment, "close", real_close)
    resumed = files(render(show, out, write_ahead=2, resume=True).out)
    assert _movie_files(resumed) == _movie_files(serial)
    assert {n: d for n, d in resumed.items() if n.endswith((".exr", ".png"))} == \
        {n: d for n, d in serial.items() if n.endswith((".exr", ".png"))}


def test_ctrl_c_between_units_stops_the_encoder_and_leaves_no_partial_segment(tmp_path, monkeypatch):
    from showrender.pipeline import show_render

    show = make_project(tmp_path / "p", CUES, fog=FOG)
    serial = files(render(show, tmp_path / "serial", write_ahead=0).out)
    real_render = show_render.Renderer.render
    started = {"n": 0}

    def interrupted(self, *args, **kw):
        started["n"] += 1
        if started["n"] == 2:  # the first unit's movie frames may still be on the encoder's queue
            raise KeyboardInterrupt
        return real_render(self, *args, **kw)

    monkeypatch.setattr(show_render.Renderer, "render", interrupted)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        render(show, out, write_ahead=2)
    assert not [t for t in threading.enumerate() if t.name == "showrender-movie" and t.is_alive()]
    assert not list(out.rglob(".*tmp*"))
    for seg in (out / "segments").glob("*.mp4"):       # a segment there was closed whole
        from showrender.formats.video import probe_video
        assert probe_video(seg)["frames"] > 0
    monkeypatch.setattr(show_render.Renderer, "render", real_render)
    resumed = files(render(show, out, write_ahead=2, resume=True).out)
    assert _movie_files(resumed) == _movie_files(serial)


def _movie_unit(tmp_path, index: int, **project):
    """The prepared CUES show (``make_project``'s ``project`` options), its movie into
    ``tmp_path / "out"`` and its unit ``index``."""
    from showrender.pipeline import show_render

    prep = show_render.prepare(read_show(make_project(tmp_path / "p", CUES, **project)), RenderOptions())
    chunks, _, _ = show_render.plan_chunks(prep, RenderOptions())
    movie = show_render.Movie(prep, tmp_path / "out", "h264", 18, caption=False)
    return prep, movie, show_render.plan_units(chunks)[index]


def _one_segment(tmp_path):
    """A real movie segment of the CUES show's first unit (with its chunk), not yet fed."""
    prep, movie, unit = _movie_unit(tmp_path, 0)
    return movie.segment(unit, "f"), unit[0], movie.segment_path(unit, "f"), (prep.venue.height, prep.venue.width)


@pytest.mark.parametrize("error", [RuntimeError("a kernel error"), KeyboardInterrupt()])
def test_movie_encoding_aborts_its_encoder_on_any_exception_in_the_block(tmp_path, error):
    """Any exception in the block (an error, Ctrl-C) stops the encoder's thread and removes
    the segments it had not closed: no temp file, no segment; the block's own exception
    is the one raised. A block that ends normally has its segments closed into place."""
    from showrender.pipeline.show_render import movie_encoding

    seg, chunk, path, (h, w) = _one_segment(tmp_path)
    frame = np.full((h, w, 3), 90, np.uint8)
    with pytest.raises(type(error)):
        with movie_encoding(0.0, 2) as encoder:
            feed = encoder.feed(seg)
            for _ in range(3):
                feed.add(chunk, chunk.start, frame)
            raise error
    assert not [t for t in threading.enumerate() if t.name == "showrender-movie" and t.is_alive()]
    assert not list((tmp_path / "out").rglob(".*tmp*")) and not path.exists()

    seg, chunk, path, _ = _one_segment(tmp_path / "again")
    with movie_encoding(0.0, 2) as encoder:
        encoder.feed(seg).add(chunk, chunk.start, frame)
        encoder.close(seg)
    assert path.is_file() and not list(path.parent.glob(".*tmp*"))
    with movie_encoding(0.0, 0) as serial, movie_encoding(0.0, 2, wanted=False) as unwanted:
        assert serial is None and unwanted is None   # the writing thread encodes; or no movie


def test_ctrl_c_in_a_unit_with_its_own_encoder_leaves_no_temp_and_no_segment(tmp_path):
    """A unit rendered without the caller's encoder (a Dask worker's ``render_unit``) has one
    of its own: Ctrl-C mid-unit stops the writer and that encoder, and leaves no temp file
    and no segment; run again, the unit's segment is closed into place."""
    from showrender.pipeline import show_render

    # unit 1: the fade and the hold after it
    prep, movie, unit = _movie_unit(tmp_path, 1, fog=FOG, extra="render: {fog_steps: 2, chunk_frames: 30}\n")
    out = movie.out
    renderer = show_render.Renderer(prep, out, RenderOptions(out=out, write_ahead=2))
    fingerprint = renderer.fingerprints([unit])[0]
    images = iter(range(1, 100))

    def interrupt(chunk, frame):
        if next(images) == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        show_render.render_unit(renderer, movie, unit, fingerprint, interrupt)
    assert not [t for t in threading.enumerate() if t.name in ("showrender-movie", "showrender-writer")
                and t.is_alive()]
    assert not list(out.rglob(".*tmp*")) and not movie.segment_path(unit, fingerprint).exists()
    show_render.render_unit(renderer, movie, unit, fingerprint, None)
    assert movie.segment_path(unit, fingerprint).is_file() and not list(out.rglob(".*tmp*"))


def test_a_full_disk_mid_render_is_one_line_and_leaves_no_truncated_file(tmp_path):
    """A disk that fills under the first hold's PNG preview (larger than what is left, the
    text files before it smaller): one line naming the file, and no PNG, EXR or movie in
    the folder that does not read back whole. OpenImageIO reports the PNG's short write
    in its error text while write_image still says it went well; the truncated PNG was
    renamed into place."""
    from showrender.formats.display_image import read_image

    show = make_project(tmp_path / "p", CUES, fog=FOG, width=480, height=288, extra="render: {fog_steps: 2}\n")
    out = tmp_path / "out"
    with files_at_most(8_000), pytest.raises(ShowrenderError) as err:   # the PNG: about 18 kB
        render(show, out)
    line = str(err.value)
    assert "\n" not in line and "cue_1_f000000.png: cannot write PNG" in line and "rerun with --resume" in line, line
    assert (out / "cues.json").is_file()                  # the small files before it were written
    for image in [*out.rglob("*.png"), *out.rglob("*.exr")]:
        read_image(image) if image.suffix == ".png" else read_exr(image)
    assert not list(out.rglob(".*tmp*"))


@pytest.mark.parametrize("short", [1, 20, 300])
def test_a_preview_cut_short_by_a_full_disk_is_an_error_not_a_png(tmp_path, short):
    """The loss of a PNG's last bytes (flushed as OpenImageIO closes the file) is in neither
    its return values nor its error text: a preview short by 13 bytes or more was renamed
    into place cut (by 1 to 12, without its IEND chunk). Now one line and no file."""
    from showrender.errors import FormatError
    from showrender.formats.display_image import write_png

    rng = np.random.default_rng(2)
    img = (120 + rng.integers(0, 20, (96, 160, 3))).astype(np.uint8)
    whole = write_png(tmp_path / "whole.png", img).stat().st_size
    with files_at_most(whole - short), pytest.raises(FormatError, match=r"cut.png: cannot write PNG: .*cut short"):
        write_png(tmp_path / "cut.png", img)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["whole.png"]


def test_a_full_disk_at_the_lock_is_one_line_and_leaves_no_lock(tmp_path):
    """The folder's lock is a render's first write: a disk with no room for its few bytes
    is one line, and no empty lock stays behind (one from no host and no pid reads as
    another render's for STALE_AFTER_S, refusing the next render for ten minutes)."""
    show = make_project(tmp_path / "p", CUES, extra="render: {fog_steps: 0}\n")
    out = tmp_path / "out"
    with files_at_most(10), pytest.raises(ShowrenderError) as err:
        render(show, out, video=False)
    line = str(err.value)
    assert "\n" not in line and "render.lock: cannot write" in line and "File too large" in line, line
    assert not (out / "render.lock").exists()
    assert render(show, out, video=False).images_written == 22    # room again: the render runs
