"""A show rendered on Dask (a local cluster of 2 worker processes) against one process:
same bytes, same movie, a worker killed mid-render, parts and assembly, the lock, errors."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import signal
import socket
import subprocess
import sys
import threading
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from showfiles import make_project
from showrender.errors import ShowrenderError
from showrender.formats.show_yaml import read_show
from showrender.pipeline.show_render import RenderOptions, render_show

distributed = pytest.importorskip("distributed")

FOG = "fog: {density: 0.05, albedo: 0.9, anisotropy: 0.2}\nrender: {fog_steps: 2, chunk_frames: 8}\n"
CUES = """  - {cue: 1, label: Dark, fade: 0, hold: 1, levels: {dim1: {intensity: 0}, spot1: {intensity: 0.3, aim: C}}}
  - {cue: 2, label: Up, fade: 2, hold: 1, levels: {dim1: {intensity: 1}, spot1: {pan_deg: 30}}}
  - {cue: 3, label: Out, fade: 1.5, hold: 0.5, levels: {dim1: {intensity: 0.2}, spot2: {intensity: 1, tilt_deg: 20}}}
"""
# units: cue 1's hold | 8 | 8 | 4 + cue 2's hold | 8 | 7 + cue 3's hold


@pytest.fixture(scope="module")
def cluster():
    """One local cluster for the module: 2 worker processes of one thread (a few seconds to start)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.CRITICAL) as c:
        yield c


@pytest.fixture
def one_thread():
    """The in-process reference at the workers' torch thread count (the EXR bytes depend on it)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def project(tmp_path_factory):
    return make_project(tmp_path_factory.mktemp("dist") / "p", CUES, fog=FOG)


@pytest.fixture(scope="module")
def reference(project, tmp_path_factory):
    """The show rendered in this process (``--workers 1``) with one torch thread."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return render(project, tmp_path_factory.mktemp("ref") / "out", video=True)
    finally:
        torch.set_num_threads(before)


def render(show_file, out, said=None, **kw):
    kw.setdefault("progress", False)
    opts = RenderOptions(out=out, video=kw.pop("video", True), **kw)
    return render_show(read_show(show_file), opts, echo=(said.append if said is not None else lambda s: None))


def digests(out: Path) -> dict[str, str]:
    """Every EXR and PNG (frames, holds, contact sheet) by name."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*.exr")) + sorted(out.rglob("*.png"))}


def decoded(movie: Path) -> tuple[np.ndarray, list[Fraction], float]:
    """The frames, each frame's time (s) and the stream's rate."""
    import av

    with av.open(str(movie)) as c:
        s = c.streams.video[0]
        frames = list(c.decode(s))
        times = [f.pts * s.time_base for f in frames]
        return np.stack([f.to_ndarray(format="rgb24") for f in frames]), times, float(s.average_rate)


def worker_loads(client) -> dict[str, int]:
    def count():
        from showrender.pipeline.distributed import LOADS

        return LOADS["count"]

    return client.run(count)


def test_two_workers_write_the_same_bytes_and_the_same_movie(cluster, project, reference, tmp_path):
    from distributed import Client

    with Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)
        loads = worker_loads(client)
        said = []
        s = render(project, tmp_path / "out", said, scheduler=cluster.scheduler_address)
        after = worker_loads(client)
    assert s.images_written == reference.images_written == 38
    ref = digests(reference.out)
    holds = len(list(reference.out.glob("holds/*.exr")))             # render.previews: holds, the default
    assert len(ref) == 38 + holds + 1 and digests(s.out) == ref       # every EXR and PNG, byte for byte
    manifest = json.loads((s.out / "manifest.json").read_text())
    assert manifest == json.loads((reference.out / "manifest.json").read_text())   # fingerprints included
    frames, pts, fps = decoded(s.movie)
    ref_frames, ref_pts, ref_fps = decoded(reference.movie)
    assert np.array_equal(frames, ref_frames) and len(frames) == 60
    assert pts == ref_pts == [Fraction(i, 10) for i in range(60)] and fps == ref_fps == 10
    # each worker read the show and loaded the venue at most once for all its units
    grew = {w: after[w] - loads.get(w, 0) for w in after}
    assert all(n <= 1 for n in grew.values()) and sum(grew.values()) >= 1, grew
    assert any(line.startswith("dask: 2 worker(s) on tcp://") for line in said)
    assert not list(s.out.rglob(".*tmp*"))


def fresh_page_faults(mb: int = 100, times: int = 20) -> int:
    """Minor page faults while a torch tensor of ``mb`` MB (the size of the kernel's larger
    temporaries at 1280x720) is made and freed ``times`` times: 256 per MB each time when
    every block is a fresh mmap."""
    import resource

    import torch

    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(times):
        x = torch.ones(mb * 2**20 // 4)
        del x
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before


PAGES = 100 * 2**20 // 4096


def test_a_worker_reuses_freed_large_blocks(cluster, project, tmp_path):
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_ for its workers, which made every
    frame-sized temporary a fresh mmap (40 % more CPU per unit, docs/show.md); a worker
    that has rendered keeps freed blocks, large ones too, for the next one."""
    from distributed import Client

    with Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)
        assert all(v == "65536" for v in client.run(os.environ.get, "MALLOC_TRIM_THRESHOLD_").values())
        render(project, tmp_path / "out", scheduler=cluster.scheduler_address)
        faults = client.run(fresh_page_faults)
    assert all(n < 5 * PAGES for n in faults.values()), faults   # fresh pages for at most ~1 in 4 of the 20


def test_one_process_reuses_freed_large_blocks_after_a_render(project, tmp_path, one_thread):
    """glibc's own tuning stops at 32 MB: above it each block was mapped anew (4.1 million page
    faults for two units of the benchmark show at 1280x720, 12 % of their CPU)."""
    render(project, tmp_path / "out", workers=1)
    assert fresh_page_faults() < 5 * PAGES


def test_a_worker_killed_mid_render_has_its_units_rerun_with_the_same_bytes(cluster, tmp_path, one_thread):
    """SIGKILL one of the two worker processes while it renders a unit."""
    from distributed import Client

    cues = ("  - {cue: 1, fade: 0, hold: 0.5, levels: {spot1: {intensity: 1, pan_deg: -40}, dim1: {intensity: 1}}}\n"
            "  - {cue: 2, fade: 12, hold: 0.5, levels: {spot1: {pan_deg: 40}, spot2: {intensity: 1, tilt_deg: 30}}}\n")
    show = make_project(tmp_path / "p", cues, fog=FOG, width=96, height=64)
    clean = render(show, tmp_path / "clean")
    out = tmp_path / "killed"
    killed = {}

    def kill_one_busy_worker(client):
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if len(list(out.glob("frames/*.exr"))) >= 3:
                busy = [w for w, keys in client.processing().items() if keys]
                if busy:
                    pid = client.run(os.getpid, workers=[busy[0]])[busy[0]]
                    killed["frames_then"] = len(list(out.glob("frames/*.exr")))
                    os.kill(pid, signal.SIGKILL)
                    killed["pid"] = pid
                    return
            time.sleep(0.005)

    with Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)
        killer = threading.Thread(target=kill_one_busy_worker, args=(client,))
        killer.start()
        try:
            s = render(show, out, scheduler=cluster.scheduler_address)
        finally:
            killer.join()
        assert "pid" in killed and killed["frames_then"] < 120           # killed while frames were still to come
        assert killed["pid"] not in client.run(os.getpid).values()
    assert s.images_written >= 122 and s.skipped_chunks == 0
    assert digests(out) == digests(clean.out)
    assert np.array_equal(decoded(s.movie)[0], decoded(clean.movie)[0])
    assert not list(out.rglob(".*tmp*"))                                    # the dead worker's temps swept


def test_a_worker_that_joins_mid_render_takes_units_with_the_same_bytes(tmp_path, one_thread):
    """A render farm's nodes come up one by one: the render starts on a cluster of one worker,
    a second joins while it runs, takes units (loading the venue once) and the files are the
    same bytes as one process's."""
    from distributed import Client, LocalCluster

    cues = ("  - {cue: 1, fade: 0, hold: 0.5, levels: {spot1: {intensity: 1, pan_deg: -40}, dim1: {intensity: 1}}}\n"
            "  - {cue: 2, fade: 90, hold: 0.5, levels: {spot1: {pan_deg: 40}, spot2: {intensity: 1, tilt_deg: 30}}}\n")
    show = make_project(tmp_path / "p", cues, fog=FOG, width=96, height=64)   # 113 units: 2-3 times a worker's start
    clean = render(show, tmp_path / "clean")
    out = tmp_path / "joined"
    joined = {}
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.CRITICAL) as cluster, Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(1, timeout=60)
        first = set(client.scheduler_info()["workers"])

        def add_a_worker():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and len(list(out.glob("frames/*.exr"))) < 3:
                time.sleep(0.01)
            joined["frames_then"] = len(list(out.glob("frames/*.exr")))
            cluster.scale(2)

        adder = threading.Thread(target=add_a_worker)
        adder.start()
        try:
            s = render(show, out, scheduler=cluster.scheduler_address)
        finally:
            adder.join()
        loads = worker_loads(client)
    late = set(loads) - first
    assert joined["frames_then"] < 300 and len(late) == 1               # it joined while frames were still to come
    assert loads[late.pop()] == 1 and all(n == 1 for n in loads.values()), loads   # it took units, one load each
    assert s.images_written == clean.images_written == 902 and s.skipped_chunks == 0
    assert digests(out) == digests(clean.out)
    assert np.array_equal(decoded(s.movie)[0], decoded(clean.movie)[0])


def test_resume_on_the_cluster_reuses_finished_units(cluster, project, reference, tmp_path, one_thread):
    out = tmp_path / "out"
    first = render(project, out, part=(1, 2))                             # half the units, in this process
    assert first.movie is None and not (out / "manifest.json").exists()
    s = render(project, out, scheduler=cluster.scheduler_address, resume=True)
    assert s.skipped_chunks == 3 and s.rendered == {"new": 3}
    assert digests(out) == digests(reference.out)
    assert np.array_equal(decoded(s.movie)[0], decoded(reference.movie)[0])


def test_a_recorded_show_renders_on_the_cluster_as_in_one_process(cluster, project, tmp_path, one_thread):
    """A .showrec is streamed forward only: each worker reads it for its units in time order."""
    from showrender.formats.showrec import ShowrecWriter
    from showrender.formats.venue_json import read_venue_json
    from showrender.model.timeline import Frame
    from showrender.pipeline.playback import DmxShow, fixture_models

    programmed = read_show(project)
    spec = read_venue_json(programmed.venue)
    dmx = DmxShow(programmed, fixture_models(programmed, {l.id: l.position for l in spec.lights}))
    rec = tmp_path / "r" / "recordings" / "take.showrec"
    rec.parent.mkdir(parents=True)
    with ShowrecWriter(rec, flush_interval_s=None, block_span_us=300_000) as w:
        for i in range(int(dmx.end_s * 40) + 1):                   # the cue list played at 40 Hz
            w.add_frame(Frame(i * 25_000, 1, dmx.state_at(i / 40)[1], source="test"))
    fog = FOG.replace("chunk_frames: 8}", "chunk_frames: 8, min_hold_s: 0.5}")
    show = make_project(tmp_path / "r", "", fog=fog, extra="timeline: ../recordings/take.showrec\n")
    here = render(show, tmp_path / "here")
    there = render(show, tmp_path / "there", scheduler=cluster.scheduler_address)
    assert here.images_written == there.images_written > 10 and here.stills >= 2
    assert digests(there.out) == digests(here.out)
    assert np.array_equal(decoded(there.movie)[0], decoded(here.movie)[0])


def test_parts_then_assemble_equal_the_whole_render(project, reference, tmp_path, one_thread):
    out = tmp_path / "out"
    render(project, out, part=(2, 2))
    with pytest.raises(ShowrenderError) as err:
        render(project, out, assemble=True)
    msg = str(err.value)
    assert "3 of 6 unit(s) not finished, the first unit 1 (frames 0-9, cue 1: new)" in msg and "\n" not in msg
    assert not (out / "manifest.json").exists() and not (out / "test.mp4").exists()
    render(project, out, part=(1, 2))
    said = []
    s = render(project, out, said, assemble=True)
    assert s.images_written == 0 and s.skipped_chunks == 6
    assert digests(out) == digests(reference.out)
    assert json.loads((out / "manifest.json").read_text()) == json.loads((reference.out / "manifest.json").read_text())
    frames, pts, fps = decoded(s.movie)
    assert np.array_equal(frames, decoded(reference.movie)[0]) and pts == [Fraction(i, 10) for i in range(60)] and fps == 10


def test_the_part_option_and_its_errors(project, tmp_path):
    from click.testing import CliRunner

    from showrender.cli.main import cli

    for bad in ("3/2", "0/4", "1", "a/b"):
        result = CliRunner().invoke(cli, ["render", str(project), "--out", str(tmp_path / "o"), "--part", bad])
        assert result.exit_code == 2 and "expected I/N with 1 <= I <= N" in result.output
        assert len(result.output.strip().splitlines()) == 1
    result = CliRunner().invoke(cli, ["render", str(project), "--out", str(tmp_path / "o"), "--workers", "0"])
    assert result.exit_code == 2 and "--workers '0': expected a count of 1 or more, or auto" in result.output


def test_progress_counts_every_workers_frames_in_one_bar(cluster, project, tmp_path, capsys):
    render(project, tmp_path / "out", scheduler=cluster.scheduler_address, progress=True, progress_every=0)
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("test: ")]
    assert len(lines) >= 10                                    # one per image as the workers report them
    assert lines[-1].startswith("test: 60/60 frames (100.0 %)") and "frames/s" in lines[-1]


@pytest.mark.parametrize("images, size, units, cores, expected", [
    (246, (960, 540), 6, 4, 1),          # the demo show: 127 image-megapixels, in this process
    (300, (1280, 720), 5, 4, 4),         # 276 image-megapixels at the benchmark's size: a worker per core
    (300, (640, 360), 5, 4, 1),          # the same images at a quarter of the pixels: not worth a cluster
    (1200, (640, 360), 20, 4, 4),        # 276 image-megapixels again
    (5000, (1920, 1080), 1, 4, 1),       # one unit cannot be shared
    (87_840, (1280, 720), 1440, 1, 1),   # one core: no cluster
    (87_840, (1280, 720), 1440, 2, 1),   # two cores: one process keeps them busy (the whole-show bench)
    (87_840, (1280, 720), 1440, 3, 3),
    (87_840, (1280, 720), 1440, 16, 16),
])
def test_workers_auto_starts_a_cluster_from_the_measured_work(monkeypatch, images, size, units, cores, expected):
    from showrender.pipeline import show_render

    monkeypatch.setattr(show_render.os, "sched_getaffinity", lambda pid: set(range(cores)))
    opts = RenderOptions(workers=None)
    assert show_render.choose_workers(opts, images, size[0] * size[1], units) == expected
    assert show_render.choose_workers(RenderOptions(workers=3), images, size[0] * size[1], units) == 3


def test_a_task_is_a_small_description(project, tmp_path):
    from showrender.pipeline.distributed import UnitTask, make_job
    from showrender.pipeline.show_render import Movie, Renderer, plan_chunks, plan_units, prepare

    show = read_show(project)
    opts = RenderOptions(out=tmp_path / "o")
    prep = prepare(show, opts)
    units = plan_units(plan_chunks(prep, opts)[0])
    renderer = Renderer(prep, tmp_path / "o", opts)
    job = make_job(prep, renderer, Movie(prep, tmp_path / "o", "h264", 18, False), opts, False)
    task = UnitTask(job, 3, (units[3][0].start, units[3][-1].stop))
    assert len(pickle.dumps(task)) < 2048                      # paths, stamps, options: no frames, no tensors
    assert job.show == str(project.absolute()) and Path(job.opts.out).is_absolute()


def test_a_late_worker_checks_itself_before_its_first_unit(project, tmp_path, monkeypatch):
    """A worker that joined after the start-up probe asks the probe's questions of itself in
    the task: another version, a show it cannot see, an output folder that is not the render's
    (no lock file, or another render's) each end the unit with one line, before any work."""
    from dataclasses import replace

    from showrender.pipeline import distributed as dist
    from showrender.pipeline.render_lock import RenderLock
    from showrender.pipeline.show_render import Movie, Renderer, plan_chunks, plan_units, prepare

    out = tmp_path / "o"
    show = read_show(project)
    opts = RenderOptions(out=out)
    prep = prepare(show, opts)
    units = plan_units(plan_chunks(prep, opts)[0])
    with RenderLock(out, None, echo=lambda s: None):
        job = dist.make_job(prep, Renderer(prep, out, opts), None, opts, False)
    assert job.lock == "render.lock" and json.loads(job.holder)["pid"] == os.getpid()

    def unit_error(j):
        monkeypatch.setattr(dist, "_CHECKED", set())
        return dist.run_unit(dist.UnitTask(j, 0, (units[0][0].start, units[0][-1].stop))).error

    assert "cannot see the output folder" in unit_error(job) and "render.lock is missing" in unit_error(job)
    with RenderLock(out, None, echo=lambda s: None):                # another render's lock now
        assert "render.lock is another render's" in unit_error(job)
        now = replace(job, holder=(out / "render.lock").read_text())
        assert "runs showrender" in unit_error(replace(now, version="0.0.0-other")) and \
            "this render 0.0.0-other: install the same version" in unit_error(replace(now, version="0.0.0-other"))
        assert "cannot see the show file /nowhere/show.yaml" in unit_error(replace(now, show="/nowhere/show.yaml"))
        # the checked worker goes on to the unit's own checks (here: another show stamp)
        assert "another show file" in unit_error(replace(now, show_stamp=("x", 0, 0)))


def test_a_unit_stops_once_its_renders_lock_is_gone(project, tmp_path, monkeypatch):
    """Dask cannot stop a running task: after the client stopped (an error, Ctrl-C) and let go
    of the folder, a worker went on writing its unit into it, beside the next render there.
    A worker now looks at the lock while it renders and stops at the next image once it is
    not its render's: one line, the files before it whole, no temp and no segment."""
    from showrender.pipeline import distributed as dist
    from showrender.pipeline.render_lock import RenderLock
    from showrender.pipeline.show_render import Movie, Renderer, plan_chunks, plan_units, prepare

    out = tmp_path / "o"
    opts = RenderOptions(out=out)
    prep = prepare(read_show(project), opts)
    unit = plan_units(plan_chunks(prep, opts)[0])[1]                 # 8 fade frames
    events = []

    class Worker:
        def log_event(self, topic, msg):
            events.append(msg)
            if len(events) == 2:
                (out / "render.lock").unlink()                     # the client has let go of the folder

    monkeypatch.setattr(distributed, "get_worker", lambda: Worker())
    monkeypatch.setattr(dist, "LOCK_CHECK_S", 0.0)
    monkeypatch.setattr(dist, "_CHECKED", set())
    with RenderLock(out, None, echo=lambda s: None):
        movie = Movie(prep, out, "h264", 18, caption=False)
        job = dist.make_job(prep, Renderer(prep, out, opts), movie, opts, False)
        result = dist.run_unit(dist.UnitTask(job, 1, (unit[0].start, unit[-1].stop)))
    assert result.error is not None and "\n" not in result.error, result.error
    assert "unit 2 stopped" in result.error and "render.lock is missing" in result.error
    written = sorted((out / "frames").glob("*.exr"))
    # the images reported, and at most the writer's 2 in flight as the check raised: not the unit's 8
    assert len(events) == 2 and 2 <= len(written) <= 4 < unit[0].stop - unit[0].start
    assert not list(out.rglob(".*tmp*")) and not list(out.rglob("*.mp4"))


def test_a_workers_full_disk_is_one_line_naming_the_worker(project, tmp_path, monkeypatch):
    """A storage error on a worker (a full disk, a read-only or unwritable folder there) ends
    the render with one line naming the file and the worker, as in one process; it used to
    travel to the client as the OSError itself, which the client reads as the scheduler
    lost ("lost the Dask scheduler (OSError: ...)"). Any other OSError stays a traceback."""
    import errno

    from showrender.pipeline import distributed as dist
    from showrender.pipeline.render_lock import RenderLock
    from showrender.pipeline.show_render import Renderer, plan_chunks, plan_units, prepare

    out = tmp_path / "o"
    opts = RenderOptions(out=out)
    prep = prepare(read_show(project), opts)
    unit = plan_units(plan_chunks(prep, opts)[0])[0]
    with RenderLock(out, None, echo=lambda s: None):
        job = dist.make_job(prep, Renderer(prep, out, opts), None, opts, False)
        task = dist.UnitTask(job, 0, (unit[0].start, unit[-1].stop))
        monkeypatch.setattr(dist, "_CHECKED", set())
        frame = str(out / "frames" / "f000001.exr")
        for code, words in ((errno.ENOSPC, "No space left on device"), (errno.EROFS, "Read-only file system")):
            def full(ctx, task, code=code, words=words):
                raise OSError(code, words, frame)

            monkeypatch.setattr(dist, "_render_unit", full)
            line = dist.run_unit(task).error
            assert line is not None and "\n" not in line, line
            assert f"{frame}: {words}" in line and f"on {os.uname().nodename}" in line and "--resume" in line

        def bug(ctx, task):
            raise OSError(errno.EBADF, "Bad file descriptor")

        monkeypatch.setattr(dist, "_render_unit", bug)
        with pytest.raises(OSError, match="Bad file descriptor"):
            dist.run_unit(task)


# ---- errors ----------------------------------------------------------------------

def test_an_unreachable_scheduler_is_one_line(project, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]                               # nothing listens there once closed
    with pytest.raises(ShowrenderError) as err:
        render(project, tmp_path / "out", scheduler=f"tcp://127.0.0.1:{port}", connect_timeout_s=1)
    msg = str(err.value)
    assert msg.startswith(f"--scheduler tcp://127.0.0.1:{port}: cannot reach the Dask scheduler") and "\n" not in msg
    assert not (tmp_path / "out" / "render.lock").exists()


def test_a_worker_with_another_version_is_refused(cluster, project, tmp_path, monkeypatch):
    monkeypatch.setattr("showrender.version.__version__", "999.0")
    with pytest.raises(ShowrenderError) as err:
        render(project, tmp_path / "out", scheduler=cluster.scheduler_address)
    msg = str(err.value)
    assert "runs showrender 0.1.0, this command 999.0: install the same version on every worker" in msg
    assert msg.startswith("worker tcp://") and "\n" not in msg
    assert not list((tmp_path / "out").rglob("*.exr")) and not (tmp_path / "out" / "render.lock").exists()


def test_the_worker_probe_names_what_a_worker_lacks(project, tmp_path):
    from showrender.pipeline.distributed import _probe_function

    probe = _probe_function()
    venue = str(project.parent.parent / "venues" / "floor")
    (tmp_path / ".token").write_text("x")
    ok = probe("showrender", str(project), venue, str(tmp_path), ".token")
    assert ok["problem"] is None and ok["version"] == "0.1.0"
    assert probe("showrender_not_installed", str(project), venue, str(tmp_path), ".token")["problem"].startswith(
        "no showrender_not_installed package (ModuleNotFoundError")
    assert "cannot see the show file" in probe("showrender", str(tmp_path / "x.yaml"), venue, str(tmp_path),
                                               ".token")["problem"]
    assert "cannot see the venue folder" in probe("showrender", str(project), str(tmp_path / "v"), str(tmp_path),
                                                  ".token")["problem"]
    assert "cannot see the output folder" in probe("showrender", str(project), venue, str(tmp_path),
                                                   ".other")["problem"]


def test_a_worker_out_of_memory_is_retried_then_one_line(monkeypatch):
    from showrender.pipeline import distributed as dist

    assert dist._is_out_of_memory(MemoryError()) and dist._is_out_of_memory(
        RuntimeError("[enforce fail at alloc_cpu.cpp:118] DefaultCPUAllocator: can't allocate memory: you tried"))
    assert not dist._is_out_of_memory(RuntimeError("shape mismatch"))
    assert dist.TASK_RETRIES >= 1


# ---- the lock ----------------------------------------------------------------------

def test_a_worker_over_its_memory_limit_is_restarted_then_one_line(tmp_path):
    """Dask's memory limit for real: the nanny kills a worker whose unit goes over it (a
    960x540 unit peaks near 0.9 GB here, the limit is 0.5 GB), the unit runs again on the
    restarted worker, and after Dask's allowed failures the render ends with one line that
    says how often and what the limit was, the frames already written complete."""
    import dask
    from distributed import LocalCluster

    from showrender.formats.exr import read_exr
    from showrender.pipeline.distributed import DistributedError

    cues = ("  - {cue: 1, fade: 0, hold: 0.5, levels: {spot1: {intensity: 1, pan_deg: -40}, dim1: {intensity: 1}}}\n"
            "  - {cue: 2, fade: 2, hold: 0.5, levels: {spot1: {pan_deg: 40}, spot2: {intensity: 1, tilt_deg: 30}}}\n")
    show = make_project(tmp_path / "p", cues, fog=FOG, width=960, height=540)
    out = tmp_path / "out"
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=":0",
                         memory_limit="500MB", silence_logs=logging.CRITICAL) as cluster:
        with pytest.raises(DistributedError) as err:
            render(show, out, scheduler=cluster.scheduler_address)
    line = str(err.value)
    assert "\n" not in line and "was lost with its worker 2 times (killed, or out of memory" in line, line
    assert "each worker may use 0.47 GiB" in line and "rerun with --resume" in line, line
    written = sorted(out.glob("frames/*.exr")) + sorted(out.glob("holds/*.exr"))
    assert all(read_exr(p)[0].shape[:2] == (540, 960) for p in written)   # what was written is whole


def test_a_second_render_into_the_same_folder_is_refused(project, tmp_path):
    from showrender.pipeline.render_lock import RenderLock, lock_name

    out = tmp_path / "out"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        out.mkdir()
        (out / lock_name(None)).write_text(json.dumps({"host": socket.gethostname(), "pid": holder.pid,
                                                       "started": time.time()}))
        with pytest.raises(ShowrenderError) as err:
            render(project, out)
        msg = str(err.value)
        assert f"another render writes into {out} now (pid {holder.pid} on {socket.gethostname()}" in msg
        assert "\n" not in msg and sorted(p.name for p in out.iterdir()) == ["render.lock"]   # nothing written
        with pytest.raises(ShowrenderError, match="another render writes"):
            render(project, out, part=(1, 2))                   # a part waits for the whole render too
    finally:
        holder.kill()
        holder.wait()
    said = []
    render(project, out, said, video=False, cues=(1, 1))          # its pid is dead on this host: stale
    assert f"removed a stale lock of pid {holder.pid} on {socket.gethostname()} (render.lock)" in said
    assert not (out / "render.lock").exists()
    # parts run side by side; a whole render waits for them
    with RenderLock(out, (1, 2)), RenderLock(out, (2, 2)):
        with pytest.raises(ShowrenderError, match="render.part-1-of-2.lock: another render"):
            RenderLock(out).acquire()
        with pytest.raises(ShowrenderError, match="render.part-2-of-2.lock: another render"):
            RenderLock(out, (2, 2)).acquire()
    assert not list(out.glob("*.lock"))


def test_a_lock_from_another_host_is_stale_only_when_its_heartbeat_stops(tmp_path):
    from showrender.pipeline.render_lock import STALE_AFTER_S, RenderLock, is_stale

    lock = tmp_path / "render.lock"
    lock.write_text(json.dumps({"host": "render-node-7", "pid": 1, "started": time.time()}))
    assert not is_stale(lock)
    with pytest.raises(ShowrenderError, match="pid 1 on render-node-7"):
        RenderLock(tmp_path).acquire()
    old = time.time() - STALE_AFTER_S - 5
    os.utime(lock, (old, old))
    assert is_stale(lock)
    with RenderLock(tmp_path, echo=lambda s: None) as held:
        assert json.loads(held.path.read_text())["host"] == socket.gethostname()
    assert not lock.exists()
